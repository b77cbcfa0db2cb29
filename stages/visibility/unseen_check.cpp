// unseen-check: is each sample left under min_views physically hidden? An independent check of
// the viewpoints stage's repair classification (docs/viewpoints-visibility.md, item 7): for every
// non-ground sample of visibility.h5 with view_count < min_views, the free share of its
// incidence cone (common/free_cone.h: rays from the sample to points inside the
// distance window, the altitude band and the safety clearance). Also, per sample, how many of
// the repair search's own grid positions (85 directions x up to 7 distances) pass the same test:
// a sample with a free cone but no free grid position is a resolution miss of the search.
//   unseen-check --surface S --viewpoints P --visibility V [--directions 600] [--examples 5]
//                [--min_altitude M] [--max_altitude M] [--safety_distance M] [--list 1]
//                [--offset 0.03] [--step 2.5]
// Window, incidence and min_views come from visibility.h5; safety and altitude band from
// viewpoints.h5's stats (the stage's values), unless given. Exit 2 usage, 3 bad input file.
#include <algorithm>
#include <array>
#include <map>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <tbb/parallel_for.h>

#include "common/artifacts.h"
#include "common/ray_scene.h"
#include "stages/viewpoints/viewpoints.h"
#include "common/free_cone.h"

using namespace viewtour;

namespace {

// The repair's whole-window grid (stages/viewpoints/viewpoints.cpp, SearchWindow): positions
// w + s·dir; counts those that are free drone positions (band, clearance, outside every closed
// part) with a free line of sight.
template <typename GroundT>
int GridFree(const RayScene& scene, const Eigen::Vector3d& w, Eigen::Vector3d n, const GroundT& ground,
             const FreeConeOptions& opt, double d_view) {
  n.normalize();
  const TangentFrame frame(n);
  const Eigen::Vector3d &side = frame.t1, &side2 = frame.t2;
  std::vector<double> dist;
  for (double s : {d_view, 0.5 * d_view, 1.5 * d_view, 1.98 * d_view, 3 * opt.safety, 2 * opt.safety,
                   1.25 * opt.safety})
    if (s > 1.05 * opt.safety && s < 1.99 * d_view) dist.push_back(s);
  const double tilts[8] = {0, 10, 20, 30, 40, 50, 60, 69}, kDeg = M_PI / 180;
  const Eigen::Vector3d o = w + opt.offset * n;
  int free = 0;
  for (double s : dist)
    for (double tilt : tilts)
      for (int a = 0; a < (tilt == 0 ? 1 : 12); ++a) {
        double t = tilt * kDeg, az = (a * 30 + (int(tilt) / 10 % 2) * 15) * kDeg;
        Eigen::Vector3d dir = std::cos(t) * n + std::sin(t) * (std::cos(az) * side + std::sin(az) * side2);
        Eigen::Vector3d p = w + s * dir;
        double g = ground(p.x(), p.y());
        if (p.z() < g + opt.min_altitude || p.z() > g + opt.max_altitude) continue;
        if (scene.Distance(p, opt.safety) < opt.safety) continue;
        if (scene.Occluded(o, p - o, 0, 1) || scene.Inside(p)) continue;
        ++free;
      }
  return free;
}

double Stat(const std::map<std::string, double>& m, const char* key, double fallback) {
  auto it = m.find(key);
  return it == m.end() ? fallback : it->second;
}

}  // namespace

