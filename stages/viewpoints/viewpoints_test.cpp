#include "stages/viewpoints/viewpoints.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "common/error.h"
#include "common/ray_scene.h"

namespace fs = std::filesystem;
using namespace viewtour;

namespace {

fs::path TempDir() {
  fs::path d = fs::temp_directory_path() / ("viewpoints_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

// Adds an axis-aligned closed box (outward triangles) and samples on its side and top faces.
void AddBox(SurfaceData& s, Eigen::Vector3d lo, Eigen::Vector3d hi, double step) {
  uint32_t b = uint32_t(s.num_vertices());
  for (int i = 0; i < 8; ++i) {
    s.vertices.push_back(i & 1 ? hi.x() : lo.x());
    s.vertices.push_back(i & 2 ? hi.y() : lo.y());
    s.vertices.push_back(i & 4 ? hi.z() : lo.z());
  }
  // Quads as (v0, v1, v2, v3) counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& q : quads) {
    s.faces.insert(s.faces.end(), {b + q[0], b + q[1], b + q[2], b + q[0], b + q[2], b + q[3]});
    s.face_ground.insert(s.face_ground.end(), {0, 0});
  }
  auto add_sample = [&](Eigen::Vector3d p, Eigen::Vector3d n, uint32_t face) {
    s.points.insert(s.points.end(), {p.x(), p.y(), p.z()});
    s.normals.insert(s.normals.end(), {float(n.x()), float(n.y()), float(n.z())});
    s.sample_face.push_back(face);
  };
  uint32_t f0 = uint32_t(s.num_faces()) - 12;
  for (double u = lo.x() + step / 2; u < hi.x(); u += step)
    for (double v = lo.y() + step / 2; v < hi.y(); v += step) add_sample({u, v, hi.z()}, {0, 0, 1}, f0 + 2);
  for (double u = lo.x() + step / 2; u < hi.x(); u += step)
    for (double z = lo.z() + step / 2; z < hi.z(); z += step) {
      add_sample({u, lo.y(), z}, {0, -1, 0}, f0 + 4);
      add_sample({u, hi.y(), z}, {0, 1, 0}, f0 + 6);
    }
  for (double v = lo.y() + step / 2; v < hi.y(); v += step)
    for (double z = lo.z() + step / 2; z < hi.z(); z += step) {
      add_sample({lo.x(), v, z}, {-1, 0, 0}, f0 + 8);
      add_sample({hi.x(), v, z}, {1, 0, 0}, f0 + 10);
    }
}

SurfaceData BoxScene() {
  SurfaceData s;
  // Ground plate 200 x 200 m at z = 0, tagged as ground.
  s.vertices = {-100, -100, 0, 100, -100, 0, 100, 100, 0, -100, 100, 0};
  s.faces = {0, 1, 2, 0, 2, 3};
  s.face_ground = {1, 1};
  for (double x = -95; x < 100; x += 10)
    for (double y = -95; y < 100; y += 10) {
      s.points.insert(s.points.end(), {x, y, 0});
      s.normals.insert(s.normals.end(), {0, 0, 1});
      s.sample_face.push_back(0);
    }
  AddBox(s, {-10, -10, 0}, {10, 10, 20}, 2.0);
  AddBox(s, {30, -10, 0}, {45, 10, 35}, 2.0);
  s.sample_spacing = 2;
  return s;
}

}  // namespace

TEST(Viewpoints, StandoffAndDirectionsFollowTheSpec) {
  ViewpointsOptions o;
  EXPECT_NEAR(o.StandoffM(), 0.01 * 8.8 * 5472 / 13.2, 1e-9);  // 36.48 m
  ViewpointsData d;
  MakeDirections({-10, -45, -80}, 8, &d);
  ASSERT_EQ(d.num_directions(), 24u);
  // a = pitch_index * yaw_count + yaw_index; pitch -45, yaw 90 deg is index 8 + 2.
  EXPECT_FLOAT_EQ(d.pitch_deg[10], -45);
  EXPECT_FLOAT_EQ(d.yaw_deg[10], 90);
  EXPECT_NEAR(d.directions[30], 0, 1e-6);
  EXPECT_NEAR(d.directions[31], std::cos(M_PI / 4), 1e-6);
  EXPECT_NEAR(d.directions[32], -std::sin(M_PI / 4), 1e-6);
  // yaw 0 = +X.
  EXPECT_NEAR(d.directions[0], std::cos(10 * M_PI / 180), 1e-6);
  EXPECT_NEAR(d.directions[1], 0, 1e-6);
}

TEST(Viewpoints, CandidatesRespectClearanceAltitudeAndSpacing) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  ViewpointsData v = RunViewpoints(o, s);
  RayScene scene(s.vertices, s.faces);
  ASSERT_GT(v.num_viewpoints(), 20u);
  EXPECT_EQ(v.mandatory, std::vector<uint32_t>{0});
  EXPECT_EQ(v.stats.at("ground_from_faces"), 1);
  for (size_t k = 1; k < v.num_viewpoints(); ++k) {
    Eigen::Vector3d p(v.positions[3 * k], v.positions[3 * k + 1], v.positions[3 * k + 2]);
    EXPECT_GE(scene.Distance(p, 10), 5.0 - 1e-6) << k;
    EXPECT_FALSE(scene.Inside(p)) << k;
    EXPECT_GE(p.z(), 5.0 - 1e-9);
    EXPECT_LE(p.z(), 120.0 + 1e-9);
    // Thinned candidates keep the spacing; repair viewpoints (appended last) keep a quarter of it.
    size_t thinned_end = v.num_viewpoints() - size_t(v.stats.at("repair_viewpoints"));
    for (size_t j = 1; j < k; ++j) {
      Eigen::Vector3d q(v.positions[3 * j], v.positions[3 * j + 1], v.positions[3 * j + 2]);
      EXPECT_GE((p - q).norm(), (k < thinned_end ? 1.0 : 0.25) * o.viewpoint_spacing - 1e-9);
    }
  }
  // The start: near the scene's (x min, y min) corner, takeoff_height above the ground.
  EXPECT_LT(v.positions[0], -100);
  EXPECT_LT(v.positions[1], -100);
  EXPECT_NEAR(v.positions[2], 10, 1e-9);
}

