// Tests of stage export: every file parsed back with a real parser (nlohmann-json, tinyxml2,
// libzip) and checked against ../shared/FORMATS.md; geo-reference through PROJ; counts agree
// with the solution in every format; report.html rendered in headless Chromium; bad input.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <proj.h>
#include <tinyxml2.h>
#include <zip.h>

#include "common/artifact.h"
#include "common/artifacts.h"
#include "common/error.h"
#include "stages/export/export.h"
#include "stages/export/flight.h"
#include "stages/export/georef.h"
#include "stages/export/writers.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace viewtour;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) out.push_back(line);
  return out;
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) { out.push_back(cur); cur.clear(); } else cur += c;
  }
  out.push_back(cur);
  return out;
}

// A synthetic instance: a 20 x 20 x 12 m block on a 200 x 200 m ground quad, a ring of
// `ring` viewpoints around it, a start at the ring's side, and a tour over the ring that skips
// one viewpoint through a closure edge.
struct Scene {
  fs::path dir;
  std::string surface, viewpoints, visibility, graph, solution;
  SurfaceData s;
  ViewpointsData v;
  VisibilityData vis;
  GraphData g;
  SolutionData sol;
  size_t expected_waypoints = 0;
  size_t expected_photos = 0;
};

void AddQuad(SurfaceData& s, std::array<double, 3> a, std::array<double, 3> b,
             std::array<double, 3> c, std::array<double, 3> d) {
  uint32_t base = static_cast<uint32_t>(s.num_vertices());
  for (auto& p : {a, b, c, d}) s.vertices.insert(s.vertices.end(), p.begin(), p.end());
  s.faces.insert(s.faces.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
}

// With `existing_surface` (a surface.h5 from the real surface stage), the ring is placed around
// that mesh's centre above its highest point instead of around the synthetic block.
Scene MakeScene(const fs::path& dir, const std::string& crs, std::array<double, 3> origin,
                int ring = 120, const std::string& tag = "",
                const std::string& existing_surface = "",
                std::array<double, 3> start = {-60, -60, 2},
                const std::vector<std::array<double, 3>>& extra_homes = {}) {
  Scene sc;
  sc.dir = dir;
  fs::create_directories(dir);
  sc.surface = (dir / ("surface" + tag + ".h5")).string();
  sc.viewpoints = (dir / ("viewpoints" + tag + ".h5")).string();
  sc.visibility = (dir / ("visibility" + tag + ".h5")).string();
  sc.graph = (dir / ("graph" + tag + ".h5")).string();
  sc.solution = (dir / ("solution" + tag + ".h5")).string();

  SurfaceData& s = sc.s;
  std::array<double, 3> shift = {0, 0, 0};
  ArtifactHeader h;
  h.producer = "export_test";
  if (!existing_surface.empty()) {
    sc.surface = existing_surface;
    s = ReadSurface(existing_surface);
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (size_t i = 0; i < s.vertices.size(); ++i) {
      lo[i % 3] = std::min(lo[i % 3], s.vertices[i]);
      hi[i % 3] = std::max(hi[i % 3], s.vertices[i]);
    }
    shift = {(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2]};
  } else {
  // Surface: ground + block (roof and four walls), samples on a 2 m grid of roof and walls.
  s.crs = crs;
  s.origin = origin;
  s.sample_spacing = 2.0;
  AddQuad(s, {-100, -100, 0}, {100, -100, 0}, {100, 100, 0}, {-100, 100, 0});
  AddQuad(s, {-10, -10, 12}, {10, -10, 12}, {10, 10, 12}, {-10, 10, 12});
  AddQuad(s, {-10, -10, 0}, {10, -10, 0}, {10, -10, 12}, {-10, -10, 12});
  AddQuad(s, {10, -10, 0}, {10, 10, 0}, {10, 10, 12}, {10, -10, 12});
  AddQuad(s, {10, 10, 0}, {-10, 10, 0}, {-10, 10, 12}, {10, 10, 12});
  AddQuad(s, {-10, 10, 0}, {-10, -10, 0}, {-10, -10, 12}, {-10, 10, 12});
  auto sample = [&](double x, double y, double z, float nx, float ny, float nz, uint32_t f) {
    s.points.insert(s.points.end(), {x, y, z});
    s.normals.insert(s.normals.end(), {nx, ny, nz});
    s.sample_face.push_back(f);
  };
  for (double x = -9; x <= 9; x += 2)
    for (double y = -9; y <= 9; y += 2) sample(x, y, 12, 0, 0, 1, 2);
  for (double t = -9; t <= 9; t += 2)
    for (double z = 1; z <= 11; z += 2) {
      sample(t, -10, z, 0, -1, 0, 4);
      sample(10, t, z, 1, 0, 0, 6);
      sample(-t, 10, z, 0, 1, 0, 8);
      sample(-10, -t, z, -1, 0, 0, 10);
    }
  WriteSurface(sc.surface, h, s);
  }

  // Viewpoints: start + ring; directions: 3 pitches x 8 yaws.
  ViewpointsData& v = sc.v;
  v.positions = {start[0], start[1], start[2]};
  for (int i = 0; i < ring; ++i) {
    double a = 2 * kPi * i / ring;
    v.positions.insert(v.positions.end(), {40 * std::cos(a), 40 * std::sin(a), 18 + (i % 5)});
  }
  // Extra homes after the ring (SPEC 2.7), each linked both ways to its two horizontally
  // nearest ring viewpoints.
  for (const auto& home : extra_homes) {
    v.homes.push_back(static_cast<uint32_t>(v.positions.size() / 3));
    v.positions.insert(v.positions.end(), home.begin(), home.end());
  }
  for (size_t i = 0; i < v.positions.size(); ++i) v.positions[i] += shift[i % 3];
  v.mandatory = {0};
  for (double p : {-10.0, -45.0, -80.0})
    for (int k = 0; k < 8; ++k) {
      double y = 45.0 * k;
      v.yaw_deg.push_back(static_cast<float>(y));
      v.pitch_deg.push_back(static_cast<float>(p));
      double pr = p * kPi / 180, yr = y * kPi / 180;
      v.directions.insert(v.directions.end(),
                          {static_cast<float>(std::cos(pr) * std::cos(yr)),
                           static_cast<float>(std::cos(pr) * std::sin(yr)),
                           static_cast<float>(std::sin(pr))});
    }
  h.inputs = json::array({InputEntry("surface", sc.surface)});
  WriteViewpoints(sc.viewpoints, h, v);
  const uint32_t n = static_cast<uint32_t>(v.num_viewpoints());
  const uint32_t A = static_cast<uint32_t>(v.num_directions());

  // Visibility: a 35° cone around each direction, within 90 m, no occlusion.
  VisibilityData& vis = sc.vis;
  vis.num_viewpoints = n;
  vis.num_directions = A;
  vis.num_samples = static_cast<uint32_t>(s.num_samples());
  vis.pose_ptr = {0};
  vis.view_count.assign(s.num_samples(), 0);
  for (uint32_t k = 0; k < n; ++k)
    for (uint32_t a = 0; a < A; ++a) {
      for (uint32_t l = 0; l < s.num_samples(); ++l) {
        double q[3], d2 = 0, dot = 0, ndot = 0;
        for (int c = 0; c < 3; ++c) {
          q[c] = s.points[3 * l + c] - v.positions[3 * k + c];
          d2 += q[c] * q[c];
          dot += q[c] * v.directions[3 * a + c];
          ndot += -q[c] * s.normals[3 * l + c];
        }
        double dist = std::sqrt(d2);
        if (dist < 90 && dot > std::cos(35 * kPi / 180) * dist && ndot > 0) {
          vis.sample.push_back(l);
          vis.hemi.push_back(1);
          vis.view_count[l]++;
        }
      }
      vis.pose_ptr.push_back(vis.sample.size());
    }
  vis.hemi_directions = {0, 0, 1};
  vis.hemi_gamma = {1};
  for (uint32_t c : vis.view_count) vis.constrained.push_back(c >= 3 ? 1 : 0);
  vis.min_views = 3;
  vis.min_distance = 5;
  vis.max_distance = 90;
  h.inputs = json::array({InputEntry("surface", sc.surface), InputEntry("viewpoints", sc.viewpoints)});
  WriteVisibility(sc.visibility, h, vis);

  // Graph: ring neighbours both ways, start <-> 1 and start <-> ring; closure edge 2 -> 4 via 3.
  std::map<uint32_t, std::map<uint32_t, std::vector<uint32_t>>> edges;
  auto link = [&](uint32_t a, uint32_t b) { edges[a][b]; edges[b][a]; };
  for (uint32_t i = 1; i <= static_cast<uint32_t>(ring); ++i) link(i, i % ring + 1);
  link(0, 1);
  link(0, static_cast<uint32_t>(ring));
  edges[2][4] = {3};
  for (size_t h = 1; h < v.homes.size(); ++h) {
    const uint32_t home = v.homes[h];
    std::vector<std::pair<double, uint32_t>> near;
    for (uint32_t k = 1; k <= static_cast<uint32_t>(ring); ++k) {
      double dx = v.positions[3 * k] - v.positions[3 * home];
      double dy = v.positions[3 * k + 1] - v.positions[3 * home + 1];
      near.push_back({dx * dx + dy * dy, k});
    }
    std::sort(near.begin(), near.end());
    link(home, near[0].second);
    link(home, near[1].second);
  }
  GraphData& g = sc.g;
  g.src_ptr = {0};
  g.via_ptr = {0};
  auto pos = [&](uint32_t k) {
    return std::array<double, 3>{v.positions[3 * k], v.positions[3 * k + 1], v.positions[3 * k + 2]};
  };
  auto energy = [&](std::array<double, 3> a, std::array<double, 3> b, double* len) {
    double d = std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                         (a[2] - b[2]) * (a[2] - b[2]));
    double dh = b[2] - a[2];
    *len = d;
    return 20 * d + 119 * std::max(dh, 0.0) + 166 * std::max(-dh, 0.0);
  };
  for (uint32_t k = 0; k < n; ++k) {
    for (const auto& [dst, via] : edges[k]) {
      std::vector<uint32_t> path = {k};
      path.insert(path.end(), via.begin(), via.end());
      path.push_back(dst);
      double e = 0, len = 0;
      for (size_t i = 0; i + 1 < path.size(); ++i) {
        double l = 0;
        e += energy(pos(path[i]), pos(path[i + 1]), &l);
        len += l;
      }
      g.dst.push_back(dst);
      g.energy.push_back(e);
      g.length.push_back(len);
      g.via.insert(g.via.end(), via.begin(), via.end());
      g.via_ptr.push_back(g.via.size());
    }
    g.src_ptr.push_back(g.dst.size());
  }
  g.kept.assign(n, 1);
  g.adjacency_radius = 5;
  g.path_closure_radius = 10;
  h.inputs = json::array({InputEntry("surface", sc.surface), InputEntry("viewpoints", sc.viewpoints)});
  WriteGraph(sc.graph, h, g);

  // Solution: 0, 1, 2, 4, 5, ..., ring (3 skipped through the closure edge), back to 0.
  SolutionData& sol = sc.sol;
  sol.tour = {0, 1, 2};
  for (uint32_t k = 4; k <= static_cast<uint32_t>(ring); ++k) sol.tour.push_back(k);
  for (uint32_t k : sol.tour) {
    if (k == 0) continue;
    int photos = 1 + static_cast<int>(k % 4);  // 1..4 photos per stop
    for (int p = 0; p < photos; ++p) {
      sol.photo_viewpoint.push_back(k);
      sol.photo_direction.push_back(static_cast<uint16_t>((k * 7 + p * 5) % A));
    }
  }
  for (int gen = 0; gen < 40; ++gen) {
    sol.history.insert(sol.history.end(), {double(gen), 1.0 + 1.0 / (gen + 1), 1.5 + 1.0 / (gen + 1), 0.1 * gen});
  }
  sol.photos = static_cast<long long>(sol.photo_viewpoint.size());
  sol.feasible = true;
  sol.solver = "ga";
  sol.preset = "default";
  sol.status = "ok";
  sol.fitness = 1.025;
  for (size_t i = 0; i < sol.tour.size(); ++i) {
    uint32_t a = sol.tour[i], b = sol.tour[(i + 1) % sol.tour.size()];
    for (uint64_t e = g.src_ptr[a]; e < g.src_ptr[a + 1]; ++e)
      if (g.dst[e] == b) sol.energy_j += g.energy[e];
  }
  h.inputs = json::array({InputEntry("viewpoints", sc.viewpoints),
                          InputEntry("visibility", sc.visibility), InputEntry("graph", sc.graph)});
  WriteSolution(sc.solution, h, sol);
  // Start, the stops, one transit (3), the return to the start.
  sc.expected_waypoints = sol.tour.size() + 1 + 1;
  sc.expected_photos = sol.photo_viewpoint.size();
  return sc;
}

