// make-city: the area asked for is covered, copies do not overlap, the same seed gives the same
// bytes and another seed other bytes, the terrain has no cliffs, and the surface stage reads the
// file with the terrain as ground (docs/city.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "tools/city/city.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

CityOptions Small(uint64_t seed) {
  CityOptions o;
  o.denhaag_path = VIEWTOUR_DATASETS_DIR "/denhaag_tile01_lod2_terrain/DenHaag_01.city.json";
  o.zurich_path = VIEWTOUR_DATASETS_DIR "/zurich_subset_lod2/zurich_subset_lod2.city.json";
  o.area_km2 = 2.5;  // 2 x 2 cells
  o.seed = seed;
  o.zurich_share = 0.25;
  o.terrain_spacing_m = 20;
  return o;
}

class CityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("city_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(CityTest, CoversTheAreaAndCopiesDoNotOverlap) {
  for (double area : {2.5, 10.0}) {
    CityOptions o = Small(7);
    o.area_km2 = area;
    CityStats st = BuildCity(o, (dir_ / "c.city.json").string());
    EXPECT_GE(st.area_km2, area);
    EXPECT_EQ(st.denhaag_copies + st.zurich_cells, st.cells_x * st.cells_y);
    EXPECT_GE(st.zurich_cells, 1);
    ASSERT_EQ(st.copies.size(), static_cast<size_t>(st.cells_x * st.cells_y));
    for (size_t a = 0; a < st.copies.size(); ++a) {
      const CityCopy& p = st.copies[a];
      EXPECT_GT(p.buildings, 0);
      // Inside its own cell, with the street margin.
      EXPECT_GE(p.min_x, p.cell_x * st.cell_m + o.gap_m / 4 - 1e-6);
      EXPECT_LE(p.max_x, (p.cell_x + 1) * st.cell_m - o.gap_m / 4 + 1e-6);
      EXPECT_GE(p.min_y, p.cell_y * st.cell_m + o.gap_m / 4 - 1e-6);
      EXPECT_LE(p.max_y, (p.cell_y + 1) * st.cell_m - o.gap_m / 4 + 1e-6);
      for (size_t b = a + 1; b < st.copies.size(); ++b) {
        const CityCopy& q = st.copies[b];
        const bool apart = p.max_x < q.min_x || q.max_x < p.min_x || p.max_y < q.min_y || q.max_y < p.min_y;
        EXPECT_TRUE(apart) << "copies " << a << " and " << b << " overlap";
      }
    }
    // A home at every cell corner, in the open: >= gap/4 from each copy's box on some axis.
    ASSERT_EQ(st.homes_local.size(), static_cast<size_t>((st.cells_x + 1) * (st.cells_y + 1)));
    EXPECT_EQ(st.origin[0], 78200);
    EXPECT_EQ(st.origin[1], 457600);
    const double shift_x = 78248.66 - st.origin[0], shift_y = 457604.591 - st.origin[1];
    for (const auto& h : st.homes_local) {
      const double x = h[0] - shift_x, y = h[1] - shift_y;
      for (const CityCopy& p : st.copies) {
        const double out = std::max({p.min_x - x, x - p.max_x, p.min_y - y, y - p.max_y});
        EXPECT_GE(out, o.gap_m / 4 - 0.01) << "home " << x << ", " << y;
      }
    }
  }
}

TEST_F(CityTest, SameSeedSameBytesOtherSeedOtherLayout) {
  const fs::path a = dir_ / "a.city.json", b = dir_ / "b.city.json", c = dir_ / "c.city.json";
  CityStats sa = BuildCity(Small(3), a.string());
  BuildCity(Small(3), b.string());
  CityStats sc = BuildCity(Small(4), c.string());
  const std::string ta = ReadAll(a);
  EXPECT_GT(ta.size(), 1000000u);
  EXPECT_EQ(ta, ReadAll(b));
  EXPECT_NE(ta, ReadAll(c));
  bool differs = false;
  for (size_t i = 0; i < sa.copies.size(); ++i) {
    differs |= sa.copies[i].min_x != sc.copies[i].min_x || sa.copies[i].rotation_deg != sc.copies[i].rotation_deg;
  }
  EXPECT_TRUE(differs);
  EXPECT_FALSE(fs::exists(a.string() + ".tmp." + std::to_string(::getpid())));
}