TEST(Viewpoints, CoverageRepairAddsViewpointsForAHiddenCourtyard) {
  // A courtyard 16 m wide between two tall blocks: the standoff along the normals is cut short.
  SurfaceData s = BoxScene();
  AddBox(s, {-10, 18, 0}, {10, 30, 40}, 2.0);
  ViewpointsOptions o;
  o.coverage_repair = 0;
  ViewpointsData plain = RunViewpoints(o, s);
  o.coverage_repair = 2;
  ViewpointsData repaired = RunViewpoints(o, s);
  EXPECT_EQ(plain.stats.at("repair_viewpoints"), 0);
  std::printf("courtyard: under %g -> %g with %g repair viewpoints\n", repaired.stats.at("under_observed_before_repair"), repaired.stats.at("under_observed_after_repair"), repaired.stats.at("repair_viewpoints"));
  EXPECT_GT(repaired.stats.at("under_observed_before_repair"), 0);
  EXPECT_GT(repaired.stats.at("repair_viewpoints"), 0);
  EXPECT_LT(repaired.stats.at("under_observed_after_repair"), repaired.stats.at("under_observed_before_repair"));
  EXPECT_EQ(repaired.num_viewpoints(), plain.num_viewpoints() + size_t(repaired.stats.at("repair_viewpoints")));
  // The thinned part is the same; repair only appends.
  EXPECT_TRUE(std::equal(plain.positions.begin(), plain.positions.end(), repaired.positions.begin()));
}

