// The flight path of a solution (SPEC §4): the tour from the start and back to it, closure edges
// expanded through their intermediate viewpoints (transit waypoints, no photos), and the photos
// of each stop as one hover with a sequence of (heading, gimbal pitch, shot) actions.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/artifacts.h"

namespace viewtour {

struct PhotoAction {
  uint32_t photo = 0;       // index into the solution's photo list (flight order)
  uint32_t sequence = 0;    // 1, 2, ... over the whole flight
  uint16_t direction = 0;   // direction index a
  double yaw_deg = 0;       // our convention: 0 = +X, counter-clockwise (local frame)
  double pitch_deg = 0;     // gimbal pitch, negative down, -90 nadir
  double heading_deg = 0;   // true heading, 0 = north, clockwise, [0, 360) (set by geo-reference)
};

enum class WaypointKind { kStart, kStop, kTransit, kReturn };
const char* WaypointKindName(WaypointKind kind);

struct FlightWaypoint {
  WaypointKind kind = WaypointKind::kStop;
  uint32_t viewpoint = 0;
  std::array<double, 3> local{0, 0, 0};  // local mesh frame, metres
  int leg = -1;                           // the tour leg that reaches it (-1 for the start)
  std::vector<PhotoAction> photos;        // empty for transit and return waypoints
  // Filled by geo-referencing (lat/lon only when a geo-reference exists):
  double lat_deg = 0, lon_deg = 0;
  double alt_m = 0;             // absolute height (source vertical datum), see docs/export.md
  double height_rel_m = 0;      // height above the takeoff point
  double heading_deg = 0;       // aircraft heading at the waypoint (first photo, or travel)
  double travel_yaw_deg = 0;    // our yaw of the direction to the next waypoint
};

struct FlightLeg {
  uint32_t from = 0, to = 0;  // viewpoints (a tour edge)
  double energy_j = 0;        // graph energy of the edge
  double length_m = 0;        // graph length of the edge (closure edges: the path length)
  uint32_t via_count = 0;     // intermediate viewpoints flown through
};

struct Flight {
  std::vector<FlightWaypoint> waypoints;  // start, ..., return to the start
  std::vector<FlightLeg> legs;            // one per tour edge, s + 1 (0 for a tour of v0 alone)
  std::array<double, 3> takeoff{0, 0, 0}; // ground point under the start (local)
  size_t num_photos = 0;
  double energy_j = 0;         // sum of leg energies
  double graph_length_m = 0;   // sum of leg lengths from graph.h5
  double path_length_m = 0;    // 3D length of the expanded polyline
  size_t num_transit = 0;
};

// Builds the flight; throws InputError naming `solution_file` when the solution does not fit
// the viewpoints/graph (index out of range, a leg that is not a graph edge, a photo at a
// viewpoint off the tour).
Flight BuildFlight(const ViewpointsData& viewpoints, const GraphData& graph,
                   const SolutionData& solution, const std::string& solution_file);

}  // namespace viewtour
