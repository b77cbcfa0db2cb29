// The buried-sample filter (option buried_samples): samples under a ground-tagged face.
#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <set>

#include "common/error.h"
#include "common/options.h"
#include "stages/surface/enclosed_samples.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

// A closed 4 × 4 m box from z = -1.5 to 3 ("building") through a 10 × 10 m terrain plate at
// z = 0 ("terrain", up-facing, ground-tagged by its name), or without the plate.
std::string WriteScene(const std::string& name, bool with_terrain) {
  fs::path dir = fs::temp_directory_path() / ("surface_buried_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::string path = (dir / (name + ".obj")).string();
  std::vector<double> bv;
  std::vector<uint32_t> bf;
  testing::Box(4, 4, 4.5, &bv, &bf);
  std::ofstream out(path);
  out << "o building\n";
  for (size_t i = 0; i < bv.size(); i += 3)
    out << "v " << bv[i] << " " << bv[i + 1] << " " << bv[i + 2] - 1.5 << "\n";
  for (size_t i = 0; i < bf.size(); i += 3)
    out << "f " << bf[i] + 1 << " " << bf[i + 1] + 1 << " " << bf[i + 2] + 1 << "\n";
  if (with_terrain) {
    out << "o terrain\n";
    out << "v -3 -3 0\nv 7 -3 0\nv 7 7 0\nv -3 7 0\n";
    out << "f 9 10 11\nf 9 11 12\n";
  }
  return path;
}

SurfaceData RunStage(const std::string& path, bool drop_buried) {
  SurfaceOptions o;
  o.sample_spacing_m = 0.25;
  o.up_axis = "z";
  o.drop_buried = drop_buried;
  return RunSurface(o, path);
}

std::set<std::array<double, 3>> PointSet(const SurfaceData& d, bool below_only = false) {
  std::set<std::array<double, 3>> s;
  for (size_t i = 0; i < d.num_samples(); ++i)
    if (!below_only || d.points[3 * i + 2] < -1e-6)
      s.insert({d.points[3 * i], d.points[3 * i + 1], d.points[3 * i + 2]});
  return s;
}

TEST(BuriedSamples, WallSamplesUnderTheTerrainAreDroppedThoseAboveKept) {
  const std::string path = WriteScene("box_in_terrain", true);
  SurfaceData drop = RunStage(path, true), keep = RunStage(path, false);
  ASSERT_GT(keep.stats.at("ground_faces"), 0);
  // Samples are in the local frame: source z = local z + origin z.
  const double z0 = drop.origin[2];
  std::set<std::array<double, 3>> kept = PointSet(keep), dropped = PointSet(drop);
  size_t below = 0;
  for (const auto& p : kept) below += p[2] + z0 < -1e-6;
  ASSERT_GT(below, 50u) << "the test needs wall samples under the plate";
  EXPECT_EQ(drop.stats.at("buried_samples_dropped"), static_cast<double>(below));
  EXPECT_EQ(keep.stats.at("buried_samples_dropped"), 0);
  EXPECT_EQ(keep.num_samples(), drop.num_samples() + below);
  for (const auto& p : dropped) EXPECT_GE(p[2] + z0, -1e-6) << "a sample under the plate is left";
  // Every sample above the plate is kept, unchanged.
  for (const auto& p : kept)
    if (p[2] + z0 >= -1e-6) EXPECT_TRUE(dropped.count(p)) << "sample at z " << p[2] + z0 << " lost";
}

TEST(BuriedSamples, SceneWithoutGroundFacesDropsNothing) {
  const std::string path = WriteScene("box_alone", false);
  SurfaceData drop = RunStage(path, true), keep = RunStage(path, false);
  EXPECT_EQ(drop.stats.at("ground_faces"), 0);
  EXPECT_EQ(drop.stats.at("buried_samples_dropped"), 0);
  EXPECT_EQ(PointSet(drop), PointSet(keep));
  EXPECT_GT(drop.num_samples(), 100u);
}

// One horizontal ground triangle at z = h wound up (+z) or down (a base), samples below it.
std::vector<uint8_t> UnderOneFace(bool face_up, const std::vector<double>& sample_z,
                                  bool tag_ground = true) {
  std::vector<double> v = {-10, -10, 2, 10, -10, 2, 0, 10, 2};
  std::vector<uint32_t> f = face_up ? std::vector<uint32_t>{0, 1, 2} : std::vector<uint32_t>{0, 2, 1};
  std::vector<uint8_t> ground = {static_cast<uint8_t>(tag_ground)};
  std::vector<double> points;
  std::vector<float> normals;
  for (double z : sample_z) {
    points.insert(points.end(), {0.0, 0.0, z});
    normals.insert(normals.end(), {1.f, 0.f, 0.f});  // a wall facing +x
  }
  return FindBuriedSamples(v, f, ground, points, normals, 0.01, 1.0);
}

TEST(BuriedSamples, UpFacingGroundBuriesAtAnyDepthDownFacingOnlyWithinOneMetre) {
  // Samples at 0.5 m, 1.5 m and 5 m under the face, and one above it.
  const std::vector<double> z = {1.5, 0.5, -3, 2.5};
  EXPECT_EQ(UnderOneFace(true, z), (std::vector<uint8_t>{1, 1, 1, 0}));
  EXPECT_EQ(UnderOneFace(false, z), (std::vector<uint8_t>{1, 0, 0, 0}));
  EXPECT_EQ(UnderOneFace(true, z, false), (std::vector<uint8_t>{0, 0, 0, 0}));
}

TEST(BuriedSamples, OptionDefaultsToDropAndTakesKeep) {
  Options o("surface");
  DeclareSurfaceOptions(o);
  EXPECT_TRUE(SurfaceOptionsFrom(o).drop_buried);
  o.Parse({"--buried_samples", "keep"});
  EXPECT_FALSE(SurfaceOptionsFrom(o).drop_buried);
  EXPECT_THROW(o.Parse({"--buried_samples", "maybe"}), UsageError);
}

}  // namespace
}  // namespace viewtour
