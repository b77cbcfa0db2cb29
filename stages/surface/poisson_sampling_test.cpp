#include "stages/surface/poisson_sampling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>

#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

using testing::Box;
using testing::MinPairDistance;
using testing::PointGrid;
using testing::RandomSurfacePoints;

// A flat square [0,s]² split into a grid of n×n quads (two triangles each).
void Plate(double s, int n, std::vector<double>* v, std::vector<uint32_t>* f) {
  v->clear();
  f->clear();
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) v->insert(v->end(), {s * i / n, s * j / n, 0.0});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 2, d = a + n + 1;
      f->insert(f->end(), {a, b, c, a, c, d});
    }
}

TEST(PoissonSampling, NoTwoSamplesCloserThanTheSpacing) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Box(12, 7, 5, &v, &f);
  for (double r : {0.3, 1.0, 2.5}) {
    PoissonOptions o;
    o.spacing_m = r;
    PoissonResult res = PoissonDiskSample(v, f, {}, o);
    ASSERT_GT(res.face.size(), 10u) << r;
    EXPECT_GE(MinPairDistance(res.points, r), r) << "spacing " << r;
  }
}

TEST(PoissonSampling, RandomSurfacePointsHaveASampleWithinOneAndAHalfSpacings) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Box(10, 6, 4, &v, &f);
  const double r = 0.5;
  PoissonOptions o;
  o.spacing_m = r;
  PoissonResult res = PoissonDiskSample(v, f, {}, o);
  PointGrid grid(res.points, r);
  auto probes = RandomSurfacePoints(v, f, 20000, 7);
  double worst = 0;
  for (size_t i = 0; i < probes.size(); i += 3) worst = std::max(worst, grid.Nearest(&probes[i]));
  std::cout << "worst coverage distance " << worst / r << " r over 20000 probes\n";
  EXPECT_LE(worst, 1.5 * r);
}

TEST(PoissonSampling, ThinFacesAreCovered) {
  // A 20 m × 2 cm strip, far thinner than the spacing: the fill pass must still cover it.
  std::vector<double> v = {0, 0, 0, 20, 0, 0, 20, 0.02, 0, 0, 0.02, 0};
  std::vector<uint32_t> f = {0, 1, 2, 0, 2, 3};
  PoissonOptions o;
  o.spacing_m = 1.0;
  PoissonResult res = PoissonDiskSample(v, f, {}, o);
  PointGrid grid(res.points, 1.0);
  auto probes = RandomSurfacePoints(v, f, 2000, 3);
  double worst = 0;
  for (size_t i = 0; i < probes.size(); i += 3) worst = std::max(worst, grid.Nearest(&probes[i]));
  EXPECT_LE(worst, 1.5);
  EXPECT_GE(res.face.size(), 10u);
}

TEST(PoissonSampling, CountMatchesAreaTimesDensity) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Plate(60, 6, &v, &f);  // 3600 m²
  for (double r : {1.0, 2.0}) {
    PoissonOptions o;
    o.spacing_m = r;
    PoissonResult res = PoissonDiskSample(v, f, {}, o);
    double expected = res.area_m2 * kPoissonDensity / (r * r);
    EXPECT_NEAR(res.area_m2, 3600, 1e-6);
    std::cout << "plate density " << res.face.size() * r * r / res.area_m2 << " per r2\n";
    EXPECT_NEAR(static_cast<double>(res.face.size()), expected, 0.2 * expected) << "r " << r;
  }
  // A box (edges and corners included) follows the same density.
  Box(20, 20, 20, &v, &f);
  PoissonOptions o;
  PoissonResult res = PoissonDiskSample(v, f, {}, o);
  double expected = 2400 * kPoissonDensity;
  EXPECT_NEAR(static_cast<double>(res.face.size()), expected, 0.2 * expected);
}

TEST(PoissonSampling, SamplesLieOnTheirFace) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Box(3, 4, 5, &v, &f);
  PoissonOptions o;
  o.spacing_m = 0.4;
  PoissonResult res = PoissonDiskSample(v, f, {}, o);
  ASSERT_EQ(res.points.size(), 3 * res.face.size());
  for (size_t s = 0; s < res.face.size(); ++s) {
    uint32_t t = res.face[s];
    ASSERT_LT(t, f.size() / 3);
    // Box faces are axis-aligned: the sample shares the constant coordinate of its face.
    const double *a = &v[3 * f[3 * t]], *b = &v[3 * f[3 * t + 1]], *c = &v[3 * f[3 * t + 2]];
    for (int ax = 0; ax < 3; ++ax)
      if (a[ax] == b[ax] && b[ax] == c[ax]) EXPECT_NEAR(res.points[3 * s + ax], a[ax], 1e-6);
  }
  EXPECT_TRUE(std::is_sorted(res.face.begin(), res.face.end()));
}

TEST(PoissonSampling, OnlyEligibleFacesAreSampled) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Box(5, 5, 5, &v, &f);
  std::vector<uint8_t> eligible(12, 1);
  eligible[2] = eligible[3] = 0;  // top
  PoissonOptions o;
  o.spacing_m = 0.5;
  PoissonResult res = PoissonDiskSample(v, f, eligible, o);
  for (uint32_t t : res.face) EXPECT_TRUE(eligible[t]);
  EXPECT_NEAR(res.area_m2, 125, 1e-9);
}

TEST(PoissonSampling, SameSeedSameSamplesOtherSeedOthers) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Box(8, 8, 3, &v, &f);
  PoissonOptions o;
  o.spacing_m = 0.5;
  PoissonResult a = PoissonDiskSample(v, f, {}, o), b = PoissonDiskSample(v, f, {}, o);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.face, b.face);
  o.seed = 2;
  PoissonResult c = PoissonDiskSample(v, f, {}, o);
  EXPECT_NE(a.points, c.points);
}

}  // namespace
}  // namespace viewtour
