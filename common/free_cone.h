// The free cone of a sample (docs/viewpoints-visibility.md, "Samples no one sees" and "Is every
// sample left under 3 views physically hidden?"): how much of a sample's incidence cone leads to
// a place where a drone could be. The viewpoints stage's cone search (the last step of its
// coverage repair, which also classifies what stays under min_views) and the `unseen-check`
// tool (which re-checks that classification at a finer resolution) both use it. A direction d of
// the cone (within max_incidence_deg of the normal) is *free* when some point p = o + s·d with
// s in [near, far] (visibility's distance window) is reached by a ray from the sample that
// meets no triangle, lies inside the altitude band [ground + min_altitude, ground +
// max_altitude], is safety_distance clear of the mesh and is not inside a closed part
// (RayScene::Inside: a cavity of the mesh, e.g. a roofed court, that no drone can enter). o is the sample moved `offset` along
// its normal. Points are tried along the ray every `step` metres from `near`, up to the first
// hit (a clear point is at least safety_distance before it). The cone is covered by a
// Fibonacci spiral, uniform in solid angle, so `share` is the free solid-angle share.
// Camera frames and the gimbal are not part of the test: it asks "could a drone stand there and
// see the sample along this line", not "does one of the stage's camera directions frame it".
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "common/artifacts.h"
#include "common/ray_scene.h"

