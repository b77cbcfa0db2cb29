// Stage graph (SPEC §2.4): the directed flight graph over the candidate viewpoints. Edges join
// viewpoints within `adjacency_radius` whose straight segment keeps `clearance` from the mesh;
// the start is linked to its `start_links` nearest collision-free viewpoints; closure edges
// (cheapest paths, with their intermediate viewpoints) join pairs within `path_closure_radius`
// that are not adjacent; viewpoints that no home (the start or /viewpoints/homes) can reach and
// return to are dropped; every home is linked like the start.
// Positions in surface.h5's local frame: metres, Z up. Energies in joules. See docs/graph.md.
#pragma once

#include <optional>
#include <string>

#include "common/artifacts.h"
#include "common/options.h"
#include "stages/graph/energy.h"

namespace viewtour {

struct GraphOptions {
  // Metres; unset = auto: kAutoAdjacencyFactor × the median nearest-neighbour spacing.
  std::optional<double> adjacency_radius;
  double clearance = 3.0;     // m, every edge's segment keeps this distance from the mesh
  long long start_links = 4;  // nearest collision-free viewpoints linked to the start
  // Layers of links that join the connected components of the adjacency (scattered buildings):
  // each layer is a spanning forest of the shortest collision-free segments between components,
  // at any distance, with endpoints unused by earlier layers. 0 = SPEC's strict radius rule.
  long long component_links = 2;
  // Metres; unset = auto: 2 × adjacency_radius. 0 = the paper's strict adjacency.
  std::optional<double> path_closure_radius;
  // A closure edge is added only if its cheapest path costs at most this many times the
  // straight-line energy (bounds the Dijkstra searches).
  double closure_max_detour = 2.0;
  std::string energy_model = "measured";  // "measured" or "zeng"
  EnergyCoefficients measured;            // the c_*_j_per_m options (energy_model measured)
  ZengAirframe zeng;                      // the zeng_* options (energy_model zeng)

  // Throws UsageError naming the bad option.
  void Check() const;
  // The linear coefficients in force.
  EnergyCoefficients Coefficients() const;
};

constexpr double kAutoAdjacencyFactor = 2.5;
// Near a viewpoint closer to the mesh than the clearance (within this factor x the clearance
// along the segment), its edges keep only 0.9 x its own distance to the mesh.
constexpr double kTightZone = 2.0;

// Declares every option of the stage (with its defaults) in `options`.
void DeclareGraphOptions(Options& options);
// Reads the parsed registry into the struct (and checks it).
GraphOptions GraphOptionsFrom(const Options& options);

// The median distance from a viewpoint to its nearest other viewpoint (0 when n < 2).
double MedianNearestNeighbourDistance(const std::vector<double>& positions);

// The whole stage without file I/O: TBB-parallel, deterministic for any thread count.
GraphData RunGraph(const GraphOptions& options, const SurfaceData& surface,
                   const ViewpointsData& viewpoints);

// File to file: reads surface.h5 and viewpoints.h5 (checking that the second was made from the
// first), writes graph.h5 with params and inputs.
void RunGraphStage(const Options& options, const std::string& producer);

}  // namespace viewtour
