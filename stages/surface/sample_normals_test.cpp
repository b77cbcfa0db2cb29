// Sample normals from the surface around each sample (issue 13) and the reconstruction-like
// test meshes.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "stages/surface/reconstruct_like.h"
#include "stages/surface/sample_normals.h"
#include "stages/surface/surface_stage.h"
#include "common/ray_scene.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

std::vector<float> FaceNormals(const std::vector<double>& v, const std::vector<uint32_t>& f) {
  std::vector<float> n;
  for (size_t t = 0; t < f.size(); t += 3) {
    const double *a = &v[3 * f[t]], *b = &v[3 * f[t + 1]], *c = &v[3 * f[t + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double x = u[1] * w[2] - u[2] * w[1], y = u[2] * w[0] - u[0] * w[2], z = u[0] * w[1] - u[1] * w[0];
    double len = std::sqrt(x * x + y * y + z * z);
    n.insert(n.end(), {float(x / len), float(y / len), float(z / len)});
  }
  return n;
}

// A 20 × 20 m plate of 0.25 m triangles at z = 0, each vertex jittered along z by N(0, 3 cm),
// plus a vertical wall along x = 20 (facing +x) rising from its edge.
void NoisyPlateAndWall(double jitter, std::vector<double>* v, std::vector<uint32_t>* f) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, jitter);
  const int n = 80;
  const double s = 0.25;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) v->insert(v->end(), {i * s, j * s, noise(rng)});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      f->insert(f->end(), {a, b, d, a, d, c});
    }
  // Wall: x = 20, y in [0, 20], z in [0, 10] -> normal +x.
  uint32_t base = static_cast<uint32_t>(v->size() / 3);
  v->insert(v->end(), {20, 0, 0, 20, 20, 0, 20, 20, 10, 20, 0, 10});
  f->insert(f->end(), {base, base + 1, base + 2, base, base + 2, base + 3});
}

double AngleDeg(const float* n, double x, double y, double z) {
  double d = (n[0] * x + n[1] * y + n[2] * z) /
             std::sqrt(double(n[0]) * n[0] + double(n[1]) * n[1] + double(n[2]) * n[2]);
  return std::acos(std::clamp(d, -1.0, 1.0)) * 180 / 3.14159265358979323846;
}

TEST(SampleNormals, NoisyPlateGetsThePlaneNormalWallKeepsItsOwn) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  NoisyPlateAndWall(0.03, &v, &f);
  std::vector<float> fn = FaceNormals(v, f);
  // Samples: 400 random points on the plate, 50 on the wall within 0.3 m of its foot.
  std::vector<double> pts;
  std::vector<uint32_t> face;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uni(0.5, 19.5);
  const size_t plate_faces = f.size() / 3 - 2;
  for (int k = 0; k < 400; ++k) {
    uint32_t t = static_cast<uint32_t>(rng() % plate_faces);
    const double *a = &v[3 * f[3 * t]], *b = &v[3 * f[3 * t + 1]], *c = &v[3 * f[3 * t + 2]];
    for (int q = 0; q < 3; ++q) pts.push_back((a[q] + b[q] + c[q]) / 3);
    face.push_back(t);
  }
  for (int k = 0; k < 50; ++k) {
    pts.insert(pts.end(), {20.0, uni(rng), 0.05 + 0.005 * k});
    face.push_back(static_cast<uint32_t>(plate_faces));
  }
  SampleNormalsResult raw = SmoothSampleNormals(v, f, fn, pts, face, 0);
  SampleNormalsResult smooth = SmoothSampleNormals(v, f, fn, pts, face, 1.0);
  double raw_mean = 0, smooth_mean = 0, smooth_max = 0, wall_max = 0;
  for (int k = 0; k < 400; ++k) {
    raw_mean += AngleDeg(&raw.normals[3 * k], 0, 0, 1) / 400;
    double a = AngleDeg(&smooth.normals[3 * k], 0, 0, 1);
    smooth_mean += a / 400;
    smooth_max = std::max(smooth_max, a);
  }
  for (int k = 400; k < 450; ++k) wall_max = std::max(wall_max, AngleDeg(&smooth.normals[3 * k], 1, 0, 0));
  std::printf("plate: face normals %.2f deg off, smoothed %.2f (max %.2f); wall max %.4f\n",
              raw_mean, smooth_mean, smooth_max, wall_max);
  EXPECT_GT(raw_mean, 6.0) << "the test needs noisy face normals";
  EXPECT_LT(smooth_mean, 1.5);
  EXPECT_LT(smooth_max, 4.0);
  EXPECT_LT(wall_max, 1e-3) << "the wall must not borrow from the plate";
  EXPECT_GT(smooth.changed, 300u);
}

