// Internal to the exact solver (mip.cpp, bound.cpp, tests): the reduced MIP model of SPEC §2.6,
// its column layout, the subtour separation and the conversions between a Solution and a column
// vector. docs/exact.md explains the model, the cuts and why the reductions keep the optimum.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/instance.h"

class OsiSolverInterface;

namespace viewtour {
namespace mip {

struct ModelOptions {
  bool reduce = true;         // optimum-preserving reductions (docs/exact.md)
  bool compact_flow = false;  // add the single-commodity flow (compact subtour elimination)
  bool two_cycle_rows = true; // x_ij + x_ji <= y_i for i, j != start (subtour cuts of size 2)
};

// The model over "vertices" (model indices; vertex 0 is the start). Columns in this order:
// x (one per arc), y (one per vertex; y_0 fixed to 1), z (one per model pose), s (one per
// coverage class, continuous), w (1 iff the tour leaves the start), f (flow per arc, compact only).
struct ExactModel {
  // Vertices.
  std::vector<uint32_t> vertex_viewpoint;  // vertex -> instance viewpoint
  std::vector<int32_t> viewpoint_vertex;   // instance viewpoint -> vertex, -1 if not in the model
  std::vector<uint8_t> vertex_mandatory;
  // Arcs (between vertices), with their instance energies.
  std::vector<uint32_t> arc_from, arc_to;
  std::vector<double> arc_energy_j;
  std::vector<uint64_t> out_ptr, in_ptr;  // CSR over vertices into arc ids
  std::vector<uint32_t> out_arc, in_arc;
  // Poses: the vertex and the instance pose id p = k*|A| + a.
  std::vector<uint32_t> pose_vertex;
  std::vector<uint64_t> pose_id;
  // Coverage classes: (l, h) pairs covered by the same pose set, merged; weight = sum of gamma.
  std::vector<double> class_weight;
  std::vector<uint64_t> class_ptr;
  std::vector<uint32_t> class_pose;  // model pose indices
  // Multi-view rows: distinct pose sets of constrained samples, each needing >= kappa.
  std::vector<uint64_t> view_ptr;
  std::vector<uint32_t> view_pose;
  int kappa = 0;
  bool start_alone_allowed = true;  // false when T has more than the start: w fixed to 1
  bool infeasible = false;           // a constrained sample has fewer than kappa model poses
  std::string infeasible_reason;

  // Objective: constant + sum of column costs.
  double objective_constant = 0;
  std::vector<double> cost;

  // Column layout.
  int num_cols = 0;
  int col_x = 0, col_y = 0, col_z = 0, col_s = 0, col_w = 0, col_f = -1;
  bool compact_flow = false;
  bool two_cycle_rows = true;  // LoadModel adds the size-2 subtour rows
  // The arc-free relaxation (bounds only): no x, no degree rows; each selected viewpoint k pays
  // w_e/E_norm * (cheapest in-arc + cheapest out-arc)/2 through y_k (the start through w).
  bool arc_free = false;

  nlohmann::json stats;  // sizes before and after the reductions

  uint32_t num_vertices() const { return static_cast<uint32_t>(vertex_viewpoint.size()); }
  uint32_t num_arcs() const { return static_cast<uint32_t>(arc_from.size()); }
  uint32_t num_poses() const { return static_cast<uint32_t>(pose_vertex.size()); }
  uint32_t num_classes() const { return static_cast<uint32_t>(class_weight.size()); }
};

ExactModel BuildExactModel(const Instance& instance, const ModelOptions& options);

// The arc-free relaxation of `model` (docs/exact.md): its LP optimum is a lower bound on F.
ExactModel ArcFreeRelaxation(const Instance& instance, const ExactModel& model);

// Loads the model's rows (no subtour cuts) into `solver` as an LP; integrality is set when
// `integer` is true. Objective without the constant.
void LoadModel(const ExactModel& model, OsiSolverInterface& solver, bool integer);

// A generalized subtour elimination cut: sum over arcs entering S of x >= y_k (k in S, the
// start not in S); as a row: sum x_a - y_k >= 0 (or sum x_a >= 1 when k is mandatory).
struct SubtourCut {
  std::vector<uint32_t> set;   // vertices of S, ascending
  std::vector<uint32_t> arcs;  // arcs entering S
  uint32_t k = 0;              // the vertex whose y is on the right-hand side
  double violation = 0;        // y_k - x(delta-(S)) at the separated point
};

// Finds violated cuts at the point (x, y) = the model's columns of `columns` (tolerance `eps`):
// first connected components of the support that miss the start, then a minimum cut from the
// start to each vertex by max-flow. At an integer point every subtour yields a cut. At most
// `max_cuts` cuts, most violated first.
std::vector<SubtourCut> SeparateSubtours(const ExactModel& model, const double* columns,
                                         double eps = 1e-6, size_t max_cuts = 200);

// Column vector of a feasible Solution in the model (projected: photos at dropped poses are
// moved to a useful pose of the same viewpoint, removed viewpoints are shortcut), or an empty
// vector when the solution cannot be represented. `projected` receives the solution it encodes.
std::vector<double> EncodeSolution(const Instance& instance, const ExactModel& model,
                                   const Solution& solution, Solution* projected);

// The Solution of an integer column vector: the tour by following x from the start, photos from
// z in flight order (direction ascending at each stop). Returns false when x is not one cycle
// through every selected vertex.
bool DecodeSolution(const Instance& instance, const ExactModel& model, const double* columns,
                    Solution* solution);

// The Lagrangian bound (lagrangian.cpp, docs/exact.md): multi-view, coverage and in-degree rows
// relaxed, subgradient steps. Needs no LP solver; O(nonzeros) per step, so it scales to cities.
struct LagrangianOptions {
  double time_limit_s = 60;
  double target = std::numeric_limits<double>::infinity();  // a feasible F (Polyak's step target)
  long long max_iterations = 100000;
  double initial_step = 2.0;   // theta of the step theta * (target - L) / |g|^2
  double min_step = 1e-4;      // stop when theta falls below this
  int patience = 100;          // halve theta after this many steps without a better L
  double deflection = 1.5;     // deflected subgradient factor (0: plain subgradient)
  bool subtour_cuts = true;    // relax-and-cut: subtour cuts of the relaxed solutions, relaxed too
  size_t max_cuts = 100000;
  uint64_t max_cut_arcs = 20000000;  // their arcs, summed
};
struct LagrangianResult {
  double bound = -std::numeric_limits<double>::infinity();  // valid lower bound on F
  long long iterations = 0;
  long long cuts = 0;  // subtour cuts added (relax-and-cut)
  double seconds = 0;
  std::string stop;  // "time_limit", "step", "target", "optimal", "iterations"
};
LagrangianResult LagrangianLowerBound(const ExactModel& model, const LagrangianOptions& options);

// Objective value of a column vector (constant included).
double ModelObjective(const ExactModel& model, const double* columns);

}  // namespace mip
}  // namespace viewtour
