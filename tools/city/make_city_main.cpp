// make-city: a >= 10 km^2 test city from the Den Haag tile and the Zurich subset (issue 15,
// docs/city.md). Same options and seed -> byte-identical CityJSON.
//   make-city --output city.city.json [--area_km2 10] [--seed 1] [--gap_m 40]
//             [--terrain_spacing_m 10] [--blend_m 50] [--zurich_share 0.15]
//             [--homes_output homes.json] [--denhaag DenHaag_01.city.json] [--zurich zurich_subset_lod2.city.json]
#include <cstdio>
#include <fstream>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "common/error.h"

#include "common/stage_main.h"
#include "tools/city/city.h"

int main(int argc, char** argv) {
  using namespace viewtour;
  Options o("make-city");
  o.AddString("denhaag", VIEWTOUR_DATASETS_DIR "/denhaag_tile01_lod2_terrain/DenHaag_01.city.json", {},
              "the Den Haag tile (CityJSON, LoD2 + TINRelief)");
  o.AddString("zurich", VIEWTOUR_DATASETS_DIR "/zurich_subset_lod2/zurich_subset_lod2.city.json", {},
              "the Zurich subset (CityJSON, LoD2 buildings)");
  o.AddOutput("output CityJSON (written atomically)");
  o.AddString("homes_output", "", {},
              "also write the cell corners as JSON [[x, y], ...] in viewtour-surface's local frame, for viewtour-viewpoints --homes");
  o.AddDouble("area_km2", 10, 0.01, 5000, "requested area; the square grid of cells covers at least this");
  o.AddInt("seed", 1, 0, 4294967295.0, "random seed (cells, rotations, offsets, Zurich angles)");
  o.AddDouble("gap_m", 40, 4, 1000, "cell side = the tile's longer side + gap_m; copies stand >= gap_m/2 apart");
  o.AddDouble("terrain_spacing_m", 10, 0.5, 1000, "spacing of the regular terrain grid, m");
  o.AddDouble("blend_m", 50, 0, 1000, "band inside each tile's TIN border blended to the common ground level, m");
  o.AddDouble("zurich_share", 0.15, 0, 0.9, "share of the cells filled with Zurich buildings (0: none)");
  AddCommonOptions(o);
  StageInfo info{"make-city", "0.1.0", "Den Haag tile + Zurich subset -> a seeded >= N km^2 CityJSON city"};
  return StageMain(argc, argv, info, o, [](const Options& opt) {
    CityOptions c;
    c.denhaag_path = opt.GetString("denhaag");
    c.zurich_path = opt.GetString("zurich");
    c.area_km2 = opt.GetDouble("area_km2");
    c.seed = static_cast<uint64_t>(opt.GetInt("seed"));
    c.gap_m = opt.GetDouble("gap_m");
    c.terrain_spacing_m = opt.GetDouble("terrain_spacing_m");
    c.blend_m = opt.GetDouble("blend_m");
    c.zurich_share = opt.GetDouble("zurich_share");
    CityStats st = BuildCity(c, opt.GetString("output"));
    if (const std::string homes = opt.GetString("homes_output"); !homes.empty()) {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& h : st.homes_local) list.push_back({h[0], h[1]});
      const std::string tmp = homes + ".tmp";
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      out << list.dump() << "\n";
      out.close();
      if (!out || std::rename(tmp.c_str(), homes.c_str()) != 0) throw Error(homes + ": cannot write the homes");
      spdlog::info("{}: {} homes (cell corners) in the surface frame with origin ({:.0f}, {:.0f}, {:.0f})", homes,
                   st.homes_local.size(), st.origin[0], st.origin[1], st.origin[2]);
    }
    spdlog::info("{}: {} x {} cells of {:.1f} m = {:.2f} km^2 ({:.0f} x {:.0f} m), {} Den Haag tiles, "
                 "{} Zurich cells, {} buildings, {} city objects, {} vertices, {} terrain triangles, "
                 "ground level {:.3f} m",
                 opt.GetString("output"), st.cells_x, st.cells_y, st.cell_m, st.area_km2, st.width_m,
                 st.height_m, st.denhaag_copies, st.zurich_cells, st.buildings, st.city_objects,
                 st.vertices, st.terrain_triangles, st.ground_z);
  });
}
