#include "stages/graph/graph.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <queue>
#include <unordered_map>

#include "common/error.h"
#include "common/log.h"
#include "stages/graph/clearance.h"

namespace viewtour {

// --- options ----------------------------------------------------------------------------------

void GraphOptions::Check() const {
  auto finite = [](double v) { return std::isfinite(v); };
  if (adjacency_radius && !(finite(*adjacency_radius) && *adjacency_radius > 0)) {
    throw UsageError("--adjacency_radius: " + std::to_string(*adjacency_radius) +
                     " is not a positive radius, expected metres > 0 or auto");
  }
  if (path_closure_radius && !(finite(*path_closure_radius) && *path_closure_radius >= 0)) {
    throw UsageError("--path_closure_radius: " + std::to_string(*path_closure_radius) +
                     " is negative, expected metres >= 0 (0 = strict adjacency) or auto");
  }
  if (!(finite(clearance) && clearance >= 0)) {
    throw UsageError("--clearance: " + std::to_string(clearance) +
                     " is negative, expected metres >= 0");
  }
  if (start_links < 0) throw UsageError("--start_links: expected a count >= 0");
  if (component_links < 0) throw UsageError("--component_links: expected a count >= 0");
  if (!(closure_max_detour >= 1)) {
    throw UsageError("--closure_max_detour: expected a factor >= 1");
  }
  if (energy_model != "measured" && energy_model != "zeng") {
    throw UsageError("--energy_model: '" + energy_model + "', expected measured or zeng");
  }
  for (double c : {measured.c_h_j_per_m, measured.c_up_j_per_m, measured.c_down_j_per_m}) {
    if (!(finite(c) && c >= 0)) throw UsageError("--c_*_j_per_m: expected joules per metre >= 0");
  }
  if (energy_model == "zeng") {
    const ZengAirframe& z = zeng;
    for (double v : {z.weight_n, z.air_density, z.rotor_radius_m, z.disc_area_m2, z.omega_rad_s,
                     z.tip_speed_m_s, z.solidity, z.cruise_speed_m_s, z.climb_speed_m_s,
                     z.descent_speed_m_s}) {
      if (!(finite(v) && v > 0)) {
        throw UsageError("--zeng_*: airframe parameters and speeds must be > 0");
      }
    }
  }
}

EnergyCoefficients GraphOptions::Coefficients() const {
  return energy_model == "zeng" ? ZengCoefficients(zeng) : measured;
}

void DeclareGraphOptions(Options& o) {
  o.AddInput("surface", "surface.h5 (the mesh the segments are tested against)");
  o.AddInput("viewpoints", "viewpoints.h5 made from the same surface.h5");
  o.AddOutput("graph.h5 to write");
  o.AddJson("adjacency_radius", "auto",
            "edge radius in metres, or auto = 2.5 x the median nearest-neighbour spacing");
  o.AddDouble("clearance", 3.0, 0.0, std::nullopt,
              "metres every edge's straight segment keeps from the mesh");
  o.AddInt("start_links", 4, 0, 100000,
           "nearest collision-free viewpoints linked to the start at any distance");
  o.AddInt("component_links", 2, 0, 16,
           "layers of shortest collision-free links (any distance) joining separate groups of "
           "viewpoints, e.g. scattered buildings; 0 = strict radius rule");
  o.AddJson("path_closure_radius", "auto",
            "metres; pairs within it that are not adjacent get their cheapest path as an edge; "
            "auto = 2 x adjacency_radius, 0 = strict adjacency");
  o.AddDouble("closure_max_detour", 2.0, 1.0, 1000.0,
              "a closure edge is kept if its path costs at most this factor x the straight "
              "line's energy");
  o.AddString("energy_model", "measured", {"measured", "zeng"},
              "measured: the c_*_j_per_m figures; zeng: figures from the zeng_* airframe");
  o.AddDouble("c_h_j_per_m", 20, 0.0, std::nullopt, "J per metre flown (energy_model measured)");
  o.AddDouble("c_up_j_per_m", 119, 0.0, std::nullopt,
              "J per metre climbed (energy_model measured)");
  o.AddDouble("c_down_j_per_m", 166, 0.0, std::nullopt,
              "J per metre descended (energy_model measured)");
  ZengAirframe z;
  o.AddDouble("zeng_weight_n", z.weight_n, 0.0, std::nullopt, "zeng: aircraft weight W, N");
  o.AddDouble("zeng_air_density", z.air_density, 0.0, std::nullopt, "zeng: air density, kg/m3");
  o.AddDouble("zeng_rotor_radius_m", z.rotor_radius_m, 0.0, std::nullopt, "zeng: rotor radius");
  o.AddDouble("zeng_disc_area_m2", z.disc_area_m2, 0.0, std::nullopt, "zeng: rotor disc area");
  o.AddDouble("zeng_omega_rad_s", z.omega_rad_s, 0.0, std::nullopt,
              "zeng: blade angular velocity, rad/s");
  o.AddDouble("zeng_tip_speed_m_s", z.tip_speed_m_s, 0.0, std::nullopt,
              "zeng: rotor blade tip speed");
  o.AddDouble("zeng_solidity", z.solidity, 0.0, std::nullopt, "zeng: rotor solidity");
  o.AddDouble("zeng_profile_drag", z.profile_drag, 0.0, std::nullopt,
              "zeng: blade profile drag coefficient");
  o.AddDouble("zeng_induced_correction", z.induced_correction, 0.0, std::nullopt,
              "zeng: incremental correction factor to induced power");
  o.AddDouble("zeng_fuselage_drag_ratio", z.fuselage_drag_ratio, 0.0, std::nullopt,
              "zeng: fuselage drag ratio");
  o.AddDouble("zeng_cruise_speed_m_s", z.cruise_speed_m_s, 0.0, std::nullopt,
              "zeng: level speed for c_h");
  o.AddDouble("zeng_climb_speed_m_s", z.climb_speed_m_s, 0.0, std::nullopt,
              "zeng: vertical climb speed for c_up");
  o.AddDouble("zeng_descent_speed_m_s", z.descent_speed_m_s, 0.0, std::nullopt,
              "zeng: vertical descent speed for c_down");
}

namespace {
std::optional<double> RadiusOption(const Options& o, const std::string& name) {
  const nlohmann::json& v = o.Get(name);
  if (v.is_string() && v.get<std::string>() == "auto") return std::nullopt;
  if (v.is_number()) return v.get<double>();
  throw UsageError("--" + name + ": '" + (v.is_string() ? v.get<std::string>() : v.dump()) +
                   "', expected a radius in metres or auto");
}
}  // namespace

GraphOptions GraphOptionsFrom(const Options& o) {
  GraphOptions g;
  g.adjacency_radius = RadiusOption(o, "adjacency_radius");
  g.path_closure_radius = RadiusOption(o, "path_closure_radius");
  g.clearance = o.GetDouble("clearance");
  g.start_links = o.GetInt("start_links");
  g.component_links = o.GetInt("component_links");
  g.closure_max_detour = o.GetDouble("closure_max_detour");
  g.energy_model = o.GetString("energy_model");
  g.measured.c_h_j_per_m = o.GetDouble("c_h_j_per_m");
  g.measured.c_up_j_per_m = o.GetDouble("c_up_j_per_m");
  g.measured.c_down_j_per_m = o.GetDouble("c_down_j_per_m");
  if (g.energy_model == "zeng") {
    for (const char* name : {"c_h_j_per_m", "c_up_j_per_m", "c_down_j_per_m"}) {
      if (o.IsSet(name)) {
        throw UsageError(std::string("--") + name +
                         " applies to energy_model measured; energy_model zeng computes it "
                         "from the zeng_* airframe options");
      }
    }
  }
  ZengAirframe& z = g.zeng;
  z.weight_n = o.GetDouble("zeng_weight_n");
  z.air_density = o.GetDouble("zeng_air_density");
  z.rotor_radius_m = o.GetDouble("zeng_rotor_radius_m");
  z.disc_area_m2 = o.GetDouble("zeng_disc_area_m2");
  z.omega_rad_s = o.GetDouble("zeng_omega_rad_s");
  z.tip_speed_m_s = o.GetDouble("zeng_tip_speed_m_s");
  z.solidity = o.GetDouble("zeng_solidity");
  z.profile_drag = o.GetDouble("zeng_profile_drag");
  z.induced_correction = o.GetDouble("zeng_induced_correction");
  z.fuselage_drag_ratio = o.GetDouble("zeng_fuselage_drag_ratio");
  z.cruise_speed_m_s = o.GetDouble("zeng_cruise_speed_m_s");
  z.climb_speed_m_s = o.GetDouble("zeng_climb_speed_m_s");
  z.descent_speed_m_s = o.GetDouble("zeng_descent_speed_m_s");
  g.Check();
  return g;
}

// --- neighbour search -------------------------------------------------------------------------

namespace {

using Vec3 = Eigen::Vector3d;

Vec3 Position(const std::vector<double>& p, size_t i) {
  return Vec3(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
}

// A uniform grid over the points (CSR: cell -> point indices, ascending within a cell).
class PointGrid {
 public:
  PointGrid(const std::vector<double>& positions, double cell_m) : positions_(positions) {
    size_t n = positions.size() / 3;
    lo_ = Vec3::Constant(std::numeric_limits<double>::infinity());
    Vec3 hi = -lo_;
    for (size_t i = 0; i < n; ++i) {
      lo_ = lo_.cwiseMin(Position(positions, i));
      hi = hi.cwiseMax(Position(positions, i));
    }
    if (n == 0) lo_ = hi = Vec3::Zero();
    cell_ = std::max(cell_m, 1e-6);
    // Keep the grid no larger than a few cells per point, whatever the radius asked for.
    for (;;) {
      Vec3 ext = (hi - lo_) / cell_;
      double cells =
          (std::floor(ext.x()) + 1) * (std::floor(ext.y()) + 1) * (std::floor(ext.z()) + 1);
      if (cells <= 4.0 * double(n) + 64) break;
      cell_ *= 1.5;
    }
    for (int a = 0; a < 3; ++a) dims_[a] = int(std::floor((hi[a] - lo_[a]) / cell_)) + 1;
    size_t num_cells = size_t(dims_[0]) * dims_[1] * dims_[2];
    start_.assign(num_cells + 1, 0);
    std::vector<uint32_t> cell_of(n);
    for (size_t i = 0; i < n; ++i) {
      cell_of[i] = uint32_t(CellIndex(Position(positions, i)));
      ++start_[cell_of[i] + 1];
    }
    for (size_t c = 0; c < num_cells; ++c) start_[c + 1] += start_[c];
    items_.resize(n);
    std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < n; ++i) items_[fill[cell_of[i]]++] = uint32_t(i);
  }

  // Calls f(j, squared distance) for every point j with |p_j − p| ≤ r.
  template <typename F>
  void ForEachWithin(const Vec3& p, double r, F&& f) const {
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::max(0, int(std::floor((p[a] - r - lo_[a]) / cell_)));
      hi[a] = std::min(dims_[a] - 1, int(std::floor((p[a] + r - lo_[a]) / cell_)));
      if (lo[a] > hi[a]) return;
    }
    double r2 = r * r;
    for (int z = lo[2]; z <= hi[2]; ++z) {
      for (int y = lo[1]; y <= hi[1]; ++y) {
        for (int x = lo[0]; x <= hi[0]; ++x) {
          size_t c = (size_t(z) * dims_[1] + y) * dims_[0] + x;
          for (uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
            uint32_t j = items_[k];
            double d2 = (Position(positions_, j) - p).squaredNorm();
            if (d2 <= r2) f(j, d2);
          }
        }
      }
    }
  }

