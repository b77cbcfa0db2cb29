// The enclosed-sample filter (option enclosed_samples): touching solids, nested solids.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <set>

#include "common/error.h"
#include "common/options.h"
#include "stages/surface/enclosed_samples.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

// Appends the box [lo, hi] (12 outward triangles, own vertices) to (v, f).
void AddBox(const std::array<double, 3>& lo, const std::array<double, 3>& hi,
            std::vector<double>* v, std::vector<uint32_t>* f) {
  std::vector<double> bv;
  std::vector<uint32_t> bf;
  testing::Box(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], &bv, &bf);
  uint32_t base = static_cast<uint32_t>(v->size() / 3);
  for (size_t i = 0; i < bv.size(); ++i) v->push_back(bv[i] + lo[i % 3]);
  for (uint32_t k : bf) f->push_back(base + k);
}

// Writes the mesh and runs the stage with enclosed_samples drop and keep.
struct Runs {
  SurfaceData drop, keep;
};
Runs RunBoth(const std::string& name, const std::vector<double>& v,
             const std::vector<uint32_t>& f, double spacing = 0.2) {
  fs::path dir = fs::temp_directory_path() / ("surface_enclosed_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::string path = (dir / (name + ".obj")).string();
  testing::WriteObj(path, v, f);
  SurfaceOptions o;
  o.sample_spacing_m = spacing;
  o.up_axis = "z";
  Runs r;
  o.drop_enclosed = true;
  r.drop = RunSurface(o, path);
  o.drop_enclosed = false;
  r.keep = RunSurface(o, path);
  return r;
}

std::set<std::array<double, 3>> PointSet(const SurfaceData& d) {
  std::set<std::array<double, 3>> s;
  for (size_t i = 0; i < d.num_samples(); ++i)
    s.insert({d.points[3 * i], d.points[3 * i + 1], d.points[3 * i + 2]});
  return s;
}

TEST(EnclosedSamples, SharedWallOfTouchingBoxesIsDroppedOnBothSides) {
  // A = [0,2]^3; B = [2,4] x [0.5,1.5] x [0,1] touches A's +x wall (no shared vertices).
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({0, 0, 0}, {2, 2, 2}, &v, &f);
  AddBox({2, 0.5, 0}, {4, 1.5, 1}, &v, &f);
  Runs r = RunBoth("touching", v, f, 0.1);
  EXPECT_EQ(r.drop.stats.at("closed_components"), 2);
  EXPECT_EQ(r.keep.stats.at("enclosed_samples_dropped"), 0);
  const double dropped = r.drop.stats.at("enclosed_samples_dropped");
  EXPECT_EQ(dropped, static_cast<double>(r.keep.num_samples() - r.drop.num_samples()));
  auto kept = PointSet(r.drop);
  size_t shared_a = 0, shared_b = 0, outer = 0;
  for (size_t i = 0; i < r.keep.num_samples(); ++i) {
    const double* p = &r.keep.points[3 * i];
    const float* n = &r.keep.normals[3 * i];
    const bool on_wall = std::fabs(p[0] - 2) < 1e-9;
    const double margin = 0.01;  // samples on the border of the shared part may go either way
    const bool inside_part = p[1] > 0.5 + margin && p[1] < 1.5 - margin && p[2] > margin &&
                             p[2] < 1 - margin;
    const bool outside_part = p[1] < 0.5 - margin || p[1] > 1.5 + margin || p[2] > 1 + margin;
    bool is_kept = kept.count({p[0], p[1], p[2]}) > 0;
    if (on_wall && inside_part) {
      EXPECT_FALSE(is_kept) << p[0] << " " << p[1] << " " << p[2];
      (n[0] > 0 ? shared_a : shared_b) += 1;
    } else if (!on_wall || outside_part) {
      EXPECT_TRUE(is_kept) << p[0] << " " << p[1] << " " << p[2];
      ++outer;
    }
  }
  EXPECT_GT(shared_a, 10u);  // A's wall (+x normal) and B's wall (-x normal) both had samples
  EXPECT_GT(shared_b, 10u);
  EXPECT_GT(outer, 100u);
  EXPECT_GE(dropped, static_cast<double>(shared_a + shared_b));
  EXPECT_LE(dropped, 1.2 * (shared_a + shared_b));  // only the border adds
}

// Two 2 m cubes side by side that share the four corners of their common wall x = 2 (as
// CityJSON terraced houses do). `same_triangles`: B's wall uses A's triangles reversed (the
// cleaning keeps one copy); otherwise the other diagonal (non-manifold edges: the orientation
// step splits the solids, so neither is a closed component).
void SharedCornerBoxes(bool same_triangles, std::vector<double>* v, std::vector<uint32_t>* f) {
  v->clear();
  f->clear();
  AddBox({0, 0, 0}, {2, 2, 2}, v, f);
  AddBox({2, 0, 0}, {4, 2, 2}, v, f);
  if (same_triangles) {
    // B's -x face (its triangles 10 and 11 in testing::Box order) -> A's +x triangles reversed.
    const uint32_t b = 8;
    uint32_t wall[6] = {b + 0, b + 7, b + 3, b + 0, b + 4, b + 7};
    for (int k = 0; k < 6; ++k) (*f)[36 + 30 + k] = wall[k];
  }
}

void ExpectSharedWallDropped(const Runs& r) {
  auto kept = PointSet(r.drop);
  size_t wall = 0;
  for (size_t i = 0; i < r.keep.num_samples(); ++i) {
    const double* p = &r.keep.points[3 * i];
    bool is_kept = kept.count({p[0], p[1], p[2]}) > 0;
    const bool on_wall = std::fabs(p[0] - 2) < 1e-9;
    const bool inner = p[1] > 0.01 && p[1] < 1.99 && p[2] > 0.01 && p[2] < 1.99;
    if (on_wall && inner) {
      EXPECT_FALSE(is_kept) << p[0] << " " << p[1] << " " << p[2];
      ++wall;
    } else if (std::fabs(p[0] - 2) > 0.01) {
      EXPECT_TRUE(is_kept) << p[0] << " " << p[1] << " " << p[2];
    }
  }
  EXPECT_GT(wall, 100u);
}

TEST(EnclosedSamples, SharedWallOfSolidsSharingCornersIsDropped) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  SharedCornerBoxes(false, &v, &f);
  Runs r = RunBoth("shared_corners", v, f, 0.1);
  EXPECT_EQ(r.drop.stats.at("closed_components"), 0);  // split at the non-manifold edges
  EXPECT_GT(r.drop.stats.at("enclosed_samples_coincident"), 100);
  ExpectSharedWallDropped(r);
}