int main(int argc, char** argv) {
  std::string surface_path, viewpoints_path, visibility_path;
  double min_alt = NAN, max_alt = NAN, safety = NAN, offset = 0.03, step = 2.5;
  int directions = 600, examples = 5, list = 0;
  long long probe = -1;  // --sample ID: the viewpoints with a free line of sight to it
  for (int i = 1; i < argc; i += 2) {
    std::string a = argv[i];
    if (i + 1 >= argc) {
      std::fprintf(stderr, "unseen-check: %s needs a value\n", a.c_str());
      return 2;
    }
    std::string v = argv[i + 1];
    try {
      if (a == "--surface") surface_path = v;
      else if (a == "--viewpoints") viewpoints_path = v;
      else if (a == "--visibility") visibility_path = v;
      else if (a == "--min_altitude") min_alt = std::stod(v);
      else if (a == "--max_altitude") max_alt = std::stod(v);
      else if (a == "--safety_distance") safety = std::stod(v);
      else if (a == "--offset") offset = std::stod(v);
      else if (a == "--step") step = std::stod(v);
      else if (a == "--directions") directions = std::stoi(v);
      else if (a == "--examples") examples = std::stoi(v);
      else if (a == "--list") list = std::stoi(v);
      else if (a == "--sample") probe = std::stoll(v);
      else {
        std::fprintf(stderr, "unseen-check: unknown option %s\n", a.c_str());
        return 2;
      }
    } catch (const std::exception&) {
      std::fprintf(stderr, "unseen-check: %s: not a number: %s\n", a.c_str(), v.c_str());
      return 2;
    }
  }
  if (surface_path.empty() || viewpoints_path.empty() || visibility_path.empty() || directions < 1 ||
      !(offset >= 0) || !(step > 0)) {
    std::fprintf(stderr,
                 "usage: unseen-check --surface S --viewpoints P --visibility V [--directions N>=1] "
                 "[--examples K] [--list 1] [--offset M>=0] [--step M>0] [--min_altitude M] [--max_altitude M] [--safety_distance M]\n");
    return 2;
  }
  try {
    SurfaceData s = ReadSurface(surface_path);
    ViewpointsData vp = ReadViewpoints(viewpoints_path);
    VisibilityData v = ReadVisibility(visibility_path);
    if (v.num_samples != s.num_samples()) {
      std::fprintf(stderr, "unseen-check: %s has %u samples, %s %zu\n", visibility_path.c_str(), v.num_samples,
                   surface_path.c_str(), s.num_samples());
      return 3;
    }
    FreeConeOptions opt;
    opt.near = v.min_distance, opt.far = v.max_distance, opt.max_incidence_deg = v.max_incidence_deg;
    opt.safety = std::isnan(safety) ? Stat(vp.stats, "safety_distance", v.min_distance) : safety;
    opt.min_altitude = std::isnan(min_alt) ? Stat(vp.stats, "min_altitude", 5) : min_alt;
    opt.max_altitude = std::isnan(max_alt) ? Stat(vp.stats, "max_altitude", 120) : max_alt;
    opt.directions = directions, opt.offset = offset, opt.step = step;
    const double d_view = Stat(vp.stats, "d_view_m", v.max_distance / 2);
    RayScene scene(s.vertices, s.faces);
    GroundModel ground_model(s);
    auto ground = [&](double x, double y) { return ground_model.At(x, y); };
    const bool tagged = s.face_ground.size() == s.num_faces();
    if (probe >= 0 && size_t(probe) < s.num_samples()) {
      const size_t l = size_t(probe);
      Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
      Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
      n.normalize();
      Eigen::Vector3d o = w + opt.offset * n;
      FreeCone fc = MeasureFreeCone(scene, w, n, ground, opt);
      if (fc.free) {
        Eigen::Vector3d p = o + fc.best_s * fc.best_dir;
        std::printf("sample %zu: first free point %.2f %.2f %.2f inside-vote %d crossings %d %d %d\n", l, p.x(), p.y(),
                    p.z(), int(scene.Inside(p)), scene.CountCrossings(p, Eigen::Vector3d(0.48, 0.6, 0.64)),
                    scene.CountCrossings(p, Eigen::Vector3d(-0.7, 0.1, 0.7)), scene.CountCrossings(p, Eigen::Vector3d(0, 0, 1)));
      }
      for (size_t k = 0; k < vp.num_viewpoints(); ++k) {
        Eigen::Vector3d c(vp.positions[3 * k], vp.positions[3 * k + 1], vp.positions[3 * k + 2]);
        double d = (c - w).norm(), inc = std::acos(std::clamp((c - w).dot(n) / d, -1.0, 1.0)) * 180 / M_PI;
        if (d < opt.near || d > opt.far || inc > opt.max_incidence_deg || scene.Occluded(o, c - o, 0, 1)) continue;
        std::printf("sample %zu: viewpoint %zu at %.2f %.2f %.2f distance %.2f incidence %.1f has a free line of sight\n",
                    l, k, c.x(), c.y(), c.z(), d, inc);
      }
    }
    std::vector<uint32_t> left;
    size_t ng = 0;
    for (size_t l = 0; l < s.num_samples(); ++l) {
      if (tagged && s.face_ground[s.sample_face[l]]) continue;
      ++ng;
      if (v.view_count[l] < uint32_t(v.min_views)) left.push_back(uint32_t(l));
    }
    std::vector<FreeCone> cone(left.size());
    std::vector<FreeCone> back(left.size());  // the cone around -n: is the other side open?
    std::vector<int> grid(left.size());
    std::vector<double> elevation(left.size(), 90);
    std::vector<double> nearest(left.size(), 1e9);  // nearest hit over 32 directions near the normal, m
    std::vector<double> ahead(left.size(), -1);  // first hit along the normal (-1: none in 1 km)
    tbb::parallel_for(tbb::blocked_range<size_t>(0, left.size(), 4), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t k = r.begin(); k != r.end(); ++k) {
        size_t l = left[k];
        Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
        Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
        // The lowest the sample appears above the horizon of a free position (degrees): a
        // camera frames it only if that is within the top edge of some direction's frame.
        double lowest = 90;
        cone[k] = MeasureFreeCone(scene, w, n, ground, opt, [&](const Eigen::Vector3d& d, const Eigen::Vector3d&) {
          lowest = std::min(lowest, std::asin(std::clamp(-d.z(), -1.0, 1.0)) * 180 / M_PI);
          return true;
        });
        elevation[k] = lowest;
        const TangentFrame frame(n.normalized());
        for (int i = 0; i < 32; ++i) {  // within 15 degrees of the normal
          RayScene::Hit hit;
          if (scene.Intersect(w + opt.offset * frame.n, frame.Spiral(i, 32, std::cos(15 * M_PI / 180)), 0, 1, &hit))
            nearest[k] = std::min(nearest[k], double(hit.t));
        }
        if (cone[k].free == 0) back[k] = MeasureFreeCone(scene, w, -n, ground, opt);
        grid[k] = GridFree(scene, w, n, ground, opt, d_view);
        RayScene::Hit hit;
        if (scene.Intersect(w + opt.offset * n.normalized(), n.normalized(), 0, 1000, &hit)) ahead[k] = hit.t;
      }
    });
    size_t zero = 0, lt1 = 0, lt5 = 0, ge5 = 0, ge5_grid0 = 0, any_grid = 0;
    size_t why_blocked = 0, why_band = 0, why_unclear = 0, why_enclosed = 0, walls0 = 0;  // of the free0 samples
    size_t ahead5 = 0, ahead10 = 0, ahead_far = 0;  // free0: mesh along the normal < safety, < near + safety, beyond
    size_t back_closed = 0;  // free0 samples whose opposite cone is >= 90% blocked too: in a cavity
    size_t back_open = 0;  // free0 samples whose opposite cone (-n) has >= 5% free: flipped face?
    for (size_t k = 0; k < left.size(); ++k) {
      double sh = cone[k].share;
      const FreeCone& c = cone[k];
      if (c.free == 0) {
        ++zero;
        walls0 += std::abs(s.normals[3 * left[k] + 2]) < 0.5;
        back_open += back[k].share >= 0.05;
        if (ahead[k] >= 0 && ahead[k] < opt.safety) ++ahead5;
        else if (ahead[k] >= 0 && ahead[k] < opt.near + opt.safety) ++ahead10;
        else ++ahead_far;
        back_closed += back[k].blocked >= 0.9 * back[k].directions;
        switch (HiddenReason(c)) {  // the sample's main reason
          case UnseenReason::kHiddenBlocked: ++why_blocked; break;
          case UnseenReason::kHiddenEnclosed: ++why_enclosed; break;
          case UnseenReason::kHiddenBand: ++why_band; break;
          default: ++why_unclear;
        }
      }
      else if (sh < 0.01) ++lt1;
      else if (sh < 0.05) ++lt5;
      else ++ge5, ge5_grid0 += grid[k] == 0;
      any_grid += grid[k] > 0;
    }
    std::printf("non_ground %zu left %zu (view_count < %lld) free0 %zu free<1%% %zu free<5%% %zu free>=5%% %zu "
                "(of those no free grid position %zu) grid_free_any %zu directions %d window [%.2f, %.2f] "
                "incidence %.0f safety %.2f band [%.1f, %.1f]\n",
                ng, left.size(), v.min_views, zero, lt1, lt5, ge5, ge5_grid0, any_grid, directions, opt.near,
                opt.far, opt.max_incidence_deg, opt.safety, opt.min_altitude, opt.max_altitude);
    std::printf("free0 samples: %zu walls; main reason blocked (mesh within near + safety) %zu, "
                "enclosed (clear points only inside a closed part) %zu, "
                "band (clear points only outside the altitude band) %zu, unclear %zu; opposite cone (-n) >= 5%% free %zu, "
                ">= 90%% blocked %zu; mesh along the normal within %.1f m %zu, %.1f-%.1f m %zu, farther or none %zu\n",
                walls0, why_blocked, why_enclosed, why_band, why_unclear, back_open, back_closed, opt.safety, ahead5, opt.safety,
                opt.near + opt.safety, ahead10, ahead_far);
    // The viewpoints stage's own reason per sample (viewpoints.h5 /samples/unseen_reason, stage
    // 0.3.0 on) against this check's verdict: a "hidden_*" sample must have no free direction
    // here, whatever the resolution; one with free directions is a miss of the stage's search.
    if (vp.unseen_reason.size() == s.num_samples()) {
      std::map<int, std::array<size_t, 5>> matrix;  // reason -> free0, <1%, 1-5%, >=5%, agreeing main reason
      size_t hidden = 0, hidden_free = 0;
      double hidden_max_share = 0;
      int hidden_max_free = 0;
      for (size_t k = 0; k < left.size(); ++k) {
        const int r = vp.unseen_reason[left[k]];
        const FreeCone& c = cone[k];
        auto& row = matrix[r];
        row[c.free == 0 ? 0 : c.share < 0.01 ? 1 : c.share < 0.05 ? 2 : 3]++;
        const bool is_hidden = r >= int(UnseenReason::kHiddenBlocked) && r <= int(UnseenReason::kHiddenUnclear);
        if (is_hidden) {
          ++hidden;
          hidden_free += c.free > 0;
          hidden_max_share = std::max(hidden_max_share, c.share);
          hidden_max_free = std::max(hidden_max_free, c.free);
          row[4] += c.free == 0 && int(HiddenReason(c)) == r;
        }
      }
      std::printf("stage reason vs this check (%d directions, step %.2f m, offset %.3f m): reason: left, free0, "
                  "free<1%%, free 1-5%%, free>=5%%, same main reason\n", directions, opt.step, opt.offset);
      for (const auto& [r, row] : matrix)
        std::printf("  %-16s %6zu %6zu %6zu %6zu %6zu %6zu\n", UnseenReasonName(UnseenReason(r)),
                    row[0] + row[1] + row[2] + row[3], row[0], row[1], row[2], row[3], row[4]);
      std::printf("stage says hidden: %zu, of them with a free direction here: %zu (at most %d of %d directions, "
                  "%.3f%% of the cone)\n", hidden, hidden_free, hidden_max_free, directions, 100 * hidden_max_share);
      // "not framed": from every free position the sample lies above the top edge of every
      // camera direction's frame (the highest pitch + the frame's half height, less the margin).
      const double top = FrameTopElevationDeg(vp.pitch_deg, vp.camera.vfov_deg(), v.frame_margin);
      size_t nf = 0, nf_above = 0;
      double nf_min = 90;
      for (size_t k = 0; k < left.size(); ++k) {
        if (vp.unseen_reason[left[k]] != uint8_t(UnseenReason::kNotFramed)) continue;
        ++nf;
        nf_above += cone[k].free > 0 && elevation[k] > top;
        nf_min = std::min(nf_min, elevation[k]);
      }
      size_t obs = 0, obs_layer = 0;
      for (size_t k = 0; k < left.size(); ++k) {
        if (vp.unseen_reason[left[k]] != uint8_t(UnseenReason::kObserved)) continue;
        ++obs;
        obs_layer += nearest[k] < 0.005;
      }
      if (obs)
        std::printf("stage says observed but visibility.h5 has it under min_views: %zu, of them with another face "
                    "within 5 mm in front of the ray origin (rounding of float rays decides): %zu\n", obs, obs_layer);
      if (nf)
        std::printf("stage says not framed: %zu, of them seen here from free positions only above the frames' top edge "
                    "(%.1f deg above the horizon): %zu (lowest elevation of the sample from a free position %.1f deg)\n",
                    nf, top, nf_above, nf_min);
    } else {
      std::printf("stage reason: not in %s (viewpoints stage before 0.3.0)\n", viewpoints_path.c_str());
    }
    // Examples: the samples with the largest free share (the ones to look at), ties by id.
    std::vector<size_t> order(left.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return cone[a].free > cone[b].free; });
    const size_t shown = list ? order.size() : std::min<size_t>(size_t(std::max(examples, 0)), order.size());
    for (size_t i = 0; i < shown; ++i) {
      size_t k = order[i], l = left[k];
      const Eigen::Vector3d& d = cone[k].best_dir;
      Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
      double g = ground(s.points[3 * l], s.points[3 * l + 1]);
      std::printf("  sample %u at %.2f %.2f %.2f (%.1f m above ground) n %.2f %.2f %.2f views %u free %.2f%% "
                  "grid_free %d (dirs blocked %d enclosed %d band %d unclear %d)",
                  l, s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2], s.points[3 * l + 2] - g, n.x(), n.y(),
                  n.z(), v.view_count[l], 100 * cone[k].share, grid[k], cone[k].blocked,
                  cone[k].enclosed, cone[k].band, cone[k].unclear);
      if (vp.unseen_reason.size() == s.num_samples())
        std::printf(" stage: %s", UnseenReasonName(UnseenReason(vp.unseen_reason[l])));
      std::printf(" ahead %.3f", ahead[k]);
      if (cone[k].free == 0) std::printf(" back (-n) free %.2f%%", 100 * back[k].share);
      if (cone[k].free)
        std::printf(" first free dir %.2f %.2f %.2f (%.0f deg off normal) at %.1f m", d.x(), d.y(), d.z(),
                    std::acos(std::clamp(d.dot(n.normalized()), -1.0, 1.0)) * 180 / M_PI, cone[k].best_s);
      std::printf("\n");
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "unseen-check: error: %s\n", e.what());
    return 3;
  }
  return 0;
}
