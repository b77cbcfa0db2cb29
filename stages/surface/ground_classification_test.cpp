// Geometric ground classification (issue 13) on synthetic scenes; the Den Haag crop against its
// TINRelief labels is in tests/ground_dataset_test.cpp.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "stages/surface/ground_classification.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

// A terrain grid over [0, size]² with cells of `step` m, height h(x, y), wound up.
void Terrain(double size, double step, double (*h)(double, double), std::vector<double>* v,
             std::vector<uint32_t>* f) {
  const int n = static_cast<int>(size / step);
  const uint32_t base = static_cast<uint32_t>(v->size() / 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) v->insert(v->end(), {i * step, j * step, h(i * step, j * step)});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      uint32_t a = base + j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      f->insert(f->end(), {a, b, d, a, d, c});
    }
}

// A box [x0, x0+sx] × [y0, y0+sy] × [z0, z0+sz] appended (outward).
void AddBox(double x0, double y0, double z0, double sx, double sy, double sz,
            std::vector<double>* v, std::vector<uint32_t>* f) {
  std::vector<double> bv;
  std::vector<uint32_t> bf;
  testing::Box(sx, sy, sz, &bv, &bf);
  const uint32_t base = static_cast<uint32_t>(v->size() / 3);
  for (size_t i = 0; i < bv.size(); i += 3) v->insert(v->end(), {bv[i] + x0, bv[i + 1] + y0, bv[i + 2] + z0});
  for (uint32_t k : bf) f->push_back(base + k);
}

// Sloped terrain with a dune: 8 m high, 25 m wide (sigma), higher than the filter's thresholds.
double Slope(double x, double y) {
  double dx = x - 150, dy = y - 150;
  return 0.04 * x + 0.03 * y + 0.5 * std::sin(x / 15) + 8 * std::exp(-(dx * dx + dy * dy) / (2 * 625.0));
}
double Gentle(double x, double y) { return 0.03 * x + 0.02 * y + 0.5 * std::sin(x / 15); }

TEST(GroundClassification, TerrainTaggedBuildingsNotEvenWithBuriedBases) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  Terrain(200, 2, Slope, &v, &f);
  const size_t terrain_faces = f.size() / 3;
  // Buildings from small to large, each based 1.5 m below the terrain (as CityJSON tiles model
  // them), heights 3 to 25 m.
  const double boxes[][4] = {{20, 20, 6, 3}, {60, 30, 15, 8}, {120, 40, 40, 12}, {40, 110, 70, 25}};
  for (const auto& b : boxes) {
    double z0 = Slope(b[0], b[1]) - 1.5;
    AddBox(b[0], b[1], z0, b[2], b[2], b[3] + 1.5, &v, &f);
  }
  GroundClassResult r = ClassifyGround(v, f);
  // Terrain faces inside a footprint are under the building (not visible, either answer is
  // acceptable); all others must be tagged, and no building face.
  size_t outside = 0, tagged_outside = 0;
  for (size_t t = 0; t < terrain_faces; ++t) {
    const double* a = &v[3 * f[3 * t]];
    bool under = false;
    for (const auto& b : boxes)
      under |= a[0] >= b[0] - 2 && a[0] <= b[0] + b[2] + 2 && a[1] >= b[1] - 2 && a[1] <= b[1] + b[2] + 2;
    if (under) continue;
    ++outside;
    tagged_outside += r.ground[t];
  }
  EXPECT_EQ(tagged_outside, outside);
  for (size_t t = terrain_faces; t < f.size() / 3; ++t) EXPECT_EQ(r.ground[t], 0) << "building face " << t;
}

TEST(GroundClassification, SingleBuildingsWithoutTerrainGetNoGround) {
  for (double height : {2.0, 6.0, 30.0}) {
    std::vector<double> v;
    std::vector<uint32_t> f;
    AddBox(0, 0, 0, 12, 8, height, &v, &f);
    EXPECT_EQ(ClassifyGround(v, f).tagged, 0u) << "box " << height << " m high";
    // Without a floor (walls and roof only, as reconstructions and many LoD2 OBJs are).
    f.erase(f.begin(), f.begin() + 6);
    EXPECT_EQ(ClassifyGround(v, f).tagged, 0u) << "floorless box " << height << " m high";
    // A step at the base (1 x 1 m, facing up, 2 cm high): low and upward, but no terrain.
    const uint32_t b = static_cast<uint32_t>(v.size() / 3);
    v.insert(v.end(), {-1, 3, 0.02, 0, 3, 0.02, 0, 4, 0.02, -1, 4, 0.02});
    f.insert(f.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
    GroundClassResult r = ClassifyGround(v, f);
    EXPECT_TRUE(r.rejected) << "box " << height << " m high with a step";
    EXPECT_EQ(r.tagged, 0u);
    EXPECT_GT(r.plan_share, 0.005);
  }
}

TEST(GroundClassification, StageUsesGeometryOnlyWithoutLabels) {
  fs::path dir = fs::temp_directory_path() / ("surface_ground_stage_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::vector<double> v;
  std::vector<uint32_t> f;
  Terrain(60, 3, Gentle, &v, &f);
  AddBox(20, 20, Gentle(20, 20) - 1, 12, 12, 10, &v, &f);
  const std::string unnamed = (dir / "scene.obj").string();
  testing::WriteObj(unnamed, v, f, "mesh");
  SurfaceOptions o;
  o.sample_spacing_m = 1;
  o.up_axis = "z";
  SurfaceData d = RunSurface(o, unnamed);
  EXPECT_EQ(d.stats.at("ground_geometric"), 1);
  EXPECT_GT(d.stats.at("ground_faces_geometric"), 600);
  EXPECT_EQ(d.stats.at("ground_faces"), d.stats.at("ground_faces_geometric"));
  // The box's base is buried 1 m: its lowest wall samples go (buried-sample rule).
  EXPECT_GT(d.stats.at("buried_samples_dropped"), 20);
  o.ground_source = "labels";
  SurfaceData none = RunSurface(o, unnamed);
  EXPECT_EQ(none.stats.at("ground_faces"), 0);
  EXPECT_EQ(none.stats.at("buried_samples_dropped"), 0);
  // Labels win: a file naming its terrain keeps exactly those faces.
  const std::string named = (dir / "named.obj").string();
  {
    std::ofstream out(named);
    for (size_t i = 0; i < v.size(); i += 3) out << "v " << v[i] << " " << v[i + 1] << " " << v[i + 2] << "\n";
    out << "o terrain\n";
    for (size_t t = 0; t < 10; ++t) out << "f " << f[3 * t] + 1 << " " << f[3 * t + 1] + 1 << " " << f[3 * t + 2] + 1 << "\n";
    out << "o rest\n";
    for (size_t t = 10; t < f.size() / 3; ++t) out << "f " << f[3 * t] + 1 << " " << f[3 * t + 1] + 1 << " " << f[3 * t + 2] + 1 << "\n";
  }
  o.ground_source = "auto";
  SurfaceData labelled = RunSurface(o, named);
  EXPECT_EQ(labelled.stats.at("ground_geometric"), 0);
  EXPECT_EQ(labelled.stats.at("ground_faces"), 10);
  o.ground_source = "geometry";
  EXPECT_GT(RunSurface(o, named).stats.at("ground_faces"), 600);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