TEST(EnclosedSamples, SharedWallWithTheSameTrianglesIsDropped) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  SharedCornerBoxes(true, &v, &f);
  Runs r = RunBoth("shared_triangles", v, f, 0.1);
  EXPECT_EQ(r.drop.stats.at("duplicate_faces_removed"), 2);
  EXPECT_EQ(r.drop.stats.at("opposite_duplicate_faces"), 2);
  ExpectSharedWallDropped(r);
}

TEST(EnclosedSamples, BoxInsideABoxLosesAllItsSamples) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({0, 0, 0}, {4, 4, 4}, &v, &f);
  AddBox({1, 1, 1}, {3, 3, 3}, &v, &f);
  Runs r = RunBoth("nested", v, f, 0.25);
  auto kept = PointSet(r.drop);
  size_t inner = 0, outer = 0;
  for (size_t i = 0; i < r.keep.num_samples(); ++i) {
    const double* p = &r.keep.points[3 * i];
    bool on_inner = true;
    for (int a = 0; a < 3; ++a) on_inner = on_inner && p[a] > 0.5 && p[a] < 3.5;
    bool is_kept = kept.count({p[0], p[1], p[2]}) > 0;
    EXPECT_EQ(is_kept, !on_inner) << p[0] << " " << p[1] << " " << p[2];
    (on_inner ? inner : outer) += 1;
  }
  EXPECT_GT(inner, 100u);
  EXPECT_EQ(r.drop.num_samples(), outer);
  EXPECT_EQ(r.drop.stats.at("enclosed_samples_dropped"), static_cast<double>(inner));
}

TEST(EnclosedSamples, SingleClosedBoxKeepsEverySample) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({0, 0, 0}, {3, 2, 1.5}, &v, &f);
  Runs r = RunBoth("single", v, f);
  EXPECT_GT(r.drop.num_samples(), 100u);
  EXPECT_EQ(r.drop.stats.at("enclosed_samples_dropped"), 0);
  // Every outward offset of a box leaves its bounding box: the pre-filter tests nothing.
  EXPECT_EQ(r.drop.stats.at("enclosed_samples_tested"), 0);
  EXPECT_EQ(r.drop.points, r.keep.points);
  EXPECT_EQ(r.drop.normals, r.keep.normals);
}

