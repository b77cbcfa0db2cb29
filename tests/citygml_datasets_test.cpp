// Issue 14 acceptance on the Ingolstadt LoD3 buildings: the same buildings read from
// CityGML, from the local OBJ and from the OBJ moved back to UTM coordinates (with --crs)
// give the same faces and vertices within 1 mm.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "stages/surface/mesh_readers.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"
#include "tests/test_helpers.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

const fs::path kDir = fs::path(VIEWTOUR_DATASETS_DIR) / "ingolstadt_lod3_buildings";

// The local OBJ's offset from its header: "# Local origin offset (add to get CRS coords): x y z".
bool ObjOffset(const fs::path& obj, double off[3]) {
  std::ifstream in(obj);
  std::string line;
  while (std::getline(in, line)) {
    size_t k = line.find("(add to get CRS coords):");
    if (k == std::string::npos) continue;
    std::istringstream ls(line.substr(k + 24));
    return static_cast<bool>(ls >> off[0] >> off[1] >> off[2]);
  }
  return false;
}

// The OBJ with the offset added to every vertex, written with millimetre digits as the
// local one is.
std::string UtmCopy(const fs::path& obj, const double off[3]) {
  fs::path dir = fs::temp_directory_path() / ("citygml_datasets_" + std::to_string(getpid()));
  fs::create_directories(dir);
  fs::path out = dir / obj.filename();
  std::ifstream in(obj);
  std::ofstream o(out);
  std::string line;
  char buf[160];
  while (std::getline(in, line)) {
    double x, y, z;
    if (line.rfind("v ", 0) == 0 && std::sscanf(line.c_str() + 2, "%lf %lf %lf", &x, &y, &z) == 3) {
      std::snprintf(buf, sizeof buf, "v %.3f %.3f %.3f", x + off[0], y + off[1], z + off[2]);
      o << buf << "\n";
    } else {
      o << line << "\n";
    }
  }
  return out.string();
}

// Largest distance from a vertex of `a` to the nearest vertex of `b`, in source coordinates.
double WorstDistance(const SurfaceData& a, const SurfaceData& b, const double b_shift[3]) {
  std::vector<double> pb(b.vertices.size());
  for (size_t i = 0; i < pb.size(); ++i) pb[i] = b.vertices[i] + b.origin[i % 3] + b_shift[i % 3];
  testing::PointGrid grid(pb, 0.05);
  double worst = 0;
  for (size_t i = 0; i < a.num_vertices(); ++i) {
    double p[3];
    for (int k = 0; k < 3; ++k) p[k] = a.vertices[3 * i + k] + a.origin[k];
    worst = std::max(worst, grid.Nearest(p, -1, 1));
  }
  return worst;
}

// The reader's triangles written as OBJ, shifted by -shift, with micrometre digits.
std::string SoupObj(const MeshSoup& m, const double shift[3], const std::string& name) {
  fs::path out = fs::temp_directory_path() / ("citygml_datasets_" + std::to_string(getpid())) / name;
  fs::create_directories(out.parent_path());
  std::ofstream o(out);
  char buf[160];
  for (size_t i = 0; i < m.num_vertices(); ++i) {
    std::snprintf(buf, sizeof buf, "v %.6f %.6f %.6f\n", m.vertices[3 * i] - shift[0],
                  m.vertices[3 * i + 1] - shift[1], m.vertices[3 * i + 2] - shift[2]);
    o << buf;
  }
  for (size_t f = 0; f < m.num_faces(); ++f)
    o << "f " << m.faces[3 * f] + 1 << " " << m.faces[3 * f + 1] + 1 << " " << m.faces[3 * f + 2] + 1 << "\n";
  return out.string();
}