TEST(Viewpoints, RepairReportsWhyBuriedSamplesStayUnderObserved) {
  // A ground-tagged terrain sheet at z = 1.5 m over the whole scene buries the lowest wall row
  // (z = 1 m): no viewpoint above the sheet sees it, and the stats say why for each sample left.
  SurfaceData s = BoxScene();
  uint32_t b = uint32_t(s.num_vertices());
  s.vertices.insert(s.vertices.end(), {-100, -100, 1.5, 100, -100, 1.5, 100, 100, 1.5, -100, 100, 1.5});
  s.faces.insert(s.faces.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
  s.face_ground.insert(s.face_ground.end(), {1, 1});
  size_t buried = 0;
  for (size_t l = 0; l < s.num_samples(); ++l)
    if (!s.face_ground[s.sample_face[l]] && s.points[3 * l + 2] < 1.5) ++buried;
  ASSERT_EQ(buried, 74u);  // one row: 4 x 10 samples around the first box, 2 x (7 + 10) around the second
  ViewpointsOptions o;
  ViewpointsData v = RunViewpoints(o, s);
  double after = v.stats.at("under_observed_after_repair");
  EXPECT_GE(after, double(buried));
  double no_slot = v.stats.at("repair_left_no_clear_slot") + v.stats.at("repair_left_no_seeing_slot");
  EXPECT_GE(no_slot, double(buried));
  EXPECT_EQ(no_slot + v.stats.at("repair_left_not_framed") + v.stats.at("repair_left_spacing_blocked") +
                v.stats.at("repair_left_other"),
            after);
}

TEST(Viewpoints, RepairSearchesTheWholeWindowAndClassifiesWhatStaysUnseen) {
  // Buried samples (under a terrain sheet at 1.5 m) have safe positions above the sheet, all
  // occluded; the roof of a 150 m tower has no safe position at all (max_altitude 120 m).
  SurfaceData s = BoxScene();
  uint32_t b = uint32_t(s.num_vertices());
  s.vertices.insert(s.vertices.end(), {-100, -100, 1.5, 100, -100, 1.5, 100, 100, 1.5, -100, 100, 1.5});
  s.faces.insert(s.faces.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
  s.face_ground.insert(s.face_ground.end(), {1, 1});
  const size_t before_tower = s.num_samples();
  AddBox(s, {-60, 40, 0}, {-50, 50, 150}, 2.0);
  size_t buried = 0, tower_roof = 0;
  for (size_t l = 0; l < s.num_samples(); ++l) {
    if (s.face_ground[s.sample_face[l]]) continue;
    buried += s.points[3 * l + 2] < 1.5;
    tower_roof += l >= before_tower && s.points[3 * l + 2] > 149;
  }
  ASSERT_EQ(tower_roof, 25u);
  ViewpointsOptions o;
  ViewpointsData v = RunViewpoints(o, s);
  std::printf("left: %g no safe position, %g occluded, %g not framed, %g spacing, %g other; "
              "searched %g found %g\n",
              v.stats.at("repair_left_no_clear_slot"), v.stats.at("repair_left_no_seeing_slot"),
              v.stats.at("repair_left_not_framed"),
              v.stats.at("repair_left_spacing_blocked"), v.stats.at("repair_left_other"),
              v.stats.at("repair_window_searched"), v.stats.at("repair_window_found"));
  EXPECT_GE(v.stats.at("repair_left_no_clear_slot"), double(tower_roof));
  EXPECT_GE(v.stats.at("repair_left_no_seeing_slot"), double(buried));
  EXPECT_GE(v.stats.at("repair_window_searched"), double(tower_roof + buried));
  EXPECT_EQ(v.stats.at("repair_left_no_clear_slot") + v.stats.at("repair_left_no_seeing_slot") +
                v.stats.at("repair_left_not_framed") + v.stats.at("repair_left_spacing_blocked") +
                v.stats.at("repair_left_other"),
            v.stats.at("under_observed_after_repair"));
}

TEST(Viewpoints, DeterministicForAnyThreadCount) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  o.orbit_layers = 2;
  ViewpointsData a, b;
  tbb::task_arena(1).execute([&] { a = RunViewpoints(o, s); });
  tbb::task_arena(2).execute([&] { b = RunViewpoints(o, s); });
  EXPECT_EQ(a.positions, b.positions);
  ViewpointsData c = RunViewpoints(o, s);
  EXPECT_EQ(a.positions, c.positions);
}

TEST(Viewpoints, CapThinsEvenlyInsteadOfTruncating) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  ViewpointsData full = RunViewpoints(o, s);
  o.max_viewpoints = 12;
  ViewpointsData capped = RunViewpoints(o, s);
  ASSERT_LE(capped.num_viewpoints(), 12u);
  ASSERT_GE(capped.num_viewpoints(), 6u);
  EXPECT_GT(capped.stats.at("viewpoint_spacing_used"), o.viewpoint_spacing);
  // Both buildings keep viewpoints (a truncated list would keep one region only).
  int near_first = 0, near_second = 0;
  for (size_t k = 1; k < capped.num_viewpoints(); ++k) {
    double x = capped.positions[3 * k];
    near_first += x < 20;
    near_second += x > 20;
  }
  EXPECT_GT(near_first, 0);
  EXPECT_GT(near_second, 0);
  EXPECT_LT(capped.num_viewpoints(), full.num_viewpoints());
}

