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

// Battery-limited sorties (SPEC §2.7). budget_j = 0: unlimited, one sortie flown as §2.5's tour.
struct SortieParams {
  double budget_j = 0;           // B per sortie, J
  double hover_j_per_photo = 0;  // hover_power_w * photo_time_s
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
  // n by 3: viewpoint positions (m), for the decomposition into regions.
  std::vector<double> positions;

  // Sorties (SPEC §2.7). Homes take off and land sorties; they take no photos and are never
  // stops (with an unlimited battery the start keeps its §2.5 role and its photos).
  std::vector<uint32_t> homes{0};       // viewpoint indices, 0 first
  std::vector<uint8_t> is_home;         // n
  double budget_j = 0;                  // B; 0 = unlimited
  double hover_j_per_photo = 0;
  // Cheapest graph paths per home (limited battery only): leg_out[h][k] from homes[h] to k,
  // leg_back[h][k] from k back to homes[h]; +infinity when there is none.
  std::vector<std::vector<double>> leg_out, leg_back;
  // Kept viewpoints that no home can fly out to and back from within B (with one photo).
  std::vector<std::pair<uint32_t, double>> over_budget;  // (viewpoint, energy needed)
  bool limited() const { return budget_j > 0; }

  uint32_t num_poses() const { return num_viewpoints * num_directions; }
  // Energy of edge (i, j), or +infinity when the graph has no such edge. O(log deg).
  double EdgeEnergy(uint32_t i, uint32_t j) const;
  // The cost the heuristics give a step i -> j of the giant tour: the edge, or with a limited
  // battery and no edge, landing at the best home after i and taking off again towards j
  // (min over homes of leg_back[h][i] + leg_out[h][j]; the split then must cut there).
  double StepEnergy(uint32_t i, uint32_t j) const;
  // Out and back legs of a sortie from `first` to `last` at its cheapest home; *home gets the
  // index into `homes` (lowest on ties). +infinity when no home reaches both.
  double LegsEnergy(uint32_t first, uint32_t last, uint32_t* home) const;
  // Index into out_dst of edge (i, j), or UINT64_MAX.
  uint64_t EdgeIndex(uint32_t i, uint32_t j) const;
};

// Builds the instance from the three artifacts' contents (already known to belong together).
Instance BuildInstance(const ViewpointsData& viewpoints, const VisibilityData& visibility,
                       const GraphData& graph, const ObjectiveWeights& weights = {},
                       const SortieParams& sorties = {});

// Reads the three artifacts and checks through inputs_json that they come from the same
// viewpoints.h5 (visibility and graph record its hash under role "viewpoints"); throws
// InputError naming the files otherwise.
Instance LoadInstance(const std::string& viewpoints_path, const std::string& visibility_path,
                      const std::string& graph_path, const ObjectiveWeights& weights = {},
                      const SortieParams& sorties = {});

// A solution: the cyclic tour from the start (tour[0] == 0, no repeat at the end) and the
// photos as (viewpoint, direction) in flight order.
struct Solution {
  std::vector<uint32_t> tour;
  std::vector<std::pair<uint32_t, uint16_t>> photos;
  // Sorties: position in `tour` of each one's first stop (S + 1 entries: 1 ... tour.size()) and
  // its home (a viewpoint of `homes`). Empty: one sortie from the start.
  std::vector<uint32_t> sortie_first;
  std::vector<uint32_t> sortie_home;
};

struct Evaluation {
  bool feasible = false;
  std::vector<std::string> violations;  // human-readable, one per problem (capped)
  double energy_j = 0;                  // E
  double coverage = 0;                  // C (weighted)
  double coverage_ratio = 0;            // C / C_max
  long long photos = 0;                 // P
  double fitness = 0;                   // F
  // The sorties as evaluated (one from 0 when the solution names none), with their energies:
  // legs, edges between stops and hover per photo.
  std::vector<uint32_t> sortie_first, sortie_home;
  std::vector<double> sortie_energy_j;
};

// Route-first, cluster-second (Beasley 1983, Prins 2004): the split of the tour's stops
// (tour[1..s], in order) into consecutive sorties of least total energy within the budget, each
// flown from its cheapest home, as a shortest path over the cut points. `photos_at[i]` = photos at
// tour[i]. A step that is no graph edge must be a cut. Unlimited battery: one sortie, the closed
// tour. ok = false when no split fits (a stop that cannot be flown alone).
struct SortieSplit {
  bool ok = false;
  double energy_j = 0;  // sum over sorties, hover included
  std::vector<uint32_t> first, home;
  std::vector<double> energy;
};
SortieSplit SplitTour(const Instance& instance, const std::vector<uint32_t>& tour,
                      const std::vector<int>& photos_at);

// Cheapest path by energy from `from` to `to` over CSR edges (ptr, dst, energy), ties broken by
// the lower viewpoint index: the viewpoints from `from` to `to` inclusive, empty when none.
std::vector<uint32_t> CheapestPath(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& dst,
                                   const std::vector<double>& energy, uint32_t from, uint32_t to);
// Energies of the cheapest paths from `root` to every viewpoint (backward = false) or from every
// viewpoint to `root` (backward = true, over the reversed CSR given).
std::vector<double> CheapestDistances(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& nbr,
                                      const std::vector<double>& energy, uint32_t root);

// The usable viewpoints among `allowed` (the rule of Instance::usable with an unlimited battery:
// on a tour through the start over the instance's edges).
std::vector<uint8_t> UsableViewpoints(const Instance& instance, std::vector<uint8_t> allowed);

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