namespace viewtour {

// Two unit tangents of a unit normal n (n, t1, t2 right-handed), and directions of a cone
// around n spread uniformly in solid angle (a Fibonacci spiral: cos(theta) uniform in
// [cos_min, 1], azimuth by the golden angle; i = 0 is the closest to n).
struct TangentFrame {
  Eigen::Vector3d n, t1, t2;
  explicit TangentFrame(const Eigen::Vector3d& unit_normal)
      : n(unit_normal),
        t1(n.cross(std::abs(n.x()) > 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX()).normalized()),
        t2(n.cross(t1)) {}
  Eigen::Vector3d Spiral(int i, int count, double cos_min) const {
    const double golden = M_PI * (3 - std::sqrt(5.0));
    const double c = 1 - (1 - cos_min) * (i + 0.5) / count, sn = std::sqrt(std::max(0.0, 1 - c * c));
    const double az = golden * i;
    return c * n + sn * (std::cos(az) * t1 + std::sin(az) * t2);
  }
};

// The elevation above the horizon of the top edge of the highest camera direction's frame,
// degrees: the highest pitch plus the frame's half height less the margin. A sample that appears
// higher than this from a position is framed by no direction there.
inline double FrameTopElevationDeg(const std::vector<float>& pitch_deg, double vfov_deg, double frame_margin) {
  double top = -90;
  for (float p : pitch_deg) top = std::max(top, double(p));
  return top + std::atan((1 - frame_margin) * std::tan(vfov_deg * M_PI / 360)) * 180 / M_PI;
}

struct FreeConeOptions {
  double near = 5, far = 72.96;        // visibility's distance window, m
  double safety = 5;                   // clearance of a drone position, m
  double min_altitude = 5, max_altitude = 120;  // band above the ground at (x, y), m
  double max_incidence_deg = 70;       // cone half-angle around the normal
  int directions = 600;                // spiral directions over the cone
  double offset = 0.03;                // m along the normal (off the sample's own face)
  double step = 2.5;                   // m between the points tried along a free ray
};

struct FreeCone {
  int directions = 0, free = 0;
  // Why the other directions are not free: `blocked`: the ray meets the mesh before near +
  // safety (no point of the window on it can be safety clear: a recess, a gap or yard narrower
  // than the window, a neighbour in front); `band`: points safety clear exist on the free part
  // of the ray but none inside the altitude band (below min_altitude: a wall base seen only
  // from low, or above max_altitude); `unclear`: the rest (the ray passes close by the mesh
  // everywhere within the window); `enclosed`: a clear point in the band exists but it is
  // inside a closed part (so is every point of the ray before its first hit).
  int blocked = 0, band = 0, unclear = 0, enclosed = 0;
  double share = 0;                      // free / directions
  Eigen::Vector3d best_dir{0, 0, 0};     // the free direction closest to the normal
  double best_s = 0;                     // its first clear distance
};

// True iff some point o + s·d, s in [near, far], is a free drone position (see above);
// *s_out gets the first such s.
// *why (optional): 0 free, 1 blocked, 2 band, 3 unclear, 4 enclosed (see FreeCone).
template <typename GroundT>
bool FreeAlong(const RayScene& scene, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
               const GroundT& ground, const FreeConeOptions& opt, double* s_out = nullptr,
               int* why = nullptr) {
  RayScene::Hit hit;
  double limit = opt.far;
  if (scene.Intersect(o, d, 0, opt.far, &hit)) limit = hit.t - opt.safety;
  bool clear_out_of_band = false;
  for (double s = opt.near; s <= limit + 1e-9; s += opt.step) {
    Eigen::Vector3d p = o + s * d;
    double g = ground(p.x(), p.y());
    bool in_band = p.z() >= g + opt.min_altitude && p.z() <= g + opt.max_altitude;
    if (!in_band && clear_out_of_band) continue;
    if (scene.Distance(p, opt.safety) < opt.safety) continue;
    if (!in_band) {
      clear_out_of_band = true;
      continue;
    }
    // The ray before its first hit stays in one cell of the mesh: one inside test decides.
    if (scene.Inside(p)) {
      if (why) *why = 4;
      return false;
    }
    if (s_out) *s_out = s;
    if (why) *why = 0;
    return true;
  }
  if (why) *why = limit < opt.near ? 1 : clear_out_of_band ? 2 : 3;
  return false;
}

// The free cone over `opt.directions` spiral directions. `on_free(d, p)` (optional) is called for
// every free direction d, closest to the normal first, with its first free point p; it returns
// false to stop the search (the counts then cover the directions searched so far, `directions`
// among them).
struct NoFreeCallback {
  bool operator()(const Eigen::Vector3d&, const Eigen::Vector3d&) const { return true; }
};

template <typename GroundT, typename OnFree = NoFreeCallback>
FreeCone MeasureFreeCone(const RayScene& scene, const Eigen::Vector3d& w, Eigen::Vector3d n,
                         const GroundT& ground, const FreeConeOptions& opt, OnFree on_free = OnFree()) {
  n.normalize();
  const TangentFrame frame(n);
  const double cmin = std::cos(opt.max_incidence_deg * M_PI / 180);
  const Eigen::Vector3d o = w + opt.offset * n;
  FreeCone r;
  r.directions = opt.directions;
  for (int i = 0; i < opt.directions; ++i) {
    const Eigen::Vector3d d = frame.Spiral(i, opt.directions, cmin);
    double s = 0;
    int why = 0;
    if (FreeAlong(scene, o, d, ground, opt, &s, &why)) {
      if (r.free == 0) r.best_dir = d, r.best_s = s;  // i ascending: closest to the normal first
      ++r.free;
      if (!on_free(d, Eigen::Vector3d(o + s * d))) {
        r.directions = i + 1;
        break;
      }
    } else {
      ++(why == 1 ? r.blocked : why == 2 ? r.band : why == 4 ? r.enclosed : r.unclear);
    }
  }
  r.share = r.directions ? double(r.free) / r.directions : 0;
  return r;
}

// The main reason of a sample with no free direction: the most frequent reason over the cone's
// directions (ties in the order blocked, enclosed, band, unclear).
inline UnseenReason HiddenReason(const FreeCone& c) {
  const int most = std::max({c.blocked, c.band, c.unclear, c.enclosed});
  return c.blocked == most    ? UnseenReason::kHiddenBlocked
         : c.enclosed == most ? UnseenReason::kHiddenEnclosed
         : c.band == most     ? UnseenReason::kHiddenBand
                              : UnseenReason::kHiddenUnclear;
}

}  // namespace viewtour