TEST(EnclosedSamples, OpenComponentsNeitherEncloseNorBreakParity) {
  // A plate through the middle of a closed box (an open component, like terrain through a
  // building): the box's own samples stay, the plate's samples inside the box go. The plate
  // starts at 0 so that the stage's origin is 0 and coordinates are unchanged.
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({1, 1, 0}, {3, 3, 2}, &v, &f);
  uint32_t b = static_cast<uint32_t>(v.size() / 3);
  for (double p : {0.0, 0.0, 1.0, 4.0, 0.0, 1.0, 4.0, 4.0, 1.0, 0.0, 4.0, 1.0}) v.push_back(p);
  for (uint32_t k : {0u, 1u, 2u, 0u, 2u, 3u}) f.push_back(b + k);
  Runs r = RunBoth("plate", v, f, 0.25);
  ASSERT_EQ(r.drop.origin, (std::array<double, 3>{0, 0, 0}));
  auto kept = PointSet(r.drop);
  size_t plate_in_box = 0;
  for (size_t i = 0; i < r.keep.num_samples(); ++i) {
    const double* p = &r.keep.points[3 * i];
    bool plate = std::fabs(p[2] - 1) < 1e-9 && r.keep.normals[3 * i + 2] > 0.99;
    bool in_box = p[0] > 1.01 && p[0] < 2.99 && p[1] > 1.01 && p[1] < 2.99;
    bool outside_box = p[0] < 0.99 || p[0] > 3.01 || p[1] < 0.99 || p[1] > 3.01;
    bool is_kept = kept.count({p[0], p[1], p[2]}) > 0;
    if (!plate || outside_box) EXPECT_TRUE(is_kept) << p[0] << " " << p[1] << " " << p[2];
    if (plate && in_box) {
      EXPECT_FALSE(is_kept) << p[0] << " " << p[1] << " " << p[2];
      ++plate_in_box;
    }
  }
  EXPECT_GT(plate_in_box, 20u);
}

TEST(EnclosedSamples, FunctionCountsPerComponentThroughCoincidentWalls) {
  // A row of three unit cubes with coincident walls (each its own component): the points just
  // inside the middle cube are enclosed whichever way the rays leave it.
  std::vector<double> v;
  std::vector<uint32_t> f;
  for (int i = 0; i < 3; ++i) AddBox({double(i), 0, 0}, {i + 1.0, 1, 1}, &v, &f);
  std::vector<uint32_t> face_component(f.size() / 3);
  for (size_t k = 0; k < face_component.size(); ++k) face_component[k] = static_cast<uint32_t>(k / 12);
  // Offset points land in cube 0, cube 2, above cube 0, beyond cube 2, in cube 1.
  std::vector<double> points = {1.0, 0.5, 0.5,  2.0, 0.3, 0.7,  0.5, 0.5, 1.0,  3.0, 0.5, 0.5,
                                2.0, 0.5, 0.5};
  std::vector<float> normals = {-1, 0, 0,  1, 0, 0,  0, 0, 1,  1, 0, 0,  -1, 0, 0};
  auto r = FindEnclosedSamples(v, f, face_component, {1, 1, 1}, points, normals, 0.05);
  EXPECT_EQ(r.enclosed, (std::vector<uint8_t>{1, 1, 0, 0, 1}));
  EXPECT_EQ(r.enclosed_count, 3u);
  // Only cube 1 closed: the others neither enclose nor change its parity.
  auto one = FindEnclosedSamples(v, f, face_component, {0, 1, 0}, points, normals, 0.05);
  EXPECT_EQ(one.enclosed, (std::vector<uint8_t>{0, 0, 0, 0, 1}));
}

TEST(EnclosedSamples, OptionDefaultsToDropAndTakesKeep) {
  Options o("surface");
  DeclareSurfaceOptions(o);
  EXPECT_TRUE(SurfaceOptionsFrom(o).drop_enclosed);
  o.Parse({"--enclosed_samples", "keep"});
  EXPECT_FALSE(SurfaceOptionsFrom(o).drop_enclosed);
  EXPECT_THROW(o.Parse({"--enclosed_samples", "maybe"}), UsageError);
}

TEST(EnclosedSamples, OffsetIsFivePercentOfTheSpacingAtLeastFiveCentimetres) {
  EXPECT_DOUBLE_EQ(EnclosedOffsetM(0.25), 0.05);
  EXPECT_DOUBLE_EQ(EnclosedOffsetM(2.5), 0.125);
}


