// Issue 14: double-precision OBJ/PLY, CityGML, several files per dataset, the up-axis guess.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "common/mesh_files.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/surface_stage.h"
#include "stages/surface/test_util.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

fs::path TempDir() {
  fs::path dir = fs::temp_directory_path() / ("surface_readers_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

std::string Write(const std::string& name, const std::string& text) {
  fs::path p = TempDir() / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

SurfaceData RunAt(const std::string& path, SurfaceOptions o = {}) {
  o.sample_spacing_m = 0.5;
  return RunSurface(o, path);
}

// A small LoD3-like scene with millimetre detail: a 6 × 4 × 3 m house (open at the bottom)
// and, on its +y wall, a 2 mm deep window recess of 0.8 × 1.2 m with 3 mm jambs; triangles.
void DetailedHouse(std::vector<double>* v, std::vector<uint32_t>* f) {
  v->clear();
  f->clear();
  auto quad = [&](std::array<double, 3> a, std::array<double, 3> b, std::array<double, 3> c,
                  std::array<double, 3> d) {
    uint32_t k = static_cast<uint32_t>(v->size() / 3);
    for (auto* p : {&a, &b, &c, &d}) v->insert(v->end(), p->begin(), p->end());
    f->insert(f->end(), {k, k + 1, k + 2, k, k + 2, k + 3});
  };
  quad({0, 0, 0}, {6, 0, 0}, {6, 0, 3}, {0, 0, 3});  // -y wall (outward -y)
  quad({6, 0, 0}, {6, 4, 0}, {6, 4, 3}, {6, 0, 3});  // +x
  quad({0, 4, 0}, {0, 0, 0}, {0, 0, 3}, {0, 4, 3});  // -x
  quad({0, 0, 3}, {6, 0, 3}, {6, 4, 3}, {0, 4, 3});  // roof
  // +y wall around a window hole [2, 2.8] × [1, 2.2], then the recess 2 mm behind it.
  quad({6, 4, 0}, {0, 4, 0}, {0, 4, 1}, {6, 4, 1});
  quad({6, 4, 2.2}, {0, 4, 2.2}, {0, 4, 3}, {6, 4, 3});
  quad({6, 4, 1}, {2.8, 4, 1}, {2.8, 4, 2.2}, {6, 4, 2.2});
  quad({2, 4, 1}, {0, 4, 1}, {0, 4, 2.2}, {2, 4, 2.2});
  quad({2.8, 3.998, 1}, {2, 3.998, 1}, {2, 3.998, 2.2}, {2.8, 3.998, 2.2});  // pane
  quad({2, 3.998, 1}, {2.8, 3.998, 1}, {2.8, 4, 1}, {2, 4, 1});              // sill
  quad({2.8, 3.998, 2.2}, {2, 3.998, 2.2}, {2, 4, 2.2}, {2.8, 4, 2.2});      // lintel
  quad({2, 3.998, 2.2}, {2, 3.998, 1}, {2, 4, 1}, {2, 4, 2.2});              // jamb
  quad({2.8, 3.998, 1}, {2.8, 3.998, 2.2}, {2.8, 4, 2.2}, {2.8, 4, 1});      // jamb
  // A 3 mm mullion strip in the pane.
  quad({2.4015, 3.998, 1}, {2.3985, 3.998, 1}, {2.3985, 3.998, 2.2}, {2.4015, 3.998, 2.2});
}

std::string ObjText(const std::vector<double>& v, const std::vector<uint32_t>& f,
                    const double off[3]) {
  std::ostringstream o;
  char buf[128];
  for (size_t i = 0; i < v.size(); i += 3) {
    std::snprintf(buf, sizeof buf, "v %.4f %.4f %.4f\n", v[i] + off[0], v[i + 1] + off[1],
                  v[i + 2] + off[2]);
    o << buf;
  }
  for (size_t i = 0; i < f.size(); i += 3) o << "f " << f[i] + 1 << " " << f[i + 1] + 1 << " " << f[i + 2] + 1 << "\n";
  return o.str();
}

std::string PlyText(const std::vector<double>& v, const std::vector<uint32_t>& f,
                    const double off[3], bool binary, bool big_endian = false) {
  std::ostringstream o;
  o << "ply\nformat " << (binary ? (big_endian ? "binary_big_endian" : "binary_little_endian") : "ascii")
    << " 1.0\ncomment issue 14\nelement vertex " << v.size() / 3
    << "\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\n"
       "element face "
    << f.size() / 3 << "\nproperty list uchar int vertex_indices\nend_header\n";
  auto put = [&](const void* p, size_t n) {
    char b[8];
    std::memcpy(b, p, n);
    if (big_endian) std::reverse(b, b + n);
    o.write(b, static_cast<std::streamsize>(n));
  };
  char buf[128];
  for (size_t i = 0; i < v.size(); i += 3) {
    if (!binary) {
      std::snprintf(buf, sizeof buf, "%.6f %.6f %.6f 7\n", v[i] + off[0], v[i + 1] + off[1],
                    v[i + 2] + off[2]);
      o << buf;
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      double x = v[i + a] + off[a];
      put(&x, 8);
    }
    unsigned char red = 7;
    put(&red, 1);
  }
  for (size_t i = 0; i < f.size(); i += 3) {
    if (!binary) {
      o << "3 " << f[i] << " " << f[i + 1] << " " << f[i + 2] << "\n";
      continue;
    }
    unsigned char n = 3;
    put(&n, 1);
    for (int c = 0; c < 3; ++c) {
      int32_t k = static_cast<int32_t>(f[i + c]);
      put(&k, 4);
    }
  }
  return o.str();
}

// Largest distance from an output vertex (origin + local) to the nearest source vertex.
double WorstVertexError(const SurfaceData& d, const std::vector<double>& src, const double off[3]) {
  std::vector<double> shifted = src;
  for (size_t i = 0; i < shifted.size(); ++i) shifted[i] += off[i % 3] - d.origin[i % 3];
  testing::PointGrid grid(shifted, 0.01);
  double worst = 0;
  for (size_t i = 0; i < d.num_vertices(); ++i)
    worst = std::max(worst, grid.Nearest(&d.vertices[3 * i], -1, 1));
  return worst;
}

TEST(Precision, UtmAndRdObjAndPlyKeepEveryFaceAndVertex) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  DetailedHouse(&v, &f);
  const double local[3] = {0, 0, 0};
  const double utm[3] = {678131.169, 5403676.983, 413.76};
  const double rd[3] = {155123.456, 463987.654, 2.5};
  SurfaceData ref = RunAt(Write("local.obj", ObjText(v, f, local)));
  ASSERT_GT(ref.num_faces(), 20u);
  for (const double* off : {utm, rd}) {
    for (int kind = 0; kind < 4; ++kind) {
      std::string name = kind == 0 ? "geo.obj" : "geo.ply";
      std::string text = kind == 0 ? ObjText(v, f, off) : PlyText(v, f, off, kind >= 2, kind == 3);
      SCOPED_TRACE(name + " kind " + std::to_string(kind) + " offset " + std::to_string(off[0]));
      SurfaceData d = RunAt(Write(name, text));
      EXPECT_EQ(d.num_faces(), ref.num_faces());
      EXPECT_EQ(d.stats.at("degenerate_faces_removed"), ref.stats.at("degenerate_faces_removed"));
      EXPECT_LT(WorstVertexError(d, v, off), 1e-6);
      EXPECT_NEAR(d.stats.at("surface_area_m2"), ref.stats.at("surface_area_m2"), 1e-6);
    }
  }
}

TEST(Precision, AssimpFormatsReportTheirSinglePrecisionLoss) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(2, 2, 2, &v, &f);
  std::ostringstream off;
  off << "OFF\n8 12 0\n";
  for (size_t i = 0; i < v.size(); i += 3)
    off << std::fixed << v[i] + 678131.169 << " " << v[i + 1] + 5403676.983 << " " << v[i + 2] << "\n";
  for (size_t k = 0; k < f.size(); k += 3) off << "3 " << f[k] << " " << f[k + 1] << " " << f[k + 2] << "\n";
  MeshSoup m = ReadMesh(Write("utm.off", off.str()), "highest");
  EXPECT_NEAR(m.stats.at("single_precision_loss_m"), 0.25, 1e-9);  // floats are 0.5 m apart
  MeshSoup near0 = ReadMesh(Write("box.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), "highest");
  EXPECT_LT(near0.stats.at("single_precision_loss_m"), 1e-7);
}

TEST(Obj, PolygonsNegativeIndicesGroupsAndErrors) {
  // A unit square as one quad with v/t/n references, a triangle by negative indices in a
  // group named terrain, a line element that is skipped.
  std::string text =
      "# test\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
      "o roof\nf 1/1/1 2/1/1 3//1 4\nl 1 2\n"
      "g Terrain_01\nv 0 0 -1\nv 1 0 -1\nv 0 1 -1\nf -3 -2 \\\n -1\n";
  MeshSoup m = ReadObj(Write("poly.obj", text));
  ASSERT_EQ(m.num_faces(), 3u);
  EXPECT_EQ(m.face_ground, (std::vector<uint8_t>{0, 0, 1}));
  EXPECT_EQ(m.face_part[0], m.face_part[1]);
  EXPECT_NE(m.face_part[1], m.face_part[2]);
  EXPECT_EQ(m.faces[6], 4u);
  for (const std::string bad : {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "v 0 0 x\n",
                                "v 0 0 0\nf 0 1 1\n", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}) {
    SCOPED_TRACE(bad);
    EXPECT_THROW(ReadObj(Write("bad.obj", bad)), InputError);
  }
  try {
    ReadObj(Write("junk.obj", "this is not a mesh\n"));
    ADD_FAILURE() << "junk accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot read as a mesh (line 1: 'this'"), std::string::npos) << e.what();
  }
  try {
    ReadObj(Write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"));
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 4"), std::string::npos) << e.what();
  }
}

TEST(Ply, TruncatedAndBadHeadersAreInputErrors) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(1, 1, 1, &v, &f);
  const double o[3] = {0, 0, 0};
  std::string bin = PlyText(v, f, o, true);
  EXPECT_EQ(ReadPly(Write("ok.ply", bin)).num_faces(), 12u);
  EXPECT_THROW(ReadPly(Write("cut.ply", bin.substr(0, bin.size() - 5))), InputError);
  EXPECT_THROW(ReadPly(Write("nohead.ply", "ply\nformat ascii 1.0\nelement vertex 1\n")), InputError);
  EXPECT_THROW(ReadPly(Write("noxyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n")),
               InputError);
}

// ---------------------------------------------------------------------------------------------
// CityGML

// A CityGML 2.0 model: a building with a LoD1 box and a LoD2 solid whose surface members
// reference (xlink:href) the polygons of its boundedBy surfaces (GroundSurface, RoofSurface with
// a hole, four WallSurfaces, one of them as an OrientableSurface "-" around a reversed ring);
// a BuildingPart with LoD2 only; and a TINRelief of two triangles.
std::string CityGml(const std::string& srs = "urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837") {
  auto ring = [](std::vector<std::array<double, 3>> pts) {
    pts.push_back(pts.front());
    std::ostringstream o;
    o << "<gml:LinearRing><gml:posList srsDimension=\"3\">";
    for (auto& p : pts) o << std::fixed << p[0] + 690000 << " " << p[1] + 5336000 << " " << p[2] << " ";
    o << "</gml:posList></gml:LinearRing>";
    return o.str();
  };
  auto poly = [&](const std::string& id, std::vector<std::array<double, 3>> ext,
                  std::vector<std::array<double, 3>> hole = {}) {
    std::string s = "<gml:Polygon gml:id=\"" + id + "\"><gml:exterior>" + ring(ext) + "</gml:exterior>";
    if (!hole.empty()) s += "<gml:interior>" + ring(hole) + "</gml:interior>";
    return s + "</gml:Polygon>";
  };
  auto surface = [&](const std::string& type, const std::string& body) {
    return "<bldg:boundedBy><bldg:" + type + "><bldg:lod2MultiSurface><gml:MultiSurface>"
           "<gml:surfaceMember>" + body + "</gml:surfaceMember></gml:MultiSurface>"
           "</bldg:lod2MultiSurface></bldg:" + type + "></bldg:boundedBy>";
  };
  // Box [0,10]×[0,8]×[0,6].
  std::string b = surface("GroundSurface", poly("g", {{0, 0, 0}, {0, 8, 0}, {10, 8, 0}, {10, 0, 0}}));
  b += surface("RoofSurface", poly("r", {{0, 0, 6}, {10, 0, 6}, {10, 8, 6}, {0, 8, 6}},
                                   {{4, 3, 6}, {4, 5, 6}, {6, 5, 6}, {6, 3, 6}}));
  b += surface("WallSurface", poly("w1", {{0, 0, 0}, {10, 0, 0}, {10, 0, 6}, {0, 0, 6}}));
  b += surface("WallSurface", poly("w2", {{10, 0, 0}, {10, 8, 0}, {10, 8, 6}, {10, 0, 6}}));
  b += surface("WallSurface", poly("w3", {{10, 8, 0}, {0, 8, 0}, {0, 8, 6}, {10, 8, 6}}));
  // -x wall written inward and flipped by its OrientableSurface.
  b += surface("WallSurface", "<gml:OrientableSurface orientation=\"-\"><gml:baseSurface>" +
                                  poly("w4", {{0, 8, 0}, {0, 8, 6}, {0, 0, 6}, {0, 0, 0}}) +
                                  "</gml:baseSurface></gml:OrientableSurface>");
  std::string solid = "<bldg:lod2Solid><gml:Solid><gml:exterior><gml:CompositeSurface>";
  for (const char* id : {"g", "r", "w1", "w2", "w3"})
    solid += std::string("<gml:surfaceMember xlink:href=\"#") + id + "\"/>";
  solid += "</gml:CompositeSurface></gml:exterior></gml:Solid></bldg:lod2Solid>";
  std::string lod1 = "<bldg:lod1MultiSurface><gml:MultiSurface><gml:surfaceMember>" +
                     poly("l1", {{0, 0, 5}, {10, 0, 5}, {10, 8, 5}, {0, 8, 5}}) +
                     "</gml:surfaceMember></gml:MultiSurface></bldg:lod1MultiSurface>";
  std::string part =
      "<bldg:consistsOfBuildingPart><bldg:BuildingPart gml:id=\"part\">" +
      surface("RoofSurface", poly("p", {{20, 0, 3}, {24, 0, 3}, {24, 4, 3}, {20, 4, 3}})) +
      "</bldg:BuildingPart></bldg:consistsOfBuildingPart>";
  std::string tin =
      "<dem:ReliefFeature gml:id=\"relief\"><dem:lod>1</dem:lod><dem:reliefComponent>"
      "<dem:TINRelief gml:id=\"tin\"><dem:lod>1</dem:lod><dem:extent>" +
      poly("ext", {{-5, -5, 0}, {30, -5, 0}, {30, 20, 0}, {-5, 20, 0}}) +
      "</dem:extent><dem:tin><gml:TriangulatedSurface><gml:trianglePatches>"
      "<gml:Triangle><gml:exterior>" + ring({{-5, -5, -0.1}, {30, -5, -0.1}, {30, 20, -0.1}}) +
      "</gml:exterior></gml:Triangle><gml:Triangle><gml:exterior>" +
      ring({{-5, -5, -0.1}, {30, 20, -0.1}, {-5, 20, -0.1}}) +
      "</gml:exterior></gml:Triangle></gml:trianglePatches></gml:TriangulatedSurface></dem:tin>"
      "</dem:TINRelief></dem:reliefComponent></dem:ReliefFeature>";
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\" "
         "xmlns:bldg=\"http://www.opengis.net/citygml/building/2.0\" "
         "xmlns:dem=\"http://www.opengis.net/citygml/relief/2.0\" "
         "xmlns:app=\"http://www.opengis.net/citygml/appearance/2.0\" "
         "xmlns:gml=\"http://www.opengis.net/gml\" xmlns:xlink=\"http://www.w3.org/1999/xlink\">"
         "<gml:boundedBy><gml:Envelope srsName=\"" + srs + "\" srsDimension=\"3\">"
         "<gml:lowerCorner>690000 5336000 0</gml:lowerCorner><gml:upperCorner>690030 5336020 6"
         "</gml:upperCorner></gml:Envelope></gml:boundedBy>"
         "<core:cityObjectMember><bldg:Building gml:id=\"b1\">" + lod1 + b + solid + part +
         "<app:appearance><app:Appearance><app:surfaceDataMember><app:X3DMaterial>"
         "<app:target>#r</app:target></app:X3DMaterial></app:surfaceDataMember></app:Appearance>"
         "</app:appearance></bldg:Building></core:cityObjectMember>"
         "<core:cityObjectMember>" + tin + "</core:cityObjectMember></core:CityModel>\n";
}

void WriteGz(const std::string& path, const std::string& text) {
  gzFile g = gzopen(path.c_str(), "wb");
  ASSERT_TRUE(g);
  ASSERT_EQ(gzwrite(g, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(g);
}

TEST(CityGml, BuildingsLodSemanticsTerrainCrsAndXlinks) {
  std::string gml = Write("city.gml", CityGml());
  MeshSoup m = ReadMesh(gml, "highest");
  EXPECT_EQ(m.format, "citygml");
  EXPECT_EQ(m.declared_up, UpAxis::kZ);
  EXPECT_EQ(NormalizeCrs(m.crs), "EPSG:25832+7837");
  // LoD2: ground 2 + roof with hole 8 + 4 walls × 2 (xlinks not counted twice); part 2; TIN 2.
  EXPECT_EQ(m.num_faces(), 2u + 8u + 8u + 2u + 2u);
  EXPECT_EQ(m.stats.at("city_objects"), 4);  // building, its part, the relief, its TIN
  EXPECT_EQ(m.stats.at("city_objects_used"), 3);
  EXPECT_EQ(m.stats.at("polygon_holes"), 1);
  size_t ground = 0;
  for (uint8_t g : m.face_ground) ground += g;
  EXPECT_EQ(ground, 4u);  // GroundSurface + TIN, not the relief's extent
  // Every face of the box points away from its centre (the flipped wall included).
  size_t box_faces = 0;
  for (size_t f = 0; f < m.num_faces(); ++f) {
    double c[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) c[a] += m.vertices[3 * m.faces[3 * f + k] + a] / 3;
    if (c[0] > 690010.01 || c[2] < -0.05) continue;  // the part and the terrain
    const std::array<double, 3> n = FaceCross(m, f);
    EXPECT_GT(n[0] * (c[0] - 690005) + n[1] * (c[1] - 5336004) + n[2] * (c[2] - 3), 0) << "face " << f;
    ++box_faces;
  }
  EXPECT_EQ(box_faces, 18u);
  SurfaceData d = RunAt(gml);
  EXPECT_EQ(d.crs, "EPSG:25832+7837");
  EXPECT_EQ(d.stats.at("source_up_axis"), 2);
  // --lod 1: the LoD1 roof plate for the building; the part has no LoD1 and drops out.
  MeshSoup l1 = ReadMesh(gml, "1");
  EXPECT_EQ(l1.num_faces(), 2u + 2u);
  EXPECT_EQ(l1.stats.at("city_objects_used"), 2);
  // The same file as .xml and gzip-compressed.
  std::string xml = Write("city.xml", CityGml());
  EXPECT_EQ(ReadMesh(xml, "highest").num_faces(), m.num_faces());
  std::string gz = (TempDir() / "city.gml.gz").string();
  WriteGz(gz, CityGml());
  MeshSoup mz = ReadMesh(gz, "highest");
  EXPECT_EQ(mz.num_faces(), m.num_faces());
  EXPECT_EQ(mz.vertices, m.vertices);
}

TEST(CityGml, Version10WithPosAndCoordinatesRings) {
  // CityGML 1.0 namespaces (default namespace for core): one LoD2 roof as gml:pos corners,
  // one wall as GML 2 coordinates, and a GenericCityObject triangle in lod1Geometry.
  std::string text =
      "<?xml version=\"1.0\"?>\n<CityModel xmlns=\"http://www.opengis.net/citygml/1.0\" "
      "xmlns:bldg=\"http://www.opengis.net/citygml/building/1.0\" "
      "xmlns:gen=\"http://www.opengis.net/citygml/generics/1.0\" "
      "xmlns:gml=\"http://www.opengis.net/gml\">"
      "<cityObjectMember><bldg:Building gml:id=\"b\"><bldg:boundedBy><bldg:RoofSurface>"
      "<bldg:lod2MultiSurface><gml:MultiSurface srsName=\"EPSG:31468\" srsDimension=\"3\">"
      "<gml:surfaceMember><gml:Polygon><gml:exterior><gml:LinearRing>"
      "<gml:pos>0 0 5</gml:pos><gml:pos>4 0 5</gml:pos><gml:pos>4 3 5</gml:pos>"
      "<gml:pos>0 3 5</gml:pos><gml:pos>0 0 5</gml:pos>"
      "</gml:LinearRing></gml:exterior></gml:Polygon></gml:surfaceMember></gml:MultiSurface>"
      "</bldg:lod2MultiSurface></bldg:RoofSurface></bldg:boundedBy>"
      "<bldg:boundedBy><bldg:WallSurface><bldg:lod2MultiSurface><gml:MultiSurface>"
      "<gml:surfaceMember><gml:Polygon><gml:exterior><gml:LinearRing>"
      "<gml:coordinates>0,0,0 4,0,0 4,0,5 0,0,5 0,0,0</gml:coordinates>"
      "</gml:LinearRing></gml:exterior></gml:Polygon></gml:surfaceMember></gml:MultiSurface>"
      "</bldg:lod2MultiSurface></bldg:WallSurface></bldg:boundedBy></bldg:Building>"
      "</cityObjectMember><cityObjectMember><gen:GenericCityObject gml:id=\"g\">"
      "<gen:lod1Geometry><gml:MultiSurface><gml:surfaceMember><gml:Polygon><gml:exterior>"
      "<gml:LinearRing><gml:posList>-1 -1 0 9 -1 0 9 9 0 -1 -1 0</gml:posList></gml:LinearRing>"
      "</gml:exterior></gml:Polygon></gml:surfaceMember></gml:MultiSurface></gen:lod1Geometry>"
      "</gen:GenericCityObject></cityObjectMember></CityModel>\n";
  MeshSoup m = ReadMesh(Write("v10.xml", text), "highest");
  EXPECT_EQ(m.format, "citygml");
  EXPECT_EQ(m.crs, "EPSG:31468");
  EXPECT_EQ(m.num_faces(), 2u + 2u + 1u);
  EXPECT_EQ(m.stats.at("lod_min"), 1);
  EXPECT_EQ(m.stats.at("lod_max"), 2);
  double z_top = 0;
  for (size_t i = 2; i < m.vertices.size(); i += 3) z_top = std::max(z_top, m.vertices[i]);
  EXPECT_EQ(z_top, 5);
  // A 2D posList is refused, naming the dimension.
  std::string flat = text;
  flat.replace(flat.find("<gml:posList>"), 13, "<gml:posList srsDimension=\"2\">");
  EXPECT_THROW(ReadMesh(Write("v10flat.gml", flat), "highest"), InputError);
}

TEST(CityGml, BadFilesAreInputErrors) {
  EXPECT_THROW(ReadMesh(Write("broken.gml", "<core:CityModel><a></core:CityModel>"), "highest"), InputError);
  EXPECT_THROW(ReadMesh(Write("other.gml", "<gml:FeatureCollection/>"), "highest"), InputError);
  std::string text = CityGml();
  size_t at = text.rfind("690010.000000");  // in a LoD2 wall
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 13, "69001x.000000");
  EXPECT_THROW(ReadMesh(Write("badnum.gml", text), "highest"), InputError);
  std::string gz = (TempDir() / "cut.gml.gz").string();
  WriteGz(gz, CityGml());
  std::string bytes;
  {
    std::ifstream in(gz, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::ofstream(gz, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(ReadMesh(gz, "highest"), InputError);
  // An .xml that is not CityGML still goes to assimp (and fails there as an input error).
  EXPECT_FALSE(LooksLikeCityGml(Write("plain.xml", "<root/>")));
}

// ---------------------------------------------------------------------------------------------
// Several files per dataset

TEST(MeshFiles, FoldersGlobsListsAndErrors) {
  fs::path dir = TempDir() / "tiles";
  fs::remove_all(dir);
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(2, 2, 2, &v, &f);
  fs::create_directories(dir);
  testing::WriteObj((dir / "b.obj").string(), v, f);
  for (double& x : v) x += 10;
  testing::WriteObj((dir / "a.obj").string(), v, f);
  Write("tiles/README.txt", "not a mesh");
  Write("tiles/a.mtl", "newmtl x\n");
  const std::string a = (dir / "a.obj").string(), b = (dir / "b.obj").string();
  EXPECT_EQ(ExpandMeshSpec(dir.string()), (std::vector<std::string>{a, b}));
  EXPECT_EQ(ExpandMeshSpec((dir / "*.obj").string()), (std::vector<std::string>{a, b}));
  EXPECT_EQ(ExpandMeshSpec(b + "," + a + "," + b), (std::vector<std::string>{b, a}));
  EXPECT_EQ(ExpandMeshSpec(b), (std::vector<std::string>{b}));
  EXPECT_THROW(ExpandMeshSpec((dir / "*.gml").string()), InputError);
  fs::create_directories(TempDir() / "empty");
  EXPECT_THROW(ExpandMeshSpec((TempDir() / "empty").string()), InputError);
  // One scene: both boxes, 24 faces, one frame.
  SurfaceOptions zup;
  zup.up_axis = "z";  // closed cubes say nothing about their up axis
  SurfaceData d = RunAt(dir.string(), zup);
  EXPECT_EQ(d.num_faces(), 24u);
  EXPECT_EQ(d.stats.at("files"), 2);
  EXPECT_EQ(d.stats.at("closed_components"), 2);
  // A folder of two kinds is refused, naming the odd file.
  Write("tiles/c.ply", PlyText(v, f, std::array<double, 3>{0, 0, 0}.data(), false));
  try {
    ExpandMeshSpec(dir.string());
    ADD_FAILURE() << "mixed folder accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("c.ply"), std::string::npos) << e.what();
  }
}

TEST(MeshFiles, OneCrsForEveryFile) {
  std::string a = Write("crs/a.gml", CityGml("EPSG:25832"));
  std::string b = Write("crs/b.gml", CityGml("urn:ogc:def:crs:EPSG::25832"));
  std::string c = Write("crs/c.gml", CityGml("EPSG:31468"));
  SurfaceData d = RunAt(a + "," + b);
  EXPECT_EQ(d.crs, "EPSG:25832");
  EXPECT_EQ(d.stats.at("files"), 2);
  try {
    RunAt(a + "," + c);
    ADD_FAILURE() << "two CRSs accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("c.gml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("EPSG:31468"), std::string::npos) << e.what();
  }
  // A file naming no CRS beside one that names one: refused unless --crs is given.
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(2, 2, 2, &v, &f);
  for (size_t i = 0; i < v.size(); i += 3) v[i] += 690000, v[i + 1] += 5336000;
  std::string obj = (TempDir() / "crs" / "d.obj").string();
  testing::WriteObj(obj, v, f);
  SurfaceOptions o;
  o.up_axis = "z";
  EXPECT_THROW(RunAt(a + "," + obj, o), InputError);
  o.crs = "EPSG:25832";
  EXPECT_EQ(RunAt(a + "," + obj, o).crs, "EPSG:25832");
}

// ---------------------------------------------------------------------------------------------
// Up axis

// A grid of n × n closed (or floorless) box buildings, 30 m apart, heights 8..29 m, Z-up;
// optionally a terrain plate under them. Then optionally turned Y-up: (x, y, z) -> (x, z, -y).
MeshSoup City(int n, bool floors, bool terrain, bool y_up) {
  MeshSoup m;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      std::vector<double> v;
      std::vector<uint32_t> f;
      testing::Box(12 + (i % 3), 10 + (j % 4), 8 + (7 * i + 3 * j) % 22, &v, &f);
      uint32_t base = static_cast<uint32_t>(m.num_vertices());
      for (size_t k = 0; k < v.size(); k += 3)
        m.vertices.insert(m.vertices.end(), {v[k] + 30 * i, v[k + 1] + 30 * j, v[k + 2]});
      for (size_t k = floors ? 0 : 6; k < f.size(); ++k) m.faces.push_back(f[k] + base);
    }
  if (terrain) {
    uint32_t base = static_cast<uint32_t>(m.num_vertices());
    double s = 30.0 * n;
    m.vertices.insert(m.vertices.end(), {-10, -10, 0, s, -10, 0, s, s, 0, -10, s, 0});
    m.faces.insert(m.faces.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  if (y_up)
    for (size_t k = 0; k < m.vertices.size(); k += 3) {
      double y = m.vertices[k + 1], z = m.vertices[k + 2];
      m.vertices[k + 1] = z, m.vertices[k + 2] = -y;
    }
  m.face_ground.assign(m.num_faces(), 0);
  return m;
}

TEST(UpAxis, FacadeHeavyCitiesWithAndWithoutTerrain) {
  for (bool floors : {false, true})
    for (bool terrain : {false, true})
      for (bool y_up : {false, true}) {
        SCOPED_TRACE(std::string(floors ? "closed" : "floorless") + (terrain ? " + terrain" : "") +
                     (y_up ? " Y-up" : " Z-up"));
        UpAxisGuess g = GuessUpAxis(City(8, floors, terrain, y_up));
        EXPECT_EQ(g.axis, y_up ? UpAxis::kY : UpAxis::kZ) << g.evidence;
      }
  // The old rule's failure: a 3.3 km city of closed boxes without terrain; façades facing ±y
  // outvoted the roofs. Now the extent decides.
  UpAxisGuess big = GuessUpAxis(City(110, true, false, false));
  EXPECT_EQ(big.axis, UpAxis::kZ) << big.evidence;
  EXPECT_EQ(big.extent_vote, UpAxis::kZ);
}

TEST(UpAxis, AmbiguousGeometryIsRefusedWithExitTwo) {
  // One closed flat-roofed tower, 20 × 20 × 60 m: roofs cancel floors, no extent is small.
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(20, 20, 60, &v, &f);
  MeshSoup tower;
  tower.vertices = v, tower.faces = f;
  UpAxisGuess g = GuessUpAxis(tower);
  EXPECT_EQ(g.axis, UpAxis::kUnknown) << g.evidence;
  std::string obj = (TempDir() / "tower.obj").string();
  testing::WriteObj(obj, v, f);
  try {
    RunAt(obj);
    ADD_FAILURE() << "ambiguous up axis accepted";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--up_axis"), std::string::npos) << e.what();
  }
  SurfaceOptions o;
  o.up_axis = "z";
  EXPECT_EQ(RunAt(obj, o).num_faces(), 12u);
}

TEST(UpAxis, SuspiciousFramesAreWarned) {
  MeshSoup city = City(8, false, true, false);
  EXPECT_EQ(WarnAboutFrame("city", city), 0);
  MeshSoup sideways = city;  // read with the wrong up axis: 125 m wide, 250 m "tall"
  for (size_t k = 0; k < sideways.vertices.size(); k += 3) {
    sideways.vertices[k] *= 0.5;
    std::swap(sideways.vertices[k + 1], sideways.vertices[k + 2]);
  }
  EXPECT_EQ(WarnAboutFrame("sideways", sideways), 1);
  MeshSoup cm = city;
  for (double& x : cm.vertices) x *= 100;  // centimetres: 2,900 m tall
  EXPECT_EQ(WarnAboutFrame("cm", cm), 1);
  MeshSoup mm = city;
  for (double& x : mm.vertices) x *= 1000;  // millimetres: 250 km across, 29 km tall
  EXPECT_EQ(WarnAboutFrame("mm", mm), 2);
}

}  // namespace
}  // namespace viewtour

namespace viewtour {
namespace {

int RunExe(const std::string& args) {
  int status = std::system((std::string(SURFACE_EXE) + " " + args + " > /dev/null 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(SurfaceExe, UpAxisRefusalIsExitTwoAndNothingIsWritten) {
  std::vector<double> v;
  std::vector<uint32_t> f;
  testing::Box(20, 20, 60, &v, &f);
  std::string obj = (TempDir() / "exe_tower.obj").string();
  testing::WriteObj(obj, v, f);
  std::string out = (TempDir() / "exe_tower.h5").string();
  fs::remove(out);
  EXPECT_EQ(RunExe("--mesh " + obj + " --output " + out), 2);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(RunExe("--mesh " + obj + " --output " + out + " --up_axis z"), 0);
  EXPECT_TRUE(fs::exists(out));
  // A glob that matches nothing and a folder of two kinds are bad input (exit 3).
  EXPECT_EQ(RunExe("--mesh '" + (TempDir() / "nothing*.obj").string() + "' --output " + out), 3);
  std::string gz = (TempDir() / "exe_city.gml.gz").string();
  WriteGz(gz, CityGml());
  EXPECT_EQ(RunExe("--mesh " + gz + " --output " + out), 0);
}

}  // namespace
}  // namespace viewtour
