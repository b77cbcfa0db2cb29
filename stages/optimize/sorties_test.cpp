// Sorties (SPEC §2.7): battery-limited plans, the split inside the search, and the promise that
// an unlimited battery with no hover cost reproduces the single-tour solutions of before.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "common/instance.h"
#include "stages/optimize/test_fixtures.h"

namespace viewtour {
namespace {
using namespace testing_fixtures;

std::string Args(const Files& f) {
  return std::string(VIEWTOUR_OPTIMIZE_EXE) + " --viewpoints " + f.vp + " --visibility " + f.vis +
         " --graph " + f.graph;
}

// Tour and photos of a solution file, one line each.
std::string TourAndPhotos(const std::string& path) {
  SolutionData d = ReadSolution(path);
  std::ostringstream os;
  os << "tour";
  for (uint32_t k : d.tour) os << ' ' << k;
  os << "\nphotos";
  for (size_t i = 0; i < d.photo_viewpoint.size(); ++i) os << ' ' << d.photo_viewpoint[i] << ':' << d.photo_direction[i];
  os << '\n';
  return os.str();
}

// testdata/single_tour_golden.txt holds the tours and photos that viewtour-optimize 0.2.0 (commit
// bdb5574, before sorties existed) wrote for these runs. An unlimited battery without hover cost
// must give them back exactly. VIEWTOUR_WRITE_GOLDEN=1 rewrites the file (only ever from a build
// of that commit).
TEST(Sorties, UnlimitedBatteryReproducesTheSingleTourSolutions) {
  fs::path dir = TempDir() / "golden";
  fs::create_directories(dir);
  Files f = WriteArtifacts(MakeSynthetic(21, 30, 4, 60, 30, 0.1), dir, "g");
  Files f2 = WriteArtifacts(MakeSynthetic(7, 40, 6, 90, 28, 0.08), dir, "h");
  const bool write = std::getenv("VIEWTOUR_WRITE_GOLDEN") != nullptr;
  const std::string extra = write ? "" : " --battery_wh 0 --hover_power_w 0";
  std::string got, out;
  int run = 0;
  for (const Files* files : {&f, &f2}) {
    for (const char* solver : {"--solver ga --generations 12 --seed 4", "--solver greedy",
                               "--solver ga --preset paper --generations 6 --seed 9",
                               "--solver ga --time_limit 0 --generations 30 --seed 2"}) {
      std::string sol = (dir / ("s" + std::to_string(run++) + ".h5")).string();
      ASSERT_EQ(RunCommand("SOURCE_DATE_EPOCH=1700000000 " + Args(*files) + " " + solver + extra +
                               " --threads 2 --log_level warn --output " + sol, &out), 0) << out;
      got += std::string(solver) + "\n" + TourAndPhotos(sol);
    }
  }
  const std::string golden = std::string(VIEWTOUR_OPTIMIZE_TESTDATA) + "/single_tour_golden.txt";
  if (write) {
    std::ofstream(golden) << got;
    GTEST_SKIP() << "wrote " << golden;
  }
  EXPECT_EQ(got, Bytes(golden));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
