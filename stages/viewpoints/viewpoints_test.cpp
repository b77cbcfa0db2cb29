#include "stages/viewpoints/viewpoints.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "common/error.h"
#include "common/ray_scene.h"
#include "stages/viewpoints/home_geo.h"

#ifdef VIEWTOUR_HAVE_PROJ
#include <proj.h>
#endif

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

// The per-sample reasons add up to the stage's count of what stays under min_views, and the
// stats agree with them.
void ExpectReasonsAddUp(const SurfaceData& s, const ViewpointsData& v) {
  ASSERT_EQ(v.unseen_reason.size(), s.num_samples());
  size_t left = 0;
  std::map<int, size_t> by;
  for (size_t l = 0; l < s.num_samples(); ++l) {
    const int r = v.unseen_reason[l];
    by[r]++;
    left += r >= int(UnseenReason::kHiddenBlocked);
    const bool ground = s.face_ground.size() == s.num_faces() && s.face_ground[s.sample_face[l]];
    EXPECT_EQ(ground, r == int(UnseenReason::kGround)) << "sample " << l;
  }
  EXPECT_EQ(double(left), v.stats.at("under_observed_after_repair"));
  for (int r = int(UnseenReason::kHiddenBlocked); r < kUnseenReasons; ++r)
    EXPECT_EQ(v.stats.at(std::string("left_") + UnseenReasonName(UnseenReason(r))), double(by[r])) << r;
}

TEST(Viewpoints, RepairReportsWhyBuriedSamplesStayUnderObserved) {
  // A ground-tagged terrain sheet at z = 1.5 m over the whole scene buries the lowest wall row
  // (z = 1 m): no viewpoint above the sheet sees it; each of them is "hidden, blocked" (the
  // sheet 0.5 m above it closes its whole cone).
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
  ExpectReasonsAddUp(s, v);
  for (size_t l = 0; l < s.num_samples(); ++l) {
    if (s.face_ground[s.sample_face[l]] || s.points[3 * l + 2] > 1.5) continue;
    EXPECT_EQ(v.unseen_reason[l], uint8_t(UnseenReason::kHiddenBlocked)) << "buried sample " << l;
  }
  EXPECT_GE(v.stats.at("left_hidden_blocked"), double(buried));
  EXPECT_GE(v.stats.at("repair_cone_searched"), double(buried));
  // The cone search over many samples in parallel: the same for any thread count.
  ViewpointsData one;
  tbb::task_arena(1).execute([&] { one = RunViewpoints(o, s); });
  EXPECT_EQ(one.positions, v.positions);
  EXPECT_EQ(one.unseen_reason, v.unseen_reason);
}

TEST(Viewpoints, RepairSearchesTheWholeWindowAndClassifiesWhatStaysUnseen) {
  // Buried samples (under a terrain sheet at 1.5 m) are hidden, blocked; the roof of a 150 m
  // tower is seen only from above max_altitude (120 m): hidden, outside the altitude band.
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
  ExpectReasonsAddUp(s, v);
  for (size_t l = 0; l < s.num_samples(); ++l) {
    if (s.face_ground[s.sample_face[l]]) continue;
    if (s.points[3 * l + 2] < 1.5) EXPECT_EQ(v.unseen_reason[l], uint8_t(UnseenReason::kHiddenBlocked)) << l;
    if (l >= before_tower && s.points[3 * l + 2] > 149)
      EXPECT_EQ(v.unseen_reason[l], uint8_t(UnseenReason::kHiddenBand)) << "tower roof sample " << l;
  }
  EXPECT_GE(v.stats.at("repair_window_searched"), double(tower_roof + buried));
}