ExportInputs Inputs(const Scene& sc, const fs::path& out, bool with_visibility = true) {
  ExportInputs in;
  in.surface = sc.surface;
  in.viewpoints = sc.viewpoints;
  in.graph = sc.graph;
  in.solution = sc.solution;
  if (with_visibility) in.visibility = sc.visibility;
  in.output = out.string();
  return in;
}

const std::array<double, 3> kDenHaagOrigin = {78200, 457600, 0};

class ExportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("viewtour_export_test_" + std::to_string(getpid()));
    fs::remove_all(root_);
    scene_ = new Scene(MakeScene(root_ / "denhaag", "EPSG:7415", kDenHaagOrigin));
    out_ = root_ / "denhaag_out";
    result_ = new ExportResult(RunExport(ExportOptions{}, Inputs(*scene_, out_)));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete result_;
    // VIEWTOUR_EXPORT_TEST_KEEP=1 keeps the exported folder (and the screenshot) to look at.
    if (!std::getenv("VIEWTOUR_EXPORT_TEST_KEEP")) fs::remove_all(root_);
  }
  static fs::path root_, out_;
  static Scene* scene_;
  static ExportResult* result_;
};
fs::path ExportTest::root_, ExportTest::out_;
Scene* ExportTest::scene_ = nullptr;
ExportResult* ExportTest::result_ = nullptr;

// The issue says "about 52.0-52.1 N, 4.2-4.4 E"; the real tile (RD x 78249-79036, y
// 457605-458276, Scheveningen) lies at 52.104-52.111 N, so the band is 52.0-52.15 N.
void ExpectInDenHaag(double lat, double lon, const std::string& where) {
  EXPECT_GT(lat, 52.0) << where;
  EXPECT_LT(lat, 52.15) << where;
  EXPECT_GT(lon, 4.2) << where;
  EXPECT_LT(lon, 4.4) << where;
}

}  // namespace

TEST_F(ExportTest, WritesEveryFile) {
  for (const char* f : {"plan.csv", "mission_01.plan", "mission_01.waypoints", "mission_01.kmz",
                        "litchi_01_1.csv", "litchi_01_2.csv", "flight.kml", "flight.geojson",
                        "scene.ply", "summary.json", "report.html"}) {
    EXPECT_TRUE(fs::is_regular_file(out_ / f)) << f;
  }
  EXPECT_FALSE(fs::exists(out_ / "litchi_01_3.csv"));
  EXPECT_FALSE(fs::exists(out_ / "mission_02.plan"));
  // No temporary siblings left behind.
  for (const auto& e : fs::directory_iterator(root_)) {
    EXPECT_EQ(e.path().filename().string().find(".denhaag_out.tmp"), std::string::npos);
  }
}

TEST_F(ExportTest, QgcPlanFollowsFormatRules) {
  json plan = json::parse(ReadText(out_ / "mission_01.plan"));
  for (const char* k : {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"}) {
    ASSERT_TRUE(plan.contains(k)) << k;
  }
  EXPECT_EQ(plan["fileType"], "Plan");
  EXPECT_EQ(plan["version"], 1);
  EXPECT_TRUE(plan["groundStation"].is_string());
  EXPECT_EQ(plan["geoFence"]["version"], 2);
  EXPECT_TRUE(plan["geoFence"]["circles"].is_array());
  EXPECT_TRUE(plan["geoFence"]["polygons"].is_array());
  EXPECT_EQ(plan["rallyPoints"]["version"], 2);
  EXPECT_TRUE(plan["rallyPoints"]["points"].is_array());
  const json& m = plan["mission"];
  EXPECT_EQ(m["version"], 2);
  EXPECT_EQ(m["firmwareType"], 12);
  EXPECT_EQ(m["vehicleType"], 2);
  ASSERT_EQ(m["plannedHomePosition"].size(), 3u);
  ExpectInDenHaag(m["plannedHomePosition"][0], m["plannedHomePosition"][1], "home");
  std::map<int, size_t> count;
  int last_seq = 0, jump = 0;
  bool saw_null = false;
  size_t positions = 0;
  std::vector<double> last_pos;
  for (const json& it : m["items"]) {
    for (const char* k : {"type", "frame", "command", "autoContinue", "doJumpId", "params"}) {
      ASSERT_TRUE(it.contains(k)) << k << " in " << it.dump();
    }
    EXPECT_EQ(it["type"], "SimpleItem");
    EXPECT_FALSE(it.contains("AltitudeMode"));
    EXPECT_FALSE(it.contains("Altitude"));
    EXPECT_FALSE(it.contains("AMSLAltAboveTerrain"));
    EXPECT_EQ(it["doJumpId"].get<int>(), ++jump);
    ASSERT_EQ(it["params"].size(), 7u) << it.dump();
    for (const json& p : it["params"]) {
      EXPECT_TRUE(p.is_number() || p.is_null()) << it.dump();
      saw_null |= p.is_null();
    }
    int c = it["command"];
    EXPECT_TRUE(c == 16 || c == 22 || c == 20 || c == 1000 || c == 2000) << c;  // PX4: no 115
    count[c]++;
    if (c == 16) {
      // A new heading in a hover is a NAV_WAYPOINT at the same spot: count positions.
      std::vector<double> pos = {it["params"][4], it["params"][5], it["params"][6]};
      if (pos != last_pos) ++positions;
      last_pos = pos;
      EXPECT_EQ(it["frame"], 3);
      ExpectInDenHaag(it["params"][4], it["params"][5], "NAV_WAYPOINT");
      EXPECT_GT(it["params"][6].get<double>(), 0.0);
    }
    if (c == 1000) {
      EXPECT_EQ(it["frame"], 2);
      EXPECT_TRUE(it["params"][2].is_null());
      EXPECT_TRUE(it["params"][3].is_null());
      EXPECT_LE(it["params"][0].get<double>(), 0.0);  // our pitches look down
    }
    if (c == 2000) {
      int seq = it["params"][3];
      EXPECT_EQ(seq, last_seq + 1);
      last_seq = seq;
      EXPECT_EQ(it["params"][2], 1);
    }
  }
  EXPECT_TRUE(saw_null);
  EXPECT_EQ(count[22], 1u);
  EXPECT_EQ(count[20], 1u);
  EXPECT_EQ(positions, scene_->expected_waypoints);
  EXPECT_GT(count[16], scene_->expected_waypoints);  // some hovers turn
  EXPECT_EQ(count[2000], scene_->expected_photos);
  EXPECT_EQ(count[1000], scene_->expected_photos);
  EXPECT_EQ(m["items"].front()["command"], 22);
  EXPECT_EQ(m["items"].back()["command"], 20);
}

TEST_F(ExportTest, QgcWplHasTwelveFieldsAndHome) {
  auto lines = Lines(ReadText(out_ / "mission_01.waypoints"));
  ASSERT_GT(lines.size(), 2u);
  EXPECT_EQ(lines[0], "QGC WPL 110");
  json plan = json::parse(ReadText(out_ / "mission_01.plan"));
  EXPECT_EQ(lines.size(), plan["mission"]["items"].size() + 2);  // header + home + items
  size_t wp = 0, photos = 0;
  std::string last_pos;
  for (size_t i = 1; i < lines.size(); ++i) {
    auto f = Split(lines[i], '\t');
    ASSERT_EQ(f.size(), 12u) << lines[i];
    EXPECT_EQ(std::stoul(f[0]), i - 1);
    if (i == 1) {
      EXPECT_EQ(f[1], "1");  // current
      EXPECT_EQ(f[2], "0");  // absolute frame
      EXPECT_EQ(f[3], "16");
    }
    int cmd = std::stoi(f[3]);
    if (cmd == 16 || cmd == 22) ExpectInDenHaag(std::stod(f[8]), std::stod(f[9]), lines[i]);
    if (cmd == 16 && i > 1) {
      std::string pos = f[8] + "," + f[9] + "," + f[10];
      if (pos != last_pos) ++wp;  // same spot, new heading: the same hover
      last_pos = pos;
    }
    if (cmd == 2000) ++photos;
    for (size_t k = 4; k < 11; ++k) EXPECT_TRUE(std::isfinite(std::stod(f[k]))) << lines[i];
  }
  EXPECT_EQ(wp, scene_->expected_waypoints);
  EXPECT_EQ(photos, scene_->expected_photos);
}

namespace {

std::string ZipEntry(zip_t* z, const char* name) {
  zip_stat_t st;
  if (zip_stat(z, name, 0, &st) != 0) return "";
  zip_file_t* f = zip_fopen(z, name, 0);
  std::string data(st.size, '\0');
  zip_fread(f, data.data(), st.size);
  zip_fclose(f);
  return data;
}

int CountDescendants(const tinyxml2::XMLElement* e, const std::string& name) {
  int n = 0;
  for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
    if (name == c->Name()) ++n;
    n += CountDescendants(c, name);
  }
  return n;
}

void CollectText(const tinyxml2::XMLElement* e, const std::string& name,
                 std::vector<std::string>* out) {
  for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
    if (name == c->Name() && c->GetText()) out->push_back(c->GetText());
    CollectText(c, name, out);
  }
}

}  // namespace

TEST_F(ExportTest, DjiKmzLayoutNamespacesAndCounts) {
  int err = 0;
  zip_t* z = zip_open((out_ / "mission_01.kmz").c_str(), ZIP_RDONLY, &err);
  ASSERT_NE(z, nullptr);
  std::string tmpl = ZipEntry(z, "wpmz/template.kml");
  std::string lines = ZipEntry(z, "wpmz/waylines.wpml");
  zip_close(z);
  ASSERT_FALSE(tmpl.empty());
  ASSERT_FALSE(lines.empty());
  for (const std::string* text : {&tmpl, &lines}) {
    tinyxml2::XMLDocument doc;
    ASSERT_EQ(doc.Parse(text->c_str()), tinyxml2::XML_SUCCESS);
    auto* kml = doc.RootElement();
    ASSERT_STREQ(kml->Name(), "kml");
    EXPECT_STREQ(kml->Attribute("xmlns"), "http://www.opengis.net/kml/2.2");
    EXPECT_STREQ(kml->Attribute("xmlns:wpml"), "http://www.dji.com/wpmz/1.0.2");
    auto* document = kml->FirstChildElement("Document");
    ASSERT_NE(document, nullptr);
    auto* config = document->FirstChildElement("wpml:missionConfig");
    ASSERT_NE(config, nullptr);
    for (const char* k : {"wpml:flyToWaylineMode", "wpml:finishAction", "wpml:exitOnRCLost",
                          "wpml:executeRCLostAction", "wpml:takeOffSecurityHeight",
                          "wpml:globalTransitionalSpeed", "wpml:globalRTHHeight",
                          "wpml:droneInfo", "wpml:payloadInfo"}) {
      EXPECT_NE(config->FirstChildElement(k), nullptr) << k;
    }
    EXPECT_STREQ(config->FirstChildElement("wpml:droneInfo")
                     ->FirstChildElement("wpml:droneEnumValue")->GetText(), "77");
    auto* folder = document->FirstChildElement("Folder");
    ASSERT_NE(folder, nullptr);
    size_t placemarks = 0;
    for (auto* p = folder->FirstChildElement("Placemark"); p; p = p->NextSiblingElement("Placemark")) {
      EXPECT_EQ(std::stoul(p->FirstChildElement("wpml:index")->GetText()), placemarks);
      auto c = Split(p->FirstChildElement("Point")->FirstChildElement("coordinates")->GetText(), ',');
      ASSERT_EQ(c.size(), 2u);
      ExpectInDenHaag(std::stod(c[1]), std::stod(c[0]), "kmz lon,lat");  // longitude first
      ++placemarks;
    }
    EXPECT_EQ(placemarks, scene_->expected_waypoints);
  }
  tinyxml2::XMLDocument doc;
  doc.Parse(lines.c_str());
  auto* folder = doc.RootElement()->FirstChildElement("Document")->FirstChildElement("Folder");
  for (const char* k : {"wpml:templateId", "wpml:waylineId", "wpml:autoFlightSpeed",
                        "wpml:executeHeightMode"}) {
    EXPECT_NE(folder->FirstChildElement(k), nullptr) << k;
  }
  EXPECT_STREQ(folder->FirstChildElement("wpml:executeHeightMode")->GetText(), "relativeToStartPoint");
  std::vector<std::string> funcs;
  CollectText(folder, "wpml:actionActuatorFunc", &funcs);
  std::map<std::string, size_t> n;
  for (const auto& f : funcs) n[f]++;
  EXPECT_EQ(n["takePhoto"], scene_->expected_photos);
  EXPECT_EQ(n["rotateYaw"], scene_->expected_photos);
  EXPECT_EQ(n["gimbalRotate"], scene_->expected_photos);
  std::vector<std::string> headings, triggers;
  CollectText(folder, "wpml:aircraftHeading", &headings);
  for (const auto& h : headings) {
    EXPECT_GE(std::stod(h), -180.0);
    EXPECT_LE(std::stod(h), 180.0);
  }
  CollectText(folder, "wpml:actionTriggerType", &triggers);
  for (const auto& t : triggers) EXPECT_EQ(t, "reachPoint");
  // gimbalRotate carries every enable/angle/time field.
  for (const char* k : {"wpml:gimbalPitchRotateEnable", "wpml:gimbalPitchRotateAngle",
                        "wpml:gimbalRollRotateEnable", "wpml:gimbalRollRotateAngle",
                        "wpml:gimbalYawRotateEnable", "wpml:gimbalYawRotateAngle",
                        "wpml:gimbalRotateTimeEnable", "wpml:gimbalRotateTime"}) {
    EXPECT_EQ(static_cast<size_t>(CountDescendants(folder, k)), scene_->expected_photos) << k;
  }
}

