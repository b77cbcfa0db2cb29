// Every third-party mesh in datasets/ loads with plausible counts, extents, frames and normals,
// and every dataset folder carries its SOURCE.txt and licence text.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

#include "common/error.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"
#include "tests/test_helpers.h"

namespace viewtour {
namespace {

struct Extent {
  double lo[3], hi[3];
  double size(int a) const { return hi[a] - lo[a]; }
};

Extent VertexExtent(const SurfaceData& d) {
  Extent e{{1e300, 1e300, 1e300}, {-1e300, -1e300, -1e300}};
  for (size_t i = 0; i < d.num_vertices(); ++i)
    for (int a = 0; a < 3; ++a) {
      e.lo[a] = std::min(e.lo[a], d.vertices[3 * i + a]);
      e.hi[a] = std::max(e.hi[a], d.vertices[3 * i + a]);
    }
  return e;
}

SurfaceData Load(const std::string& rel, double spacing, SurfaceOptions o = {}) {
  o.sample_spacing_m = spacing;
  std::string path = test::Dataset(rel);
  if (!std::filesystem::exists(path)) return {};
  return RunSurface(o, path);
}

// Invariants every result must satisfy.
void CheckCommon(const SurfaceData& d, const std::string& what, double cutoff_deg = 10) {
  SCOPED_TRACE(what);
  ASSERT_GT(d.num_faces(), 0u);
  ASSERT_GT(d.num_samples(), 0u);
  ASSERT_EQ(d.face_ground.size(), d.num_faces());
  ASSERT_EQ(d.normals.size(), d.points.size());
  ASSERT_EQ(d.sample_face.size(), d.num_samples());
  Extent e = VertexExtent(d);
  for (int a = 0; a < 3; ++a) {
    // Re-centred on a round point at most 100 m below the minimum.
    EXPECT_GE(e.lo[a], -1e-9);
    EXPECT_LT(e.lo[a], 100.0);
    EXPECT_EQ(std::fmod(d.origin[a], 100.0), 0.0);
  }
  for (uint32_t f : d.faces) ASSERT_LT(f, d.num_vertices());
  const double down = -std::cos(cutoff_deg * M_PI / 180);
  for (size_t s = 0; s < d.num_samples(); ++s) {
    ASSERT_LT(d.sample_face[s], d.num_faces());
    const float* n = &d.normals[3 * s];
    ASSERT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0, 1e-5);
    ASSERT_GE(n[2], down);
  }
  EXPECT_EQ(d.stats.at("samples"), static_cast<double>(d.num_samples()));
}

// Fraction of sample area (by count) whose normal points away from the mesh's vertex centroid.
double OutwardFraction(const SurfaceData& d) {
  double c[3] = {0, 0, 0};
  for (size_t i = 0; i < d.num_vertices(); ++i)
    for (int a = 0; a < 3; ++a) c[a] += d.vertices[3 * i + a] / d.num_vertices();
  size_t out = 0;
  for (size_t s = 0; s < d.num_samples(); ++s) {
    double dot = 0;
    for (int a = 0; a < 3; ++a) dot += (d.points[3 * s + a] - c[a]) * d.normals[3 * s + a];
    out += dot > 0;
  }
  return static_cast<double>(out) / d.num_samples();
}

// Outward orientation seen from the sky: at the (x, y) of random samples, the topmost face of
// the mesh (a vertical ray from above) must face up. Returns the fraction of probes where it
// does (probes hitting a near-vertical face are skipped).
double TopSurfaceUpFraction(const SurfaceData& d, size_t probes = 300) {
  size_t up = 0, n = 0;
  const size_t step = std::max<size_t>(1, d.num_samples() / probes);
  for (size_t s = 0; s < d.num_samples(); s += step) {
    double x = d.points[3 * s], y = d.points[3 * s + 1], best_z = -1e300, best_nz = 0;
    for (size_t f = 0; f < d.num_faces(); ++f) {
      const double* a = &d.vertices[3 * d.faces[3 * f]];
      const double* b = &d.vertices[3 * d.faces[3 * f + 1]];
      const double* c = &d.vertices[3 * d.faces[3 * f + 2]];
      double det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
      if (std::fabs(det) < 1e-12) continue;
      double u = ((x - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (y - a[1])) / det;
      double v = ((b[0] - a[0]) * (y - a[1]) - (x - a[0]) * (b[1] - a[1])) / det;
      if (u < 0 || v < 0 || u + v > 1) continue;
      double z = a[2] + u * (b[2] - a[2]) + v * (c[2] - a[2]);
      if (z <= best_z) continue;
      double nx = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1]);
      double ny = (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2]);
      best_z = z;
      best_nz = det / std::sqrt(nx * nx + ny * ny + det * det);
    }
    if (best_z == -1e300 || std::fabs(best_nz) < 0.1) continue;
    ++n;
    up += best_nz > 0;
  }
  return n ? static_cast<double>(up) / n : 0;
}