TEST_F(CityTest, TerrainIsOneContinuousSheetWithoutCliffs) {
  const fs::path p = dir_ / "t.city.json";
  CityOptions o = Small(5);
  CityStats st = BuildCity(o, p.string());
  nlohmann::json doc = nlohmann::json::parse(ReadAll(p));
  ASSERT_EQ(doc["CityObjects"]["terrain"]["type"], "TINRelief");
  const auto& faces = doc["CityObjects"]["terrain"]["geometry"][0]["boundaries"];
  EXPECT_EQ(static_cast<long long>(faces.size()), st.terrain_triangles);
  const auto& v = doc["vertices"];
  const double scale = doc["transform"]["scale"][2].get<double>();
  // Every terrain edge is short and no steeper than the source TIN allows (< 1:1).
  double steepest = 0;
  for (const auto& f : faces) {
    const auto& r = f[0];
    for (int k = 0; k < 3; ++k) {
      const auto& a = v[r[k].get<int>()];
      const auto& b = v[r[(k + 1) % 3].get<int>()];
      const double run = std::hypot(a[0].get<double>() - b[0].get<double>(), a[1].get<double>() - b[1].get<double>()) * scale;
      const double rise = std::abs(a[2].get<double>() - b[2].get<double>()) * scale;
      ASSERT_LT(run, 2 * o.terrain_spacing_m);
      steepest = std::max(steepest, rise / run);
    }
  }
  EXPECT_LT(steepest, 1.0);
  // The outer border of the grid lies on the common ground level.
  const double g = doc["metadata"]["viewtour_city"]["ground_z"].get<double>();
  EXPECT_NEAR(v[faces[0][0][0].get<int>()][2].get<double>() * scale, g, 1e-3);
}

TEST_F(CityTest, BadInputIsAnInputError) {
  CityOptions o = Small(1);
  o.denhaag_path = (dir_ / "missing.city.json").string();
  EXPECT_THROW(BuildCity(o, (dir_ / "x.city.json").string()), InputError);
  std::ofstream(dir_ / "notcity.json") << "{\"type\": \"FeatureCollection\"}";
  o.denhaag_path = (dir_ / "notcity.json").string();
  EXPECT_THROW(BuildCity(o, (dir_ / "x.city.json").string()), InputError);
  EXPECT_FALSE(fs::exists(dir_ / "x.city.json"));
  // The Zurich subset has no terrain: a tile without TINRelief is refused.
  o.denhaag_path = o.zurich_path;
  EXPECT_THROW(BuildCity(o, (dir_ / "x.city.json").string()), InputError);
}

// The CLI end to end: exit codes, and viewtour-surface reads the city with ground excluded.
TEST_F(CityTest, CliWritesACityTheSurfaceStageReads) {
  const fs::path city = dir_ / "cli.city.json";
  const std::string exe = MAKE_CITY_EXE;
  EXPECT_EQ(WEXITSTATUS(std::system((exe + " --output " + city.string() + " --area_km2 -1 2>/dev/null").c_str())), 2);
  EXPECT_EQ(WEXITSTATUS(std::system((exe + " --output " + city.string() + " --denhaag " + (dir_ / "nope.json").string() +
                                     " 2>/dev/null").c_str())), 3);
  EXPECT_FALSE(fs::exists(city));
  ASSERT_EQ(std::system((exe + " --output " + city.string() +
                         " --area_km2 1.2 --zurich_share 0.5 --terrain_spacing_m 20 --log_level warn").c_str()), 0);
  const fs::path surface = dir_ / "surface.h5", log = dir_ / "surface.log";
  ASSERT_EQ(std::system((std::string(SURFACE_EXE) + " --mesh " + city.string() + " --output " + surface.string() +
                         " --sample_spacing 5 --ground exclude > " + log.string() + " 2>&1").c_str()), 0)
      << ReadAll(log);
  EXPECT_TRUE(fs::exists(surface));
}

}  // namespace
}  // namespace viewtour