TEST_F(ExportTest, LitchiColumnsAndSplit) {
  const std::string header =
      "latitude,longitude,altitude(m),heading(deg),curvesize(m),rotationdir,gimbalmode,"
      "gimbalpitchangle,actiontype1,actionparam1,actiontype2,actionparam2,actiontype3,"
      "actionparam3,actiontype4,actionparam4,actiontype5,actionparam5,actiontype6,actionparam6,"
      "actiontype7,actionparam7,actiontype8,actionparam8,actiontype9,actionparam9,actiontype10,"
      "actionparam10,actiontype11,actionparam11,actiontype12,actionparam12,actiontype13,"
      "actionparam13,actiontype14,actionparam14,actiontype15,actionparam15,altitudemode,"
      "speed(m/s),poi_latitude,poi_longitude,poi_altitude(m),poi_altitudemode,"
      "photo_timeinterval,photo_distinterval";
  ASSERT_EQ(Split(header, ',').size(), 46u);
  size_t rows = 0, photos = 0;
  for (const char* name : {"litchi_01_1.csv", "litchi_01_2.csv"}) {
    auto lines = Lines(ReadText(out_ / name));
    ASSERT_FALSE(lines.empty());
    EXPECT_EQ(lines[0], header);
    EXPECT_GE(lines.size() - 1, 2u) << name;
    EXPECT_LE(lines.size() - 1, 99u) << name;
    for (size_t i = 1; i < lines.size(); ++i) {
      auto f = Split(lines[i], ',');
      ASSERT_EQ(f.size(), 46u) << lines[i];
      ExpectInDenHaag(std::stod(f[0]), std::stod(f[1]), name);
      double heading = std::stod(f[3]);
      EXPECT_GE(heading, 0.0);
      EXPECT_LT(heading, 360.0);
      EXPECT_EQ(f[6], "2");   // gimbalmode interpolate
      EXPECT_EQ(f[38], "0");  // altitudemode relative to takeoff
      EXPECT_EQ(f[44], "-1");
      EXPECT_EQ(f[45], "-1");
      for (int a = 0; a < 15; ++a) {
        int type = std::stoi(f[8 + 2 * a]);
        EXPECT_TRUE(type == -1 || type == 0 || type == 1 || type == 4 || type == 5) << type;
        if (type == 1) ++photos;
      }
      ++rows;
    }
  }
  EXPECT_EQ(rows, scene_->expected_waypoints);
  EXPECT_EQ(photos, scene_->expected_photos);
}

TEST(LitchiSplit, AtMost99AndNeverOne) {
  for (size_t n : {1u, 2u, 99u, 100u, 198u, 199u, 500u}) {
    auto sizes = LitchiSplit(n);
    size_t total = 0;
    for (size_t s : sizes) {
      EXPECT_LE(s, 99u);
      if (n >= 2) EXPECT_GE(s, 2u);
      total += s;
    }
    EXPECT_EQ(total, n);
    EXPECT_EQ(sizes.size(), (n + 98) / 99);
  }
}

TEST(LitchiRows, ManyPhotosAtOneStopContinueInANewRow) {
  ExportOptions opt;
  ExportContext ctx;
  ctx.options = &opt;
  FlightWaypoint w;
  for (uint32_t i = 0; i < 8; ++i) {  // 8 photos, each with a new heading and pitch: 24 actions
    PhotoAction p;
    p.sequence = i + 1;
    p.heading_deg = 40.0 * i;
    p.pitch_deg = i % 2 ? -30.0 : -60.0;
    w.photos.push_back(p);
  }
  w.heading_deg = 0;
  ctx.flight.waypoints = {w};
  auto rows = BuildLitchiRows(ctx);
  ASSERT_EQ(rows.size(), 2u);
  size_t shots = 0;
  for (const auto& r : rows) {
    EXPECT_LE(r.actions.size(), 15u);
    for (const auto& a : r.actions) shots += a.first == 1;
    EXPECT_EQ(r.lat, rows[0].lat);
  }
  EXPECT_EQ(shots, 8u);
}

TEST_F(ExportTest, KmlIsLongitudeFirstWithCounts) {
  tinyxml2::XMLDocument doc;
  ASSERT_EQ(doc.LoadFile((out_ / "flight.kml").c_str()), tinyxml2::XML_SUCCESS);
  auto* kml = doc.RootElement();
  EXPECT_STREQ(kml->Attribute("xmlns"), "http://www.opengis.net/kml/2.2");
  auto* top = kml->FirstChildElement("Document");
  size_t sortie_folders = 0;
  for (auto* e = top->FirstChildElement("Folder"); e; e = e->NextSiblingElement("Folder")) ++sortie_folders;
  EXPECT_EQ(sortie_folders, 1u);  // one folder per sortie
  auto* document = top->FirstChildElement("Folder");
  ASSERT_NE(document, nullptr);
  EXPECT_STREQ(document->FirstChildElement("name")->GetText(), "sortie 1");
  auto* line = document->FirstChildElement("Placemark")->FirstChildElement("LineString");
  ASSERT_NE(line, nullptr);
  EXPECT_STREQ(line->FirstChildElement("altitudeMode")->GetText(), "absolute");
  std::stringstream coords(line->FirstChildElement("coordinates")->GetText());
  std::string tuple;
  size_t tuples = 0;
  while (coords >> tuple) {
    auto c = Split(tuple, ',');
    ASSERT_EQ(c.size(), 3u);
    ExpectInDenHaag(std::stod(c[1]), std::stod(c[0]), "kml lon,lat,alt");
    ++tuples;
  }
  EXPECT_EQ(tuples, scene_->expected_waypoints);
  size_t folders[2] = {0, 0};
  int f = 0;
  for (auto* folder = document->FirstChildElement("Folder"); folder && f < 2;
       folder = folder->NextSiblingElement("Folder"), ++f) {
    for (auto* p = folder->FirstChildElement("Placemark"); p; p = p->NextSiblingElement("Placemark")) {
      ++folders[f];
      if (auto* cam = p->FirstChildElement("Camera")) {
        double tilt = std::stod(cam->FirstChildElement("tilt")->GetText());
        EXPECT_GE(tilt, 0.0);
        EXPECT_LE(tilt, 90.0);
      }
    }
  }
  EXPECT_EQ(folders[0], scene_->expected_waypoints);
  EXPECT_EQ(folders[1], scene_->expected_photos);
}

TEST_F(ExportTest, GeoJsonCounts) {
  json g = json::parse(ReadText(out_ / "flight.geojson"));
  EXPECT_EQ(g["type"], "FeatureCollection");
  size_t points = 0, photos = 0, lines = 0;
  for (const json& f : g["features"]) {
    EXPECT_EQ(f["type"], "Feature");
    if (f["geometry"]["type"] == "LineString") {
      ++lines;
      EXPECT_EQ(f["geometry"]["coordinates"].size(), scene_->expected_waypoints);
    } else {
      ASSERT_EQ(f["geometry"]["type"], "Point");
      ++points;
      const json& c = f["geometry"]["coordinates"];
      ExpectInDenHaag(c[1], c[0], "geojson lon,lat");
      photos += f["properties"]["photos"].size();
    }
  }
  EXPECT_EQ(lines, 1u);
  EXPECT_EQ(points, scene_->expected_waypoints);
  EXPECT_EQ(photos, scene_->expected_photos);
}

TEST_F(ExportTest, PlanCsvAndSummaryAgreeWithSolution) {
  auto lines = Lines(ReadText(out_ / "plan.csv"));
  auto head = Split(lines[0], ',');
  ASSERT_EQ(head.size(), 14u);
  EXPECT_EQ(head.back(), "sortie");
  std::set<std::string> waypoints;
  size_t photos = 0;
  for (size_t i = 1; i < lines.size(); ++i) {
    auto f = Split(lines[i], ',');
    ASSERT_EQ(f.size(), 14u);
    EXPECT_EQ(f[13], "1");
    waypoints.insert(f[0]);
    photos += f[11] == "1";
    ExpectInDenHaag(std::stod(f[6]), std::stod(f[7]), "plan.csv");
  }
  EXPECT_EQ(waypoints.size(), scene_->expected_waypoints);
  EXPECT_EQ(photos, scene_->expected_photos);

  json s = json::parse(ReadText(out_ / "summary.json"));
  EXPECT_EQ(s["counts"]["waypoints"], scene_->expected_waypoints);
  EXPECT_EQ(s["counts"]["photos"], scene_->expected_photos);
  EXPECT_EQ(s["counts"]["transit_waypoints"], 1);
  EXPECT_EQ(s["counts"]["legs"], scene_->sol.tour.size());
  EXPECT_NEAR(s["flight"]["energy_j"].get<double>(), scene_->sol.energy_j, 1e-2);
  EXPECT_NEAR(s["flight"]["energy_wh"].get<double>(), scene_->sol.energy_j / 3600, 1e-3);
  // The expanded path has the graph's lengths (closure edge = its path).
  EXPECT_NEAR(s["flight"]["length_m"].get<double>(), s["flight"]["graph_length_m"].get<double>(), 1e-2);
  double t = s["flight"]["length_m"].get<double>() / 10.0 + 2.0 * scene_->expected_photos;
  EXPECT_NEAR(s["flight"]["flight_time_s"].get<double>(), t, 0.1);
  double usable = 77 * 0.75;
  const double hover_wh = 77.0 * 60 / 38 * 2.0 * scene_->expected_photos / 3600;  // mavic3e
  EXPECT_NEAR(s["flight"]["hover_energy_wh"].get<double>(), hover_wh, 1e-3);
  EXPECT_EQ(s["flight"]["batteries"].get<long long>(),
            std::max(1LL, static_cast<long long>(
                              std::ceil((scene_->sol.energy_j / 3600 + hover_wh) / usable))));
  // One sortie from the start, with every stop and photo.
  ASSERT_EQ(s["sorties"].size(), 1u);
  const json& k = s["sorties"][0];
  EXPECT_EQ(k["sortie"], 1);
  EXPECT_EQ(k["home"], 0);
  EXPECT_EQ(k["stops"], scene_->sol.tour.size() - 1);
  EXPECT_EQ(k["photos"], scene_->expected_photos);
  EXPECT_NEAR(k["energy_wh"].get<double>(), scene_->sol.energy_j / 3600 + hover_wh, 1e-3);
  EXPECT_NEAR(k["battery_share"].get<double>(), k["energy_wh"].get<double>() / 77, 1e-5);
  EXPECT_NEAR(k["budget_share"].get<double>(), k["energy_wh"].get<double>() / usable, 1e-5);
  EXPECT_EQ(k["files"]["qgc_plan"], json::array({"mission_01.plan"}));
  EXPECT_EQ(k["files"]["litchi"], json::array({"litchi_01_1.csv", "litchi_01_2.csv"}));
  EXPECT_EQ(s["sortie_totals"]["sorties"], 1);
  EXPECT_EQ(s["coverage"]["visibility_given"], true);
  ExpectInDenHaag(s["georef"]["takeoff_lat_deg"], s["georef"]["takeoff_lon_deg"], "summary");
  // The takeoff point is the ground under the start (z = 0 in the synthetic scene).
  EXPECT_NEAR(s["georef"]["takeoff_local"][2].get<double>(), 0.0, 1e-3);
}

TEST_F(ExportTest, ScenePlyCounts) {
  std::ifstream in(out_ / "scene.ply");
  std::string line;
  std::map<std::string, size_t> elements;
  std::getline(in, line);
  ASSERT_EQ(line, "ply");
  while (std::getline(in, line) && line != "end_header") {
    std::stringstream ss(line);
    std::string word, name;
    size_t count;
    ss >> word;
    if (word == "element") { ss >> name >> count; elements[name] = count; }
  }
  const size_t q = scene_->expected_photos, wp = scene_->expected_waypoints;
  EXPECT_EQ(elements["vertex"], scene_->s.num_vertices() + wp + 5 * q);
  EXPECT_EQ(elements["face"], scene_->s.num_faces() + 4 * q);
  EXPECT_EQ(elements["edge"], wp - 1 + 8 * q);
  size_t body = 0;
  while (std::getline(in, line)) ++body;
  EXPECT_EQ(body, elements["vertex"] + elements["face"] + elements["edge"]);
}

