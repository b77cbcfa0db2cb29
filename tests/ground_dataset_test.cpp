// The geometric ground classification (issue 13, stages/surface/ground_classification.cpp)
// against real labels: a crop of the Den Haag tile, whose TINRelief object says what is terrain.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "stages/surface/ground_classification.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/surface_stage.h"
#include "tests/test_helpers.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

// A square crop of the Den Haag tile's OBJ (TINRelief object = the labels), through the stage's
// cleaning: the geometric tags must agree with the labels on most faces and most area.
TEST(GroundClassification, DenHaagCropAgreesWithTinReliefLabels) {
  const std::string tile = test::Dataset("denhaag_tile01_lod2_terrain/DenHaag_01.obj");
  MeshSoup mesh = ReadMesh(tile, "highest");
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  for (size_t i = 0; i < mesh.num_vertices(); ++i)
    for (int a = 0; a < 2; ++a) {
      lo[a] = std::min(lo[a], mesh.vertices[3 * i + a]);
      hi[a] = std::max(hi[a], mesh.vertices[3 * i + a]);
    }
  const double cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2, half = 120;
  fs::path dir = test::FreshTempDir("ground_crop");
  const std::string crop = (dir / "crop.obj").string();
  {
    std::ofstream out(crop);
    out.precision(12);
    for (size_t i = 0; i < mesh.num_vertices(); ++i)
      out << "v " << mesh.vertices[3 * i] << " " << mesh.vertices[3 * i + 1] << " "
          << mesh.vertices[3 * i + 2] << "\n";
    for (int ground = 0; ground < 2; ++ground) {
      out << (ground ? "o TINRelief\n" : "o buildings\n");
      for (size_t t = 0; t < mesh.num_faces(); ++t) {
        if (mesh.face_ground[t] != ground) continue;
        double mx = 0, my = 0;
        for (int k = 0; k < 3; ++k) mx += mesh.vertices[3 * mesh.faces[3 * t + k]] / 3,
                                    my += mesh.vertices[3 * mesh.faces[3 * t + k] + 1] / 3;
        if (std::abs(mx - cx) > half || std::abs(my - cy) > half) continue;
        out << "f " << mesh.faces[3 * t] + 1 << " " << mesh.faces[3 * t + 1] + 1 << " "
            << mesh.faces[3 * t + 2] + 1 << "\n";
      }
    }
  }
  SurfaceOptions o;
  o.sample_spacing_m = 50;
  o.up_axis = "z";
  o.ground_source = "labels";
  o.normal_radius = 0;
  SurfaceData d = RunSurface(o, crop);
  ASSERT_GT(d.stats.at("ground_faces"), 100);
  ASSERT_GT(d.num_faces() - d.stats.at("ground_faces"), 1000);
  GroundClassResult r = ClassifyGround(d.vertices, d.faces);
  size_t agree = 0, labelled = 0, found = 0;
  double area = 0, area_agree = 0;
  for (size_t t = 0; t < d.num_faces(); ++t) {
    const double* a = &d.vertices[3 * d.faces[3 * t]];
    const double* b = &d.vertices[3 * d.faces[3 * t + 1]];
    const double* c = &d.vertices[3 * d.faces[3 * t + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double fa = 0.5 * std::sqrt(std::pow(u[1] * w[2] - u[2] * w[1], 2) +
                                std::pow(u[2] * w[0] - u[0] * w[2], 2) +
                                std::pow(u[0] * w[1] - u[1] * w[0], 2));
    bool same = (d.face_ground[t] != 0) == (r.ground[t] != 0);
    agree += same;
    area += fa;
    if (same) area_agree += fa;
    labelled += d.face_ground[t] != 0;
    found += d.face_ground[t] && r.ground[t];
  }
  const double share = double(agree) / d.num_faces(), share_area = area_agree / area;
  std::printf("crop: %zu faces, %zu labelled, %llu tagged, agree %.4f (area %.4f), recall %.4f\n",
              d.num_faces(), labelled, (unsigned long long)r.tagged, share, share_area,
              double(found) / labelled);
  EXPECT_GE(share, 0.95);
  EXPECT_GE(share_area, 0.95);
  EXPECT_GE(double(found) / labelled, 0.9);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