TEST(Viewpoints, UndersideSeenOnlyFromBelowIsNotFramed) {
  // The underside of a 20 x 20 m plate 40 m up: drone positions below it are free (in the band,
  // clear, with a free line of sight), but every camera direction looks down (pitch <= 0), so
  // none frames it: "not framed", not "hidden".
  SurfaceData s;
  s.vertices = {-10, -10, 40, 10, -10, 40, 10, 10, 40, -10, 10, 40,
                -100, -100, 0, 100, -100, 0, 100, 100, 0, -100, 100, 0};
  s.faces = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7};  // the plate facing down; ground-tagged terrain
  s.face_ground = {0, 0, 1, 1};
  for (double x = -8; x <= 8; x += 4)
    for (double y = -8; y <= 8; y += 4) {
      s.points.insert(s.points.end(), {x, y, 40});
      s.normals.insert(s.normals.end(), {0.f, 0.f, -1.f});
      s.sample_face.push_back(uint32_t(x + y > 0));
    }
  ViewpointsOptions o;
  o.start = nlohmann::json::array({-40, -40, 2});
  ViewpointsData v = RunViewpoints(o, s);
  ExpectReasonsAddUp(s, v);
  for (size_t l = 0; l < s.num_samples(); ++l)
    EXPECT_EQ(int(v.unseen_reason[l]), int(UnseenReason::kNotFramed)) << "underside sample " << l;
}