// report.html's 3D view shows the tile's 40,946 triangles simplified to at most 35,000 (report.cpp
// kMaxDisplayFaces), with one photo count per shown triangle and in-range indices.
void ExpectDisplayMeshSimplified(const std::string& html, size_t faces);

// The real Den Haag tile through the real surface stage, when it is built in this tree.
TEST(ExportRealTile, DenHaagPlanLandsInDenHaag) {
  // The surface stage built beside this test, or the one named by VIEWTOUR_SURFACE_EXE.
  fs::path surface_exe = fs::path(VIEWTOUR_BIN_DIR) / "viewtour-surface";
  if (const char* env = std::getenv("VIEWTOUR_SURFACE_EXE")) surface_exe = env;
  const fs::path tile = fs::path(VIEWTOUR_DATASETS_DIR) / "denhaag_tile01_lod2_terrain" /
                        "DenHaag_01.city.json";
  ASSERT_TRUE(fs::exists(tile)) << "missing dataset " << tile << " (datasets/ is part of the repository)";
  if (!fs::exists(surface_exe)) GTEST_SKIP() << "viewtour-surface is not built in " << surface_exe.parent_path();
  fs::path root = fs::temp_directory_path() / ("viewtour_export_real_" + std::to_string(getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string surface = (root / "surface.h5").string();
  ASSERT_EQ(std::system((surface_exe.string() + " --log_level error --threads 1 --mesh " +
                         tile.string() + " --sample_spacing 20 --output " + surface).c_str()), 0);
  Scene sc = MakeScene(root, "", {0, 0, 0}, 16, "", surface);
  ASSERT_EQ(sc.s.crs, "EPSG:7415");
  auto r = RunExport(ExportOptions{}, Inputs(sc, root / "out"));
  json plan = json::parse(ReadText(root / "out" / "mission_01.plan"));
  for (const json& it : plan["mission"]["items"]) {
    if (it["command"] == 16) ExpectInDenHaag(it["params"][4], it["params"][5], "real tile");
  }
  // The start's position agrees with PROJ applied to its source (RD) coordinates directly.
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* op = proj_create_crs_to_crs(ctx, "EPSG:28992", "EPSG:4326", nullptr);
  PJ* norm = proj_normalize_for_visualization(ctx, op);
  const auto& t = r.summary["georef"]["takeoff_local"];
  PJ_COORD c = proj_trans(norm, PJ_FWD,
                          proj_coord(t[0].get<double>() + sc.s.origin[0],
                                     t[1].get<double>() + sc.s.origin[1], 0, 0));
  EXPECT_NEAR(r.summary["georef"]["takeoff_lat_deg"].get<double>(), c.xy.y, 1e-7);
  EXPECT_NEAR(r.summary["georef"]["takeoff_lon_deg"].get<double>(), c.xy.x, 1e-7);
  proj_destroy(norm);
  proj_destroy(op);
  proj_context_destroy(ctx);
  EXPECT_EQ(r.summary["counts"]["waypoints"], sc.expected_waypoints);
  ExpectDisplayMeshSimplified(ReadText(root / "out" / "report.html"), sc.s.num_faces());
  fs::remove_all(root);
}

// ---------------------------------------------------------------------------------------------
// Geo-reference

TEST(GeoReference, ProjectedRoundTripWithinOneCentimetre) {
  auto geo = GeoReference::FromCrs("EPSG:7415", kDenHaagOrigin, "surface.h5");
  for (double x : {0.0, 350.0, 787.0})
    for (double y : {0.0, 300.0, 672.0})
      for (double z : {0.0, 40.0}) {
        Geodetic g = geo.ToWgs84({x, y, z});
        ExpectInDenHaag(g.lat_deg, g.lon_deg, "tile");
        auto back = geo.FromWgs84(g);
        EXPECT_NEAR(back[0], x, 0.01);
        EXPECT_NEAR(back[1], y, 0.01);
        EXPECT_NEAR(back[2], z, 0.01);
      }
  // The CityJSON URL form of the same CRS gives the same position.
  auto url = GeoReference::FromCrs("https://www.opengis.net/def/crs/EPSG/0/7415", kDenHaagOrigin, "s");
  Geodetic a = geo.ToWgs84({10, 20, 0}), b = url.ToWgs84({10, 20, 0});
  EXPECT_DOUBLE_EQ(a.lat_deg, b.lat_deg);
  EXPECT_DOUBLE_EQ(a.lon_deg, b.lon_deg);
}

TEST(GeoReference, LocalEnuRoundTripAndScale) {
  GeoOrigin o{47.3769, 8.5417, 408.0};
  std::array<double, 3> origin = {100, -50, 2};  // source = local + origin
  auto geo = GeoReference::FromGeoOrigin(o, origin);
  // The mesh file's (0,0,0) (local = -origin) is the geo origin itself.
  Geodetic g0 = geo.ToWgs84({-100, 50, -2});
  EXPECT_NEAR(g0.lat_deg, o.lat_deg, 1e-9);
  EXPECT_NEAR(g0.lon_deg, o.lon_deg, 1e-9);
  EXPECT_NEAR(g0.alt_m, o.alt_m, 1e-4);
  // 1 km north and east, checked against the WGS84 radii of curvature (independent maths).
  const double a = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f);
  double phi = o.lat_deg * kPi / 180, w = std::sqrt(1 - e2 * std::sin(phi) * std::sin(phi));
  double m = a * (1 - e2) / (w * w * w), n = a / w;
  Geodetic gn = geo.ToWgs84({-100, 1050, -2});
  EXPECT_NEAR((gn.lat_deg - o.lat_deg) * kPi / 180 * m, 1000.0, 0.1);
  EXPECT_NEAR(gn.lon_deg, o.lon_deg, 1e-9);
  Geodetic ge = geo.ToWgs84({900, 50, -2});
  EXPECT_NEAR((ge.lon_deg - o.lon_deg) * kPi / 180 * n * std::cos(phi), 1000.0, 0.2);
  for (double x : {-500.0, 0.0, 800.0})
    for (double y : {-300.0, 0.0, 900.0}) {
      auto back = geo.FromWgs84(geo.ToWgs84({x, y, 30}));
      EXPECT_NEAR(back[0], x, 0.01);
      EXPECT_NEAR(back[1], y, 0.01);
      EXPECT_NEAR(back[2], 30, 0.01);
    }
}

TEST(GeoReference, HeadingsFollowNorthClockwise) {
  auto enu = GeoReference::FromGeoOrigin({52.08, 4.3, 0}, {0, 0, 0});
  EXPECT_NEAR(enu.TrueHeadingDeg({0, 0, 0}, 90), 0.0, 1e-3);    // +Y is north
  EXPECT_NEAR(enu.TrueHeadingDeg({0, 0, 0}, 0), 90.0, 1e-3);    // +X is east
  EXPECT_NEAR(enu.TrueHeadingDeg({0, 0, 0}, 180), 270.0, 1e-3); // -X is west
  EXPECT_NEAR(enu.TrueHeadingDeg({0, 0, 0}, -90), 180.0, 1e-3); // -Y is south
}

TEST(GeoReference, GridConvergenceMatchesProjFactors) {
  // RD New at Den Haag, west of the projection centre (5.387639 E): grid north points east of
  // true north... i.e. its true azimuth is negative there.
  auto geo = GeoReference::FromCrs("EPSG:28992", kDenHaagOrigin, "surface.h5");
  Geodetic g = geo.ToWgs84({400, 300, 0});
  double conv = geo.GridConvergenceDeg({400, 300, 0});
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* rd = proj_create(ctx, "EPSG:28992");
  ASSERT_NE(rd, nullptr);
  PJ_COORD lp = proj_coord(g.lon_deg * kPi / 180, g.lat_deg * kPi / 180, 0, 0);
  PJ_FACTORS fac = proj_factors(rd, lp);
  double proj_conv = fac.meridian_convergence * 180 / kPi;
  proj_destroy(rd);
  proj_context_destroy(ctx);
  EXPECT_GT(std::fabs(proj_conv), 0.5);  // about 0.85° at 4.3 E
  EXPECT_NEAR(std::fabs(conv), std::fabs(proj_conv), 0.02);
  EXPECT_LT(conv, 0.0);
  // A heading along grid north is corrected by exactly the convergence.
  EXPECT_NEAR(Wrap180(geo.TrueHeadingDeg({400, 300, 0}, 90.0)), conv, 1e-9);
  EXPECT_NEAR(Wrap180(geo.TrueHeadingDeg({400, 300, 0}, 0.0) - 90.0), conv, 0.02);
}

TEST(GeoReference, ParseGeoOriginForms) {
  auto a = ParseGeoOrigin("52.1,4.3,12");
  EXPECT_DOUBLE_EQ(a.lat_deg, 52.1);
  EXPECT_DOUBLE_EQ(a.lon_deg, 4.3);
  EXPECT_DOUBLE_EQ(a.alt_m, 12);
  auto b = ParseGeoOrigin(R"({"lat": 47.5, "lon": 8.5, "alt": 400})");
  EXPECT_DOUBLE_EQ(b.alt_m, 400);
  auto c = ParseGeoOrigin("[1, 2]");
  EXPECT_DOUBLE_EQ(c.alt_m, 0);
  EXPECT_THROW(ParseGeoOrigin("91,0,0"), UsageError);
  EXPECT_THROW(ParseGeoOrigin("a,b,c"), UsageError);
  EXPECT_THROW(ParseGeoOrigin("1"), UsageError);
}

// ---------------------------------------------------------------------------------------------
// Local meshes, bad input, atomic output

TEST(ExportLocal, GeoOriginPlacesTheFlight) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_local_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "", {1000, 2000, 5}, 12);
  ExportOptions opt;
  opt.geo_origin = GeoOrigin{47.3769, 8.5417, 408.0};
  auto r = RunExport(opt, Inputs(sc, root / "out", false));
  json plan = json::parse(ReadText(root / "out" / "mission_01.plan"));
  double lat = plan["mission"]["plannedHomePosition"][0], lon = plan["mission"]["plannedHomePosition"][1];
  // The start is at local (-60,-60), i.e. file coordinates (940, 1940) from the geo origin.
  EXPECT_NEAR((lat - 47.3769) * 111195, 1940, 15);
  EXPECT_NEAR((lon - 8.5417) * 111195 * std::cos(47.3769 * kPi / 180), 940, 15);
  EXPECT_EQ(r.summary["coverage"]["visibility_given"], false);
  std::string html = ReadText(root / "out" / "report.html");
  EXPECT_NE(html.find("No visibility.h5 was given"), std::string::npos);
  fs::remove_all(root);
}

TEST(ExportBadInput, LocalMeshWithoutGeoOriginNeedsNonGeographicFormats) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_nogeo_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "", {0, 0, 0}, 12);
  try {
    RunExport(ExportOptions{}, Inputs(sc, root / "out"));
    FAIL() << "expected an error";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("geo_origin"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root / "out"));
  ExportOptions opt;
  opt.formats = ParseFormats("csv,ply,report");
  auto r = RunExport(opt, Inputs(sc, root / "out"));
  EXPECT_TRUE(fs::exists(root / "out" / "plan.csv"));
  EXPECT_TRUE(fs::exists(root / "out" / "report.html"));
  EXPECT_FALSE(fs::exists(root / "out" / "mission_01.plan"));
  fs::remove_all(root);
}

TEST(ExportBadInput, UnknownCrsIsAnInputError) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_crs_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:999999", {0, 0, 0}, 12);
  try {
    RunExport(ExportOptions{}, Inputs(sc, root / "out"));
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("EPSG:999999"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root / "out"));
  fs::remove_all(root);
}

TEST(ExportBadInput, SolutionFromAnotherInstanceLeavesTheOldFolder) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_other_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene a = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12, "_a");
  Scene b = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 14, "_b");
  fs::create_directories(root / "out");
  { std::ofstream(root / "out" / "old.txt") << "previous export"; }
  ExportInputs in = Inputs(a, root / "out");
  in.solution = b.solution;
  try {
    RunExport(ExportOptions{}, in);
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("different"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(root / "out" / "old.txt"));
  EXPECT_FALSE(fs::exists(root / "out" / "mission_01.plan"));
  // A good run replaces the folder as a whole.
  RunExport(ExportOptions{}, Inputs(a, root / "out"));
  EXPECT_FALSE(fs::exists(root / "out" / "old.txt"));
  EXPECT_TRUE(fs::exists(root / "out" / "mission_01.plan"));
  for (const auto& e : fs::directory_iterator(root)) {
    EXPECT_EQ(e.path().filename().string().find(".out."), std::string::npos) << e.path();
  }
  fs::remove_all(root);
}

