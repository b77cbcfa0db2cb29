#include "stages/export/flight.h"

#include <algorithm>
#include <cmath>
#include <map>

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

Flight BuildFlight(const ViewpointsData& vp, const GraphData& graph, const SolutionData& sol,
                   const std::string& file) {
  const size_t n = vp.num_viewpoints();
  const size_t num_dirs = vp.num_directions();
  if (graph.src_ptr.size() != n + 1) {
    throw InputError(file + ": graph has " + std::to_string(graph.src_ptr.size() - 1) +
                     " viewpoints, viewpoints.h5 has " + std::to_string(n));
  }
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
                       " twice, expected distinct viewpoints");
    }
    on_tour[k] = 1;
  }
  for (const auto& [k, list] : photos_at) {
    if (!on_tour[k]) {
      throw InputError(file + ": " + std::to_string(list.size()) + " photo(s) at viewpoint " +
                       std::to_string(k) + ", which is not on the tour");
    }
  }

  Flight f;
  uint32_t sequence = 0;
  auto add_stop = [&](WaypointKind kind, uint32_t k, int leg) {
    FlightWaypoint w;
    w.kind = kind;
    w.viewpoint = k;
    w.local = position(k);
    w.leg = leg;
    if (kind != WaypointKind::kReturn) {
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

  add_stop(WaypointKind::kStart, sol.tour[0], -1);
  const size_t stops = sol.tour.size();
  if (stops > 1) {
    for (size_t i = 0; i < stops; ++i) {
      uint32_t a = sol.tour[i], b = sol.tour[(i + 1) % stops];
      auto first = graph.dst.begin() + static_cast<long>(graph.src_ptr[a]);
      auto last = graph.dst.begin() + static_cast<long>(graph.src_ptr[a + 1]);
      auto it = std::lower_bound(first, last, b);
      if (it == last || *it != b) {
        throw InputError(file + ": the tour flies " + std::to_string(a) + " -> " +
                         std::to_string(b) + ", which is not an edge of graph.h5");
      }
      size_t e = static_cast<size_t>(it - graph.dst.begin());
      FlightLeg leg;
      leg.from = a;
      leg.to = b;
      leg.energy_j = graph.energy[e];
      leg.length_m = graph.length[e];
      const int leg_index = static_cast<int>(f.legs.size());
      if (!graph.via_ptr.empty()) {
        for (uint64_t v = graph.via_ptr[e]; v < graph.via_ptr[e + 1]; ++v) {
          uint32_t k = graph.via[v];
          if (k >= n) throw InputError(file + ": graph.h5 /graph/via holds viewpoint out of range");
          FlightWaypoint w;
          w.kind = WaypointKind::kTransit;
          w.viewpoint = k;
          w.local = position(k);
          w.leg = leg_index;
          f.waypoints.push_back(w);
          ++leg.via_count;
          ++f.num_transit;
        }
      }
      f.legs.push_back(leg);
      f.energy_j += leg.energy_j;
      f.graph_length_m += leg.length_m;
      add_stop(i + 1 < stops ? WaypointKind::kStop : WaypointKind::kReturn, b, leg_index);
    }
  }
  for (size_t i = 0; i + 1 < f.waypoints.size(); ++i) {
    const auto& p = f.waypoints[i].local;
    const auto& q = f.waypoints[i + 1].local;
    double dx = q[0] - p[0], dy = q[1] - p[1], dz = q[2] - p[2];
    f.path_length_m += std::sqrt(dx * dx + dy * dy + dz * dz);
    f.waypoints[i].travel_yaw_deg =
        (dx == 0 && dy == 0) ? 0.0 : std::atan2(dy, dx) * 180.0 / 3.14159265358979323846;
  }
  if (f.waypoints.size() > 1) {
    f.waypoints.back().travel_yaw_deg = f.waypoints[f.waypoints.size() - 2].travel_yaw_deg;
  }
  if (f.num_photos != sol.photo_viewpoint.size()) {
    throw Error("internal: flight holds " + std::to_string(f.num_photos) + " photos, solution " +
                std::to_string(sol.photo_viewpoint.size()));
  }
  return f;
}

}  // namespace viewtour