TEST(Viewpoints, ConeSearchReachesASampleSeenOnlyThroughAHole) {
  // A wall sample behind a screen 8 m in front of it with one 1 x 1 m hole, 6 m to the side and
  // 5 m up (its lines of sight through the hole are ~40 degrees off its normal, a cone of ~4
  // degrees): the 25 repair slots and the 85 x 7 window grid miss the hole, the cone search
  // finds it, and the sample ends with min_views poses (if not, it is a sliver, never hidden).
  SurfaceData s;
  auto quad = [&](Eigen::Vector3d a, Eigen::Vector3d b, Eigen::Vector3d c, Eigen::Vector3d d) {
    uint32_t k = uint32_t(s.num_vertices());
    for (auto* p : {&a, &b, &c, &d}) s.vertices.insert(s.vertices.end(), {p->x(), p->y(), p->z()});
    s.faces.insert(s.faces.end(), {k, k + 1, k + 2, k, k + 2, k + 3});
    s.face_ground.insert(s.face_ground.end(), {0, 0});
  };
  // The wall at y = 0 facing +y; the screen at y = 8, x in [-40, 40], z in [0, 140], with the
  // hole x in [-0.5, 0.5], z in [19.5, 20.5].
  quad({-30, 0, 0}, {30, 0, 0}, {30, 0, 30}, {-30, 0, 30});
  quad({-40, 8, 0}, {40, 8, 0}, {40, 8, 19.5}, {-40, 8, 19.5});
  quad({-40, 8, 20.5}, {40, 8, 20.5}, {40, 8, 140}, {-40, 8, 140});
  quad({-40, 8, 19.5}, {-0.5, 8, 19.5}, {-0.5, 8, 20.5}, {-40, 8, 20.5});
  quad({0.5, 8, 19.5}, {40, 8, 19.5}, {40, 8, 20.5}, {0.5, 8, 20.5});
  s.points = {6, 0, 15};
  s.normals = {0.f, 1.f, 0.f};
  s.sample_face = {0};
  ViewpointsOptions o;
  o.start = nlohmann::json::array({-60, 60, 2});
  ViewpointsData v = RunViewpoints(o, s);
  ExpectReasonsAddUp(s, v);
  const int r = v.unseen_reason[0];
  std::printf("hole: reason %s, %zu viewpoints, window searched %g found %g, cone searched %g found %g added %g\n",
              UnseenReasonName(UnseenReason(r)), v.num_viewpoints(), v.stats.at("repair_window_searched"),
              v.stats.at("repair_window_found"), v.stats.at("repair_cone_searched"), v.stats.at("repair_cone_found"),
              v.stats.at("repair_cone_viewpoints"));
  EXPECT_TRUE(r == int(UnseenReason::kObserved) || r == int(UnseenReason::kSliver)) << UnseenReasonName(UnseenReason(r));
  EXPECT_EQ(v.stats.at("repair_window_found"), 0);
  EXPECT_GT(v.stats.at("repair_cone_viewpoints"), 0);
  // The cone search is deterministic for any thread count.
  ViewpointsData one, two;
  tbb::task_arena(1).execute([&] { one = RunViewpoints(o, s); });
  tbb::task_arena(2).execute([&] { two = RunViewpoints(o, s); });
  EXPECT_EQ(one.positions, v.positions);
  EXPECT_EQ(two.positions, v.positions);
  EXPECT_EQ(one.unseen_reason, two.unseen_reason);
  // Every cone viewpoint is a drone position that sees the sample through the hole.
  RayScene scene(s.vertices, s.faces);
  const Eigen::Vector3d w(6, 0.01, 15);
  for (size_t k = v.num_viewpoints() - size_t(v.stats.at("repair_cone_viewpoints")); k < v.num_viewpoints(); ++k) {
    const Eigen::Vector3d c(v.positions[3 * k], v.positions[3 * k + 1], v.positions[3 * k + 2]);
    EXPECT_GT(c.y(), 13) << k;
    EXPECT_GE(scene.Distance(c, 5), 5 - 1e-9) << k;
    EXPECT_FALSE(scene.Occluded(w, c - w, 0, 1)) << k;
  }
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

TEST(Viewpoints, GimbalRangeLimitsTheDirections) {
  // SPEC 2.7: no direction outside the drone's gimbal pitch range.
  Options reg("viewpoints");
  DeclareViewpointsOptions(reg);
  reg.Set("pitch_deg", nlohmann::json::array({-10, 20, 40, -80, -90}));
  ViewpointsOptions o = ViewpointsOptionsFrom(reg);  // mavic3e: -90 .. +35
  EXPECT_EQ(o.drone_profile, "mavic3e");
  EXPECT_EQ(o.UsablePitches(), (std::vector<double>{-10, 20, -80, -90}));
  SurfaceData s = BoxScene();
  o.coverage_repair = 0;
  ViewpointsData v = RunViewpoints(o, s);
  ASSERT_EQ(v.num_directions(), 4u * 8u);
  for (float p : v.pitch_deg) {
    EXPECT_GE(p, -90);
    EXPECT_LE(p, 35);
  }
  EXPECT_EQ(v.stats.at("pitches_outside_gimbal"), 1);
  // The generic PX4 profile's gimbal does not look up: pitches above 0 are dropped too.
  reg.Set("profile", "px4_x500");
  EXPECT_EQ(ViewpointsOptionsFrom(reg).UsablePitches(), (std::vector<double>{-10, -80, -90}));
  // An explicit range wins over the profile's.
  reg.Set("gimbal_pitch_deg", nlohmann::json::array({-60, 30}));
  o = ViewpointsOptionsFrom(reg);
  EXPECT_EQ(o.UsablePitches(), (std::vector<double>{-10, 20}));
  // Nothing left: a usage error naming the range and the pitches.
  reg.Set("gimbal_pitch_deg", nlohmann::json::array({0, 30}));
  reg.Set("pitch_deg", nlohmann::json::array({-10, -45}));
  try {
    ViewpointsOptionsFrom(reg);
    ADD_FAILURE() << "expected a UsageError";
  } catch (const UsageError& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("[0, 30]"), std::string::npos) << m;
    EXPECT_NE(m.find("-10, -45"), std::string::npos) << m;
  }
  reg.Set("gimbal_pitch_deg", nlohmann::json::array({10, -10}));
  EXPECT_THROW(ViewpointsOptionsFrom(reg), UsageError);  // inverted
  EXPECT_THROW(reg.Set("profile", "phantom"), UsageError);
  // The options are part of params_json (and so of the runner's cache key).
  EXPECT_TRUE(reg.OutputParams().contains("gimbal_pitch_deg"));
  EXPECT_TRUE(reg.OutputParams().contains("profile"));
  EXPECT_TRUE(reg.OutputParams().contains("homes"));
}