TEST(ExportBadInput, TourEdgeMissingFromGraph) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_edge_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  SolutionData sol = sc.sol;
  std::swap(sol.tour[3], sol.tour[6]);  // 4 -> 7 is not an edge
  EXPECT_THROW(BuildFlight(sc.v, sc.g, sol, "solution.h5"), InputError);
  fs::remove_all(root);
}

// ---------------------------------------------------------------------------------------------
// The executable, and the report in a real browser

namespace {
int RunShell(const std::string& cmd) {
  int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
}  // namespace

TEST(ExportExecutable, RunsAndMapsBadInputToExit3) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_exe_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene a = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12, "_a");
  Scene b = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 14, "_b");
  std::string base = std::string(VIEWTOUR_EXPORT_EXE) + " --log_level error --surface " +
                     a.surface + " --viewpoints " + a.viewpoints + " --graph " + a.graph +
                     " --visibility " + a.visibility;
  EXPECT_EQ(RunShell(base + " --solution " + a.solution + " --output " + (root / "ok").string() +
                " --cruise_speed_m_s 10 --firmware ardupilot"), 0);
  json plan = json::parse(ReadText(root / "ok" / "mission_01.plan"));
  EXPECT_EQ(plan["mission"]["firmwareType"], 3);
  // ArduPilot: one NAV_WAYPOINT per waypoint, turns inside a hover by CONDITION_YAW.
  std::map<int, size_t> count;
  for (const json& it : plan["mission"]["items"]) count[it["command"].get<int>()]++;
  EXPECT_EQ(count[16], a.expected_waypoints);
  EXPECT_GT(count[115], 0u);
  EXPECT_EQ(count[2000], a.expected_photos);
  EXPECT_EQ(RunShell(base + " --solution " + b.solution + " --output " + (root / "bad").string() +
                " 2>/dev/null"), 3);
  EXPECT_FALSE(fs::exists(root / "bad"));
  EXPECT_EQ(RunShell(base + " --solution " + a.solution + " --output " + (root / "bad").string() +
                " --formats nonsense 2>/dev/null"), 2);
  // A profile sets the drone figures, and for the M350 class the DJI aircraft and payload.
  EXPECT_EQ(RunShell(base + " --solution " + a.solution + " --output " + (root / "m350").string() +
                " --profile m350 --formats dji_kmz"), 0);
  {
    int err = 0;
    zip_t* z = zip_open((root / "m350" / "mission_01.kmz").c_str(), ZIP_RDONLY, &err);
    ASSERT_NE(z, nullptr);
    std::string wl = ZipEntry(z, "wpmz/waylines.wpml");
    zip_close(z);
    EXPECT_NE(wl.find("<wpml:droneEnumValue>89</wpml:droneEnumValue>"), std::string::npos);
    EXPECT_NE(wl.find("<wpml:payloadEnumValue>50</wpml:payloadEnumValue>"), std::string::npos);
    json m350 = json::parse(ReadText(root / "m350" / "summary.json"));
    EXPECT_EQ(m350["flight"]["profile"], "m350");
    EXPECT_DOUBLE_EQ(m350["flight"]["battery_wh"].get<double>(), 2 * 263.2);
    EXPECT_DOUBLE_EQ(m350["flight"]["cruise_speed_m_s"].get<double>(), 12.0);
  }
  EXPECT_EQ(RunShell(base + " --solution " + a.solution + " --output " + (root / "bad").string() +
                " --max_mission_items 2 2>/dev/null"), 2);
  EXPECT_EQ(RunShell(base + " --solution " + a.solution + " --output " + (root / "bad").string() +
                " --profile nonsense 2>/dev/null"), 2);
  EXPECT_FALSE(fs::exists(root / "bad"));
  fs::remove_all(root);
}

TEST_F(ExportTest, ReportRendersInHeadlessChromium) {
  std::string html = ReadText(out_ / "report.html");
  // Self-contained: scripts inline (three.js bundled), no external resources.
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  size_t svgs = 0;
  for (size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  EXPECT_EQ(svgs, 5u);  // sorties chart + 4 plots (the 3D view: report_browser, ctest)
  if (!fs::exists("/usr/bin/chromium")) GTEST_SKIP() << "chromium is not installed";
  fs::path profile = root_ / "chromium_profile";
  fs::path shot = root_ / "report.png";
  fs::path dom = root_ / "report_dom.html";
  std::string flags = "timeout 90 /usr/bin/chromium --headless --no-sandbox --disable-gpu "
                      "--disable-quic --no-first-run --disable-background-networking "
                      "--disable-component-update --disable-sync --disable-dev-shm-usage "
                      "--user-data-dir=" + profile.string() + " ";
  std::string url = "file://" + (out_ / "report.html").string();
  RunShell(flags + "--screenshot=" + shot.string() + " --window-size=1200,3000 " + url +
      " >/dev/null 2>&1");
  ASSERT_TRUE(fs::exists(shot));
  EXPECT_GT(fs::file_size(shot), 20000u);
  RunShell(flags + "--dump-dom " + url + " >" + dom.string() + " 2>/dev/null");
  std::string rendered = ReadText(dom);
  size_t rendered_svgs = 0;
  for (size_t p = rendered.find("<svg"); p != std::string::npos; p = rendered.find("<svg", p + 1)) {
    ++rendered_svgs;
  }
  EXPECT_EQ(rendered_svgs, 5u);
  EXPECT_NE(rendered.find("GA convergence"), std::string::npos);
  EXPECT_NE(rendered.find("Coverage map"), std::string::npos);
  EXPECT_NE(rendered.find("Energy per leg"), std::string::npos);
  EXPECT_NE(rendered.find("Views per sample"), std::string::npos);
}

TEST(ExportDeterminism, SameInputsGiveByteIdenticalFolders) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_det_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  const char* old = std::getenv("SOURCE_DATE_EPOCH");
  std::string saved = old ? old : "";
  setenv("SOURCE_DATE_EPOCH", "1700000000", 1);
  RunExport(ExportOptions{}, Inputs(sc, root / "a"));
  RunExport(ExportOptions{}, Inputs(sc, root / "b"));
  if (old) setenv("SOURCE_DATE_EPOCH", saved.c_str(), 1); else unsetenv("SOURCE_DATE_EPOCH");
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(root / "a")) {
    fs::path other = root / "b" / e.path().filename();
    ASSERT_TRUE(fs::exists(other)) << other;
    EXPECT_EQ(ReadText(e.path()), ReadText(other)) << e.path().filename();
    ++files;
  }
  EXPECT_EQ(files, 10u);  // plan.csv, 2 QGC, kmz, 1 litchi, kml, geojson, ply, summary, report
  fs::remove_all(root);
}

TEST(ExportEdgeCases, TourOfTheStartAlone) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_one_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  SolutionData sol = sc.sol;
  sol.tour = {0};
  sol.photo_viewpoint = {0, 0};
  sol.photo_direction = {3, 17};
  sol.history.clear();
  sol.solver = "greedy";
  ArtifactHeader h;
  h.producer = "export_test";
  h.inputs = json::array({InputEntry("viewpoints", sc.viewpoints),
                          InputEntry("visibility", sc.visibility), InputEntry("graph", sc.graph)});
  WriteSolution(sc.solution, h, sol);
  auto r = RunExport(ExportOptions{}, Inputs(sc, root / "out"));
  EXPECT_EQ(r.summary["counts"]["waypoints"], 1);
  EXPECT_EQ(r.summary["counts"]["photos"], 2);
  EXPECT_EQ(r.summary["counts"]["legs"], 0);
  EXPECT_EQ(r.summary["flight"]["energy_j"].get<double>(), 0.0);
  json plan = json::parse(ReadText(root / "out" / "mission_01.plan"));
  size_t shots = 0;
  for (const json& it : plan["mission"]["items"]) shots += it["command"] == 2000;
  EXPECT_EQ(shots, 2u);
  std::string html = ReadText(root / "out" / "report.html");
  EXPECT_NE(html.find("recorded no generations"), std::string::npos);
  EXPECT_NE(html.find("no legs"), std::string::npos);
  fs::remove_all(root);
}

TEST(ExportEdgeCases, StartOutsideTheMeshTakesOffAtItsLowestPoint) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_off_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12, "", "", {-150, -150, 7});
  ExportOptions opt;
  opt.formats = ParseFormats("csv");
  auto r = RunExport(opt, Inputs(sc, root / "out"));
  EXPECT_NEAR(r.summary["georef"]["takeoff_local"][2].get<double>(), 0.0, 1e-9);
  auto lines = Lines(ReadText(root / "out" / "plan.csv"));
  EXPECT_EQ(Split(lines[1], ',')[8], "7.000");  // the start's height above takeoff
  fs::remove_all(root);
}

TEST(GeoReference, RefusesUnknownAndGeographicCrs) {
  try {
    GeoReference::FromCrs("EPSG:4326", {0, 0, 0}, "surface.h5");
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a projected CRS"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GeoReference::FromCrs("not a crs", {0, 0, 0}, "surface.h5"), InputError);
  // Projected CRSs of the shared datasets are accepted: UTM 32N, Swiss LV95, RD New.
  for (const char* crs : {"EPSG:32632", "EPSG:2056", "EPSG:28992"}) {
    EXPECT_NO_THROW(GeoReference::FromCrs(crs, {500000, 1200000, 0}, "surface.h5")) << crs;
  }
}

TEST(ExportReport, ManySamplesAreBinnedOnTheMap) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_bin_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  ExportOptions opt;
  opt.formats = ParseFormats("report");
  opt.max_map_points = 10;  // fewer than the 340 samples
  RunExport(opt, Inputs(sc, root / "out"));
  std::string html = ReadText(root / "out" / "report.html");
  size_t map = html.find("Coverage map (top-down");
  ASSERT_NE(map, std::string::npos);
  std::string svg = html.substr(map, html.find("</svg>", map) - map);
  // No sample dots before the path: the only circles are the waypoint marks drawn after it.
  EXPECT_GT(svg.find("<circle"), svg.find("<polyline"));
  EXPECT_NE(svg.find("<rect x="), std::string::npos);
  size_t svgs = 0;
  for (size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  EXPECT_EQ(svgs, 5u);  // the sorties chart and the four plots
  fs::remove_all(root);
}

// ---------------------------------------------------------------------------------------------
// Sorties

namespace {

// Rewrites the scene's solution.h5 with `sol` (same inputs).
void RewriteSolution(const Scene& sc, const SolutionData& sol) {
  ArtifactHeader h;
  h.producer = "export_test";
  h.inputs = json::array({InputEntry("viewpoints", sc.viewpoints),
                          InputEntry("visibility", sc.visibility), InputEntry("graph", sc.graph)});
  WriteSolution(sc.solution, h, sol);
}

class EpochGuard {
 public:
  EpochGuard() {
    const char* old = std::getenv("SOURCE_DATE_EPOCH");
    had_ = old != nullptr;
    if (old) saved_ = old;
    setenv("SOURCE_DATE_EPOCH", "1700000000", 1);
  }
  ~EpochGuard() {
    if (had_) setenv("SOURCE_DATE_EPOCH", saved_.c_str(), 1); else unsetenv("SOURCE_DATE_EPOCH");
  }

 private:
  bool had_ = false;
  std::string saved_;
};

}  // namespace

// The mission files of a single tour are those viewtour-export 0.1.0 wrote (testdata/one_sortie:
// mission.plan, mission.waypoints, litchi_01.csv and the KMZ's two entries, written by 0.1.0 at
// its default speed of 8 m/s), both for a solution without /sorties and for one with a single
// sortie from the start and no budget.
TEST(ExportSorties, OneSortieMissionsAreUnchanged) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_golden_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  EpochGuard epoch;
  ExportOptions opt;
  opt.drone.cruise_speed_m_s = 8.0;
  const fs::path golden = fs::path(VIEWTOUR_EXPORT_TESTDATA) / "one_sortie";
  auto check = [&](const fs::path& out) {
    EXPECT_EQ(ReadText(out / "mission_01.plan"), ReadText(golden / "mission.plan"));
    EXPECT_EQ(ReadText(out / "mission_01.waypoints"), ReadText(golden / "mission.waypoints"));
    EXPECT_EQ(ReadText(out / "litchi_01_1.csv"), ReadText(golden / "litchi_01.csv"));
    EXPECT_FALSE(fs::exists(out / "litchi_01_2.csv"));
    int err = 0;
    zip_t* z = zip_open((out / "mission_01.kmz").c_str(), ZIP_RDONLY, &err);
    ASSERT_NE(z, nullptr);
    EXPECT_EQ(ZipEntry(z, "wpmz/template.kml"), ReadText(golden / "template.kml"));
    EXPECT_EQ(ZipEntry(z, "wpmz/waylines.wpml"), ReadText(golden / "waylines.wpml"));
    zip_close(z);
  };
  RunExport(opt, Inputs(sc, root / "old"));
  check(root / "old");
  SolutionData sol = sc.sol;
  sol.sortie_first = {1, static_cast<uint32_t>(sol.tour.size())};
  sol.sortie_home = {0};
  sol.sortie_energy_j = {sol.energy_j};
  RewriteSolution(sc, sol);
  auto r = RunExport(opt, Inputs(sc, root / "one"));
  check(root / "one");
  EXPECT_EQ(r.summary["sorties"].size(), 1u);
  EXPECT_NEAR(r.summary["sorties"][0]["solution_energy_j"].get<double>(), sol.energy_j, 1e-3);
  // battery_wh 0 (unlimited): no shares, one battery, the same missions.
  opt.drone.battery_wh = 0;
  auto u = RunExport(opt, Inputs(sc, root / "unlimited"));
  check(root / "unlimited");
  EXPECT_TRUE(u.summary["sorties"][0]["battery_share"].is_null());
  EXPECT_TRUE(u.summary["sorties"][0]["budget_share"].is_null());
  EXPECT_EQ(u.summary["flight"]["batteries"], 1);
  fs::remove_all(root);
}

