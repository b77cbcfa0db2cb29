// Geometric ground classification for meshes without ground labels (issue 13, docs/surface.md
// "Ground without labels"): a terrain model from the mesh's lowest surfaces on a grid, cleaned
// by a progressive morphological filter (Zhang et al. 2003), then faces that face up and lie on
// that terrain are tagged ground.
#pragma once

#include <cstdint>
#include <vector>

namespace viewtour {

struct GroundClassOptions {
  double cell_m = 0;             // grid cell; 0 = max(1 m, sqrt(xy bbox area / 4e6))
  double max_window_m = 130;     // largest opening window: structures narrower are removed
  double slope = 0.3;            // terrain slope tolerated by the progressive thresholds
  double height_tol_m = 0.5;     // dh0: a face point within this of the terrain is on it
  double max_height_m = 2.5;     // dh_max: cap of the progressive thresholds
  double max_face_slope_deg = 40;  // ground faces are at most this steep
  double min_cover = 0.05;       // tags covering less of the mesh's plan area are dropped
};

struct GroundClassResult {
  std::vector<uint8_t> ground;   // F, 1 = tagged ground
  uint64_t tagged = 0;           // faces tagged
  uint64_t grown = 0;            // of those, tagged because their upward patch is ground
  double cell_m = 0;             // the cell size used
  uint64_t cells = 0;            // grid cells with surface in them
  uint64_t ground_cells = 0;     // of those, cells the filter kept as terrain
  double plan_share = 0;         // plan area of the tagged faces / plan area of the cells
  bool rejected = false;         // plan_share < min_cover: no terrain, nothing tagged
  // Per face (diagnostics, ground-check): the mean height of its lattice points above the
  // terrain used by the face test; NaN for faces that do not face up.
  std::vector<float> height;
};

// vertices: V by 3 (Z up, metres), faces: F by 3 with outward winding where known. Deterministic
// (the same result for any thread count).
GroundClassResult ClassifyGround(const std::vector<double>& vertices,
                                 const std::vector<uint32_t>& faces,
                                 const GroundClassOptions& options = {});

}  // namespace viewtour