namespace {

// The InputError message of f(), or "" when it throws none.
template <class F>
std::string InputErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Viewpoints, HomesArePlacedAboveTheGroundAndAppended) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  o.mandatory = {{0, -40, 10}};
  ViewpointsData plain = RunViewpoints(o, s);
  // z picks the surface: 3 above the plate (ground 0), one above the first box's roof (z 20).
  o.homes = {{-50, 60, 3}, {80, 60, 0}, {0, 0, 25}, {-60, -70}};
  ViewpointsData v = RunViewpoints(o, s);
  const size_t n = plain.num_viewpoints();
  ASSERT_EQ(v.num_viewpoints(), n + 4);
  EXPECT_EQ(v.homes, (std::vector<uint32_t>{0, uint32_t(n), uint32_t(n + 1), uint32_t(n + 2), uint32_t(n + 3)}));
  // Not mandatory, and nothing else changes: the candidates are the same, the homes come last.
  EXPECT_EQ(v.mandatory, plain.mandatory);
  EXPECT_TRUE(std::equal(plain.positions.begin(), plain.positions.end(), v.positions.begin()));
  auto at = [&](size_t k) { return Eigen::Vector3d(v.positions[3 * k], v.positions[3 * k + 1], v.positions[3 * k + 2]); };
  // Embree's hit distances are single precision: 0.1 mm.
  EXPECT_LT((at(n) - Eigen::Vector3d(-50, 60, 10)).norm(), 1e-4);  // takeoff_height above the plate
  EXPECT_LT((at(n + 1) - Eigen::Vector3d(80, 60, 10)).norm(), 1e-4);
  EXPECT_LT((at(n + 2) - Eigen::Vector3d(0, 0, 30)).norm(), 1e-4);  // a rooftop home
  EXPECT_LT((at(n + 3) - Eigen::Vector3d(-60, -70, 10)).norm(), 1e-4);
  EXPECT_EQ(v.stats.at("homes"), 5);
  o.takeoff_height = 25;
  std::vector<HomePlacement> placed = PlaceHomes(o, s);
  ASSERT_EQ(placed.size(), 4u);
  EXPECT_NEAR(placed[0].position.z(), 25, 1e-4);
  EXPECT_TRUE(placed[0].ground_from_ray);
  EXPECT_NEAR(placed[2].ground_z, 20, 1e-4);
}

TEST(Viewpoints, BadHomesAreInputErrorsNamingTheHome) {
  SurfaceData s = BoxScene();
  ViewpointsOptions o;
  // [37, 0]: the ground under the second (35 m) box: 10 m above it is inside the box.
  o.homes = {{-50, 60, 0}, {37, 0}};
  std::string m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("--homes[1] [37,0]"), std::string::npos) << m;
  EXPECT_NE(m.find("inside the mesh"), std::string::npos) << m;
  EXPECT_NE(InputErrorOf([&] { RunViewpoints(o, s); }), "");
  // 2 m from the first box's wall: no clearance.
  o.homes = {{12, 0, 0}};
  m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("--homes[0] [12,0,0]"), std::string::npos) << m;
  EXPECT_NE(m.find("from the mesh, expected at least safety_distance 5.00 m"), std::string::npos) << m;
  o.safety_distance = 1.5;
  EXPECT_NO_THROW(PlaceHomes(o, s));
  o = ViewpointsOptions();
  o.homes = {{20000, 0, 0}};
  m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("km from the scene"), std::string::npos) << m;
  // A lat/lon needs the mesh's crs or a geo_origin.
  o.homes = {{{"lat", 52.0}, {"lon", 4.3}}};
  m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("--homes[0]"), std::string::npos) << m;
  EXPECT_NE(m.find("geo_origin"), std::string::npos) << m;
  s.crs = "EPSG:4326";  // geographic: not a frame in metres
  m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("not a projected CRS"), std::string::npos) << m;
  s.crs = "EPSG:999999";
  EXPECT_NE(InputErrorOf([&] { PlaceHomes(o, s); }), "");
  // Malformed entries are usage errors (exit 2).
  for (const char* bad : {R"([[1, 2, 3, 4]])", R"([{"lat": 52}])", R"([{"lat": 95, "lon": 4}])",
                          R"([{"lat": 52, "lon": 4, "alt": 3}])", R"([[1, "2"]])", R"(["home"])",
                          R"({"lat": 52, "lon": 4})"}) {
    o.homes = nlohmann::json::parse(bad);
    EXPECT_THROW(o.Check(), UsageError) << bad;
  }
  o.homes = nlohmann::json::array();
  o.geo_origin = "52,x,0";
  EXPECT_THROW(o.Check(), UsageError);
}