namespace {

// Cheapest energy from a to b by Bellman-Ford over every edge (an independent recomputation of
// the out and back legs).
double CheapestEnergy(const GraphData& g, uint32_t a, uint32_t b) {
  const size_t n = g.src_ptr.size() - 1;
  std::vector<double> d(n, 1e300);
  d[a] = 0;
  for (size_t round = 0; round < n; ++round) {
    bool changed = false;
    for (uint32_t u = 0; u < n; ++u) {
      for (uint64_t e = g.src_ptr[u]; e < g.src_ptr[u + 1]; ++e) {
        if (d[u] + g.energy[e] < d[g.dst[e]] - 1e-12) {
          d[g.dst[e]] = d[u] + g.energy[e];
          changed = true;
        }
      }
    }
    if (!changed) break;
  }
  return d[b];
}

double EdgeEnergy(const GraphData& g, uint32_t a, uint32_t b) {
  for (uint64_t e = g.src_ptr[a]; e < g.src_ptr[a + 1]; ++e)
    if (g.dst[e] == b) return g.energy[e];
  return 1e300;
}

// Three sorties over a ring of 60: two from the start, one from a home on the block's roof
// (15 m, the roof at 12 m), with a budget, so out and back legs are cheapest paths.
struct SortieScene {
  Scene sc;
  std::vector<double> energy_j;  // per sortie, recomputed independently (legs + hover)
  std::vector<size_t> photos;    // per sortie
  uint32_t roof_home = 0;
};

SortieScene MakeSortieScene(const fs::path& root) {
  SortieScene ss;
  ss.sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 60, "", "", {-60, -60, 2}, {{6, 4, 15}});
  Scene& sc = ss.sc;
  ss.roof_home = sc.v.homes.at(1);
  SolutionData& sol = sc.sol;
  const uint32_t s = static_cast<uint32_t>(sol.tour.size());
  sol.sortie_first = {1, 21, 41, s};
  sol.sortie_home = {0, 0, ss.roof_home};
  const double hover_j = ExportOptions{}.drone.HoverJPerPhoto();
  sol.hover_j_per_photo = hover_j;
  sol.battery_budget_j = 1e7;
  sol.energy_j = 0;
  std::map<uint32_t, size_t> photos_at;
  for (uint32_t k : sol.photo_viewpoint) photos_at[k]++;
  for (size_t k = 0; k < 3; ++k) {
    const uint32_t home = sol.sortie_home[k];
    double e = CheapestEnergy(sc.g, home, sol.tour[sol.sortie_first[k]]) +
               CheapestEnergy(sc.g, sol.tour[sol.sortie_first[k + 1] - 1], home);
    size_t photos = 0;
    for (uint32_t p = sol.sortie_first[k]; p < sol.sortie_first[k + 1]; ++p) {
      if (p + 1 < sol.sortie_first[k + 1]) e += EdgeEnergy(sc.g, sol.tour[p], sol.tour[p + 1]);
      photos += photos_at[sol.tour[p]];
    }
    e += hover_j * static_cast<double>(photos);
    ss.energy_j.push_back(e);
    ss.photos.push_back(photos);
    sol.energy_j += e;
  }
  sol.sortie_energy_j = ss.energy_j;
  RewriteSolution(sc, sol);
  return ss;
}

std::vector<std::string> Names(const json& list) {
  std::vector<std::string> out;
  for (const auto& n : list) out.push_back(n.get<std::string>());
  return out;
}

}  // namespace

TEST(ExportSorties, EveryFormatHoldsOneMissionPerSortie) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_sorties_" + std::to_string(getpid()));
  fs::remove_all(root);
  SortieScene ss = MakeSortieScene(root / "in");
  const Scene& sc = ss.sc;
  const fs::path out = root / "out";
  auto r = RunExport(ExportOptions{}, Inputs(sc, out));
  const json& sum = r.summary;
  ASSERT_EQ(sum["sorties"].size(), 3u);
  EXPECT_EQ(sum["sortie_totals"]["sorties"], 3);
  EXPECT_EQ(sum["flight"]["batteries"], 3);
  EXPECT_FALSE(fs::exists(out / "mission.plan"));
  EXPECT_FALSE(fs::exists(out / "mission_04.plan"));
  EXPECT_EQ(sum.dump(), json::parse(ReadText(out / "summary.json")).dump());

  size_t total_photos = 0;
  int last_seq = 0;
  for (size_t k = 0; k < 3; ++k) {
    const json& e = sum["sorties"][k];
    const std::string tag = "sortie " + std::to_string(k + 1);
    EXPECT_EQ(e["sortie"], k + 1);
    EXPECT_EQ(e["home"], k < 2 ? 0 : 1) << tag;
    EXPECT_EQ(e["home_viewpoint"], sc.sol.sortie_home[k]) << tag;
    EXPECT_EQ(e["photos"], ss.photos[k]) << tag;
    EXPECT_EQ(e["stops"], sc.sol.sortie_first[k + 1] - sc.sol.sortie_first[k]) << tag;
    EXPECT_NEAR(e["energy_j"].get<double>(), ss.energy_j[k], 1e-2) << tag;
    EXPECT_NEAR(e["solution_energy_j"].get<double>(), ss.energy_j[k], 1e-2) << tag;
    EXPECT_NEAR(e["battery_share"].get<double>(), ss.energy_j[k] / (77 * 3600.0), 1e-5) << tag;
    EXPECT_NEAR(e["budget_share"].get<double>(), ss.energy_j[k] / 1e7, 1e-5) << tag;
    double t = e["length_m"].get<double>() / 10.0 + 2.0 * ss.photos[k];
    EXPECT_NEAR(e["flight_time_s"].get<double>(), t, 0.1) << tag;
    ExpectInDenHaag(e["home_lat_deg"], e["home_lon_deg"], tag);
    // The roof home takes off from the roof: heights are above it.
    EXPECT_NEAR(e["takeoff_local"][2].get<double>(), k < 2 ? 0.0 : 12.0, 1e-6) << tag;
    total_photos += e["photos"].get<size_t>();
    const size_t waypoints = e["waypoints"];
    const size_t photos = e["photos"];
    // The later sorties' out legs fly over earlier stops: transit waypoints.
    if (k == 1) EXPECT_GT(e["transit_waypoints"].get<size_t>(), 10u);

    // QGC plan: takes off at its home, lands there; counts.
    ASSERT_EQ(Names(e["files"]["qgc_plan"]), std::vector<std::string>{"mission_0" + std::to_string(k + 1) + ".plan"});
    json plan = json::parse(ReadText(out / e["files"]["qgc_plan"][0].get<std::string>()));
    for (const char* key : {"fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"}) {
      ASSERT_TRUE(plan.contains(key)) << key;
    }
    const json& m = plan["mission"];
    const json& items = m["items"];
    EXPECT_NEAR(m["plannedHomePosition"][0].get<double>(), e["home_lat_deg"].get<double>(), 1e-8);
    EXPECT_NEAR(m["plannedHomePosition"][1].get<double>(), e["home_lon_deg"].get<double>(), 1e-8);
    EXPECT_NEAR(m["plannedHomePosition"][2].get<double>(), e["takeoff_alt_m"].get<double>(), 1e-3);
    ASSERT_EQ(items.front()["command"], 22) << tag;
    EXPECT_EQ(items.front()["params"][4], m["plannedHomePosition"][0]) << tag;
    EXPECT_EQ(items.front()["params"][5], m["plannedHomePosition"][1]) << tag;
    EXPECT_NEAR(items.front()["params"][6].get<double>(), k < 2 ? 2.0 : 3.0, 1e-9) << tag;
    EXPECT_EQ(items.back()["command"], 20) << tag;
    std::map<int, size_t> count;
    size_t positions = 0;
    std::vector<double> last_pos, first_pos;
    for (const json& it : items) {
      ASSERT_EQ(it["params"].size(), 7u);
      int c = it["command"];
      count[c]++;
      if (c == 16) {
        std::vector<double> pos = {it["params"][4], it["params"][5], it["params"][6]};
        if (first_pos.empty()) first_pos = pos;
        if (pos != last_pos) ++positions;
        last_pos = pos;
      }
      if (c == 2000) {
        EXPECT_EQ(it["params"][3].get<int>(), last_seq + 1);  // numbered over the whole plan
        last_seq = it["params"][3];
      }
    }
    EXPECT_EQ(first_pos, last_pos) << tag << ": the last waypoint is the home again";
    EXPECT_NEAR(first_pos[0], e["home_lat_deg"].get<double>(), 1e-8);
    EXPECT_EQ(count[22], 1u);
    EXPECT_EQ(count[20], 1u);
    EXPECT_EQ(positions, waypoints) << tag;
    EXPECT_EQ(count[2000], photos) << tag;

    // QGC WPL: the same items, home line at the sortie's home.
    auto lines = Lines(ReadText(out / e["files"]["qgc_wpl"][0].get<std::string>()));
    ASSERT_EQ(lines.size(), items.size() + 2);
    auto home = Split(lines[1], '\t');
    ASSERT_EQ(home.size(), 12u);
    EXPECT_NEAR(std::stod(home[8]), e["home_lat_deg"].get<double>(), 1e-8);
    for (size_t i = 2; i < lines.size(); ++i) {
      auto f = Split(lines[i], '\t');
      ASSERT_EQ(f.size(), 12u);
      EXPECT_EQ(std::stoi(f[3]), items[i - 2]["command"].get<int>());
    }

    // DJI KMZ: placemarks, photos, heights above this sortie's takeoff.
    int err = 0;
    zip_t* z = zip_open((out / e["files"]["dji_kmz"][0].get<std::string>()).c_str(), ZIP_RDONLY, &err);
    ASSERT_NE(z, nullptr);
    std::string wl = ZipEntry(z, "wpmz/waylines.wpml");
    std::string tmpl = ZipEntry(z, "wpmz/template.kml");
    zip_close(z);
    tinyxml2::XMLDocument tdoc;
    ASSERT_EQ(tdoc.Parse(tmpl.c_str()), tinyxml2::XML_SUCCESS);
    tinyxml2::XMLDocument doc;
    ASSERT_EQ(doc.Parse(wl.c_str()), tinyxml2::XML_SUCCESS);
    auto* folder = doc.RootElement()->FirstChildElement("Document")->FirstChildElement("Folder");
    ASSERT_NE(folder, nullptr);
    size_t placemarks = 0;
    std::string first_height;
    for (auto* p = folder->FirstChildElement("Placemark"); p; p = p->NextSiblingElement("Placemark")) {
      EXPECT_EQ(std::stoul(p->FirstChildElement("wpml:index")->GetText()), placemarks);
      if (placemarks == 0) first_height = p->FirstChildElement("wpml:executeHeight")->GetText();
      ++placemarks;
    }
    EXPECT_EQ(placemarks, waypoints) << tag;
    EXPECT_EQ(first_height, k < 2 ? "2.00" : "3.00") << tag;
    std::vector<std::string> funcs;
    CollectText(folder, "wpml:actionActuatorFunc", &funcs);
    EXPECT_EQ(static_cast<size_t>(std::count(funcs.begin(), funcs.end(), "takePhoto")), photos);

    // Litchi: one file (< 99 rows), one row per waypoint.
    ASSERT_EQ(Names(e["files"]["litchi"]), std::vector<std::string>{"litchi_0" + std::to_string(k + 1) + "_1.csv"});
    auto rows = Lines(ReadText(out / e["files"]["litchi"][0].get<std::string>()));
    EXPECT_EQ(rows.size() - 1, waypoints);
    size_t shots = 0;
    for (size_t i = 1; i < rows.size(); ++i) {
      auto f = Split(rows[i], ',');
      ASSERT_EQ(f.size(), 46u);
      for (int a = 0; a < 15; ++a) shots += f[8 + 2 * a] == "1";
    }
    EXPECT_EQ(shots, photos);
    if (k == 2) EXPECT_EQ(Split(rows[1], ',')[2], "3.00");  // the roof home, 3 m above the roof
  }
  EXPECT_EQ(total_photos, sc.expected_photos);

  // KML: a folder per sortie, each with its path.
  tinyxml2::XMLDocument kml;
  ASSERT_EQ(kml.LoadFile((out / "flight.kml").c_str()), tinyxml2::XML_SUCCESS);
  size_t folders = 0;
  for (auto* f = kml.RootElement()->FirstChildElement("Document")->FirstChildElement("Folder"); f;
       f = f->NextSiblingElement("Folder")) {
    EXPECT_EQ(std::string(f->FirstChildElement("name")->GetText()), "sortie " + std::to_string(folders + 1));
    std::stringstream coords(
        f->FirstChildElement("Placemark")->FirstChildElement("LineString")->FirstChildElement("coordinates")->GetText());
    std::string tuple;
    size_t tuples = 0;
    while (coords >> tuple) ++tuples;
    EXPECT_EQ(tuples, sum["sorties"][folders]["waypoints"].get<size_t>());
    ++folders;
  }
  EXPECT_EQ(folders, 3u);
  std::set<std::string> styles;
  for (auto* st = kml.RootElement()->FirstChildElement("Document")->FirstChildElement("Style"); st;
       st = st->NextSiblingElement("Style")) {
    styles.insert(st->FirstChildElement("LineStyle")->FirstChildElement("color")->GetText());
  }
  EXPECT_EQ(styles.size(), 3u);  // a colour per sortie

  // GeoJSON: a sortie on every feature, one path per sortie.
  json g = json::parse(ReadText(out / "flight.geojson"));
  std::map<int, size_t> lines_of, points_of;
  for (const json& f : g["features"]) {
    ASSERT_TRUE(f["properties"].contains("sortie")) << f.dump();
    int k = f["properties"]["sortie"];
    if (f["geometry"]["type"] == "LineString") lines_of[k]++; else points_of[k]++;
  }
  for (int k = 1; k <= 3; ++k) {
    EXPECT_EQ(lines_of[k], 1u);
    EXPECT_EQ(points_of[k], sum["sorties"][k - 1]["waypoints"].get<size_t>());
  }

  // plan.csv: the sortie column agrees with the summary's waypoint ranges.
  auto csv = Lines(ReadText(out / "plan.csv"));
  for (size_t i = 1; i < csv.size(); ++i) {
    auto f = Split(csv[i], ',');
    ASSERT_EQ(f.size(), 14u);
    size_t wp = std::stoul(f[0]);
    int k = std::stoi(f[13]);
    ASSERT_GE(k, 1);
    ASSERT_LE(k, 3);
    EXPECT_GE(wp, sum["sorties"][k - 1]["first_waypoint"].get<size_t>());
    EXPECT_LE(wp, sum["sorties"][k - 1]["last_waypoint"].get<size_t>());
  }

  // scene.ply: no edge between two sorties; the sorties' path colours differ.
  std::ifstream ply(out / "scene.ply");
  std::string line;
  std::map<std::string, size_t> elements;
  bool comment = false;
  while (std::getline(ply, line) && line != "end_header") {
    std::stringstream l(line);
    std::string word, name;
    size_t n;
    l >> word;
    if (word == "element") { l >> name >> n; elements[name] = n; }
    if (line.find("3 sorties: path and frusta coloured by sortie") != std::string::npos) comment = true;
  }
  EXPECT_TRUE(comment);
  const size_t wp = sum["counts"]["waypoints"];
  EXPECT_EQ(elements["edge"], wp - 3 + 8 * sc.expected_photos);
  std::vector<std::string> colours;
  const size_t base = sc.s.num_vertices();
  for (size_t i = 0; i < base + wp && std::getline(ply, line); ++i) {
    if (i < base) continue;
    auto f = Split(line, ' ');
    colours.push_back(f[3] + " " + f[4] + " " + f[5]);
  }
  ASSERT_EQ(colours.size(), wp);
  const size_t first2 = sum["sorties"][1]["first_waypoint"], first3 = sum["sorties"][2]["first_waypoint"];
  EXPECT_NE(colours[0], colours[first2]);
  EXPECT_NE(colours[first2], colours[first3]);
  fs::remove_all(root);
}