TEST(SurfaceDatasets, LinzObjsAreYUpAndComeOutZUp) {
  SurfaceData d = Load("linz_lod2_single_buildings/linz_ID_73.obj", 2.0);
  CheckCommon(d, "linz_ID_73");
  Extent e = VertexExtent(d);
  EXPECT_NEAR(e.size(0), 163.3, 1.5);
  EXPECT_NEAR(e.size(1), 110.7, 1.5);
  EXPECT_NEAR(e.size(2), 61.3, 1.5);
  EXPECT_EQ(d.stats.at("source_up_axis"), 1);
  EXPECT_GT(TopSurfaceUpFraction(d), 0.9);
  for (const char* id : {"33", "1039", "3064"}) {
    SurfaceData o = Load(std::string("linz_lod2_single_buildings/linz_ID_") + id + ".obj", 2.0);
    CheckCommon(o, id);
    EXPECT_EQ(o.stats.at("source_up_axis"), 1) << id;
    Extent oe = VertexExtent(o);
    EXPECT_LT(oe.size(2), std::max(oe.size(0), oe.size(1))) << id;
    EXPECT_GT(TopSurfaceUpFraction(o), 0.9) << id;
  }
}

TEST(SurfaceDatasets, UpAxisOptionOverridesTheGuess) {
  SurfaceOptions o;
  o.up_axis = "z";
  SurfaceData d = Load("linz_lod2_single_buildings/linz_ID_73.obj", 4.0, o);
  Extent e = VertexExtent(d);
  EXPECT_NEAR(e.size(2), 110.7, 1.5);  // taken as Z-up: its Y-up height axis is now horizontal
  o.up_axis = "auto";
  o.scale = 2;
  SurfaceData s = Load("linz_lod2_single_buildings/linz_ID_73.obj", 4.0, o);
  EXPECT_NEAR(VertexExtent(s).size(2), 2 * 61.3, 3);
}

TEST(SurfaceDatasets, ColladaInchesComeOutInMetres) {
  SurfaceData d = Load("gazebo_osrf_buildings_dae/house_1.dae", 0.5);
  CheckCommon(d, "house_1");
  Extent e = VertexExtent(d);
  // 9.7 m of geometry, stretched by the node's <scale>1.13238 1 1</scale>.
  EXPECT_NEAR(e.size(0), 9.7 * 1.13238, 0.3);
  EXPECT_NEAR(e.size(1), 8.6, 0.3);
  EXPECT_NEAR(e.size(2), 5.1, 0.3);
  for (const char* name : {"apartment", "school"}) {
    SurfaceData o = Load(std::string("gazebo_osrf_buildings_dae/") + name + ".dae", 1.0);
    CheckCommon(o, name);
    Extent oe = VertexExtent(o);
    for (int a = 0; a < 3; ++a) EXPECT_LT(oe.size(a), 200.0) << name;  // not inches
    EXPECT_GT(oe.size(2), 2.0) << name;
  }
}

TEST(SurfaceDatasets, OfficeBuildingNegativeScaleKeepsNormalsOutward) {
  SurfaceData d = Load("gazebo_osrf_buildings_dae/office_building.dae", 1.0);
  CheckCommon(d, "office_building");
  EXPECT_GE(d.stats.at("meshes_mirrored"), 1);
  double outward = OutwardFraction(d), top = TopSurfaceUpFraction(d);
  std::cout << "office_building: " << outward << " of samples face away from the centroid, "
            << "topmost faces up: " << top << "\n";
  EXPECT_GT(outward, 0.6);
  EXPECT_GT(top, 0.95);
}

