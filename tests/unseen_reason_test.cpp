// The viewpoints stage's reason for every sample left under min_views (viewpoints.h5
// /samples/unseen_reason, docs/viewpoints-visibility.md item 7) against visibility.h5 and an
// independent free-cone measurement, on real LoD3/LoD2 buildings at default options (the
// stages as processes): "observed" is what visibility constrains, "hidden" samples have no free
// direction (at most a sub-degree sliver at another resolution), "not framed" ones are seen only
// from where they lie above every camera frame's top edge.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "common/free_cone.h"
#include "common/ray_scene.h"
#include "stages/viewpoints/viewpoints.h"
#include "tests/test_helpers.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;
using test::RunCommand;

TEST(UnseenReasons, AgreeWithVisibilityAndAFreeConeCheckOnRealBuildings) {
  const std::string bin = test::BinDir().string();
  const fs::path root = test::FreshTempDir("unseen-reason");
  size_t checked_left = 0;
  for (const char* rel : {"linz_lod2_single_buildings/linz_ID_73.obj", "ingolstadt_lod3_buildings/4018215.obj"}) {
    SCOPED_TRACE(rel);
    const fs::path dir = root / fs::path(rel).stem();
    fs::create_directories(dir);
    const std::string surface = (dir / "surface.h5").string(), vp = (dir / "viewpoints.h5").string(),
                      vis = (dir / "visibility.h5").string();
    std::string out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-surface --mesh " + test::Dataset(rel) + " --output " + surface +
                             " --log_level error", &out), 0) << out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-viewpoints --surface " + surface + " --output " + vp + " --log_level warn",
                         &out), 0) << out;
    ASSERT_EQ(RunCommand(bin + "/viewtour-visibility --surface " + surface + " --viewpoints " + vp + " --output " +
                             vis + " --log_level warn", &out), 0) << out;
    const SurfaceData s = ReadSurface(surface);
    const ViewpointsData v = ReadViewpoints(vp);
    const VisibilityData c = ReadVisibility(vis);
    ASSERT_EQ(v.unseen_reason.size(), s.num_samples());

    RayScene scene(s.vertices, s.faces);
    GroundModel ground_model(s);
    auto ground = [&](double x, double y) { return ground_model.At(x, y); };
    // A coarser spiral than the stage's 2,400 directions (other directions, other step and offset).
    FreeConeOptions opt;
    opt.near = c.min_distance, opt.far = c.max_distance, opt.max_incidence_deg = c.max_incidence_deg;
    opt.safety = v.stats.at("safety_distance");
    opt.min_altitude = v.stats.at("min_altitude"), opt.max_altitude = v.stats.at("max_altitude");
    opt.directions = 600, opt.step = 2.5, opt.offset = 0.02;
    const double top = FrameTopElevationDeg(v.pitch_deg, v.camera.vfov_deg(), c.frame_margin);

    size_t left = 0, hidden = 0, hidden_free = 0, not_framed = 0, not_framed_low = 0, mismatch = 0;
    for (size_t l = 0; l < s.num_samples(); ++l) {
      const auto r = UnseenReason(v.unseen_reason[l]);
      const bool ground_sample = s.face_ground.size() == s.num_faces() && s.face_ground[s.sample_face[l]];
      ASSERT_EQ(ground_sample, r == UnseenReason::kGround) << l;
      if (ground_sample) continue;
      // The stage's count of poses follows visibility's default rules.
      mismatch += (r == UnseenReason::kObserved) != (c.view_count[l] >= uint32_t(c.min_views));
      if (r == UnseenReason::kObserved) continue;
      ++left;
      const Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
      const Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
      double lowest = 90;
      const FreeCone fc = MeasureFreeCone(scene, w, n, ground, opt, [&](const Eigen::Vector3d& d, const Eigen::Vector3d&) {
        lowest = std::min(lowest, std::asin(std::clamp(-d.z(), -1.0, 1.0)) * 180 / M_PI);
        return true;
      });
      if (r >= UnseenReason::kHiddenBlocked && r <= UnseenReason::kHiddenUnclear) {
        ++hidden;
        hidden_free += fc.free > 0;
        EXPECT_LT(fc.share, 0.005) << "sample " << l << " called " << UnseenReasonName(r);
      }
      if (r == UnseenReason::kNotFramed) {
        ++not_framed;
        not_framed_low += fc.free > 0 && lowest <= top - 1.0;
      }
    }
    std::printf("%s: left %zu, hidden %zu (free here %zu), not framed %zu (low free point %zu), "
                "stage vs visibility mismatches %zu\n",
                rel, left, hidden, hidden_free, not_framed, not_framed_low, mismatch);
    EXPECT_EQ(mismatch, 0u);
    EXPECT_EQ(double(left), v.stats.at("under_observed_after_repair"));
    EXPECT_GT(hidden, 0u);
    EXPECT_LE(hidden_free * 100, hidden) << "more than 1% of the hidden samples have a free direction";
    EXPECT_EQ(not_framed_low, 0u);
    checked_left += left;
  }
  EXPECT_GT(checked_left, 100u);
}

}  // namespace
}  // namespace viewtour