TEST(ExportSorties, MaxMissionItemsSplitsSortiesIntoParts) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_parts_" + std::to_string(getpid()));
  fs::remove_all(root);
  SortieScene ss = MakeSortieScene(root / "in");
  auto whole = RunExport(ExportOptions{}, Inputs(ss.sc, root / "whole"));
  ExportOptions opt;
  opt.drone.max_mission_items = 25;
  auto r = RunExport(opt, Inputs(ss.sc, root / "parts"));
  for (size_t k = 0; k < 3; ++k) {
    const json& e = r.summary["sorties"][k];
    const std::string tag = "sortie " + std::to_string(k + 1);
    // QGC: every part within the limit; the first takes off, the last lands; together they are
    // the sortie's unsplit mission.
    auto plans = Names(e["files"]["qgc_plan"]);
    ASSERT_GT(plans.size(), 1u) << tag;
    json joined = json::array();
    for (size_t p = 0; p < plans.size(); ++p) {
      std::string number = std::to_string(p + 1);
      number.insert(0, std::to_string(plans.size()).size() - number.size(), '0');
      EXPECT_EQ(plans[p], "mission_0" + std::to_string(k + 1) + "_" + number + ".plan");
      json plan = json::parse(ReadText(root / "parts" / plans[p]));
      const json& items = plan["mission"]["items"];
      EXPECT_LE(items.size(), 25u) << plans[p];
      EXPECT_EQ(items.front()["command"] == 22, p == 0) << plans[p];
      EXPECT_EQ(items.back()["command"] == 20, p + 1 == plans.size()) << plans[p];
      EXPECT_NEAR(plan["mission"]["plannedHomePosition"][0].get<double>(), e["home_lat_deg"].get<double>(), 1e-8);
      for (const json& it : items) {
        json copy = it;
        copy.erase("doJumpId");
        joined.push_back(copy);
      }
      auto wpl = Lines(ReadText(root / "parts" / Names(e["files"]["qgc_wpl"])[p]));
      EXPECT_EQ(wpl.size(), items.size() + 2);
    }
    json unsplit = json::parse(ReadText(root / "whole" / ("mission_0" + std::to_string(k + 1) + ".plan")));
    json expected = json::array();
    for (json it : unsplit["mission"]["items"]) {
      it.erase("doJumpId");
      expected.push_back(it);
    }
    EXPECT_EQ(joined, expected) << tag;
    // DJI and Litchi: parts of at most 25 waypoints that together hold the sortie.
    size_t placemarks = 0;
    for (const auto& name : Names(e["files"]["dji_kmz"])) {
      int err = 0;
      zip_t* z = zip_open((root / "parts" / name).c_str(), ZIP_RDONLY, &err);
      ASSERT_NE(z, nullptr) << name;
      std::string wl = ZipEntry(z, "wpmz/waylines.wpml");
      zip_close(z);
      tinyxml2::XMLDocument doc;
      ASSERT_EQ(doc.Parse(wl.c_str()), tinyxml2::XML_SUCCESS);
      auto* folder = doc.RootElement()->FirstChildElement("Document")->FirstChildElement("Folder");
      size_t n = 0;
      for (auto* p = folder->FirstChildElement("Placemark"); p; p = p->NextSiblingElement("Placemark")) ++n;
      EXPECT_LE(n, 25u) << name;
      EXPECT_GE(n, 2u) << name;
      placemarks += n;
    }
    EXPECT_EQ(placemarks, e["waypoints"].get<size_t>()) << tag;
    size_t rows = 0;
    for (const auto& name : Names(e["files"]["litchi"])) {
      auto lines = Lines(ReadText(root / "parts" / name));
      EXPECT_LE(lines.size() - 1, 25u) << name;
      rows += lines.size() - 1;
    }
    EXPECT_EQ(rows, e["waypoints"].get<size_t>()) << tag;
  }
  // Every file the summary names exists, and nothing else.
  size_t on_disk = 0;
  for (const auto& f : fs::directory_iterator(root / "parts")) {
    (void)f;
    ++on_disk;
  }
  EXPECT_EQ(on_disk, r.summary["files"].size());
  // A hover that cannot fit in one file is refused before anything is written.
  opt.drone.max_mission_items = 5;
  EXPECT_THROW(RunExport(opt, Inputs(ss.sc, root / "tiny")), UsageError);
  EXPECT_FALSE(fs::exists(root / "tiny"));
  fs::remove_all(root);
}

TEST(ExportSorties, BadSortiesAreInputErrors) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_badsort_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  auto expect_error = [&](SolutionData sol, const std::string& words) {
    try {
      BuildFlight(sc.v, sc.g, sol, "solution.h5");
      FAIL() << "expected an error about " << words;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  SolutionData sol = sc.sol;
  const uint32_t s = static_cast<uint32_t>(sol.tour.size());
  sol.sortie_first = {1, 5, s};
  sol.sortie_home = {0, 7};  // 7 is no home
  sol.battery_budget_j = 1e6;
  expect_error(sol, "not a home");
  sol.sortie_home = {0, 0};
  sol.sortie_first = {1, 5, 5, s};
  expect_error(sol, "entries");
  sol.sortie_home = {0, 0, 0};
  expect_error(sol, "no stops");
  sol.sortie_first = {1, 5, s - 1};
  sol.sortie_home = {0, 0};
  expect_error(sol, "expected 1 to");
  // Without a budget the legs from and back to the home must be graph edges.
  sol.sortie_first = {1, 5, s};
  sol.battery_budget_j = 0;
  expect_error(sol, "not an edge");
  sol.battery_budget_j = 1e6;
  EXPECT_NO_THROW(BuildFlight(sc.v, sc.g, sol, "solution.h5"));
  fs::remove_all(root);
}

TEST(CheapestPath, PrefersFewerEdgesOnTiesAndSkipsDroppedViewpoints) {
  // 0 -> 1 -> 2 costs 1 + 1, 0 -> 2 costs 2: the direct edge wins the tie. 0 -> 3 -> 4 (1 + 1)
  // and 0 -> 2 -> 4 (2 + 5): 3 is dropped, so the path goes through 2.
  GraphData g;
  std::vector<std::vector<std::pair<uint32_t, double>>> out = {
      {{1, 1}, {2, 2}, {3, 1}}, {{2, 1}}, {{4, 5}}, {{4, 1}}, {}};
  g.src_ptr = {0};
  for (const auto& list : out) {
    for (auto [d, e] : list) {
      g.dst.push_back(d);
      g.energy.push_back(e);
      g.length.push_back(e);
    }
    g.src_ptr.push_back(g.dst.size());
  }
  g.kept = {1, 1, 1, 1, 1};
  auto p = CheapestPathEdges(g, 0, 2);
  ASSERT_TRUE(p.has_value());
  ASSERT_EQ(p->size(), 1u);
  EXPECT_EQ(g.dst[(*p)[0]], 2u);
  auto q = CheapestPathEdges(g, 0, 4);
  ASSERT_TRUE(q.has_value());
  EXPECT_EQ(q->size(), 2u);
  EXPECT_EQ(g.dst[(*q)[0]], 3u);
  g.kept[3] = 0;
  q = CheapestPathEdges(g, 0, 4);
  ASSERT_TRUE(q.has_value());
  ASSERT_EQ(q->size(), 2u);
  EXPECT_EQ(g.dst[(*q)[0]], 2u);
  EXPECT_FALSE(CheapestPathEdges(g, 4, 0).has_value());
  EXPECT_TRUE(CheapestPathEdges(g, 1, 1)->empty());
}

// ---------------------------------------------------------------------------------------------
// report.html with sorties (the browser checks are ctest report_browser*, docs/export.md)

namespace {
// The JSON the 3D view reads.
json ReportData(const std::string& html) {
  const std::string open = "<script type=\"application/json\" id=\"viewtour-data\">";
  size_t a = html.find(open);
  if (a == std::string::npos) return json();
  a += open.size();
  return json::parse(html.substr(a, html.find("</script>", a) - a));
}
size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}
}  // namespace