#ifdef VIEWTOUR_HAVE_PROJ
TEST(Viewpoints, LatLonHomesThroughTheGeoOrigin) {
  // A local mesh: the file's (0,0,0) at geo_origin; surface.h5's origin (100, 200, 0) re-centred.
  SurfaceData s = BoxScene();
  s.origin = {100, 200, 0};
  ViewpointsOptions o;
  o.geo_origin = {{"lat", 52.0}, {"lon", 4.35}, {"alt", 0}};
  // 0.0005 deg north of the origin: about 55.7 m along the WGS84 meridian at 52 deg.
  o.homes = {{{"lat", 52.0}, {"lon", 4.35}}, {{"lat", 52.0005}, {"lon", 4.35}}};
  std::vector<HomePlacement> placed = PlaceHomes(o, s);
  ASSERT_EQ(placed.size(), 2u);
  EXPECT_NEAR(placed[0].position.x(), -100, 1e-6);
  EXPECT_NEAR(placed[0].position.y(), -200, 1e-6);
  // Meridian radius of curvature at 52 deg: M = a(1-e2)/(1-e2 sin^2)^1.5.
  const double a = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f), sp = std::sin(52 * M_PI / 180);
  const double m_radius = a * (1 - e2) / std::pow(1 - e2 * sp * sp, 1.5);
  EXPECT_NEAR(placed[1].position.y() + 200, m_radius * 0.0005 * M_PI / 180, 0.05);
  EXPECT_NEAR(placed[1].position.x(), -100, 0.01);
  EXPECT_NEAR(placed[1].position.z(), 10, 1e-4);
}

namespace {

// A triangulated OBJ of tests' shared datasets (cityjson2obj.py): vertices, faces, the local
// origin offset and object names per face.
SurfaceData LoadCityObj(const std::string& path, std::vector<std::string>* face_object) {
  SurfaceData s;
  std::ifstream in(path);
  std::string line, object;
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
      for (size_t i = 1; i + 1 < idx.size(); ++i) {
        s.faces.insert(s.faces.end(), {idx[0], idx[i], idx[i + 1]});
        face_object->push_back(object);
      }
    } else if (tag == "o") {
      ls >> object;
    } else if (line.rfind("# Local origin offset", 0) == 0) {
      std::istringstream os(line.substr(line.find(':') + 1));
      os >> s.origin[0] >> s.origin[1] >> s.origin[2];
    } else if (line.rfind("# CRS: ", 0) == 0) {
      s.crs = line.substr(7);
    }
  }
  return s;
}

}  // namespace