// The soup rule: two boxes that interpenetrate by 3 cm (jittered party walls), one triangle of
// the second box missing (a hole), a terrain plate under both. A point on the first box's
// party wall facing into the second is inside it by the vote; points on outer walls, on the
// roof and above the terrain are not; a point under the (tagged) terrain is the buried rule's.
TEST(SoupEnclosedSamples, PartyWallInsideTheNeighbourThroughAHole) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({0, 0, 0}, {10, 10, 8}, &v, &f);
  AddBox({9.97, 0, 0}, {20, 10, 6}, &v, &f);
  f.erase(f.begin() + 3 * 12 + 3 * 4, f.begin() + 3 * 12 + 3 * 5);  // a hole in the second box
  const uint32_t base = static_cast<uint32_t>(v.size() / 3);
  for (double x : {-30.0, 50.0})
    for (double y : {-30.0, 50.0}) v.insert(v.end(), {x, y, 0.5});
  f.insert(f.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
  std::vector<uint8_t> ground(f.size() / 3, 0);
  ground[ground.size() - 1] = ground[ground.size() - 2] = 1;
  // Samples: party wall of box 1 (x = 10, facing +x, into box 2), its outer wall (x = 0, facing
  // -x), its roof (z = 8, up), the part of its party wall above box 2 (z = 7, open air), the
  // second box's far wall (x = 20, +x), a point under the terrain plate (z = 0.2, up).
  const std::vector<double> points = {10, 5, 3, 0, 5, 3, 5, 5, 8, 10, 5, 7, 20, 5, 3, 25, 5, 0.2};
  const std::vector<float> normals = {1, 0, 0, -1, 0, 0, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1};
  const std::vector<uint8_t> skip(6, 0);
  std::vector<uint8_t> got = FindSoupEnclosedSamples(v, f, ground, points, normals, skip, 0.125);
  EXPECT_EQ(got, (std::vector<uint8_t>{1, 0, 0, 0, 0, 0}));
  // With the terrain untagged, the point under it counts it (odd from below, like a solid).
  std::vector<uint8_t> untagged(f.size() / 3, 0);
  got = FindSoupEnclosedSamples(v, f, untagged, points, normals, skip, 0.125);
  EXPECT_EQ(got[0], 1);
  EXPECT_EQ(got[5], 1);
  // Skipped samples are not tested.
  got = FindSoupEnclosedSamples(v, f, ground, points, normals, std::vector<uint8_t>(6, 1), 0.125);
  EXPECT_EQ(got, std::vector<uint8_t>(6, 0));
}

// The crack rule: two boxes 8 cm apart (the jittered sides of a party wall that no longer touch),
// a third box 3 m away, a drainpipe (a thin box) 15 cm in front of an outer wall. A point on
// the party wall faces the neighbour within 0.25 m along all five rays: in a crack; a point on
// the wall facing the box 3 m away, one beside the drainpipe's foot (the tilted rays pass it),
// a point at the crack's mouth (the tilted rays leave it) and the roof are not.
TEST(CrackSamples, PartyWallGapIsACrackAnOpenWallAndAPipeAreNot) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  AddBox({0, 0, 0}, {10, 10, 8}, &v, &f);
  AddBox({10.08, 0, 0}, {20, 10, 8}, &v, &f);
  AddBox({-13, 0, 0}, {-3, 10, 8}, &v, &f);
  AddBox({5, -0.25, 0}, {5.1, -0.15, 8}, &v, &f);  // the pipe, 15 cm in front of the y = 0 wall
  // Party wall (x = 10, +x), its mouth (x = 10, y = 0.05, +x), the wall facing the box 3 m away
  // (x = 0, -x), the wall behind the pipe (y = 0, -y, at x = 5.05), the roof (z = 8, +z).
  const std::vector<double> points = {10, 5, 4, 10, 0.05, 4, 0, 5, 4, 5.05, 0, 4, 5, 5, 8};
  const std::vector<float> normals = {1, 0, 0, 1, 0, 0, -1, 0, 0, 0, -1, 0, 0, 0, 1};
  const std::vector<uint8_t> skip(5, 0);
  EXPECT_EQ(FindCrackSamples(v, f, points, normals, skip, 0.25), (std::vector<uint8_t>{1, 0, 0, 0, 0}));
  // A wider crack is not one at a narrower limit; skipped samples are not tested.
  EXPECT_EQ(FindCrackSamples(v, f, points, normals, skip, 0.05), std::vector<uint8_t>(5, 0));
  EXPECT_EQ(FindCrackSamples(v, f, points, normals, std::vector<uint8_t>(5, 1), 0.25), std::vector<uint8_t>(5, 0));
  EXPECT_DOUBLE_EQ(CrackGapM(1.0), 0.25);
}

}  // namespace
}  // namespace viewtour
