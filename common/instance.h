// The optimization instance (SPEC §2.5) assembled from viewpoints.h5 + visibility.h5 + graph.h5,
// the solution representation, and the one shared evaluator. Every solver reports through
// Evaluate(); nothing else computes fitness.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/artifacts.h"

namespace viewtour {

struct ObjectiveWeights {
  double w_e = 1, w_c = 1, w_p = 1;
};

struct Instance {
  uint32_t num_viewpoints = 0;  // n, all of V (dropped ones keep their indices)
  uint32_t num_directions = 0;  // |A|
  uint32_t num_samples = 0;     // m
  uint32_t num_hemi = 0;        // K
  int min_views = 3;            // kappa

  std::vector<uint8_t> kept;       // n: 1 if the graph keeps the viewpoint
  std::vector<uint8_t> mandatory;  // n: 1 if in T (the start, index 0, always)

  // Directed edges (CSR by source, destinations ascending), energies in joules.
  std::vector<uint64_t> out_ptr;  // n + 1
  std::vector<uint32_t> out_dst;
  std::vector<double> out_energy;
  std::vector<uint32_t> out_edge_id;  // index of the edge in graph.h5 (for /graph/via)
  // Incoming edges (CSR by destination), for insertion moves.
  std::vector<uint64_t> in_ptr;  // n + 1
  std::vector<uint32_t> in_src;
  std::vector<double> in_energy;

  // Coverage by pose p = k*|A| + a over kept viewpoints only (poses of dropped viewpoints are
  // empty): samples ascending and their hemisphere bit masks.
  std::vector<uint64_t> pose_ptr;  // n*|A| + 1
  std::vector<uint32_t> pose_sample;
  std::vector<uint32_t> pose_hemi;
  // The transpose: poses that see each sample, ascending, with the same masks.
  std::vector<uint64_t> sample_ptr;  // m + 1
  std::vector<uint32_t> sample_pose;
  std::vector<uint32_t> sample_hemi;

  std::vector<uint8_t> constrained;  // m: |S_l| over kept poses >= kappa
  std::vector<float> gamma;          // K: weight of hemisphere point h
  // Union of coverable hemisphere bits of each sample over kept poses (defines C_max).
  std::vector<uint32_t> sample_coverable;  // m

  // Normalizers (SPEC §2.5) and weights.
  double E_norm = 1, C_max = 1, P_norm = 1;
  ObjectiveWeights weights;

  // Samples excluded because dropped viewpoints pushed them below kappa (for the report).
  std::vector<uint32_t> lost_samples;

  // Extension: n, 1 if a kept viewpoint can lie on a tour through the start (it is in the start's
  // strongly connected component and, unless it forms a 2-cycle with the start, has an in- and an
  // out-neighbour that differ). Solvers select only usable viewpoints.
  std::vector<uint8_t> usable;
  std::vector<uint32_t> mandatory_list;  // the viewpoints of T, ascending (0 first)

  uint32_t num_poses() const { return num_viewpoints * num_directions; }
  // Energy of edge (i, j), or +infinity when the graph has no such edge. O(log deg).
  double EdgeEnergy(uint32_t i, uint32_t j) const;
  // Index into out_dst of edge (i, j), or UINT64_MAX.
  uint64_t EdgeIndex(uint32_t i, uint32_t j) const;
};

// Builds the instance from the three artifacts' contents (already known to belong together).
Instance BuildInstance(const ViewpointsData& viewpoints, const VisibilityData& visibility,
                       const GraphData& graph, const ObjectiveWeights& weights = {});

// Reads the three artifacts and checks through inputs_json that they come from the same
// viewpoints.h5 (visibility and graph record its hash under role "viewpoints"); throws
// InputError naming the files otherwise.
Instance LoadInstance(const std::string& viewpoints_path, const std::string& visibility_path,
                      const std::string& graph_path, const ObjectiveWeights& weights = {});

// A solution: the cyclic tour from the start (tour[0] == 0, no repeat at the end) and the
// photos as (viewpoint, direction) in flight order.
struct Solution {
  std::vector<uint32_t> tour;
  std::vector<std::pair<uint32_t, uint16_t>> photos;
};

struct Evaluation {
  bool feasible = false;
  std::vector<std::string> violations;  // human-readable, one per problem (capped)
  double energy_j = 0;                  // E
  double coverage = 0;                  // C (weighted)
  double coverage_ratio = 0;            // C / C_max
  long long photos = 0;                 // P
  double fitness = 0;                   // F
};

// Feasibility (SPEC §2.5) with the list of violations, and E, C, P, F.
Evaluation Evaluate(const Instance& instance, const Solution& solution);

// Extension: why the instance has no feasible solution (a mandatory viewpoint dropped or not
// usable, a constrained sample with fewer than kappa poses at usable viewpoints), one line each,
// naming the viewpoint or sample; empty when no such reason is found.
std::vector<std::string> InfeasibilityReasons(const Instance& instance);
// Throws InputError "<what>: instance is infeasible: <reasons>" when there is any.
void CheckInstanceFeasible(const Instance& instance, const std::string& what);

// F from the three raw figures with the instance's normalizers and weights.
double Fitness(const Instance& instance, double energy_j, double coverage, double photos);

}  // namespace viewtour
