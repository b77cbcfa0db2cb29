#include "stages/visibility/visibility.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include "common/error.h"
#include "common/ray_scene.h"

namespace fs = std::filesystem;
using namespace viewtour;

namespace {

constexpr double kDeg = M_PI / 180;

fs::path TempDir() {
  fs::path d = fs::temp_directory_path() / ("visibility_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

void AddQuad(SurfaceData& s, Eigen::Vector3d a, Eigen::Vector3d b, Eigen::Vector3d c, Eigen::Vector3d d) {
  uint32_t base = uint32_t(s.num_vertices());
  for (auto& p : {a, b, c, d}) s.vertices.insert(s.vertices.end(), {p.x(), p.y(), p.z()});
  s.faces.insert(s.faces.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
}

void AddSample(SurfaceData& s, Eigen::Vector3d p, Eigen::Vector3d n) {
  n.normalize();
  s.points.insert(s.points.end(), {p.x(), p.y(), p.z()});
  s.normals.insert(s.normals.end(), {float(n.x()), float(n.y()), float(n.z())});
  s.sample_face.push_back(0);
}

// The square: the plane x = 0, y in [-30, 30], z in [0, 40], facing +X.
SurfaceData Square() {
  SurfaceData s;
  AddQuad(s, {0, -30, 0}, {0, 30, 0}, {0, 30, 40}, {0, -30, 40});
  return s;
}

// One direction (or several) from yaw/pitch, with the SPEC §2.2 vector.
void AddDirection(ViewpointsData& v, double yaw_deg, double pitch_deg) {
  double y = yaw_deg * kDeg, p = pitch_deg * kDeg;
  v.directions.insert(v.directions.end(), {float(std::cos(p) * std::cos(y)), float(std::cos(p) * std::sin(y)),
                                           float(std::sin(p))});
  v.yaw_deg.push_back(float(yaw_deg));
  v.pitch_deg.push_back(float(pitch_deg));
}

// A camera at (20, 0, 20) looking at -X (yaw 180, pitch 0); hfov 73.74, vfov 53.13 (tan = 0.75, 0.5).
ViewpointsData CameraFacingSquare() {
  ViewpointsData v;
  v.positions = {20, 0, 20};
  v.mandatory = {0};
  AddDirection(v, 180, 0);
  v.stats["d_view_m"] = 36.48;
  v.stats["safety_distance"] = 5;
  return v;
}

std::vector<uint32_t> SeenBy(const CoverageChunk& c, size_t pose) {
  return std::vector<uint32_t>(c.sample.begin() + c.pose_ptr[pose], c.sample.begin() + c.pose_ptr[pose + 1]);
}

CoverageChunk Cover(const VisibilityOptions& o, const SurfaceData& s, const ViewpointsData& v,
                  double min_d = 5, double max_d = 100) {
  return ComputeCoverage(o, s, v, min_d, max_d, 0, uint32_t(v.num_viewpoints()));
}

}  // namespace

TEST(Visibility, FrameEdgesWithMargin) {
  SurfaceData s = Square();
  // (1 - 0.05) * 0.75 * 20 = 14.25 m across, (1 - 0.05) * 0.5 * 20 = 9.5 m up/down.
  const double ys[] = {0, 14.2, 14.3, -14.2, -14.3, 14.9, 15.1};
  for (double y : ys) AddSample(s, {0, y, 20}, {1, 0, 0});      // samples 0..6
  const double dz[] = {9.45, 9.55, -9.45, -9.55, 9.95, 10.05};
  for (double z : dz) AddSample(s, {0, 0, 20 + z}, {1, 0, 0});  // samples 7..12
  AddSample(s, {0, 14.2, 29.45}, {1, 0, 0});                     // 13: inside corner
  AddSample(s, {0, 14.3, 29.45}, {1, 0, 0});                     // 14: outside corner
  ViewpointsData v = CameraFacingSquare();
  VisibilityOptions o;
  CoverageChunk c = Cover(o, s, v);
  EXPECT_EQ(SeenBy(c, 0), (std::vector<uint32_t>{0, 1, 3, 7, 9, 13}));
  // Without the margin the frame is 15 m across and 10 m up/down.
  o.frame_margin = 0;
  c = Cover(o, s, v);
  EXPECT_EQ(SeenBy(c, 0), (std::vector<uint32_t>{0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 13, 14}));
  // A camera looking the other way sees nothing; with both directions, pose 1 sees the frame.
  ViewpointsData v2 = v;
  v2.directions.clear(), v2.yaw_deg.clear(), v2.pitch_deg.clear();
  AddDirection(v2, 0, 0);
  AddDirection(v2, 180, 0);
  c = Cover(o, s, v2);
  EXPECT_TRUE(SeenBy(c, 0).empty());
  EXPECT_EQ(SeenBy(c, 1).size(), 13u);
}

TEST(Visibility, UpAxisOfAPitchedCamera) {
  // Pitch -45 looking -X from (20, 0, 20): the sample straight below the optical axis' hit on
  // x = 0 is at z = 0 (distance along d: 20*sqrt(2)); u points up-and-towards -X.
  SurfaceData s = Square();
  AddSample(s, {0, 0, 0.5}, {1, 0, 0});    // close to the axis
  AddSample(s, {0, 0, 39.5}, {1, 0, 0});   // far above the frame
  ViewpointsData v = CameraFacingSquare();
  v.directions.clear(), v.yaw_deg.clear(), v.pitch_deg.clear();
  AddDirection(v, 180, -45);
  VisibilityOptions o;
  CoverageChunk c = Cover(o, s, v);
  EXPECT_EQ(SeenBy(c, 0), std::vector<uint32_t>{0});
}

TEST(Visibility, PlateOccludesHalfTheSquare) {
  SurfaceData s = Square();
  // Plate at x = 10 covering y in [0, 30]: the ray from (0, y, z) to (20, 0, 20) crosses x = 10
  // at y/2, so samples with y > 0 are hidden.
  AddQuad(s, {10, 0, 0}, {10, 30, 0}, {10, 30, 40}, {10, 0, 40});
  for (double y : {-10.0, -5.0, -1.0, 1.0, 5.0, 10.0}) AddSample(s, {0, y, 20}, {1, 0, 0});
  ViewpointsData v = CameraFacingSquare();
  VisibilityOptions o;
  CoverageChunk c = Cover(o, s, v);
  EXPECT_EQ(SeenBy(c, 0), (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(c.rays_cast, 6u);
}

TEST(Visibility, SampleBehindItsFaceIncidenceAndDistance) {
  SurfaceData s = Square();
  AddSample(s, {0, 0, 20}, {-1, 0, 0});  // 0: faces away from the camera
  AddSample(s, {0, 0, 19}, {std::cos(69 * kDeg), std::sin(69 * kDeg), 0});  // 1: 69.03 deg incidence
  AddSample(s, {0, 0, 18}, {std::cos(71 * kDeg), std::sin(71 * kDeg), 0});  // 2: 71.1 deg
  AddSample(s, {0, 0, 21}, {1, 0, 0});   // 3: 20.025 m away
  ViewpointsData v = CameraFacingSquare();
  VisibilityOptions o;
  CoverageChunk c = Cover(o, s, v);
  // Incidence is measured to the viewing ray, which for sample 1 is 1 m off the x axis.
  double inc1 = std::acos(Eigen::Vector3d(std::cos(69 * kDeg), std::sin(69 * kDeg), 0)
                              .dot(Eigen::Vector3d(20, 0, 1).normalized())) / kDeg;
  ASSERT_LT(inc1, 70);
  EXPECT_EQ(SeenBy(c, 0), (std::vector<uint32_t>{1, 3}));
  EXPECT_EQ(c.rays_cast, 2u);  // culls cast no ray
  // Distance window: sample 3 is at 20.025 m, sample 1 at 20.025 m too.
  c = Cover(o, s, v, 5, 20.0);
  EXPECT_TRUE(SeenBy(c, 0).empty());
  c = Cover(o, s, v, 20.03, 100);
  EXPECT_TRUE(SeenBy(c, 0).empty());
  c = Cover(o, s, v, 20.0, 20.03);
  EXPECT_EQ(SeenBy(c, 0), (std::vector<uint32_t>{1, 3}));
}

TEST(Visibility, HemisphereBitsForKnownDirections) {
  std::vector<float> dirs, gamma;
  FibonacciHemisphere(16, &dirs, &gamma);
  ASSERT_EQ(gamma.size(), 16u);
  EXPECT_FLOAT_EQ(gamma[0], 0.96875f);  // z = 1 - (i + 0.5) / K
  EXPECT_FLOAT_EQ(dirs[2], gamma[0]);
  // Viewing straight along the normal: only h with angle <= 25 deg, i.e. h_z >= 0.9063: bit 0.
  SurfaceData s = Square();
  AddSample(s, {0, 0, 20}, {1, 0, 0});
  ViewpointsData v = CameraFacingSquare();
  VisibilityOptions o;
  CoverageChunk c = Cover(o, s, v);
  ASSERT_EQ(c.hemi.size(), 1u);
  EXPECT_EQ(c.hemi[0], 1u);
  o.hemisphere_radius_deg = 30;  // h_z >= 0.866: bits 0 and 1
  c = Cover(o, s, v);
  EXPECT_EQ(c.hemi[0], 3u);

  // A roof sample (n = z): frame e = x, t1 = n x e = +Y, t2 = n x t1 = -X. A camera placed along
  // hemisphere point 5 (world h = hx*t1 + hy*t2 + hz*n) and looking at the sample sets bit 5.
  SurfaceData roof;
  AddQuad(roof, {-50, -50, 0}, {50, -50, 0}, {50, 50, 0}, {-50, 50, 0});
  AddSample(roof, {0, 0, 0}, {0, 0, 1});
  Eigen::Vector3d h(dirs[15], dirs[16], dirs[17]);
  Eigen::Vector3d hw = h.x() * Eigen::Vector3d(0, 1, 0) + h.y() * Eigen::Vector3d(-1, 0, 0) + h.z() * Eigen::Vector3d(0, 0, 1);
  ViewpointsData rv;
  Eigen::Vector3d cam = 30 * hw;
  rv.positions = {cam.x(), cam.y(), cam.z()};
  rv.mandatory = {0};
  Eigen::Vector3d look = -hw;
  AddDirection(rv, std::atan2(look.y(), look.x()) / kDeg, std::asin(look.z()) / kDeg);
  o.hemisphere_radius_deg = 25;
  c = Cover(o, roof, rv);
  ASSERT_EQ(c.hemi.size(), 1u);
  uint32_t expected = 0;
  for (int i = 0; i < 16; ++i) {
    Eigen::Vector3d hi(dirs[3 * i], dirs[3 * i + 1], dirs[3 * i + 2]);
    if (std::acos(std::min(1.0, hi.dot(h))) <= 25 * kDeg) expected |= 1u << i;
  }
  EXPECT_TRUE(c.hemi[0] & (1u << 5));
  EXPECT_EQ(c.hemi[0], expected);
}

namespace {

SurfaceData LoadObj(const std::string& path) {
  SurfaceData s;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      double x, y, z;
      ls >> x >> y >> z;
      s.vertices.insert(s.vertices.end(), {x, y, z});
    } else if (tag == "f") {
      std::vector<uint32_t> idx;
      std::string tok;
      while (ls >> tok) idx.push_back(uint32_t(std::stoul(tok.substr(0, tok.find('/'))) - 1));
      for (size_t i = 1; i + 1 < idx.size(); ++i) s.faces.insert(s.faces.end(), {idx[0], idx[i], idx[i + 1]});
    }
  }
  return s;
}

bool SegmentHitsTriangle(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // Möller–Trumbore, t in [0, 1] along d.
  Eigen::Vector3d e1 = b - a, e2 = c - a, p = d.cross(e2);
  double det = e1.dot(p);
  if (std::abs(det) < 1e-14) return false;
  double inv = 1 / det;
  Eigen::Vector3d s = o - a;
  double u = s.dot(p) * inv;
  if (u < 0 || u > 1) return false;
  Eigen::Vector3d q = s.cross(e1);
  double v = d.dot(q) * inv;
  if (v < 0 || u + v > 1) return false;
  double t = e2.dot(q) * inv;
  return t >= 0 && t <= 1;
}

}  // namespace

TEST(Visibility, BruteForceAgreesOnARealMesh) {
  std::string path = std::string(VIEWTOUR_DATASETS_DIR) + "/ingolstadt_lod3_buildings/4018150a.obj";
  ASSERT_TRUE(fs::exists(path)) << "missing dataset " << path << " (datasets/ is part of the repository)";
  SurfaceData s = LoadObj(path);
  ASSERT_GT(s.num_faces(), 3000u);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u01(0, 1);
  auto vtx = [&](uint32_t i) { return Eigen::Vector3d(s.vertices[3 * i], s.vertices[3 * i + 1], s.vertices[3 * i + 2]); };
  // 1500 random samples on random faces, with the face normal.
  for (int i = 0; i < 1500; ++i) {
    uint32_t f = uint32_t(rng() % s.num_faces());
    Eigen::Vector3d a = vtx(s.faces[3 * f]), b = vtx(s.faces[3 * f + 1]), c = vtx(s.faces[3 * f + 2]);
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    double r1 = std::sqrt(u01(rng)), r2 = u01(rng);
    AddSample(s, a * (1 - r1) + b * (r1 * (1 - r2)) + c * (r1 * r2), n);
    s.sample_face.back() = f;
  }
  // Viewpoints: 25 m off random samples along their normals, kept when 3 m clear.
  RayScene scene(s.vertices, s.faces);
  ViewpointsData v;
  for (size_t l = 0; l < s.num_samples() && v.num_viewpoints() < 40; l += 7) {
    Eigen::Vector3d p = Eigen::Vector3d(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]) +
                        25 * Eigen::Vector3d(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]).cast<double>();
    if (scene.Distance(p, 3) >= 3) v.positions.insert(v.positions.end(), {p.x(), p.y(), p.z()});
  }
  for (double p : {-10.0, -45.0, -80.0})
    for (int y = 0; y < 8; ++y) AddDirection(v, 45.0 * y, p);
  v.mandatory = {0};
  VisibilityOptions o;
  const double min_d = 3, max_d = 60;
  CoverageChunk cov = Cover(o, s, v, min_d, max_d);
  const size_t A = v.num_directions();
  ASSERT_GT(cov.sample.size(), 1000u);

  const double th = 0.95 * std::tan(v.camera.hfov_deg() * kDeg / 2), tv = 0.95 * std::tan(v.camera.vfov_deg() * kDeg / 2);
  int agree = 0, disagree = 0, positives = 0;
  for (int trial = 0; trial < 8000; ++trial) {
    size_t k = rng() % v.num_viewpoints(), a = rng() % A, l = rng() % s.num_samples();
    if (trial % 2) {  // half the trials from the stage's positives, so both outcomes are tested
      size_t p = rng() % (v.num_viewpoints() * A);
      if (cov.pose_ptr[p] == cov.pose_ptr[p + 1]) continue;
      k = p / A, a = p % A;
      l = cov.sample[cov.pose_ptr[p] + rng() % (cov.pose_ptr[p + 1] - cov.pose_ptr[p])];
    }
    Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
    Eigen::Vector3d n = Eigen::Vector3d(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]).normalized();
    Eigen::Vector3d vp(v.positions[3 * k], v.positions[3 * k + 1], v.positions[3 * k + 2]);
    Eigen::Vector3d t = vp - w;
    double dist = t.norm();
    bool expect = dist >= min_d && dist <= max_d && n.dot(t / dist) >= std::cos(70 * kDeg);
    Eigen::Vector3d d(v.directions[3 * a], v.directions[3 * a + 1], v.directions[3 * a + 2]);
    d.normalize();
    Eigen::Vector3d r = d.cross(Eigen::Vector3d::UnitZ()).normalized(), up = r.cross(d);
    Eigen::Vector3d q = w - vp;
    expect = expect && d.dot(q) > 0 && std::abs(r.dot(q)) <= th * d.dot(q) && std::abs(up.dot(q)) <= tv * d.dot(q);
    if (expect) {
      Eigen::Vector3d o0 = w + 0.01 * n, seg = vp - o0;
      for (size_t f = 0; f < s.num_faces() && expect; ++f) {
        if (SegmentHitsTriangle(o0, seg, vtx(s.faces[3 * f]), vtx(s.faces[3 * f + 1]), vtx(s.faces[3 * f + 2]))) expect = false;
      }
    }
    size_t p = k * A + a;
    bool got = std::binary_search(cov.sample.begin() + cov.pose_ptr[p], cov.sample.begin() + cov.pose_ptr[p + 1], uint32_t(l));
    (got == expect ? agree : disagree)++;
    positives += expect;
  }
  std::printf("brute force: %d agree, %d disagree, %d positives\n", agree, disagree, positives);
  EXPECT_GT(positives, 500);
  EXPECT_GT(agree, 4000);
  // Single-precision Embree may differ from the double test on rays grazing an edge.
  EXPECT_LE(disagree * 1000, agree + disagree) << disagree << " disagreements";
}

