// Readers, cleaning and the stage function on tiny hand-checkable inputs.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "stages/surface/mesh_cleaning.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

std::string TempFile(const std::string& name, const std::string& text) {
  fs::path dir = fs::temp_directory_path() / ("surface_unit_" + std::to_string(getpid()));
  fs::create_directories(dir);
  std::string path = (dir / name).string();
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

SurfaceData RunOn(const std::string& path, double spacing = 0.25, SurfaceOptions o = {}) {
  o.sample_spacing_m = spacing;
  return RunSurface(o, path);
}

// A 10 × 10 m square with a 4 × 4 m hole (z = 0, counter-clockwise from above), a 2 m cube
// solid with semantics (its bottom a GroundSurface), and a TINRelief triangle. Vertices are
// integers scaled by 0.5 and translated, CRS given as an OGC URL.
const char* kCityJson = R"({
  "type": "CityJSON", "version": "2.0",
  "metadata": {"referenceSystem": "https://www.opengis.net/def/crs/EPSG/0/7415"},
  "transform": {"scale": [0.5, 0.5, 0.5], "translate": [1000.0, 2000.0, 10.0]},
  "vertices": [[0,0,0],[20,0,0],[20,20,0],[0,20,0],[6,6,0],[6,14,0],[14,14,0],[14,6,0],
               [40,0,0],[44,0,0],[44,4,0],[40,4,0],[40,0,4],[44,0,4],[44,4,4],[40,4,4],
               [0,40,0],[20,40,0],[0,60,0]],
  "CityObjects": {
    "plaza": {"type": "GenericCityObject", "geometry": [{"type": "MultiSurface", "lod": "1",
      "boundaries": [[[0,1,2,3],[4,5,6,7]]]}]},
    "cube": {"type": "Building", "geometry": [{"type": "Solid", "lod": "2",
      "boundaries": [[ [[8,11,10,9]], [[12,13,14,15]], [[8,9,13,12]], [[9,10,14,13]],
                       [[10,11,15,14]], [[11,8,12,15]] ]],
      "semantics": {"surfaces": [{"type": "GroundSurface"}, {"type": "RoofSurface"},
                                 {"type": "WallSurface"}],
                    "values": [[0, 1, 2, 2, 2, 2]]}},
      {"type": "MultiSurface", "lod": "1", "boundaries": [[[8,9,10,11]]]}]},
    "terrain": {"type": "TINRelief", "geometry": [{"type": "CompositeSurface", "lod": "1",
      "boundaries": [[[16,17,18]]]}]}
  }
})";