TEST(Viewpoints, LatLonHomesOnTheDenHaagTile) {
  // The real Den Haag tile (EPSG:7415, 844 buildings on a TIN terrain): a home given in WGS84 in
  // a street lands there, 10 m above the terrain; one on a building is refused.
  std::string path = std::string(VIEWTOUR_DATASETS_DIR) + "/denhaag_tile01_lod2_terrain/DenHaag_01.obj";
  ASSERT_TRUE(fs::exists(path)) << "missing dataset " << path << " (datasets/ is part of the repository)";
  std::vector<std::string> object;
  SurfaceData s = LoadCityObj(path, &object);
  ASSERT_EQ(s.num_faces(), 41187u);
  ASSERT_EQ(s.crs, "https://www.opengis.net/def/crs/EPSG/0/7415");
  s.face_ground.resize(s.num_faces());
  for (size_t f = 0; f < s.num_faces(); ++f) s.face_ground[f] = object[f].rfind("TINRelief", 0) == 0;
  // Buildings only, for choosing the test points.
  std::vector<uint32_t> bfaces;
  for (size_t f = 0; f < s.num_faces(); ++f)
    if (!s.face_ground[f]) bfaces.insert(bfaces.end(), {s.faces[3 * f], s.faces[3 * f + 1], s.faces[3 * f + 2]});
  RayScene buildings(s.vertices, bfaces), all(s.vertices, s.faces);
  // A street point: the first terrain vertex (in file order) 25 m clear of every building.
  Eigen::Vector3d street(0, 0, 0), roof(0, 0, 0);
  bool found_street = false, found_roof = false;
  for (size_t f = 0; f < s.num_faces() && !(found_street && found_roof); ++f) {
    const uint32_t* t = &s.faces[3 * f];
    Eigen::Vector3d c(0, 0, 0);
    for (int k = 0; k < 3; ++k) c += Eigen::Vector3d(s.vertices[3 * t[k]], s.vertices[3 * t[k] + 1], s.vertices[3 * t[k] + 2]) / 3;
    if (s.face_ground[f] && !found_street && buildings.Distance(c, 25) >= 25) street = c, found_street = true;
    if (!s.face_ground[f] && !found_roof && c.z() > 15) roof = c, found_roof = true;  // on a tall building
  }
  ASSERT_TRUE(found_street && found_roof);
  // Their WGS84 positions, through PROJ forward (RD New to WGS84): the stage does the inverse.
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* op = proj_create_crs_to_crs(ctx, "EPSG:28992", "EPSG:4326", nullptr);
  ASSERT_NE(op, nullptr);
  PJ* norm = proj_normalize_for_visualization(ctx, op);
  auto wgs84 = [&](const Eigen::Vector3d& p) {
    PJ_COORD r = proj_trans(norm, PJ_FWD, proj_coord(p.x() + s.origin[0], p.y() + s.origin[1], 0, 0));
    return nlohmann::json{{"lat", r.xyz.y}, {"lon", r.xyz.x}};
  };
  nlohmann::json street_ll = wgs84(street), roof_ll = wgs84(roof);
  proj_destroy(norm);
  proj_destroy(op);
  proj_context_destroy(ctx);
  EXPECT_NEAR(street_ll["lat"].get<double>(), 52.07, 0.05);  // Den Haag
  EXPECT_NEAR(street_ll["lon"].get<double>(), 4.30, 0.08);
  ViewpointsOptions o;
  o.homes = nlohmann::json::array({street_ll});
  std::vector<HomePlacement> placed = PlaceHomes(o, s);
  ASSERT_EQ(placed.size(), 1u);
  EXPECT_NEAR(placed[0].position.x(), street.x(), 0.01);
  EXPECT_NEAR(placed[0].position.y(), street.y(), 0.01);
  EXPECT_TRUE(placed[0].ground_from_ray);
  RayScene::Hit hit;
  ASSERT_TRUE(all.Intersect(Eigen::Vector3d(street.x(), street.y(), 500), Eigen::Vector3d(0, 0, -1), 0, 1e4, &hit));
  EXPECT_NEAR(placed[0].position.z(), 500 - hit.t + 10, 0.01);
  EXPECT_NEAR(placed[0].ground_z, street.z(), 0.05);  // on the terrain triangle it came from
  // On the building: the terrain under its roof, 10 m up, is inside it or too close to it.
  o.homes = nlohmann::json::array({street_ll, roof_ll});
  std::string m = InputErrorOf([&] { PlaceHomes(o, s); });
  EXPECT_NE(m.find("--homes[1]"), std::string::npos) << m;
  EXPECT_TRUE(m.find("inside the mesh") != std::string::npos || m.find("from the mesh") != std::string::npos) << m;
}
#endif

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
  // A home inside the mesh: exit 3, one line naming it, no output.
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out2 +
        " --homes '[[0, 0, 0]]' 2>" + (dir / "err.txt").string();
  rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 3);
  EXPECT_FALSE(fs::exists(out2));
  {
    std::ifstream err(dir / "err.txt");
    std::string all((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
    EXPECT_NE(all.find("--homes[0] [0,0,0]"), std::string::npos) << all;
  }
  // A gimbal range that leaves no direction: exit 2.
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out2 +
        " --gimbal_pitch_deg 0,30 2>/dev/null";
  rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  EXPECT_FALSE(fs::exists(out2));
  // Homes reach the artifact.
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out2 +
        " --homes '[[-50, 60, 0]]' --log_level warn";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  ViewpointsData vh = ReadViewpoints(out2);
  ASSERT_EQ(vh.homes.size(), 2u);
  EXPECT_EQ(vh.homes[1], vh.num_viewpoints() - 1);
  EXPECT_NEAR(vh.positions[3 * vh.homes[1] + 2], 10, 1e-4);
  fs::remove(out2);
  // Impossible camera: exit 2, no output.
  cmd = std::string(VIEWPOINTS_EXE) + " --surface " + surface + " --output " + out2 +
        " --focal_mm 0 2>/dev/null";
  rc = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  EXPECT_FALSE(fs::exists(out2));
  fs::remove_all(dir);
}