TEST(SurfaceDatasets, DenHaagTileKeepsItsCrsAndTagsTheTerrain) {
  // enclosed_samples and buried_samples keep: the coverage probes below are drawn on every
  // face, party walls and walls under the terrain too.
  SurfaceOptions keep;
  keep.drop_enclosed = false;
  keep.drop_buried = false;
  SurfaceData d = Load("denhaag_tile01_lod2_terrain/DenHaag_01.city.json", 4.0, keep);
  CheckCommon(d, "DenHaag_01.city.json");
  EXPECT_EQ(d.crs, "EPSG:7415");
  EXPECT_EQ(d.origin[0], 78200);
  EXPECT_EQ(d.origin[1], 457600);
  EXPECT_EQ(d.origin[2], 0);
  Extent e = VertexExtent(d);
  EXPECT_NEAR(e.size(0), 787.4, 1);
  EXPECT_NEAR(e.size(1), 671.8, 1);
  EXPECT_NEAR(e.size(2), 35.0, 1);
  EXPECT_GT(d.num_faces(), 40000u);
  EXPECT_LT(d.num_faces(), 42000u);
  double ground = d.stats.at("ground_faces");
  EXPECT_GT(ground, 1000);
  EXPECT_LT(ground, d.num_faces());
  EXPECT_GT(TopSurfaceUpFraction(d), 0.9);
  // The sampling guarantees hold on the real tile too.
  EXPECT_GE(testing::MinPairDistance(d.points, 4.0), 4.0);
  std::vector<uint8_t> sampled(d.num_faces(), 1);
  for (size_t f = 0; f < d.num_faces(); ++f) {
    const double* a = &d.vertices[3 * d.faces[3 * f]];
    const double* b = &d.vertices[3 * d.faces[3 * f + 1]];
    const double* c = &d.vertices[3 * d.faces[3 * f + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    sampled[f] = n[2] / std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) >= -std::cos(10 * M_PI / 180);
  }
  testing::PointGrid grid(d.points, 4.0);
  auto probes = testing::RandomSurfacePoints(d.vertices, d.faces, 5000, 11, sampled);
  double worst = 0;
  for (size_t i = 0; i < probes.size(); i += 3) worst = std::max(worst, grid.Nearest(&probes[i]));
  std::cout << "Den Haag at 4 m: worst coverage distance " << worst / 4 << " r\n";
  EXPECT_LE(worst, 1.5 * 4.0);

  // The default drops the samples on party walls and other enclosed surfaces, and those buried
  // under the terrain or a building's base, nothing else.
  SurfaceData dropped = Load("denhaag_tile01_lod2_terrain/DenHaag_01.city.json", 4.0);
  EXPECT_EQ(d.stats.at("enclosed_samples_dropped"), 0);
  EXPECT_EQ(d.stats.at("buried_samples_dropped"), 0);
  EXPECT_GT(dropped.stats.at("enclosed_samples_dropped"), 0);
  EXPECT_GT(dropped.stats.at("buried_samples_dropped"), 0);
  // (and the downward rule on the smoothed normals, which the drops can change by a sample)
  auto stat = [](const SurfaceData& x, const char* k) {
    return x.stats.count(k) ? x.stats.at(k) : 0.0;
  };
  EXPECT_EQ(dropped.stats.at("enclosed_samples_dropped") +
                dropped.stats.at("buried_samples_dropped") +
                stat(dropped, "normals_downward_dropped") - stat(d, "normals_downward_dropped"),
            static_cast<double>(d.num_samples()) - static_cast<double>(dropped.num_samples()));
  EXPECT_GE(testing::MinPairDistance(dropped.points, 4.0), 4.0);

  SurfaceOptions o;
  o.exclude_ground = true;
  SurfaceData x = Load("denhaag_tile01_lod2_terrain/DenHaag_01.city.json", 4.0, o);
  CheckCommon(x, "ground exclude");
  EXPECT_EQ(x.num_faces(), d.num_faces());  // ground stays in the mesh
  for (uint32_t f : x.sample_face) ASSERT_EQ(x.face_ground[f], 0);
  EXPECT_LT(x.num_samples(), d.num_samples() * 0.7);
  o.exclude_ground = false;
  o.crs = "EPSG:28992";
  EXPECT_EQ(Load("denhaag_tile01_lod2_terrain/DenHaag_01.city.json", 8.0, o).crs, "EPSG:28992");
}

TEST(SurfaceDatasets, DenHaagObjMatchesTheCityJson) {
  SurfaceData d = Load("denhaag_tile01_lod2_terrain/DenHaag_01.obj", 4.0);
  CheckCommon(d, "DenHaag_01.obj");
  EXPECT_EQ(d.crs, "");
  EXPECT_EQ(d.stats.at("source_up_axis"), 2);
  Extent e = VertexExtent(d);
  EXPECT_NEAR(e.size(0), 787.4, 1);
  EXPECT_NEAR(e.size(2), 35.0, 1);
  EXPECT_GT(d.stats.at("ground_faces"), 1000);  // the TINRelief object, by name
}

TEST(SurfaceDatasets, OtherCityJsonFiles) {
  SurfaceData z = Load("zurich_subset_lod2/zurich_subset_lod2.city.json", 4.0);
  CheckCommon(z, "zurich");
  EXPECT_EQ(z.crs, "EPSG:2056");
  EXPECT_NEAR(VertexExtent(z).size(0), 9185.5, 2);

  SurfaceData s = Load("denhaag_subset_4bldg/DH_01_subs.city.json", 1.0);  // CityJSON 1.1
  CheckCommon(s, "DH_01_subs");
  EXPECT_GT(s.num_faces(), 100u);
  EXPECT_GT(TopSurfaceUpFraction(s), 0.9);

  SurfaceData b = Load("bag3d_multi_lod_10bldg/multi_lod.city.json", 1.0);
  CheckCommon(b, "multi_lod");
  EXPECT_EQ(b.crs, "");
  EXPECT_DOUBLE_EQ(b.stats.at("lod_max"), 2.2);
  EXPECT_DOUBLE_EQ(b.stats.at("lod_min"), 2.2);
  EXPECT_EQ(b.stats.at("closed_components"), b.stats.at("components"));
  SurfaceOptions o;
  o.lod = "1.2";
  SurfaceData b12 = Load("bag3d_multi_lod_10bldg/multi_lod.city.json", 1.0, o);
  CheckCommon(b12, "multi_lod lod 1.2");
  EXPECT_DOUBLE_EQ(b12.stats.at("lod_max"), 1.2);
  EXPECT_LT(b12.num_faces(), b.num_faces());
}

TEST(SurfaceDatasets, OtherObjFiles) {
  for (const char* rel : {"zurich_subset_lod2/zurich_subset_lod2.obj",
                          "bag3d_multi_lod_10bldg/multi_lod.obj",
                          "ingolstadt_lod3_buildings/4018150a.obj",
                          "ingolstadt_lod3_buildings/4018206.obj",
                          "ingolstadt_lod3_buildings/4018215.obj"}) {
    SurfaceData d = Load(rel, 2.0);
    CheckCommon(d, rel);
    EXPECT_EQ(d.stats.at("source_up_axis"), 2) << rel;  // all Z-up
    double up = TopSurfaceUpFraction(d);
    std::cout << rel << ": topmost faces up at " << up << " of probes\n";
    EXPECT_GT(up, 0.95) << rel;
  }
}

TEST(SurfaceDatasets, EveryMeshFileIsCovered) {
  // Guards the lists above: a new third-party mesh in datasets/ must get a test here (the
  // project's own demo/ is tested by the surface stage's tests).
  const std::set<std::string> covered = {
      "linz_ID_73.obj", "linz_ID_33.obj", "linz_ID_1039.obj", "linz_ID_3064.obj",
      "house_1.dae", "apartment.dae", "school.dae", "office_building.dae",
      "DenHaag_01.city.json", "DenHaag_01.obj", "zurich_subset_lod2.city.json",
      "zurich_subset_lod2.obj", "DH_01_subs.city.json", "multi_lod.city.json", "multi_lod.obj",
      "4018150a.obj", "4018206.obj", "4018215.obj",
      "4018150a.gml", "4018206.gml", "4018215.gml"};  // the .gml: tests/citygml_datasets_test.cpp
  size_t seen = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(test::DatasetsDir())) {
    if (entry.path().parent_path().filename() == "demo") continue;
    std::string name = entry.path().filename().string();
    std::string ext = entry.path().extension().string();
    if (ext == ".obj" || ext == ".dae" || ext == ".gml" || name.find(".city.json") != std::string::npos) {
      EXPECT_TRUE(covered.count(name)) << entry.path() << " has no test";
      ++seen;
    }
  }
  EXPECT_EQ(seen, covered.size()) << "a mesh of the list above is missing from datasets/";
}