TEST(Viewpoints, StartAndMandatoryPoints) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  o.start = {-50, -50, 3};
  o.mandatory = {{0, 0, 40}, {0, -40, 10}};
  ViewpointsData v = RunViewpoints(o, s);
  EXPECT_EQ(v.mandatory, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(v.positions[0], -50);
  EXPECT_EQ(v.positions[5], 40);
  o.mandatory = {{0, 0, 10}};  // inside the first box
  EXPECT_THROW(RunViewpoints(o, s), UsageError);
  o.mandatory = {{0, 0, 22}};  // 2 m above its roof
  EXPECT_THROW(RunViewpoints(o, s), UsageError);
  o.mandatory = {{0, 0}};
  EXPECT_THROW(RunViewpoints(o, s), UsageError);
}

TEST(Viewpoints, BadOptionsAreUsageErrors) {
  ViewpointsOptions o;
  o.pitch_deg = {-10, -30, -50, -70, -90};
  o.yaw_count = 13;  // 65 directions
  EXPECT_THROW(o.Check(), UsageError);
  o = ViewpointsOptions();
  o.camera.focal_mm = 0;
  EXPECT_THROW(o.Check(), UsageError);
  o = ViewpointsOptions();
  o.max_altitude = 3;
  EXPECT_THROW(o.Check(), UsageError);
  Options reg("viewpoints");
  DeclareViewpointsOptions(reg);
  EXPECT_THROW(reg.Set("focal_mm", -1.0), UsageError);
  EXPECT_THROW(reg.Set("image_width", 0), UsageError);
  reg.Set("yaw_count", 64);
  EXPECT_THROW(ViewpointsOptionsFrom(reg), UsageError);  // 3 x 64 > 64
}

TEST(ViewpointsExe, WritesArtifactAndRefusesBadInput) {
  fs::path dir = TempDir();
  std::string surface = (dir / "surface.h5").string();
  ArtifactHeader h;
  h.producer = "test";
  WriteSurface(surface, h, BoxScene());
  std::string out = (dir / "viewpoints.h5").string();
  std::string cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out +
                    " --log_level warn";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  ArtifactHeader back;
  ViewpointsData v = ReadViewpoints(out, &back);
  EXPECT_EQ(v.num_directions(), 24u);
  EXPECT_EQ(back.inputs[0]["role"], "surface");
  EXPECT_NEAR(v.stats.at("d_view_m"), 36.48, 1e-9);

  // A viewpoints file given as the surface: exit 3, no output.
  std::string out2 = (dir / "bad.h5").string();
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + out + " --output " + out2 + " 2>/dev/null";
  int rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 3);
  EXPECT_FALSE(fs::exists(out2));
  // Impossible camera: exit 2, no output.
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out2 +
        " --focal_mm 0 2>/dev/null";
  rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  EXPECT_FALSE(fs::exists(out2));
  fs::remove_all(dir);
}