TEST(CityGmlDatasets, IngolstadtGmlLocalObjAndUtmObjAgree) {
  for (const char* f : {"4018150a.gml", "4018206.gml", "4018215.gml"})
    ASSERT_TRUE(fs::exists(test::Dataset("ingolstadt_lod3_buildings/" + std::string(f))));
  for (const char* id : {"4018150a", "4018206", "4018215"}) {
    SCOPED_TRACE(id);
    const std::string gml_path = (kDir / (std::string(id) + ".gml")).string();
    SurfaceOptions o;
    o.sample_spacing_m = 1.0;
    SurfaceData gml = RunSurface(o, gml_path);
    EXPECT_EQ(gml.crs, "EPSG:32632");
    EXPECT_EQ(gml.stats.at("lod_max"), 3);
    // The same buildings as a local OBJ and as a UTM OBJ (given --crs): same faces, same
    // vertices (to the micrometre digits written).
    MeshSoup soup = ReadMesh(gml_path, "highest");
    const double local_shift[3] = {678000, 5403000, 400}, none[3] = {0, 0, 0};
    SurfaceData local = RunSurface(o, SoupObj(soup, local_shift, std::string(id) + "_local.obj"));
    o.crs = "EPSG:32632";
    SurfaceData utm = RunSurface(o, SoupObj(soup, none, std::string(id) + "_utm.obj"));
    EXPECT_EQ(utm.crs, "EPSG:32632");
    EXPECT_EQ(local.num_faces(), gml.num_faces());
    EXPECT_EQ(utm.num_faces(), gml.num_faces());
    EXPECT_EQ(local.stats.at("degenerate_faces_removed"), gml.stats.at("degenerate_faces_removed"));
    EXPECT_EQ(utm.stats.at("degenerate_faces_removed"), gml.stats.at("degenerate_faces_removed"));
    EXPECT_LT(WorstDistance(utm, gml, none), 1e-5);
    EXPECT_LT(WorstDistance(gml, utm, none), 1e-5);
    const double unshift[3] = {-local_shift[0], -local_shift[1], -local_shift[2]};
    EXPECT_LT(WorstDistance(local, gml, unshift), 1e-5);
    EXPECT_LT(WorstDistance(gml, local, local_shift), 1e-5);
    EXPECT_NEAR(local.stats.at("surface_area_m2"), gml.stats.at("surface_area_m2"), 1e-3);
    EXPECT_NEAR(utm.stats.at("surface_area_m2"), gml.stats.at("surface_area_m2"), 1e-3);

    // The shared OBJ converted from it (local, rounded to mm) and its copy moved back to UTM:
    // the copy keeps every face and vertex; both have the CityGML's vertices within 1 mm.
    double off[3];
    const fs::path obj = kDir / (std::string(id) + ".obj");
    ASSERT_TRUE(ObjOffset(obj, off));
    o.crs = "";
    SurfaceData shared = RunSurface(o, obj.string());
    o.crs = "EPSG:32632";
    SurfaceData shared_utm = RunSurface(o, UtmCopy(obj, off));
    EXPECT_EQ(shared_utm.num_faces(), shared.num_faces());
    EXPECT_EQ(shared_utm.stats.at("degenerate_faces_removed"), shared.stats.at("degenerate_faces_removed"));
    const double back[3] = {-off[0], -off[1], -off[2]};
    EXPECT_LT(WorstDistance(shared_utm, shared, off), 1e-6);
    EXPECT_LT(WorstDistance(shared, shared_utm, back), 1e-6);
    EXPECT_LT(WorstDistance(gml, shared, off), 0.001);
    EXPECT_LT(WorstDistance(shared, gml, back), 0.001);
    std::printf("%s: faces gml %zu, local obj %zu, utm obj %zu, shared obj %zu (area %.1f vs gml "
                "%.1f m2)\n", id, gml.num_faces(), local.num_faces(), utm.num_faces(),
                shared.num_faces(), shared.stats.at("surface_area_m2"),
                gml.stats.at("surface_area_m2"));
  }
}

}  // namespace
}  // namespace viewtour
