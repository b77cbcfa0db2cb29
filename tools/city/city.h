// make-city: a seeded synthetic city of >= N km^2 built from the real CityJSON data in
// datasets/ (issue 15, docs/city.md). Copies of the Den Haag LoD2 tile (rotated by multiples of
// 90 deg, jittered in their cells) and cells of Zurich LoD2 buildings (each at an arbitrary
// angle) on a square grid, standing on one regular-grid TINRelief terrain: the tile's TIN
// resampled inside each copy, blended to a common ground level towards the copy's TIN border
// and flat between copies, so there are no gaps or cliffs. Output: one CityJSON 2.0 file
// (EPSG:7415, millimetre integer vertices) that viewtour-surface reads; the terrain keeps the
// TINRelief type, so `ground: exclude` drops it. Same options and seed -> byte-identical file.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace viewtour {

struct CityOptions {
  double area_km2 = 10;           // requested area; the grid's area is at least this
  uint64_t seed = 1;              // placements, rotations, which cells hold Zurich buildings
  double gap_m = 40;              // cell side = the tile's longer side + gap_m (streets)
  double terrain_spacing_m = 10;  // the terrain grid's spacing
  double blend_m = 50;            // band inside a copy's TIN border blended to the ground level
  double zurich_share = 0.15;     // share of the cells that hold Zurich buildings (0: none)
  std::string denhaag_path;       // DenHaag_01.city.json (LoD2 + TINRelief)
  std::string zurich_path;        // zurich_subset_lod2.city.json (LoD2 buildings)
};

// One placed copy: a Den Haag tile or one Zurich cell. The box is the xy extent of its
// buildings (and, for a tile, its TIN) in the output CRS, metres.
struct CityCopy {
  std::string source;  // "denhaag" or "zurich"
  int cell_x = 0, cell_y = 0;
  int rotation_deg = 0;  // Den Haag tiles: 0, 90, 180, 270; Zurich cells: 0 (each building has its own)
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
  int buildings = 0;
};

struct CityStats {
  int cells_x = 0, cells_y = 0;
  double cell_m = 0;
  double width_m = 0, height_m = 0, area_km2 = 0;
  double ground_z = 0;  // common ground level (the tile's median terrain height), m
  int denhaag_copies = 0, zurich_cells = 0;
  long long buildings = 0, city_objects = 0, vertices = 0, terrain_triangles = 0;
  std::vector<CityCopy> copies;
  // Takeoff points for battery-limited sorties: every cell corner (a street crossing, >= gap_m/4
  // from any building in x and y), as [x, y] in viewtour-surface's local frame (source minus the
  // bounding-box minimum floored to 100 m, docs/surface.md), for `viewtour-viewpoints --homes`.
  std::vector<std::array<double, 2>> homes_local;
  double origin[3] = {0, 0, 0};  // that frame's origin in EPSG:7415
};

// Builds the city and writes it atomically to `output_path` (a temporary file renamed at the
// end). Throws UsageError for bad options, InputError for unreadable or unexpected inputs.
CityStats BuildCity(const CityOptions& options, const std::string& output_path);

}  // namespace viewtour
