// The flight path of a solution (SPEC §2.7, §4), as sorties: each takes off at its home, flies
// the out leg (the graph's cheapest path to its first stop; intermediate viewpoints flown without
// photos), its stops (closure edges expanded through their intermediate viewpoints), and the back
// leg to the same home. The photos of each stop are one hover with a sequence of (heading, gimbal
// pitch, shot) actions. A solution without sorties (battery_wh 0, or an older file) is one sortie
// from the start whose legs from and back to it are graph edges: the tour of SPEC §2.5.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "common/artifacts.h"

namespace viewtour {

struct PhotoAction {
  uint32_t photo = 0;       // index into the solution's photo list (flight order)
  uint32_t sequence = 0;    // 1, 2, ... over the whole flight (all sorties)
  uint16_t direction = 0;   // direction index a
  double yaw_deg = 0;       // our convention: 0 = +X, counter-clockwise (local frame)
  double pitch_deg = 0;     // gimbal pitch, negative down, -90 nadir
  double heading_deg = 0;   // true heading, 0 = north, clockwise, [0, 360) (set by geo-reference)
};

// kStart: the sortie's home at takeoff; kReturn: the same home at the end of the sortie.
enum class WaypointKind { kStart, kStop, kTransit, kReturn };
const char* WaypointKindName(WaypointKind kind);

struct FlightWaypoint {
  WaypointKind kind = WaypointKind::kStop;
  uint32_t viewpoint = 0;
  std::array<double, 3> local{0, 0, 0};  // local mesh frame, metres
  int leg = -1;                           // the leg that reaches it (-1 for a sortie's start)
  int sortie = 0;                         // 0-based sortie it belongs to
  std::vector<PhotoAction> photos;        // empty for transit and return waypoints
  // Filled by geo-referencing (lat/lon only when a geo-reference exists):
  double lat_deg = 0, lon_deg = 0;
  double alt_m = 0;             // absolute height (source vertical datum), see docs/export.md
  double height_rel_m = 0;      // height above its sortie's takeoff point
  double heading_deg = 0;       // aircraft heading at the waypoint (first photo, or travel)
  double travel_yaw_deg = 0;    // our yaw of the direction to the next waypoint of the sortie
};

// kOut: home -> first stop; kBetween: stop -> stop; kBack: last stop -> home.
enum class LegKind { kOut, kBetween, kBack };
const char* LegKindName(LegKind kind);

struct FlightLeg {
  uint32_t from = 0, to = 0;  // viewpoints (home or stop)
  double energy_j = 0;        // graph energy (a path: the sum of its edges)
  double length_m = 0;        // graph length (closure edges and paths: the path length)
  uint32_t via_count = 0;     // intermediate viewpoints flown through (transit waypoints)
  int sortie = 0;
  LegKind kind = LegKind::kBetween;
};

struct FlightSortie {
  uint32_t home = 0;        // viewpoint index of its home
  size_t home_index = 0;    // position of the home in /viewpoints/homes
  size_t first_waypoint = 0, end_waypoint = 0;  // [first, end) into Flight::waypoints
  size_t first_leg = 0, end_leg = 0;            // [first, end) into Flight::legs
  size_t stops = 0, photos = 0, transit = 0;
  double energy_j = 0;        // sum of its leg energies (no hover)
  double out_energy_j = 0, back_energy_j = 0;
  double graph_length_m = 0;  // sum of its leg lengths from graph.h5
  double path_length_m = 0;   // 3D length of its expanded polyline
  double recorded_energy_j = std::numeric_limits<double>::quiet_NaN();  // /sorties/energy_j
  // Set by the export (geo-reference): the ground point under the home, where it takes off.
  std::array<double, 3> takeoff{0, 0, 0};
  double takeoff_lat_deg = 0, takeoff_lon_deg = 0, takeoff_alt_m = 0;
};

struct Flight {
  std::vector<FlightWaypoint> waypoints;  // sortie after sortie: start, ..., return
  std::vector<FlightLeg> legs;            // out, between..., back per sortie
  std::vector<FlightSortie> sorties;      // at least one
  std::array<double, 3> takeoff{0, 0, 0}; // the first sortie's takeoff (local)
  size_t num_photos = 0;
  double energy_j = 0;         // sum of leg energies
  double graph_length_m = 0;   // sum of leg lengths from graph.h5
  double path_length_m = 0;    // sum of the sorties' polyline lengths
  size_t num_transit = 0;
  bool legs_are_paths = false; // out/back legs are cheapest paths (battery budget > 0)
};

// The cheapest path from `from` to `to` over graph.h5's directed edges by energy: Dijkstra,
// through kept viewpoints only (the ends may be any), ties broken by fewer edges, then by the
// smaller predecessor viewpoint, so the path is the same on every machine. Returns the edge
// indices in flight order (empty when from == to), nullopt when `to` is unreachable.
// (To be unified with common/instance.h's CheapestPath.)
std::optional<std::vector<size_t>> CheapestPathEdges(const GraphData& graph, uint32_t from,
                                                     uint32_t to);

// Builds the flight; throws InputError naming `solution_file` when the solution does not fit
// the viewpoints/graph (index out of range, a leg that is not a graph edge, a home that is not
// in /viewpoints/homes, inconsistent /sorties, a photo at a viewpoint off the tour, an
// unreachable leg).
Flight BuildFlight(const ViewpointsData& viewpoints, const GraphData& graph,
                   const SolutionData& solution, const std::string& solution_file);

}  // namespace viewtour