namespace {

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

int Exe(const std::string& args) {
  std::string cmd = std::string(VISIBILITY_EXE) + " " + args + " --log_level error 2>/dev/null";
  int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A few boxes with samples, and viewpoints around them written with inputs_json = surface.
void WriteScene(const fs::path& dir, int variant) {
  SurfaceData s;
  AddQuad(s, {-60, -60, 0}, {60, -60, 0}, {60, 60, 0}, {-60, 60, 0});
  s.face_ground = {1, 1};
  for (int b = 0; b < 3; ++b) {
    double x0 = -30 + 25 * b, h = 10 + 5 * b + variant;
    AddQuad(s, {x0, -5, 0}, {x0, 5, 0}, {x0, 5, h}, {x0, -5, h});  // facing -X
    AddQuad(s, {x0 + 10, 5, 0}, {x0 + 10, -5, 0}, {x0 + 10, -5, h}, {x0 + 10, 5, h});
    AddQuad(s, {x0, -5, h}, {x0, 5, h}, {x0 + 10, 5, h}, {x0 + 10, -5, h});
    for (int i = 0; i < 4; ++i) s.face_ground.push_back(0), s.face_ground.push_back(0);
    s.face_ground.resize(s.num_faces(), 0);
    for (double y = -4.5; y < 5; y += 1)
      for (double z = 0.5; z < h; z += 1) {
        AddSample(s, {x0, y, z}, {-1, 0, 0});
        AddSample(s, {x0 + 10, y, z}, {1, 0, 0});
      }
    for (double x = x0 + 0.5; x < x0 + 10; x += 1)
      for (double y = -4.5; y < 5; y += 1) AddSample(s, {x, y, h}, {0, 0, 1});
  }
  ArtifactHeader h;
  h.producer = "test";
  WriteSurface((dir / "surface.h5").string(), h, s);
  ViewpointsData v;
  v.positions = {-80, -80, 10};
  for (int i = 0; i < 23; ++i) {
    double ang = i * 2 * M_PI / 23;
    v.positions.insert(v.positions.end(), {35 * std::cos(ang), 35 * std::sin(ang), 8.0 + (i % 4) * 8});
  }
  v.mandatory = {0};
  for (double p : {-10.0, -45.0, -80.0})
    for (int y = 0; y < 8; ++y) AddDirection(v, 45.0 * y, p);
  v.stats["d_view_m"] = 36.48;
  v.stats["safety_distance"] = 5;
  ArtifactHeader vh;
  vh.producer = "test";
  vh.inputs = nlohmann::json::array({InputEntry("surface", (dir / "surface.h5").string())});
  WriteViewpoints((dir / "viewpoints.h5").string(), vh, v);
}

}  // namespace

TEST(VisibilityExe, ChunksMergeAndThreadsGiveIdenticalFiles) {
  fs::path dir = TempDir() / "chunks";
  fs::create_directories(dir);
  WriteScene(dir, 0);
  setenv("SOURCE_DATE_EPOCH", "1700000000", 1);
  std::string io = "--surface " + (dir / "surface.h5").string() + " --viewpoints " + (dir / "viewpoints.h5").string();
  std::string one = (dir / "one.h5").string(), two = (dir / "two.h5").string();
  ASSERT_EQ(Exe(io + " --output " + one + " --threads 1"), 0);
  ASSERT_EQ(Exe(io + " --output " + two + " --threads 2"), 0);
  EXPECT_EQ(ReadBytes(one), ReadBytes(two));
  std::string chunks;
  for (int start : {0, 10, 20}) {
    std::string c = (dir / ("chunk" + std::to_string(start) + ".h5")).string();
    ASSERT_EQ(Exe(io + " --output " + c + " --range_start " + std::to_string(start) + " --range_size 10"), 0);
    chunks = c + (chunks.empty() ? "" : "," + chunks);  // any order
  }
  std::string merged = (dir / "merged.h5").string();
  ASSERT_EQ(Exe(io + " --merge " + chunks + " --output " + merged), 0);
  EXPECT_EQ(ReadBytes(one), ReadBytes(merged));
  // A missing chunk: exit 3, no output.
  std::string partial = (dir / "partial.h5").string();
  EXPECT_EQ(Exe(io + " --merge " + (dir / "chunk0.h5").string() + " --output " + partial), 3);
  EXPECT_FALSE(fs::exists(partial));
  unsetenv("SOURCE_DATE_EPOCH");

  VisibilityData d = ReadVisibility(one);
  EXPECT_EQ(d.num_poses(), 24u * 24u);
  EXPECT_GT(d.nnz(), 1000u);
  EXPECT_EQ(d.hemi_gamma.size(), 16u);
  EXPECT_DOUBLE_EQ(d.min_distance, 5);
  EXPECT_DOUBLE_EQ(d.max_distance, 2 * 36.48);
  for (size_t l = 0; l < d.num_samples; ++l) EXPECT_EQ(d.constrained[l], d.view_count[l] >= 3 ? 1 : 0);
  size_t total = 0;
  for (auto c : d.view_count) total += c;
  EXPECT_EQ(total, d.nnz());
  fs::remove_all(dir);
}

TEST(VisibilityExe, BadInputGivesClearErrorsAndNoOutput) {
  fs::path dir = TempDir() / "bad";
  fs::path other = dir / "other";
  fs::create_directories(other);
  WriteScene(dir, 0);
  WriteScene(other, 1);
  std::string surface = (dir / "surface.h5").string(), viewpoints = (dir / "viewpoints.h5").string();
  std::string out = (dir / "out.h5").string();
  // Wrong schema: a surface given as viewpoints.
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + surface + " --output " + out), 3);
  // Viewpoints made from a different surface.
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + (other / "viewpoints.h5").string() + " --output " + out), 3);
  // Too many hemisphere points, bad distance option.
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + viewpoints + " --output " + out + " --hemisphere_points 33"), 2);
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + viewpoints + " --output " + out + " --max_distance -3"), 2);
  // |A| = 65 and an impossible camera in viewpoints.h5.
  ViewpointsData v = ReadViewpoints(viewpoints);
  ArtifactHeader vh;
  vh.producer = "test";
  vh.inputs = nlohmann::json::array({InputEntry("surface", surface)});
  ViewpointsData many = v;
  for (int i = 0; i < 41; ++i) AddDirection(many, i, -30);
  std::string many_path = (dir / "many.h5").string();
  WriteViewpoints(many_path, vh, many);
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + many_path + " --output " + out), 3);
  ViewpointsData cam = v;
  cam.camera.focal_mm = 0;
  std::string cam_path = (dir / "camera.h5").string();
  WriteViewpoints(cam_path, vh, cam);
  EXPECT_EQ(Exe("--surface " + surface + " --viewpoints " + cam_path + " --output " + out), 3);
  EXPECT_FALSE(fs::exists(out));
  // In-process: the library's typed errors.
  VisibilityOptions o;
  o.hemisphere_points = 33;
  EXPECT_THROW(o.Check(), UsageError);
  fs::remove_all(dir);
}
