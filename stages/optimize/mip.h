// The exact model of SPEC §2.6 solved with CBC (--solver mip), and lower bounds on F for
// instances too large for branch-and-cut (--solver bound). docs/exact.md describes the model,
// the subtour cuts, the reductions and why they keep the optimum.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "common/instance.h"

namespace viewtour {

struct MipOptions {
  double time_limit_s = 600;     // wall-clock limit for CBC (seconds)
  int threads = 1;               // CBC threads when CBC is built with them, else 1
  bool branch_and_cut = true;    // lazy subtour cuts (true) or the compact single-commodity flow
  bool reduce = true;            // optimum-preserving model reductions (docs/exact.md)
  std::string write_mps;         // if not empty: write the model to this MPS file
  const Solution* warm_start = nullptr;  // a feasible solution CBC starts from (not owned)
  uint64_t seed = 1;             // CBC's random seed
  bool verbose = false;          // CBC's own log on stderr
  double relative_gap = 0;       // stop when (F - bound) / F <= this (0: prove the optimum)
  bool cbc_cuts = true;          // CBC's general cuts (Gomory, probing, ...) besides subtour cuts
  double bound_time_share = 0.5; // bound: share of time_limit_s for the LP cutting loop
  double lagrangian_time_share = 0.25;  // bound: share for the Lagrangian phase when LPs follow
  int bound_lp_max_columns = 100000;    // bound: no LP phases above this many model columns
};

struct MipResult {
  bool has_solution = false;
  Solution solution;             // tour in flight order, photos in flight order
  std::string status;            // "optimal", "time_limit", "infeasible", "bound", "no_solution"
  double objective = 0;          // F of `solution` (== Evaluate(...).fitness)
  double bound = 0;              // proven lower bound on F
  double gap = 0;                // (objective - bound) / max(|objective|, 1e-12), 0 if optimal
  long long nodes = 0;           // branch-and-bound nodes
  double seconds = 0;            // wall time of the solve
  nlohmann::json model_stats;    // model size before and after the reductions, cuts added
};

// Solves the exact model (--solver mip). Never returns a solution worse than the warm start.
MipResult SolveMip(const Instance& instance, const MipOptions& options);

// A valid lower bound on F (--solver bound): the best of a Lagrangian bound (any size) and, for
// models up to bound_lp_max_columns, the LP relaxation strengthened with separated subtour cuts. `solution` carries the warm start (if any) so a gap can be reported.
MipResult ComputeLowerBound(const Instance& instance, const MipOptions& options);

// One grep-able line: "mip: status=optimal F=0.351234 bound=0.351200 gap=0.0097% nodes=12
// seconds=3.2 ...".
std::string MipStatusLine(const MipResult& result);

}  // namespace viewtour