TEST(CityJson, TransformHolesSemanticsAndCrs) {
  MeshSoup m = ReadCityJson(TempFile("a.city.json", kCityJson), "highest");
  EXPECT_EQ(NormalizeCrs(m.crs), "EPSG:7415");
  EXPECT_DOUBLE_EQ(m.vertices[3 * 1 + 0], 1010.0);  // 20 * 0.5 + 1000
  EXPECT_DOUBLE_EQ(m.vertices[3 * 18 + 1], 2030.0);
  double area[2] = {0, 0};  // non-ground, ground
  size_t ground_faces = 0;
  for (size_t f = 0; f < m.num_faces(); ++f) {
    const double* a = &m.vertices[3 * m.faces[3 * f]];
    const double* b = &m.vertices[3 * m.faces[3 * f + 1]];
    const double* c = &m.vertices[3 * m.faces[3 * f + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    area[m.face_ground[f]] += 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    ground_faces += m.face_ground[f];
    if (!m.face_ground[f] && a[2] == 10 && b[2] == 10 && c[2] == 10) {
      EXPECT_GT(n[2], 0) << "plaza triangles keep the ring's orientation";
    }
  }
  // Plaza 100 − 16 = 84 m², cube (lod 2 solid, not its lod 1 footprint) 4 walls + roof = 20 m²;
  // ground: the cube's bottom 4 m² + TIN triangle 50 m².
  EXPECT_NEAR(area[0], 84 + 20, 1e-9);
  EXPECT_NEAR(area[1], 4 + 50, 1e-9);
  EXPECT_EQ(ground_faces, 3u);
  EXPECT_EQ(m.stats.at("polygon_holes"), 1);
}

TEST(CityJson, LodOptionTakesTheHighestNotAboveIt) {
  MeshSoup m = ReadCityJson(TempFile("b.city.json", kCityJson), "1");
  EXPECT_EQ(m.stats.at("lod_max"), 1);
  // The cube contributes only its lod 1 footprint (2 triangles) instead of 12 triangles.
  EXPECT_EQ(m.num_faces(), 8u + 2u + 1u);
}

TEST(CityJson, Version10WithoutTransformAndGeometryInstances) {
  const char* text = R"({"type":"CityJSON","version":"1.0",
    "metadata":{"referenceSystem":"urn:ogc:def:crs:EPSG::28992"},
    "vertices":[[0.5,0.5,0.0],[10.5,0.5,0.0]],
    "geometry-templates":{"templates":[{"type":"MultiSurface","lod":2,
        "boundaries":[[[0,1,2]]]}],
      "vertices-templates":[[0,0,0],[1,0,0],[0,1,0]]},
    "CityObjects":{"tree1":{"type":"SolitaryVegetationObject","geometry":[{"type":"GeometryInstance",
        "template":0,"boundaries":[0],
        "transformationMatrix":[2,0,0,0, 0,2,0,0, 0,0,2,0, 0,0,0,1]}]},
      "tree2":{"type":"SolitaryVegetationObject","geometry":[{"type":"GeometryInstance",
        "template":0,"boundaries":[1],
        "transformationMatrix":[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]}}})";
  MeshSoup m = ReadCityJson(TempFile("c.city.json", text), "highest");
  EXPECT_EQ(NormalizeCrs(m.crs), "EPSG:28992");
  ASSERT_EQ(m.num_faces(), 2u);
  const double* p = &m.vertices[3 * m.faces[1]];  // tree1's (1,0,0) scaled by 2 + (0.5, 0.5, 0)
  EXPECT_DOUBLE_EQ(p[0], 2.5);
  EXPECT_DOUBLE_EQ(p[1], 0.5);
  const double* q = &m.vertices[3 * m.faces[5]];  // tree2's (0,1,0) + (10.5, 0.5, 0)
  EXPECT_DOUBLE_EQ(q[0], 10.5);
  EXPECT_DOUBLE_EQ(q[1], 1.5);
}

TEST(CityJson, GroundExcludeDropsGroundSamplesAndTheCrsOptionOverrides) {
  std::string path = TempFile("d.city.json", kCityJson);
  SurfaceOptions o;
  o.exclude_ground = true;
  o.crs = "epsg:2056";
  SurfaceData d = RunOn(path, 0.25, o);
  EXPECT_EQ(d.crs, "EPSG:2056");
  EXPECT_EQ(d.origin[0], 1000);
  EXPECT_EQ(d.origin[1], 2000);
  EXPECT_EQ(d.origin[2], 0);
  ASSERT_GT(d.num_samples(), 0u);
  for (uint32_t f : d.sample_face) EXPECT_EQ(d.face_ground[f], 0);
  SurfaceData all = RunOn(path, 0.25);
  EXPECT_EQ(all.crs, "EPSG:7415");
  size_t on_ground = 0;
  for (uint32_t f : all.sample_face) on_ground += all.face_ground[f];
  EXPECT_GT(on_ground, 100u);  // the TIN triangle (the cube's bottom faces down: unsampled)
}

TEST(CityJson, BadFilesAreInputErrors) {
  EXPECT_THROW(ReadCityJson(TempFile("e.json", "{\"type\":"), "highest"), InputError);
  EXPECT_THROW(ReadCityJson(TempFile("f.json", "{\"type\":\"FeatureCollection\"}"), "highest"),
               InputError);
  EXPECT_THROW(ReadCityJson(TempFile("g.json", R"({"type":"CityJSON","version":"2.0",
    "vertices":[[0,0,0],[1,0,0]],"CityObjects":{"x":{"type":"Building","geometry":[
    {"type":"MultiSurface","lod":"1","boundaries":[[[0,1,-1]]]}]}}})"), "highest"), InputError);
}

TEST(Crs, Normalisation) {
  EXPECT_EQ(NormalizeCrs("https://www.opengis.net/def/crs/EPSG/0/7415"), "EPSG:7415");
  EXPECT_EQ(NormalizeCrs("http://www.opengis.net/def/crs/EPSG/0/2056"), "EPSG:2056");
  EXPECT_EQ(NormalizeCrs("urn:ogc:def:crs:EPSG::28992"), "EPSG:28992");
  EXPECT_EQ(NormalizeCrs(" EPSG:32632 "), "EPSG:32632");
  EXPECT_EQ(NormalizeCrs(""), "");
  EXPECT_EQ(NormalizeCrs("LOCAL_CS[\"x\"]"), "LOCAL_CS[\"x\"]");
}

TEST(Cleaning, InsideOutBoxIsTurnedOutwardAndCounted) {
  MeshSoup m;
  testing::Box(2, 3, 4, &m.vertices, &m.faces);
  for (size_t f = 0; f < m.num_faces(); ++f) std::swap(m.faces[3 * f + 1], m.faces[3 * f + 2]);
  // A vertex split in two (within tolerance), a duplicate face, a degenerate face.
  m.vertices.insert(m.vertices.end(), {2.0 + 1e-5, 3.0, 4.0});  // = vertex 6
  for (size_t k = 0; k < m.faces.size(); ++k)
    if (m.faces[k] == 6) {
      m.faces[k] = 8;
      break;
    }
  m.faces.insert(m.faces.end(), {m.faces[0], m.faces[1], m.faces[2], 1, 1, 2});
  std::map<std::string, double> stats;
  CleanMesh(&m, 1e-3, &stats);
  EXPECT_EQ(stats.at("duplicate_vertices_merged"), 1);
  EXPECT_EQ(stats.at("duplicate_faces_removed"), 1);
  EXPECT_EQ(stats.at("degenerate_faces_removed"), 1);
  EXPECT_EQ(stats.at("open_edges"), 0);
  EXPECT_EQ(stats.at("closed_components"), 1);
  ASSERT_EQ(m.num_faces(), 12u);
  double volume6 = 0;
  for (size_t f = 0; f < m.num_faces(); ++f) {
    const double* a = &m.vertices[3 * m.faces[3 * f]];
    const double* b = &m.vertices[3 * m.faces[3 * f + 1]];
    const double* c = &m.vertices[3 * m.faces[3 * f + 2]];
    volume6 += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
               a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  EXPECT_GT(volume6, 0);
}

TEST(Cleaning, OpenAndNonManifoldMeshesAreAcceptedAndCounted) {
  // Three triangles sharing the edge (0,1): one non-manifold edge, six open edges.
  MeshSoup m;
  m.vertices = {0, 0, 0, 1, 0, 0, 0.5, 1, 0, 0.5, -1, 0, 0.5, 0, 1};
  m.faces = {0, 1, 2, 1, 0, 3, 0, 1, 4};
  std::map<std::string, double> stats;
  CleanMesh(&m, 0, &stats);
  EXPECT_EQ(stats.at("non_manifold_edges"), 1);
  EXPECT_EQ(stats.at("open_edges"), 6);
  EXPECT_EQ(m.num_faces(), 3u);
}

TEST(UpAxis, GuessFindsYUpPitchedRoofs) {
  // A gable house, Z-up, then the same rotated to Y-up: (x, y, z) -> (x, z, -y).
  MeshSoup z;
  z.vertices = {0, 0, 0, 10, 0, 0, 10, 8, 0, 0, 8, 0, 0, 0, 5, 10, 0, 5, 10, 8, 5, 0, 8, 5,
                0, 4, 8, 10, 4, 8};
  z.faces = {0, 1, 5, 0, 5, 4, 2, 3, 7, 2, 7, 6, 4, 5, 9, 4, 9, 8, 6, 7, 8, 6, 8, 9,
             1, 2, 6, 1, 6, 9, 1, 9, 5, 3, 0, 4, 3, 4, 8, 3, 8, 7};
  EXPECT_EQ(GuessUpAxis(z).axis, UpAxis::kZ);
  MeshSoup y = z;
  for (size_t i = 0; i < y.vertices.size(); i += 3) {
    double yy = y.vertices[i + 1], zz = y.vertices[i + 2];
    y.vertices[i + 1] = zz;
    y.vertices[i + 2] = -yy;
  }
  EXPECT_EQ(GuessUpAxis(y).axis, UpAxis::kY);
}

TEST(Stage, ClosedBoxHasUnitOutwardNormalsAndNoDownwardSamples) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(4, 3, 2, &v, &f);
  std::string path = TempFile("box.obj", "");
  testing::WriteObj(path, v, f);
  SurfaceOptions zup;
  zup.up_axis = "z";  // a closed box says nothing about its up axis (the guess refuses)
  SurfaceData d = RunOn(path, 0.2, zup);
  ASSERT_GT(d.num_samples(), 300u);
  const double centre[3] = {2, 1.5, 1};
  for (size_t s = 0; s < d.num_samples(); ++s) {
    const float* n = &d.normals[3 * s];
    EXPECT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0, 1e-6);
    double dot = 0;
    for (int a = 0; a < 3; ++a) dot += (d.points[3 * s + a] - centre[a]) * n[a];
    EXPECT_GT(dot, 0) << "sample " << s;
    EXPECT_GT(n[2], -0.5) << "the bottom faces down and carries no samples";
  }
  EXPECT_EQ(d.stats.at("faces_downward_unsampled"), 2);
  // The same box wound inside out comes out the same way round.
  for (size_t k = 0; k < f.size(); k += 3) std::swap(f[k + 1], f[k + 2]);
  testing::WriteObj(path, v, f);
  SurfaceData inv = RunOn(path, 0.2, zup);
  for (size_t s = 0; s < inv.num_samples(); ++s) {
    double dot = 0;
    for (int a = 0; a < 3; ++a) dot += (inv.points[3 * s + a] - centre[a]) * inv.normals[3 * s + a];
    EXPECT_GT(dot, 0);
  }
}

// One horizontal triangle at height 3 in a Y-up glTF, counter-clockwise seen from above.
std::string Gltf(const std::string& node) {
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[)" + node +
         R"(],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
  "buffers":[{"byteLength":42,"uri":"data:application/octet-stream;base64,AAAAAAAAQEAAAAAAAACAPwAAQEAAAAAAAAAAAAAAQEAAAIC/AAABAAIA"}],
  "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],
  "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,3,-1],"max":[1,3,0]},
               {"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]})";
}

TEST(Stage, GltfIsYUpAndMirroredNodesKeepTheirNormals) {
  for (const std::string node : {R"({"mesh":0})", R"({"mesh":0,"scale":[-1,1,1]})",
                                 R"({"mesh":0,"scale":[2,2,2]})"}) {
    SCOPED_TRACE(node);
    SurfaceData d = RunOn(TempFile("t.gltf", Gltf(node)), 0.1);
    ASSERT_GT(d.num_samples(), 5u);
    EXPECT_EQ(d.stats.at("source_up_axis"), 1);
    bool doubled = node.find("2,2,2") != std::string::npos;
    for (size_t i = 0; i < d.num_vertices(); ++i)
      EXPECT_NEAR(d.vertices[3 * i + 2] + d.origin[2], doubled ? 6 : 3, 1e-6);  // height
    for (size_t s = 0; s < d.num_samples(); ++s) EXPECT_NEAR(d.normals[3 * s + 2], 1, 1e-6);
  }
}

TEST(Stage, PlyStlAndOffAreRead) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(2, 2, 2, &v, &f);
  std::ostringstream ply, stl, off;
  ply << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
         "property float z\nelement face 12\nproperty list uchar int vertex_indices\nend_header\n";
  off << "OFF\n8 12 0\n";
  for (size_t i = 0; i < v.size(); i += 3) {
    ply << v[i] << " " << v[i + 1] << " " << v[i + 2] << "\n";
    off << v[i] << " " << v[i + 1] << " " << v[i + 2] << "\n";
  }
  stl << "solid box\n";
  for (size_t k = 0; k < f.size(); k += 3) {
    ply << "3 " << f[k] << " " << f[k + 1] << " " << f[k + 2] << "\n";
    off << "3 " << f[k] << " " << f[k + 1] << " " << f[k + 2] << "\n";
    stl << "facet normal 0 0 0\nouter loop\n";
    for (int c = 0; c < 3; ++c)
      stl << "vertex " << v[3 * f[k + c]] << " " << v[3 * f[k + c] + 1] << " " << v[3 * f[k + c] + 2] << "\n";
    stl << "endloop\nendfacet\n";
  }
  stl << "endsolid box\n";
  for (const auto& [name, text] : {std::pair<std::string, std::string>{"box.ply", ply.str()},
                                   {"box.stl", stl.str()}, {"box.off", off.str()}}) {
    SCOPED_TRACE(name);
    SurfaceOptions zup;
    zup.up_axis = "z";  // closed boxes: the guess refuses
    SurfaceData d = RunOn(TempFile(name, text), 0.5, zup);
    EXPECT_EQ(d.num_faces(), 12u);
    EXPECT_EQ(d.num_vertices(), 8u);
    EXPECT_EQ(d.stats.at("closed_components"), 1);
    EXPECT_NEAR(d.stats.at("surface_area_m2"), 24, 1e-9);
    EXPECT_GT(d.num_samples(), 30u);
  }
}

TEST(Stage, LodOptionIsChecked) {
  Options o("surface");
  DeclareSurfaceOptions(o);
  o.Set("lod", "two");
  EXPECT_THROW(SurfaceOptionsFrom(o), UsageError);
  o.Set("lod", "2.2");
  EXPECT_EQ(SurfaceOptionsFrom(o).lod, "2.2");
  o.Set("lod", 2.2);  // a YAML number
  EXPECT_EQ(SurfaceOptionsFrom(o).lod, "2.2");
  o.Parse({"--lod", "1"});
  EXPECT_EQ(SurfaceOptionsFrom(o).lod, "1");
  o.Parse({"--lod", "highest"});
  EXPECT_EQ(SurfaceOptionsFrom(o).lod, "highest");
  o.Set("lod", nlohmann::json::array({1}));
  EXPECT_THROW(SurfaceOptionsFrom(o), UsageError);
}

}  // namespace
}  // namespace viewtour