TEST(SampleNormals, CleanPlanarModelKeepsFaceNormalsBitForBit) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(10, 6, 4, &v, &f);
  std::vector<float> fn = FaceNormals(v, f);
  std::vector<double> pts = testing::RandomSurfacePoints(v, f, 2000, 5);
  std::vector<uint32_t> face;
  // The face of each point: the one it lies on (nearest plane among the 12).
  for (size_t s = 0; s < pts.size() / 3; ++s) {
    uint32_t best = 0;
    double bd = 1e300;
    for (uint32_t t = 0; t < f.size() / 3; ++t) {
      Eigen::Vector3d p(pts[3 * s], pts[3 * s + 1], pts[3 * s + 2]);
      auto corner = [&](int k) { return Eigen::Vector3d(v[3 * f[3 * t + k]], v[3 * f[3 * t + k] + 1], v[3 * f[3 * t + k] + 2]); };
      double d = (ClosestPointOnTriangle(p, corner(0), corner(1), corner(2)) - p).norm();
      if (d < bd) bd = d, best = t;
    }
    face.push_back(best);
  }
  SampleNormalsResult r = SmoothSampleNormals(v, f, fn, pts, face, 1.0);
  EXPECT_EQ(r.changed, 0u);
  for (size_t s = 0; s < face.size(); ++s)
    for (int k = 0; k < 3; ++k) ASSERT_EQ(r.normals[3 * s + k], fn[3 * face[s] + k]) << "sample " << s;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(ReconstructLike, SeededSplitJitteredCentimetreYUpSoup) {
  fs::path dir = fs::temp_directory_path() / ("surface_recon_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(10, 6, 4, &v, &f);
  for (size_t i = 0; i < v.size(); i += 3) v[i] += 1000, v[i + 1] += 2000;
  const std::string in = (dir / "box.obj").string();
  testing::WriteObj(in, v, f, "building");
  ReconstructLikeOptions o;
  o.levels = 3;
  o.missing = 0.05;
  const std::string a = (dir / "a.obj").string(), b = (dir / "b.obj").string(),
                    c = (dir / "c.obj").string();
  ReconstructLikeStats st = MakeReconstructionLike(in, a, o);
  MakeReconstructionLike(in, b, o);
  o.seed = 2;
  MakeReconstructionLike(in, c, o);
  EXPECT_EQ(ReadAll(a), ReadAll(b));
  EXPECT_NE(ReadAll(a), ReadAll(c));
  EXPECT_EQ(st.faces_out + st.faces_removed, 12u * 64);
  EXPECT_GT(st.faces_removed, 10u);
  EXPECT_LT(st.faces_removed, 80u);
  // Back through the stage in metres and Z up: the box's extent, give or take the jitter.
  SurfaceOptions so;
  so.sample_spacing_m = 0.5;
  so.up_axis = "y";
  so.scale = 0.01;
  SurfaceData d = RunSurface(so, a);
  EXPECT_NEAR(d.stats.at("extent_x_m"), 10, 0.3);
  EXPECT_NEAR(d.stats.at("extent_y_m"), 6, 0.3);
  EXPECT_NEAR(d.stats.at("extent_z_m"), 4, 0.3);
  // (The jitter can take the minimum just below 1000 m: the origin is then 900.)
  EXPECT_TRUE(d.origin[0] == 1000 || d.origin[0] == 900) << d.origin[0];
  EXPECT_TRUE(d.origin[1] == 2000 || d.origin[1] == 1900) << d.origin[1];
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