TEST(SurfaceDatasets, EveryFolderHasItsSourceAndLicence) {
  // Each third-party folder: SOURCE.txt with repository, commit, path and licence per file, and
  // the licence text it names (license_file:) beside it.
  size_t folders = 0;
  for (const auto& dir : std::filesystem::directory_iterator(test::DatasetsDir())) {
    const std::string name = dir.path().filename().string();
    if (!dir.is_directory() || name == "demo" || name == "examples") continue;
    SCOPED_TRACE(name);
    ++folders;
    std::ifstream in(dir.path() / "SOURCE.txt");
    ASSERT_TRUE(in) << "no SOURCE.txt";
    std::map<std::string, size_t> keys;
    std::string line;
    while (std::getline(in, line)) {
      const size_t colon = line.find(':');
      if (colon == std::string::npos) continue;
      const std::string key = line.substr(0, colon);
      ++keys[key];
      if (key == "license_file") {
        std::string file = line.substr(colon + 1);
        file.erase(0, file.find_first_not_of(' '));
        EXPECT_TRUE(std::filesystem::exists(dir.path() / file)) << "licence text " << file;
      }
    }
    for (const char* key : {"repository", "commit", "path", "license", "license_file"})
      EXPECT_GT(keys[key], 0u) << "SOURCE.txt has no " << key;
  }
  EXPECT_EQ(folders, 7u);
}

}  // namespace
}  // namespace viewtour
