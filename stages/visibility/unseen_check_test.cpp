// unseen_check.h: a sample at the bottom of a deep narrow slot has (almost) no free cone, a
// sample on an open wall a large one; the altitude band and the clearance both count.
#include "common/free_cone.h"

#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

using namespace viewtour;

namespace {

void AddQuad(std::vector<double>& v, std::vector<uint32_t>& f, Eigen::Vector3d a, Eigen::Vector3d b,
             Eigen::Vector3d c, Eigen::Vector3d d) {
  uint32_t base = uint32_t(v.size() / 3);
  for (auto& p : {a, b, c, d}) v.insert(v.end(), {p.x(), p.y(), p.z()});
  f.insert(f.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
}

// A back wall x = 0 (y in [-60, 60], z in [0, 60]) facing +x, with two fins at y = +-0.5 that
// stick out 30 m (x in [0, 30]) over the whole height: a slot 1 m wide, 30 m deep, 60 m tall.
struct Slot {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Slot() {
    AddQuad(v, f, {0, -60, 0}, {0, 60, 0}, {0, 60, 60}, {0, -60, 60});
    for (double y : {-0.5, 0.5}) AddQuad(v, f, {0, y, 0}, {30, y, 0}, {30, y, 60}, {0, y, 60});
  }
};

auto flat = [](double, double) { return 0.0; };

}  // namespace

TEST(UnseenCheck, SlotBottomIsHiddenOpenWallIsNot) {
  Slot m;
  RayScene scene(m.v, m.f);
  FreeConeOptions opt;  // defaults: window [5, 72.96], safety 5, band [5, 120], 70 deg, 600 dirs
  FreeCone slot = MeasureFreeCone(scene, {0, 0, 20}, {1, 0, 0}, flat, opt);
  FreeCone wall = MeasureFreeCone(scene, {0, 40, 20}, {1, 0, 0}, flat, opt);
  EXPECT_EQ(slot.directions, 600);
  // Out of the slot only through the sliver |dy/dx| < 1/60 along its axis (the top, 40 m up,
  // would need a tilt > 63 deg with the same sliver): about 1% of the cone, all near the axis.
  EXPECT_LT(slot.share, 0.02) << slot.free;
  EXPECT_LT(std::abs(slot.best_dir.y()), 0.02);
  // Its other directions meet a fin within near + safety = 10 m, nearly all of them.
  EXPECT_EQ(slot.free + slot.blocked + slot.band + slot.unclear, slot.directions);
  EXPECT_GT(slot.blocked, 0.9 * slot.directions);
  // The open wall 39.5 m beside the slot: all of the cone but the part towards the fin and the
  // part going down below 5 m above the ground within the window.
  EXPECT_GT(wall.share, 0.5) << wall.free;
  ASSERT_GT(wall.free, 0);
  // The first free direction is the one closest to the normal, clear at the window's start.
  EXPECT_GT(wall.best_dir.x(), 0.99);
  EXPECT_NEAR(wall.best_s, 5.0, 1e-9);
}

TEST(UnseenCheck, AltitudeBandAndClearanceCount) {
  Slot m;
  RayScene scene(m.v, m.f);
  FreeConeOptions opt;
  // The band above 200 m: no point of the window (at most ~93 m up) is in it.
  opt.min_altitude = 200, opt.max_altitude = 300;
  FreeCone high = MeasureFreeCone(scene, {0, 40, 20}, {1, 0, 0}, flat, opt);
  EXPECT_EQ(high.free, 0);
  EXPECT_GT(high.band, high.directions / 2);  // clear of the mesh, but below the band
  // A safety clearance wider than the window: nothing is clear.
  FreeConeOptions wide;
  wide.safety = 80;
  EXPECT_EQ(MeasureFreeCone(scene, {0, 40, 20}, {1, 0, 0}, flat, wide).free, 0);
  // Along the normal out of the slot's middle: blocked sideways only, so straight out is free
  // once past the fins (x >= 35: 5 m clear of their ends).
  FreeConeOptions def;
  double s = 0;
  EXPECT_TRUE(FreeAlong(scene, {0.03, 0, 20}, {1, 0, 0}, flat, def, &s));
  EXPECT_GE(s, 35 - 0.03);
  EXPECT_LE(s, 35 + def.step);
  // Towards a fin: hits it after 0.5 m, no clear point.
  EXPECT_FALSE(FreeAlong(scene, {0.03, 0, 20}, Eigen::Vector3d(1, 1, 0).normalized(), flat, def));
  // Straight out but the window ends before the fins' ends are 5 m behind: not free.
  def.far = 30;
  EXPECT_FALSE(FreeAlong(scene, {0.03, 0, 20}, {1, 0, 0}, flat, def));
}

TEST(UnseenCheck, CavityIsEnclosed) {
  // A closed 40 m cube (a roofed court): from its floor every direction reaches points 5 m
  // clear of the walls inside the band, but all inside a closed part: no drone gets there.
  std::vector<double> v;
  std::vector<uint32_t> f;
  const double a = 40;
  AddQuad(v, f, {0, 0, 0}, {a, 0, 0}, {a, a, 0}, {0, a, 0});
  AddQuad(v, f, {0, 0, a}, {a, 0, a}, {a, a, a}, {0, a, a});
  AddQuad(v, f, {0, 0, 0}, {a, 0, 0}, {a, 0, a}, {0, 0, a});
  AddQuad(v, f, {0, a, 0}, {a, a, 0}, {a, a, a}, {0, a, a});
  AddQuad(v, f, {0, 0, 0}, {0, a, 0}, {0, a, a}, {0, 0, a});
  AddQuad(v, f, {a, 0, 0}, {a, a, 0}, {a, a, a}, {a, 0, a});
  RayScene scene(v, f);
  auto below = [](double, double) { return -10.0; };  // the band starts at z = -5
  FreeConeOptions opt;
  FreeCone in = MeasureFreeCone(scene, {20, 20, 0}, {0, 0, 1}, below, opt);
  EXPECT_EQ(in.free, 0);
  EXPECT_GT(in.enclosed, in.directions / 2);
  // The roof's top, outside: open.
  FreeCone out = MeasureFreeCone(scene, {20, 20, a}, {0, 0, 1}, below, opt);
  EXPECT_EQ(out.enclosed, 0);
  EXPECT_GT(out.share, 0.9);
}
