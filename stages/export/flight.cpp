#include "stages/export/flight.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <queue>
#include <tuple>

#include "common/error.h"

namespace viewtour {

const char* WaypointKindName(WaypointKind kind) {
  switch (kind) {
    case WaypointKind::kStart: return "start";
    case WaypointKind::kStop: return "stop";
    case WaypointKind::kTransit: return "transit";
    case WaypointKind::kReturn: return "return";
  }
  return "?";
}

const char* LegKindName(LegKind kind) {
  switch (kind) {
    case LegKind::kOut: return "out";
    case LegKind::kBetween: return "between";
    case LegKind::kBack: return "back";
  }
  return "?";
}

std::optional<std::vector<size_t>> CheapestPathEdges(const GraphData& g, uint32_t from,
                                                     uint32_t to) {
  const size_t n = g.src_ptr.empty() ? 0 : g.src_ptr.size() - 1;
  if (from >= n || to >= n) return std::nullopt;
  if (from == to) return std::vector<size_t>{};
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Label of a viewpoint: (energy, edges, predecessor viewpoint), compared lexicographically.
  std::vector<double> dist(n, kInf);
  std::vector<uint32_t> hops(n, 0), pred(n, UINT32_MAX);
  std::vector<size_t> pred_edge(n, SIZE_MAX);
  std::vector<uint8_t> done(n, 0);
  using Entry = std::tuple<double, uint32_t, uint32_t>;  // energy, edges, viewpoint
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  dist[from] = 0;
  queue.emplace(0.0, 0u, from);
  while (!queue.empty()) {
    auto [d, h, u] = queue.top();
    queue.pop();
    if (done[u] || d != dist[u] || h != hops[u]) continue;
    done[u] = 1;
    if (u == to) break;
    // Only the ends may be viewpoints the graph dropped.
    if (u != from && !g.kept.empty() && !g.kept[u]) continue;
    for (uint64_t e = g.src_ptr[u]; e < g.src_ptr[u + 1]; ++e) {
      const uint32_t v = g.dst[e];
      if (done[v]) continue;
      const double nd = d + g.energy[e];
      const uint32_t nh = h + 1;
      if (std::tie(nd, nh, u) < std::tie(dist[v], hops[v], pred[v])) {
        dist[v] = nd;
        hops[v] = nh;
        pred[v] = u;
        pred_edge[v] = static_cast<size_t>(e);
        queue.emplace(nd, nh, v);
      }
    }
  }
  if (!done[to]) return std::nullopt;
  std::vector<size_t> path;
  for (uint32_t v = to; v != from; v = pred[v]) path.push_back(pred_edge[v]);
  std::reverse(path.begin(), path.end());
  return path;
}

Flight BuildFlight(const ViewpointsData& vp, const GraphData& graph, const SolutionData& sol,
                   const std::string& file) {
  const size_t n = vp.num_viewpoints();
  const size_t num_dirs = vp.num_directions();
  if (graph.src_ptr.size() != n + 1) {
    throw InputError(file + ": graph has " + std::to_string(graph.src_ptr.size() - 1) +
                     " viewpoints, viewpoints.h5 has " + std::to_string(n));
  }
  if (sol.tour.empty()) throw InputError(file + ": /tour is empty, expected the start first");
  auto position = [&](uint32_t k) {
    return std::array<double, 3>{vp.positions[3 * k], vp.positions[3 * k + 1],
                                 vp.positions[3 * k + 2]};
  };
  for (uint32_t k : sol.tour) {
    if (k >= n) {
      throw InputError(file + ": /tour holds viewpoint " + std::to_string(k) +
                       ", expected below " + std::to_string(n) + " (viewpoints.h5)");
    }
  }
  // Photos grouped by viewpoint, keeping flight order.
  std::map<uint32_t, std::vector<uint32_t>> photos_at;
  for (size_t i = 0; i < sol.photo_viewpoint.size(); ++i) {
    uint32_t k = sol.photo_viewpoint[i];
    if (k >= n || sol.photo_direction[i] >= num_dirs) {
      throw InputError(file + ": photo " + std::to_string(i) + " (viewpoint " +
                       std::to_string(k) + ", direction " +
                       std::to_string(sol.photo_direction[i]) + ") is out of range, expected " +
                       std::to_string(n) + " viewpoints and " + std::to_string(num_dirs) +
                       " directions");
    }
    photos_at[k].push_back(static_cast<uint32_t>(i));
  }
  std::vector<uint8_t> on_tour(n, 0);
  for (uint32_t k : sol.tour) {
    if (on_tour[k]) {
      throw InputError(file + ": /tour visits viewpoint " + std::to_string(k) +
                       " twice, expected distinct viewpoints (no viewpoint is a stop of two "
                       "sorties)");
    }
    on_tour[k] = 1;
  }
  for (const auto& [k, list] : photos_at) {
    if (!on_tour[k]) {
      throw InputError(file + ": " + std::to_string(list.size()) + " photo(s) at viewpoint " +
                       std::to_string(k) + ", which is not on the tour");
    }
  }

  // The sorties: home and [first, end) positions in /tour.
  struct Plan { uint32_t home; size_t first, end; };
  std::vector<Plan> plans;
  const size_t tour_size = sol.tour.size();
  if (sol.sortie_home.empty() && sol.sortie_first.empty()) {
    plans.push_back({sol.tour[0], 1, tour_size});  // an older file: one sortie from the start
  } else {
    const size_t S = sol.sortie_home.size();
    if (sol.sortie_first.size() != S + 1) {
      throw InputError(file + ": /sorties/first has " + std::to_string(sol.sortie_first.size()) +
                       " entries, expected " + std::to_string(S + 1) + " (sorties + 1)");
    }
    if (S == 0) {
      if (tour_size != 1) {
        throw InputError(file + ": no sortie in /sorties flies the tour's " +
                         std::to_string(tour_size - 1) + " stops");
      }
      plans.push_back({sol.tour[0], 1, 1});
    }
    if (S > 0 && (sol.sortie_first.front() != 1 || sol.sortie_first.back() != tour_size)) {
      throw InputError(file + ": /sorties/first runs from " +
                       std::to_string(sol.sortie_first.front()) + " to " +
                       std::to_string(sol.sortie_first.back()) + ", expected 1 to " +
                       std::to_string(tour_size) + " (the length of /tour)");
    }
    if (!sol.sortie_energy_j.empty() && sol.sortie_energy_j.size() != S) {
      throw InputError(file + ": /sorties/energy_j has " +
                       std::to_string(sol.sortie_energy_j.size()) + " entries, expected " +
                       std::to_string(S));
    }
    for (size_t k = 0; k < S; ++k) {
      if (sol.sortie_first[k] >= sol.sortie_first[k + 1]) {
        throw InputError(file + ": sortie " + std::to_string(k + 1) +
                         " has no stops (/sorties/first " + std::to_string(sol.sortie_first[k]) +
                         ", then " + std::to_string(sol.sortie_first[k + 1]) +
                         "), expected increasing positions");
      }
      const uint32_t h = sol.sortie_home[k];
      if (std::find(vp.homes.begin(), vp.homes.end(), h) == vp.homes.end()) {
        throw InputError(file + ": sortie " + std::to_string(k + 1) + " takes off at viewpoint " +
                         std::to_string(h) + ", which is not a home of viewpoints.h5 "
                         "(/viewpoints/homes)");
      }
      plans.push_back({h, sol.sortie_first[k], sol.sortie_first[k + 1]});
    }
  }
  // Photos at the start (older single tours may have some) are taken at the start waypoint of
  // the first sortie from it; homes otherwise take none (SPEC 2.7).
  int start_photo_sortie = -1;
  for (size_t k = 0; k < plans.size() && start_photo_sortie < 0; ++k) {
    if (plans[k].home == sol.tour[0]) start_photo_sortie = static_cast<int>(k);
  }
  if (start_photo_sortie < 0 && photos_at.count(sol.tour[0])) {
    throw InputError(file + ": photo(s) at the start " + std::to_string(sol.tour[0]) +
                     ", but no sortie takes off there");
  }

  Flight f;
  f.legs_are_paths = sol.battery_budget_j > 0;
  uint32_t sequence = 0;
  int sortie_index = 0;
  auto add_stop = [&](WaypointKind kind, uint32_t k, int leg) {
    FlightWaypoint w;
    w.kind = kind;
    w.viewpoint = k;
    w.local = position(k);
    w.leg = leg;
    w.sortie = sortie_index;
    const bool photos = kind == WaypointKind::kStop ||
                        (kind == WaypointKind::kStart && k == sol.tour[0] &&
                         sortie_index == start_photo_sortie);
    if (photos) {
      auto it = photos_at.find(k);
      if (it != photos_at.end()) {
        for (uint32_t i : it->second) {
          PhotoAction a;
          a.photo = i;
          a.sequence = ++sequence;
          a.direction = sol.photo_direction[i];
          a.yaw_deg = vp.yaw_deg[a.direction];
          a.pitch_deg = vp.pitch_deg[a.direction];
          w.photos.push_back(a);
        }
      }
    }
    f.num_photos += w.photos.size();
    f.waypoints.push_back(std::move(w));
  };
  auto add_transit = [&](uint32_t k, int leg) {
    if (k >= n) throw InputError(file + ": graph.h5 /graph/via holds viewpoint out of range");
    FlightWaypoint w;
    w.kind = WaypointKind::kTransit;
    w.viewpoint = k;
    w.local = position(k);
    w.leg = leg;
    w.sortie = sortie_index;
    f.waypoints.push_back(w);
    ++f.num_transit;
  };
  auto edge_between = [&](uint32_t a, uint32_t b) -> std::optional<size_t> {
    auto first = graph.dst.begin() + static_cast<long>(graph.src_ptr[a]);
    auto last = graph.dst.begin() + static_cast<long>(graph.src_ptr[a + 1]);
    auto it = std::lower_bound(first, last, b);
    if (it == last || *it != b) return std::nullopt;
    return static_cast<size_t>(it - graph.dst.begin());
  };
  // Flies a -> b (transit waypoints for the intermediate viewpoints); returns the leg index.
  auto add_leg = [&](uint32_t a, uint32_t b, LegKind kind) {
    std::vector<size_t> edges;
    if (kind != LegKind::kBetween && f.legs_are_paths) {
      auto path = CheapestPathEdges(graph, a, b);
      if (!path) {
        throw InputError(file + ": sortie " + std::to_string(sortie_index + 1) + ": no path of "
                         "graph.h5 leads from " + std::to_string(a) + " to " + std::to_string(b) +
                         (kind == LegKind::kOut ? " (home to first stop)" : " (last stop to home)"));
      }
      edges = *path;
    } else {
      auto e = edge_between(a, b);
      if (!e) {
        throw InputError(file + ": the tour flies " + std::to_string(a) + " -> " +
                         std::to_string(b) + ", which is not an edge of graph.h5");
      }
      edges = {*e};
    }
    FlightLeg leg;
    leg.from = a;
    leg.to = b;
    leg.kind = kind;
    leg.sortie = sortie_index;
    const int leg_index = static_cast<int>(f.legs.size());
    uint32_t at = a;
    for (size_t i = 0; i < edges.size(); ++i) {
      const size_t e = edges[i];
      if (i > 0) {
        add_transit(at, leg_index);
        ++leg.via_count;
      }
      leg.energy_j += graph.energy[e];
      leg.length_m += graph.length[e];
      if (!graph.via_ptr.empty()) {
        for (uint64_t v = graph.via_ptr[e]; v < graph.via_ptr[e + 1]; ++v) {
          add_transit(graph.via[v], leg_index);
          ++leg.via_count;
        }
      }
      at = graph.dst[e];
    }
    f.legs.push_back(leg);
    f.energy_j += leg.energy_j;
    f.graph_length_m += leg.length_m;
    FlightSortie& s = f.sorties.back();
    s.energy_j += leg.energy_j;
    s.graph_length_m += leg.length_m;
    s.transit += leg.via_count;
    if (kind == LegKind::kOut) s.out_energy_j = leg.energy_j;
    if (kind == LegKind::kBack) s.back_energy_j = leg.energy_j;
    return leg_index;
  };

  for (size_t k = 0; k < plans.size(); ++k) {
    const Plan& p = plans[k];
    sortie_index = static_cast<int>(k);
    FlightSortie s;
    s.home = p.home;
    auto hit = std::find(vp.homes.begin(), vp.homes.end(), p.home);
    s.home_index = hit == vp.homes.end() ? 0 : static_cast<size_t>(hit - vp.homes.begin());
    if (k < sol.sortie_energy_j.size()) s.recorded_energy_j = sol.sortie_energy_j[k];
    s.first_waypoint = f.waypoints.size();
    s.first_leg = f.legs.size();
    f.sorties.push_back(s);
    const size_t photos_before = f.num_photos;
    add_stop(WaypointKind::kStart, p.home, -1);
    uint32_t prev = p.home;
    for (size_t pos = p.first; pos < p.end; ++pos) {
      const uint32_t stop = sol.tour[pos];
      int leg = add_leg(prev, stop, pos == p.first ? LegKind::kOut : LegKind::kBetween);
      add_stop(WaypointKind::kStop, stop, leg);
      prev = stop;
    }
    if (p.end > p.first) {
      int leg = add_leg(prev, p.home, LegKind::kBack);
      add_stop(WaypointKind::kReturn, p.home, leg);
    }
    FlightSortie& done = f.sorties.back();
    done.stops = p.end - p.first;
    done.photos = f.num_photos - photos_before;
    done.end_waypoint = f.waypoints.size();
    done.end_leg = f.legs.size();
    // Polyline length and the direction of travel, within the sortie.
    for (size_t i = done.first_waypoint; i + 1 < done.end_waypoint; ++i) {
      const auto& a = f.waypoints[i].local;
      const auto& b = f.waypoints[i + 1].local;
      double dx = b[0] - a[0], dy = b[1] - a[1], dz = b[2] - a[2];
      done.path_length_m += std::sqrt(dx * dx + dy * dy + dz * dz);
      f.waypoints[i].travel_yaw_deg =
          (dx == 0 && dy == 0) ? 0.0 : std::atan2(dy, dx) * 180.0 / 3.14159265358979323846;
    }
    if (done.end_waypoint - done.first_waypoint > 1) {
      f.waypoints[done.end_waypoint - 1].travel_yaw_deg =
          f.waypoints[done.end_waypoint - 2].travel_yaw_deg;
    }
    f.path_length_m += done.path_length_m;
  }
  if (f.num_photos != sol.photo_viewpoint.size()) {
    throw Error("internal: flight holds " + std::to_string(f.num_photos) + " photos, solution " +
                std::to_string(sol.photo_viewpoint.size()));
  }
  return f;
}

}  // namespace viewtour
