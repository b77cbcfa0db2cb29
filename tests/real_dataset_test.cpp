// Real datasets through the real stages as processes (surface -> viewpoints -> visibility ->
// graph -> optimize): every solver's solution must be feasible per the evaluator
// (`viewtour-optimize --evaluate`).
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/test_helpers.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;
using test::RunCommand;

// Linz ID_1039 with 4-m viewpoint spacing has a cluster of viewpoints that no tour stop links
// to directly: the repair's path insertion must reach it from both sides; on bag3d at 120
// viewpoints the two cheapest paths share a viewpoint and the way back must go around it
// (greedy returned an infeasible solution on both before).
TEST(Stage, SolutionsOnARealDatasetAreFeasible) {
  const std::string bin = test::BinDir().string();
  for (const char* exe : {"viewtour-surface", "viewtour-viewpoints", "viewtour-visibility",
                          "viewtour-graph", "viewtour-optimize"})
    ASSERT_TRUE(fs::exists(bin + "/" + exe)) << exe << " not built in " << bin;
  struct Case {
    const char* mesh;
    const char* surface_options;
    const char* viewpoint_options;
  };
  const Case cases[] = {
      {"bag3d_multi_lod_10bldg/multi_lod.obj", "--sample_spacing 2", "--viewpoint_spacing 16 --max_viewpoints 60"},
      {"linz_lod2_single_buildings/linz_ID_1039.obj", "--sample_spacing 2 --up_axis y",
       "--viewpoint_spacing 4 --max_viewpoints 150"},
      // bench-table4's bag3d: both shortest paths to the far cluster pass the same viewpoint.
      {"bag3d_multi_lod_10bldg/multi_lod.obj", "--sample_spacing 1", "--viewpoint_spacing 16 --max_viewpoints 120"},
  };
  const fs::path root = test::FreshTempDir("real-dataset");
  int solved = 0;
  for (const Case& c : cases) {
    const std::string mesh = test::Dataset(c.mesh);
    fs::path dir = root / "real";
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string surface = (dir / "surface.h5").string(), vp = (dir / "viewpoints.h5").string(),
                      vis = (dir / "visibility.h5").string(), graph = (dir / "graph.h5").string();
    const std::string optimize = bin + "/viewtour-optimize --viewpoints " + vp + " --visibility " + vis +
                                 " --graph " + graph;
    std::string out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-surface --mesh " + mesh + " --output " + surface + " " +
                      c.surface_options + " --log_level warn", &out), 0) << out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-viewpoints --surface " + surface + " --output " + vp + " " +
                      c.viewpoint_options + " --log_level warn", &out), 0) << out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-visibility --surface " + surface + " --viewpoints " + vp +
                      " --output " + vis + " --log_level warn", &out), 0) << out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-graph --surface " + surface + " --viewpoints " + vp +
                      " --output " + graph + " --log_level warn", &out), 0) << out;
    const std::vector<std::string> runs = {"--solver greedy", "--solver ga --time_limit 3",
                                           "--solver ga --preset paper --generations 15"};
    for (size_t i = 0; i < runs.size(); ++i) {
      std::string sol = (dir / ("s" + std::to_string(i) + ".h5")).string();
      int rc = RunCommand(optimize + " " + runs[i] + " --log_level warn --output " + sol, &out);
      if (rc == 3 && out.find("instance is infeasible") != std::string::npos) break;  // reported, fine
      ASSERT_EQ(rc, 0) << c.mesh << " " << runs[i] << ": " << out;
      ASSERT_EQ(RunCommand(optimize + " --evaluate " + sol, &out), 0) << c.mesh << " " << runs[i] << ": " << out;
      EXPECT_NE(out.find("feasible: yes"), std::string::npos) << c.mesh << " " << runs[i] << ": " << out;
      ++solved;
    }
  }
  fs::remove_all(root);
  EXPECT_GE(solved, 3) << "no real instance was solved";
}

}  // namespace
}  // namespace viewtour