TEST(ExportReport, SortiesApartInEverySection) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_rsort_" + std::to_string(getpid()));
  fs::remove_all(root);
  SortieScene ss = MakeSortieScene(root / "in");
  ExportOptions opt;
  opt.formats = ParseFormats("report");
  auto r = RunExport(opt, Inputs(ss.sc, root / "out"));
  const std::string html = ReadText(root / "out" / "report.html");
  // The plain summary comes first and names the sorties and both takeoff points.
  const size_t summary = html.find("<section id=\"summary\">");
  ASSERT_NE(summary, std::string::npos);
  EXPECT_LT(summary, html.find("<section id=\"view3d\">"));
  EXPECT_NE(html.find("<b>3 sorties</b>"), std::string::npos);
  EXPECT_NE(html.find("<dt>Takeoff points</dt>"), std::string::npos);
  EXPECT_NE(html.find("(sorties 1, 2)"), std::string::npos);
  // Table rows and chart bars: one per sortie, in the sortie's colour.
  const std::string sorties = html.substr(html.find("<section id=\"sorties\">"));
  EXPECT_EQ(Count(sorties.substr(0, sorties.find("</table>")), "<span class=\"swatch\""), 3u);
  EXPECT_EQ(Count(sorties.substr(0, sorties.find("</section>")), "class=\"sortie-bar\""), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_NE(sorties.find("background:" + SortieColourHex(k)), std::string::npos) << k;
    EXPECT_NE(sorties.find("fill=\"" + SortieColourHex(k) + "\"><title>sortie " + std::to_string(k + 1)),
              std::string::npos) << k;
    // The photos column equals the sortie's photos.
    EXPECT_EQ(r.summary["sorties"][k]["photos"].get<size_t>(), ss.photos[k]);
  }
  // The 3D data: every waypoint with its sortie, every photo, the two homes, the same colours.
  json d = ReportData(html);
  ASSERT_TRUE(d.is_object());
  const auto& w = d["waypoints"];
  ASSERT_EQ(w["kind"].size(), r.summary["counts"]["waypoints"].get<size_t>());
  EXPECT_EQ(d["photos"]["sequence"].size(), r.summary["counts"]["photos"].get<size_t>());
  EXPECT_EQ(w["photo_ptr"].back().get<size_t>(), d["photos"]["sequence"].size());
  std::vector<size_t> photos(3, 0);
  for (size_t i = 0; i < w["kind"].size(); ++i) {
    const int k = w["sortie"][i].get<int>();
    ASSERT_GE(k, 0);
    ASSERT_LT(k, 3);
    photos[k] += w["photo_ptr"][i + 1].get<size_t>() - w["photo_ptr"][i].get<size_t>();
  }
  EXPECT_EQ(photos, ss.photos);
  ASSERT_EQ(d["homes"].size(), 2u);
  EXPECT_EQ(d["homes"][1]["viewpoint"].get<uint32_t>(), ss.roof_home);
  EXPECT_EQ(d["homes"][1]["sorties"], json::array({2}));
  for (size_t k = 0; k < 3; ++k) EXPECT_EQ(d["sortie_colours"][k], SortieColourHex(k));
  // The mesh as it is (small): every triangle, one photo count each.
  EXPECT_EQ(d["mesh"]["face_count"].get<size_t>(), ss.sc.s.num_faces());
  EXPECT_EQ(d["mesh"]["cell_m"].get<double>(), 0.0);
  // The three.js bundle and the viewer are inline; nothing is loaded from elsewhere.
  EXPECT_NE(html.find("var THREE="), std::string::npos);
  EXPECT_NE(html.find("window.viewtour = api"), std::string::npos);
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  fs::remove_all(root);
}

namespace {
std::string FromBase64(const std::string& text) {
  std::string out;
  int bits = 0, value = 0;
  for (char c : text) {
    const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const char* p = std::strchr(table, c);
    if (c == '=' || !p || !*p) break;
    value = (value << 6) | static_cast<int>(p - table);
    bits += 6;
    if (bits >= 8) { bits -= 8; out += static_cast<char>((value >> bits) & 0xff); }
  }
  return out;
}
}  // namespace

void ExpectDisplayMeshSimplified(const std::string& html, size_t faces) {
  json d = ReportData(html);
  ASSERT_TRUE(d.is_object());
  const json& m = d["mesh"];
  EXPECT_EQ(m["original_face_count"].get<size_t>(), faces);
  const size_t shown = m["face_count"].get<size_t>(), vertices = m["vertex_count"].get<size_t>();
  EXPECT_GT(faces, 35000u);
  EXPECT_LE(shown, 35000u);
  EXPECT_GT(shown, faces / 2);  // simplified, not gutted
  EXPECT_GT(m["cell_m"].get<double>(), 0.0);
  EXPECT_EQ(FromBase64(m["views"]).size(), shown);
  EXPECT_EQ(FromBase64(m["positions"]).size(), 6 * vertices);
  const std::string idx = FromBase64(m["indices"]);
  const int bytes = m["index_bits"].get<int>() / 8;
  ASSERT_EQ(idx.size(), 3 * shown * bytes);
  uint32_t top = 0;
  for (size_t i = 0; i < 3 * shown; ++i) {
    uint32_t v = 0;
    std::memcpy(&v, idx.data() + i * bytes, bytes);  // little-endian
    top = std::max(top, v);
  }
  EXPECT_LT(top, vertices);
}

// Best F and mean F a few ulps apart (a GA whose time limit ran out while initialising copies
// pop[0] into the rest of the population, and the mean of N equal F values need not be exactly
// F) gave the convergence plot a y span below double resolution; the tick loop then never
// advanced and grew until std::bad_alloc (the CityGML street on a loaded machine). The report
// is written in a child process so the old code fails here instead of eating the machine.
TEST(ExportReport, ConvergedHistoryOfUlpWideRangeFinishes) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_flat_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  SolutionData sol = sc.sol;
  sol.history.clear();
  const double f = 0.318477175;
  for (int gen = 0; gen < 30; ++gen) {
    sol.history.insert(sol.history.end(),
                       {double(gen), f, std::nextafter(std::nextafter(f, 1.0), 1.0), 0.1 * gen});
  }
  ArtifactHeader h;
  h.producer = "export_test";
  h.inputs = json::array({InputEntry("viewpoints", sc.viewpoints),
                          InputEntry("visibility", sc.visibility), InputEntry("graph", sc.graph)});
  WriteSolution(sc.solution, h, sol);
  ExportOptions opt;
  opt.formats = ParseFormats("report");
  pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    alarm(20);
    try {
      RunExport(opt, Inputs(sc, root / "out"));
    } catch (...) {
      _exit(2);
    }
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "report did not finish (signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0) << ")";
  std::string html = ReadText(root / "out" / "report.html");
  size_t plot = html.find("aria-label=\"GA convergence (");
  ASSERT_NE(plot, std::string::npos);
  size_t end = html.find("</svg>", plot);
  // A handful of y ticks, not one per representable double.
  size_t ticks = 0;
  for (size_t at = html.find("text-anchor=\"end\"", plot); at < end; at = html.find("text-anchor=\"end\"", at + 1)) ++ticks;
  EXPECT_GE(ticks, 1u);
  EXPECT_LE(ticks, 12u);
  fs::remove_all(root);
}

// ---------------------------------------------------------------------------------------------
// Why samples stay unobservable (viewpoints.h5 /samples/unseen_reason)

namespace {

// Rewrites viewpoints.h5, visibility.h5, graph.h5 and solution.h5 from the scene's data, each
// recording its inputs' new hashes, after a test changed sc.v or sc.vis.
void RewriteChain(const Scene& sc) {
  ArtifactHeader h;
  h.producer = "export_test";
  h.inputs = json::array({InputEntry("surface", sc.surface)});
  WriteViewpoints(sc.viewpoints, h, sc.v);
  h.inputs = json::array({InputEntry("surface", sc.surface), InputEntry("viewpoints", sc.viewpoints)});
  WriteVisibility(sc.visibility, h, sc.vis);
  WriteGraph(sc.graph, h, sc.g);
  RewriteSolution(sc, sc.sol);
}

// Leaves samples [first, first + count) unconstrained in visibility.h5 (view counts 0 and 2 in
// turn, as visibility would for samples under κ = 3 candidate poses).
void Unconstrain(Scene& sc, size_t first, size_t count) {
  for (size_t l = first; l < first + count; ++l) {
    sc.vis.constrained[l] = 0;
    sc.vis.view_count[l] = (l % 2) ? 2 : 0;
  }
}

}  // namespace

TEST(ExportReport, UnobservableSamplesByReason) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_why_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  const size_t m = sc.s.num_samples();
  ASSERT_EQ(m, 340u);
  ASSERT_TRUE(std::all_of(sc.vis.constrained.begin(), sc.vis.constrained.end(), [](uint8_t c) { return c; }));
  // 13 unconstrained samples: 7 hidden_blocked, 3 hidden_band, 2 spacing, 1 observed (the stage
  // saw it by its default rules; this visibility run did not). A constrained sample marked cap
  // (the stage's reason, not visibility's) is not counted.
  Unconstrain(sc, 100, 13);
  sc.v.unseen_reason.assign(m, static_cast<uint8_t>(UnseenReason::kObserved));
  for (size_t l = 100; l < 107; ++l) sc.v.unseen_reason[l] = static_cast<uint8_t>(UnseenReason::kHiddenBlocked);
  for (size_t l = 107; l < 110; ++l) sc.v.unseen_reason[l] = static_cast<uint8_t>(UnseenReason::kHiddenBand);
  for (size_t l = 110; l < 112; ++l) sc.v.unseen_reason[l] = static_cast<uint8_t>(UnseenReason::kSpacing);
  sc.v.unseen_reason[5] = static_cast<uint8_t>(UnseenReason::kCap);
  sc.v.stats["safety_distance"] = 5;
  sc.v.stats["min_altitude"] = 10;
  sc.v.stats["max_altitude"] = 120;
  RewriteChain(sc);
  ExportOptions opt;
  opt.formats = ParseFormats("report");
  RunExport(opt, Inputs(sc, root / "out"));

  json s = json::parse(ReadText(root / "out" / "summary.json"));
  const json& cov = s["coverage"];
  ASSERT_TRUE(cov.contains("unobservable_by_reason")) << cov.dump();
  EXPECT_EQ(cov["unobservable_by_reason"],
            json({{"hidden_blocked", 7}, {"hidden_band", 3}, {"spacing", 2}, {"observed", 1}}));
  EXPECT_EQ(cov["constrained_samples"], m - 13);

  std::string html = ReadText(root / "out" / "report.html");
  const size_t cover = html.find("Not observable: 3.8 % (7 samples no candidate pose sees at all, 6 seen from fewer");
  ASSERT_NE(cover, std::string::npos);
  const size_t why = html.find("Why, by the viewpoints stage: 7 (2.1 %) hidden (no drone position", cover);
  const size_t band = html.find("; 3 (0.9 %) seen only from below the minimum flight altitude (10 m) or above the maximum (120 m)", cover);
  const size_t spacing = html.find("; 2 (0.6 %) whose free positions each lie within 1 m of a viewpoint", cover);
  const size_t observed = html.find("; 1 (0.3 %) counted observable by the viewpoints stage but under κ poses here", cover);
  const std::string words = html.substr(cover, html.find("</", cover) - cover);
  EXPECT_NE(why, std::string::npos) << words;
  EXPECT_NE(html.find("keeping the 5 m safety clearance", cover), std::string::npos);
  EXPECT_NE(band, std::string::npos) << words;
  EXPECT_NE(spacing, std::string::npos) << words;
  EXPECT_NE(observed, std::string::npos) << words;
  // Largest first.
  EXPECT_LT(why, band);
  EXPECT_LT(band, spacing);
  EXPECT_LT(spacing, observed);
  EXPECT_EQ(html.find("max_viewpoints cap"), std::string::npos);
  EXPECT_EQ(html.find("narrow gaps between buildings"), std::string::npos);
  fs::remove_all(root);
}

// viewpoints.h5 without /samples/unseen_reason (older files): the generic words, no key.
TEST(ExportReport, UnobservableWithoutReasonsKeepsTheGenericWords) {
  fs::path root = fs::temp_directory_path() / ("viewtour_export_nowhy_" + std::to_string(getpid()));
  fs::remove_all(root);
  Scene sc = MakeScene(root, "EPSG:7415", kDenHaagOrigin, 12);
  Unconstrain(sc, 100, 13);
  ASSERT_TRUE(sc.v.unseen_reason.empty());
  RewriteChain(sc);
  ExportOptions opt;
  opt.formats = ParseFormats("report");
  RunExport(opt, Inputs(sc, root / "out"));
  json s = json::parse(ReadText(root / "out" / "summary.json"));
  EXPECT_FALSE(s["coverage"].contains("unobservable_by_reason")) << s["coverage"].dump();
  EXPECT_EQ(s["coverage"]["constrained_samples"], sc.s.num_samples() - 13);
  std::string html = ReadText(root / "out" / "report.html");
  EXPECT_NE(html.find("Not observable: 3.8 % — 7 samples no candidate camera position can see at all "
                      "(hidden: narrow gaps between buildings"),
            std::string::npos);
  EXPECT_EQ(html.find("Why, by the viewpoints stage"), std::string::npos);
  fs::remove_all(root);
}