 private:
  size_t CellIndex(const Vec3& p) const {
    int c[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = std::clamp(int(std::floor((p[a] - lo_[a]) / cell_)), 0, dims_[a] - 1);
    }
    return (size_t(c[2]) * dims_[1] + c[1]) * dims_[0] + c[0];
  }

  const std::vector<double>& positions_;
  Vec3 lo_;
  double cell_ = 1;
  int dims_[3] = {1, 1, 1};
  std::vector<uint32_t> start_;
  std::vector<uint32_t> items_;
};

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

double MedianNearestNeighbourDistance(const std::vector<double>& positions) {
  size_t n = positions.size() / 3;
  if (n < 2) return 0;
  Vec3 lo = Position(positions, 0), hi = lo;
  for (size_t i = 1; i < n; ++i) {
    lo = lo.cwiseMin(Position(positions, i));
    hi = hi.cwiseMax(Position(positions, i));
  }
  double diag = (hi - lo).norm();
  if (diag <= 0) return 0;
  // The spacing of n points spread over a surface of that extent: a first guess for the cell.
  double guess = std::max(diag / std::sqrt(double(n)), diag * 1e-6);
  PointGrid grid(positions, guess);
  std::vector<double> nearest(n);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) {
      Vec3 p = Position(positions, i);
      double best2 = std::numeric_limits<double>::infinity();
      for (double radius = guess;; radius *= 2) {
        grid.ForEachWithin(p, radius, [&](uint32_t j, double d2) {
          if (j != i) best2 = std::min(best2, d2);
        });
        if (std::isfinite(best2) || radius > 2 * diag) break;
      }
      nearest[i] = std::sqrt(best2);
    }
  });
  std::nth_element(nearest.begin(), nearest.begin() + n / 2, nearest.end());
  return nearest[n / 2];
}

// --- the stage --------------------------------------------------------------------------------

namespace {

// Closure edges found from one source, in ascending dst order.
struct SourceClosure {
  std::vector<uint32_t> dst;
  std::vector<double> energy, length;
  std::vector<uint32_t> via_count;
  std::vector<uint32_t> via;
};

// Per-thread Dijkstra buffers, reset through `touched` after every search.
struct DijkstraWorkspace {
  std::vector<double> cost;
  std::vector<uint32_t> pred;
  std::vector<uint8_t> settled;
  std::vector<uint32_t> touched;
  std::vector<std::pair<double, uint32_t>> heap;
  void Init(size_t n) {
    if (cost.size() == n) return;
    cost.assign(n, std::numeric_limits<double>::infinity());
    pred.assign(n, UINT32_MAX);
    settled.assign(n, 0);
  }
  void Reset() {
    for (uint32_t v : touched) {
      cost[v] = std::numeric_limits<double>::infinity();
      pred[v] = UINT32_MAX;
      settled[v] = 0;
    }
    touched.clear();
    heap.clear();
  }
};

}  // namespace

GraphData RunGraph(const GraphOptions& options, const SurfaceData& surface,
                   const ViewpointsData& viewpoints) {
  options.Check();
  auto t_start = std::chrono::steady_clock::now();
  const std::vector<double>& pos = viewpoints.positions;
  const size_t n = viewpoints.num_viewpoints();
  if (n >= UINT32_MAX) throw InputError("viewpoints: too many viewpoints for u32 indices");
  const EnergyCoefficients coeff = options.Coefficients();
  auto P = [&](size_t i) { return Position(pos, i); };

  GraphData g;
  g.energy_model = options.energy_model;
  g.c_h_j_per_m = coeff.c_h_j_per_m;
  g.c_up_j_per_m = coeff.c_up_j_per_m;
  g.c_down_j_per_m = coeff.c_down_j_per_m;
  g.clearance = options.clearance;

  double median_spacing = MedianNearestNeighbourDistance(pos);
  double r_a =
      options.adjacency_radius ? *options.adjacency_radius : kAutoAdjacencyFactor * median_spacing;
  double r_c = options.path_closure_radius ? *options.path_closure_radius : 2 * r_a;
  if (!options.adjacency_radius && n > 1 && r_a <= 0) {
    spdlog::warn("adjacency_radius auto: the viewpoints have no spacing (all at one point); only "
                 "start links are made. Give --adjacency_radius in metres.");
  }
  g.adjacency_radius = r_a;
  g.path_closure_radius = r_c;
  spdlog::info(
      "{} viewpoints, median spacing {:.2f} m, adjacency radius {:.2f} m{}, clearance "
      "{:.2f} m, closure radius {:.2f} m, energy {} (c_h {:.3f}, c_up {:.3f}, c_down "
      "{:.3f} J/m)",
      n, median_spacing, r_a, options.adjacency_radius ? "" : " (auto)", options.clearance, r_c,
      options.energy_model, coeff.c_h_j_per_m, coeff.c_up_j_per_m, coeff.c_down_j_per_m);

  SegmentClearance scene(surface.vertices, surface.faces);

  // A viewpoint closer to the mesh than the clearance (a takeoff point near the ground, a
  // user's mandatory point) could have no edge at all: within kTightZone x clearance of it, its
  // edges need keep only 0.9 x its own distance to the mesh; farther on, the full clearance.
  std::vector<double> required(n, options.clearance);
  if (options.clearance > 0) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t i = r.begin(); i != r.end(); ++i) {
                          double d = scene.PointDistance(P(i), options.clearance);
                          if (d < options.clearance) required[i] = 0.9 * d;
                        }
                      });
  }
  size_t tight = 0;
  for (size_t i = 0; i < n; ++i) tight += required[i] < options.clearance;
  if (tight > 0) {
    spdlog::warn(
        "{} viewpoint(s) lie closer than the clearance {:.2f} m to the mesh{}; near them "
        "their edges keep 0.9 x their own distance",
        tight, options.clearance, required[0] < options.clearance ? " (the start too)" : "");
  }
  const double zone_m = kTightZone * options.clearance;
  auto clear_pair = [&](size_t i, size_t j) {
    Vec3 a = P(i), b = P(j);
    bool tight_a = required[i] < options.clearance, tight_b = required[j] < options.clearance;
    if (!tight_a && !tight_b) return scene.Clear(a, b, options.clearance);
    // Fractions of the segment in a's and b's zones (split at the middle when both are tight).
    double z = zone_m / std::max((b - a).norm(), 1e-12);
    double cap = tight_a && tight_b ? 0.5 : 1.0;
    double fa = tight_a ? std::min(cap, z) : 0.0, fb = tight_b ? std::min(cap, z) : 0.0;
    Vec3 pa = a + (b - a) * fa, pb = b + (a - b) * fb;
    if (fa > 0 && !scene.Clear(a, pa, required[i])) return false;
    if (fb > 0 && !scene.Clear(pb, b, required[j])) return false;
    if (fa + fb < 1 && !scene.Clear(pa, pb, options.clearance)) return false;
    return true;
  };

  // 1. Adjacency: every unordered pair within r_a tested once, both directions kept.
  auto t_adj = std::chrono::steady_clock::now();
  std::vector<std::vector<uint32_t>> up(n);  // up[i]: clear j > i
  std::vector<uint64_t> tested(n, 0);
  if (r_a > 0 && n > 1) {
    PointGrid grid(pos, r_a);
    Progress progress("graph adjacency", n, "viewpoints");
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16),
                      [&](const tbb::blocked_range<size_t>& r) {
                        std::vector<uint32_t> candidates;
                        for (size_t i = r.begin(); i != r.end(); ++i) {
                          candidates.clear();
                          grid.ForEachWithin(P(i), r_a, [&](uint32_t j, double) {
                            if (j > i) candidates.push_back(j);
                          });
                          std::sort(candidates.begin(), candidates.end());
                          tested[i] = candidates.size();
                          for (uint32_t j : candidates) {
                            if (clear_pair(i, j)) up[i].push_back(j);
                          }
                          progress.Add();
                        }
                      });
    progress.Finish();
  }
  std::vector<std::vector<uint32_t>> adj(n);
  uint64_t pairs_tested = 0, pairs_clear = 0;
  for (size_t i = 0; i < n; ++i) {
    pairs_tested += tested[i];
    pairs_clear += up[i].size();
    for (uint32_t j : up[i]) {
      adj[i].push_back(j);
      adj[j].push_back(uint32_t(i));
    }
    std::vector<uint32_t>().swap(up[i]);
  }
  double adjacency_seconds = Seconds(t_adj);

  // 2. The homes' links (SPEC 2.4, 2.7): the start and every extra home of /viewpoints/homes is
  // linked to its `start_links` nearest collision-free viewpoints at any distance (not to other
  // homes: they take no photos), both directions.
  std::vector<uint8_t> is_home(n, 0);
  for (uint32_t h : viewpoints.homes) {
    if (h >= n) throw InputError("viewpoints: home index " + std::to_string(h) + " is out of range");
    is_home[h] = 1;
  }
  std::vector<uint32_t> homes;  // distinct, in the file's order (0 first)
  for (uint32_t h : viewpoints.homes)
    if (std::find(homes.begin(), homes.end(), h) == homes.end()) homes.push_back(h);
  if (homes.empty() || homes[0] != 0) homes.insert(homes.begin(), 0), is_home[0] = 1;
  uint64_t start_links = 0, start_links_new = 0, home_links = 0, home_links_new = 0;
  for (uint32_t h : homes) {
    if (n <= 1 || options.start_links <= 0) break;
    std::vector<uint32_t> order;
    order.reserve(n - 1);
    for (size_t k = 0; k < n; ++k)
      if (k != h && !is_home[k]) order.push_back(uint32_t(k));
    std::vector<double> d2(n);
    for (size_t j = 0; j < n; ++j) d2[j] = (P(j) - P(h)).squaredNorm();
    std::sort(order.begin(), order.end(),
              [&](uint32_t a, uint32_t b) { return d2[a] != d2[b] ? d2[a] < d2[b] : a < b; });
    const size_t batch = 64;
    std::vector<uint8_t> clear(batch);
    std::vector<uint32_t> linked;
    for (size_t b0 = 0; b0 < order.size() && linked.size() < size_t(options.start_links);
         b0 += batch) {
      size_t b1 = std::min(order.size(), b0 + batch);
      tbb::parallel_for(size_t(b0), b1, [&](size_t k) {
        uint32_t j = order[k];
        bool known = std::binary_search(adj[h].begin(), adj[h].end(), j);
        clear[k - b0] = known || clear_pair(h, j);
      });
      for (size_t k = b0; k < b1 && linked.size() < size_t(options.start_links); ++k) {
        if (clear[k - b0]) linked.push_back(order[k]);
      }
    }
    uint64_t added = 0;
    for (uint32_t j : linked) {
      if (std::binary_search(adj[h].begin(), adj[h].end(), j)) continue;
      ++added;
      adj[h].insert(std::lower_bound(adj[h].begin(), adj[h].end(), j), j);
      adj[j].insert(std::lower_bound(adj[j].begin(), adj[j].end(), h), h);
    }
    (h == 0 ? start_links : home_links) += linked.size();
    (h == 0 ? start_links_new : home_links_new) += added;
    if (linked.size() < size_t(options.start_links)) {
      if (h == 0) {
        spdlog::warn("the start has only {} collision-free link(s) of the {} asked for",
                     linked.size(), options.start_links);
      } else {
        spdlog::warn("home {} has only {} collision-free link(s) of the {} asked for", h,
                     linked.size(), options.start_links);
      }
    }
  }

  // 2b. Component links: groups of viewpoints farther apart than the radius (scattered
  // buildings) are joined by their shortest collision-free segments, layer by layer (each layer a
  // spanning forest over the components, endpoints not reused), so that a tour can go in on one
  // link and come back on another.
  uint64_t components_before = 0, component_links_added = 0;
  if (options.component_links > 0 && n > 1) {
    std::vector<uint32_t> comp(n, UINT32_MAX);
    uint32_t num_comp = 0;
    std::vector<uint32_t> stack;
    for (size_t s0 = 0; s0 < n; ++s0) {
      if (comp[s0] != UINT32_MAX) continue;
      comp[s0] = num_comp;
      stack.assign(1, uint32_t(s0));
      while (!stack.empty()) {
        uint32_t u = stack.back();
        stack.pop_back();
        for (uint32_t v : adj[u]) {
          if (comp[v] == UINT32_MAX) comp[v] = num_comp, stack.push_back(v);
        }
      }
      ++num_comp;
    }
    components_before = num_comp;
    if (num_comp > 1) {
      std::vector<uint32_t> comp_size(num_comp, 0);
      for (size_t i = 0; i < n; ++i) ++comp_size[comp[i]];
      uint32_t largest = uint32_t(
          std::max_element(comp_size.begin(), comp_size.end()) - comp_size.begin());
      Vec3 lo = P(0), hi = P(0);
      for (size_t i = 1; i < n; ++i) lo = lo.cwiseMin(P(i)), hi = hi.cwiseMax(P(i));
      double diag = (hi - lo).norm();
      double cell = r_a > 0 ? r_a : std::max(median_spacing, 1.0);
      PointGrid grid(pos, cell);
      constexpr size_t kCandidates = 16;
      struct Candidate {
        double d2;
        uint32_t i, j;  // i < j
        bool operator<(const Candidate& o) const {
          return d2 != o.d2 ? d2 < o.d2 : (i != o.i ? i < o.i : j < o.j);
        }
        bool operator==(const Candidate& o) const { return i == o.i && j == o.j; }
      };
      std::unordered_map<uint64_t, uint8_t> clear_cache;  // i * n + j (i < j) -> segment clear
      std::vector<uint8_t> endpoint_used(n, 0);
      // A viewpoint alone in its group may carry several links (the tour passes through it);
      // in a larger group each layer's links need ends of their own, or the group would hang
      // on a single viewpoint.
      auto reusable = [&](uint32_t v) { return !endpoint_used[v] || comp_size[comp[v]] == 1; };
      std::vector<uint32_t> label(n);
      std::vector<std::vector<std::pair<double, uint32_t>>> nearest(n);
      for (long long layer = 0; layer < options.component_links; ++layer) {
        std::vector<uint32_t> parent(num_comp);
        for (uint32_t c = 0; c < num_comp; ++c) parent[c] = c;
        auto find = [&](uint32_t c) {
          while (parent[c] != c) c = parent[c] = parent[parent[c]];
          return c;
        };
        std::vector<uint32_t> used_now;
        // Borůvka-like rounds: every group still apart proposes its nearest viewpoints in other
        // groups; the proposals are taken shortest first (Kruskal); repeat until one group is
        // left or no proposal is clear.
        for (int round = 0; round < 64; ++round) {
          for (size_t i = 0; i < n; ++i) label[i] = find(comp[i]);
          std::vector<uint32_t> label_size(num_comp, 0);
          for (size_t i = 0; i < n; ++i) ++label_size[label[i]];
          uint32_t big = uint32_t(std::max_element(label_size.begin(), label_size.end()) -
                                  label_size.begin());
          if (label_size[big] == n) break;
          tbb::parallel_for(
              tbb::blocked_range<size_t>(0, n, 16), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                  auto& out = nearest[i];
                  out.clear();
                  if (label[i] == big || !reusable(uint32_t(i))) continue;
                  for (double radius = cell;; radius *= 2) {
                    out.clear();
                    grid.ForEachWithin(P(i), radius, [&](uint32_t j, double d2) {
                      if (label[j] != label[i] && reusable(j)) out.emplace_back(d2, j);
                    });
                    if (out.size() >= kCandidates || radius > 2 * diag) break;
                  }
                  size_t keep = std::min(out.size(), kCandidates);
                  std::partial_sort(out.begin(), out.begin() + keep, out.end());
                  out.resize(keep);
                }
              });
          std::vector<Candidate> candidates;
          for (size_t i = 0; i < n; ++i) {
            for (auto [d2, j] : nearest[i]) {
              candidates.push_back({d2, std::min(uint32_t(i), j), std::max(uint32_t(i), j)});
            }
          }
          std::sort(candidates.begin(), candidates.end());
          candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
          auto key = [&](const Candidate& c) { return uint64_t(c.i) * n + c.j; };
          std::vector<size_t> todo;
          for (size_t k = 0; k < candidates.size(); ++k) {
            if (!clear_cache.count(key(candidates[k]))) todo.push_back(k);
          }
          std::vector<uint8_t> result(todo.size(), 0);
          tbb::parallel_for(size_t(0), todo.size(), [&](size_t t) {
            result[t] = clear_pair(candidates[todo[t]].i, candidates[todo[t]].j);
          });
          for (size_t t = 0; t < todo.size(); ++t) clear_cache[key(candidates[todo[t]])] = result[t];
          size_t added = 0;
          for (const Candidate& c : candidates) {
            if (!clear_cache[key(c)]) continue;
            if (std::binary_search(adj[c.i].begin(), adj[c.i].end(), c.j)) continue;
            uint32_t a = find(comp[c.i]), b = find(comp[c.j]);
            if (a == b) continue;
            parent[std::max(a, b)] = std::min(a, b);
            adj[c.i].insert(std::lower_bound(adj[c.i].begin(), adj[c.i].end(), c.j), c.j);
            adj[c.j].insert(std::lower_bound(adj[c.j].begin(), adj[c.j].end(), c.i), c.i);
            used_now.push_back(c.i);
            used_now.push_back(c.j);
            ++component_links_added;
            ++added;
          }
          if (added == 0) break;
        }
        if (used_now.empty()) break;
        for (uint32_t v : used_now) endpoint_used[v] = 1;
      }
      spdlog::info("{} separate groups of viewpoints; joined by {} component link(s)", num_comp,
                   component_links_added);
    }
  }

  // 3. Keep what some home can reach and return to (SPEC 2.4, 2.7): the strongly connected
  // components of the homes, by a forward and a backward search from each home not already kept
  // by an earlier one (a kept home lies in that home's component).
  std::vector<std::vector<uint32_t>> radj(n);
  for (size_t i = 0; i < n; ++i) {
    for (uint32_t j : adj[i]) radj[j].push_back(uint32_t(i));
  }
  auto reach = [&](const std::vector<std::vector<uint32_t>>& graph, uint32_t from) {
    std::vector<uint8_t> seen(n, 0);
    std::vector<uint32_t> stack{from};
    seen[from] = 1;
    while (!stack.empty()) {
      uint32_t u = stack.back();
      stack.pop_back();
      for (uint32_t v : graph[u]) {
        if (!seen[v]) seen[v] = 1, stack.push_back(v);
      }
    }
    return seen;
  };
  g.kept.assign(n, 0);
  std::vector<uint8_t> kept_by_start;
  for (uint32_t h : homes) {
    if (g.kept[h]) continue;
    std::vector<uint8_t> forward = reach(adj, h), backward = reach(radj, h);
    for (size_t i = 0; i < n; ++i) {
      if (forward[i] && backward[i]) g.kept[i] = 1;
    }
    if (h == 0) kept_by_start = g.kept;
  }
  std::vector<std::vector<uint32_t>>().swap(radj);
  size_t dropped = 0, kept_from_start = 0, kept_only_by_homes = 0;  // the last: homes not counted
  for (size_t i = 0; i < n; ++i) {
    dropped += !g.kept[i];
    kept_from_start += kept_by_start[i];
    kept_only_by_homes += g.kept[i] && !kept_by_start[i] && !is_home[i];
  }
  size_t dropped_mandatory = 0;
  for (uint32_t t : viewpoints.mandatory) dropped_mandatory += !g.kept[t];
  for (size_t i = 0; i < n; ++i) {
    if (!g.kept[i]) {
      std::vector<uint32_t>().swap(adj[i]);
      continue;
    }
    adj[i].erase(
        std::remove_if(adj[i].begin(), adj[i].end(), [&](uint32_t j) { return !g.kept[j]; }),
        adj[i].end());
  }
  if (homes.size() > 1) {
    spdlog::info("homes: {} extra home(s) with {} link(s); {} viewpoint(s) kept only thanks to "
                 "them (not joined to the start both ways); still dropped: {} of {}",
                 homes.size() - 1, home_links, kept_only_by_homes, dropped, n);
  } else {
    spdlog::info("dropped {} of {} viewpoints not reachable from the start (or unable to return)",
                 dropped, n);
  }
  if (dropped_mandatory > 0) {
    spdlog::warn(
        "{} mandatory viewpoint(s) dropped: no collision-free path joins them to {}",
        dropped_mandatory, homes.size() > 1 ? "a home" : "the start");
  }

  // The adjacency as flat CSR with its energies: the direct edges of the output, and what the
  // Dijkstra searches relax (the same doubles, so closure sums re-add exactly).
  std::vector<uint64_t> adj_ptr(n + 1, 0);
  for (size_t i = 0; i < n; ++i) adj_ptr[i + 1] = adj_ptr[i] + adj[i].size();
  std::vector<uint32_t> adj_dst(adj_ptr[n]);
  std::vector<double> adj_energy(adj_ptr[n]);
  for (size_t i = 0; i < n; ++i) {
    std::copy(adj[i].begin(), adj[i].end(), adj_dst.begin() + adj_ptr[i]);
    for (uint64_t k = adj_ptr[i]; k < adj_ptr[i + 1]; ++k) {
      adj_energy[k] = coeff.Energy(P(i), P(adj_dst[k]));
    }
  }
  std::vector<std::vector<uint32_t>>().swap(adj);
  auto adjacent = [&](size_t i, uint32_t j) {
    return std::binary_search(adj_dst.begin() + adj_ptr[i], adj_dst.begin() + adj_ptr[i + 1], j);
  };

  // 4. Closure edges: the cheapest path (Dijkstra on energy) to every kept viewpoint within r_c
  // that is not adjacent.
  auto t_closure = std::chrono::steady_clock::now();
  std::vector<SourceClosure> closure(n);
  std::vector<uint32_t> closure_targets(n, 0);  // non-adjacent kept pairs within r_c, per source
  std::vector<uint32_t> closure_settled(n, 0);  // viewpoints each search settled
  if (r_c > 0 && n > 1) {
    PointGrid grid(pos, r_c);
    const double detour = options.closure_max_detour;
    tbb::enumerable_thread_specific<DijkstraWorkspace> workspaces;
    Progress progress("graph closure", n, "viewpoints");
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n, 8), [&](const tbb::blocked_range<size_t>& r) {
          DijkstraWorkspace& ws = workspaces.local();
          ws.Init(n);
          std::vector<uint32_t> targets;
          std::vector<std::pair<double, uint32_t>> limits;  // (energy limit, target), descending
          for (size_t i = r.begin(); i != r.end(); ++i) {
            progress.Add();
            if (!g.kept[i]) continue;
            targets.clear();
            grid.ForEachWithin(P(i), r_c, [&](uint32_t j, double) {
              if (j != i && g.kept[j] && !adjacent(i, j)) {
                targets.push_back(j);
              }
            });
            if (targets.empty()) continue;
            std::sort(targets.begin(), targets.end());
            // The search ends when every target is settled, or when the cost passes the largest
            // limit among the targets still open.
            limits.clear();
            for (uint32_t t : targets) limits.emplace_back(detour * coeff.Energy(P(i), P(t)), t);
            std::sort(limits.begin(), limits.end(), std::greater<>());
            size_t top = 0;
            size_t open_targets = targets.size();
            for (uint32_t t : targets) ws.settled[t] = 2, ws.touched.push_back(t);  // 2 = target
            auto push = [&](uint32_t v, double c, uint32_t from) {
              if (c < ws.cost[v]) {
                if (ws.cost[v] == std::numeric_limits<double>::infinity() && ws.settled[v] == 0) {
                  ws.touched.push_back(v);
                }
                ws.cost[v] = c;
                ws.pred[v] = from;
                ws.heap.emplace_back(c, v);
                std::push_heap(ws.heap.begin(), ws.heap.end(), std::greater<>());
              }
            };
            push(uint32_t(i), 0.0, UINT32_MAX);
            while (!ws.heap.empty() && open_targets > 0) {
              std::pop_heap(ws.heap.begin(), ws.heap.end(), std::greater<>());
              auto [c, u] = ws.heap.back();
              ws.heap.pop_back();
              if (c > ws.cost[u] || ws.settled[u] == 1 || ws.settled[u] == 3) continue;
              if (c > limits[top].first) break;
              if (ws.settled[u] == 2) --open_targets;
              ws.settled[u] = ws.settled[u] == 2 ? 3 : 1;  // 3 = settled target
              ++closure_settled[i];
              while (top + 1 < limits.size() && ws.settled[limits[top].second] == 3) ++top;
              for (uint64_t k = adj_ptr[u]; k < adj_ptr[u + 1]; ++k) {
                uint32_t v = adj_dst[k];
                if (ws.settled[v] == 1 || ws.settled[v] == 3) continue;
                push(v, c + adj_energy[k], u);
              }
            }
            closure_targets[i] = targets.size();
            SourceClosure& out = closure[i];
            std::vector<uint32_t> path;
            for (uint32_t t : targets) {
              if (ws.settled[t] != 3 || ws.cost[t] > detour * coeff.Energy(P(i), P(t))) continue;
              path.clear();
              for (uint32_t v = t; v != UINT32_MAX; v = ws.pred[v]) path.push_back(v);
              std::reverse(path.begin(), path.end());  // i ... t
              double length = 0;
              for (size_t k = 0; k + 1 < path.size(); ++k)
                length += (P(path[k + 1]) - P(path[k])).norm();
              out.dst.push_back(t);
              out.energy.push_back(ws.cost[t]);
              out.length.push_back(length);
              out.via_count.push_back(uint32_t(path.size() - 2));
              out.via.insert(out.via.end(), path.begin() + 1, path.end() - 1);
            }
            ws.Reset();
          }
        });
    progress.Finish();
  }
  double closure_seconds = Seconds(t_closure);

  // 5. CSR, dst ascending per source: direct and closure edges are disjoint sets.
  g.src_ptr.assign(n + 1, 0);
  g.via_ptr.assign(1, 0);
  uint64_t closure_edges = 0, via_total = 0, closure_pairs = 0, settled_total = 0;
  for (size_t i = 0; i < n; ++i) {
    closure_pairs += closure_targets[i];
    settled_total += closure_settled[i];
    const SourceClosure& c = closure[i];
    uint64_t a = adj_ptr[i], a_end = adj_ptr[i + 1];
    size_t b = 0, via_pos = 0;
    while (a < a_end || b < c.dst.size()) {
      bool take_direct = b == c.dst.size() || (a < a_end && adj_dst[a] < c.dst[b]);
      if (take_direct) {
        uint32_t j = adj_dst[a];
        g.dst.push_back(j);
        g.energy.push_back(adj_energy[a]);
        g.length.push_back((P(j) - P(i)).norm());
        ++a;
      } else {
        g.dst.push_back(c.dst[b]);
        g.energy.push_back(c.energy[b]);
        g.length.push_back(c.length[b]);
        g.via.insert(g.via.end(), c.via.begin() + via_pos,
                     c.via.begin() + via_pos + c.via_count[b]);
        via_pos += c.via_count[b];
        ++b;
        ++closure_edges;
      }
      g.via_ptr.push_back(g.via.size());
    }
    via_total += c.via.size();
    g.src_ptr[i + 1] = g.dst.size();
  }
  std::vector<SourceClosure>().swap(closure);

  size_t kept = n - dropped;
  double seconds = Seconds(t_start);
  uint64_t edges = g.dst.size();
  if (r_c > 0) {
    spdlog::info(
        "closure: {} of {} non-adjacent pairs within {:.2f} m got a path edge (the rest "
        "cost more than {} x the straight line), {:.2f} intermediate viewpoints each on "
        "average",
        closure_edges, closure_pairs, r_c, options.closure_max_detour,
        closure_edges > 0 ? double(via_total) / double(closure_edges) : 0.0);
  }
  spdlog::info(
      "{} edges ({} direct, {} closure, {} start links, {} home links), {} pairs tested, "
      "{:.1f} s ({:.0f} edges/s)",
      edges, edges - closure_edges, closure_edges, start_links, home_links, pairs_tested, seconds,
      seconds > 0 ? edges / seconds : 0.0);
  g.stats = {
      {"viewpoints", double(n)},
      {"kept", double(kept)},
      {"dropped", double(dropped)},
      {"dropped_mandatory", double(dropped_mandatory)},
      {"edges", double(edges)},
      {"direct_edges", double(edges - closure_edges)},
      {"closure_edges", double(closure_edges)},
      {"closure_via_total", double(via_total)},
      {"closure_pairs", double(closure_pairs)},
      {"closure_settled_total", double(settled_total)},
      {"closure_pairs_over_detour", double(closure_pairs - closure_edges)},
      {"start_links", double(start_links)},
      {"start_links_beyond_radius", double(start_links_new)},
      {"homes", double(homes.size())},
      {"home_links", double(home_links)},
      {"home_links_beyond_radius", double(home_links_new)},
      {"kept_by_start", double(kept_from_start)},
      {"kept_only_by_extra_homes", double(kept_only_by_homes)},
      {"components", double(components_before)},
      {"component_links", double(component_links_added)},
      {"pairs_tested", double(pairs_tested)},
      {"pairs_clear", double(pairs_clear)},
      {"tight_viewpoints", double(tight)},
      {"median_spacing_m", median_spacing},
      {"adjacency_radius_auto", options.adjacency_radius ? 0.0 : 1.0},
      {"closure_max_detour", options.closure_max_detour},
      {"mean_out_degree", kept > 0 ? double(edges) / double(kept) : 0.0},
      {"seconds", RecordedSeconds(seconds)},
      {"adjacency_seconds", RecordedSeconds(adjacency_seconds)},
      {"closure_seconds", RecordedSeconds(closure_seconds)},
  };
  if (options.energy_model == "zeng") {
    const ZengAirframe& z = options.zeng;
    g.stats["zeng_profile_power_w"] = z.ProfilePowerW();
    g.stats["zeng_induced_power_w"] = z.InducedPowerW();
    g.stats["zeng_hover_induced_velocity_m_s"] = z.HoverInducedVelocity();
    g.stats["zeng_hover_power_w"] = z.HoverPowerW();
    g.stats["zeng_level_power_w"] = z.LevelPowerW(z.cruise_speed_m_s);
    g.stats["zeng_climb_power_w"] = z.ClimbPowerW(z.climb_speed_m_s);
    g.stats["zeng_descent_power_w"] = z.DescentPowerW(z.descent_speed_m_s);
  }
  return g;
}

void RunGraphStage(const Options& options, const std::string& producer) {
  GraphOptions graph_options = GraphOptionsFrom(options);
  std::string surface_path = options.GetString("surface");
  std::string viewpoints_path = options.GetString("viewpoints");
  std::string output_path = options.GetString("output");
  SurfaceData surface = ReadSurface(surface_path);
  {
    ArtifactReader reader(viewpoints_path, "viewpoints", kSchemaMajor);
    CheckDerivedFrom(reader, "surface", surface_path);
  }
  ViewpointsData viewpoints = ReadViewpoints(viewpoints_path);
  GraphData graph = RunGraph(graph_options, surface, viewpoints);
  ArtifactHeader header;
  header.producer = producer;
  header.params = options.OutputParams();
  header.inputs = nlohmann::json::array(
      {InputEntry("surface", surface_path), InputEntry("viewpoints", viewpoints_path)});
  WriteGraph(output_path, header, graph);
  spdlog::info("wrote {}", output_path);
}

}  // namespace viewtour
