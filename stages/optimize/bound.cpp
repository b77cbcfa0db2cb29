// --solver bound: a valid lower bound on F for instances too large for branch-and-cut.
// Lagrangian phase (lagrangian.cpp): no LP at all, scales to city instances. Then, only for
// models up to MipOptions::bound_lp_max_columns (Clp does not honour its wall-clock limit at city
// scale, so a bigger LP could overrun the time limit by far): phase 0: the arc-free relaxation (energy bounded below through the viewpoints' cheapest arcs).
// Phase 1: the LP relaxation of the reduced model, strengthened by rounds of separated subtour
// cuts until none is violated (every round's LP optimum is a valid bound). Phase 2: CBC's root
// node (its general cuts plus the subtour cuts) without branching. See docs/exact.md.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include <CbcModel.hpp>  // before CbcCutGenerator.hpp, which needs CbcNode
#include <CbcCutGenerator.hpp>
#include <CbcModel.hpp>
#include <CglGomory.hpp>
#include <CglKnapsackCover.hpp>
#include <CglMixedIntegerRounding2.hpp>
#include <CglZeroHalf.hpp>
#include <ClpSimplex.hpp>
#include <CoinMessageHandler.hpp>
#include <OsiAuxInfo.hpp>
#include <OsiClpSolverInterface.hpp>
#include <OsiCuts.hpp>

#include "stages/optimize/mip.h"
#include "stages/optimize/mip_internal.h"
#include "stages/optimize/mip_model.h"

namespace viewtour {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Loads `model` as an LP into `lp`, quiet, with Clp's wall-clock limit (not honoured on very
// large LPs: see bound_lp_max_columns), and solves it.
void SolveLp(const mip::ExactModel& model, double limit_s, OsiClpSolverInterface* lp) {
  mip::LoadModel(model, *lp, false);
  lp->messageHandler()->setLogLevel(0);
  lp->setHintParam(OsiDoReducePrint, true, OsiHintTry);
  lp->getModelPtr()->setMaximumWallSeconds(std::max(1.0, limit_s));
  lp->initialSolve();
}

// The bound, the gap to the warm start and the model summary.
MipResult Finish(const mip::ExactModel& model, double best, std::chrono::steady_clock::time_point t0,
                 MipResult* result) {
  result->bound = std::isfinite(best) ? best : 0;
  if (!std::isfinite(best)) result->status = "no_bound";
  if (result->has_solution) {
    // No clamping: a bound above a feasible F would be a bug, and the tests look for it.
    result->gap =
        std::max(0.0, (result->objective - result->bound) / std::max(std::fabs(result->objective), 1e-12));
  }
  result->model_stats["summary"] = std::to_string(model.num_vertices()) + " viewpoints, " +
                                   std::to_string(model.num_arcs()) + " arcs, " +
                                   std::to_string(model.num_poses()) + " poses, " +
                                   std::to_string(model.num_classes()) + " coverage classes";
  result->seconds = Seconds(t0);
  return *result;
}

}  // namespace

MipResult ComputeLowerBound(const Instance& instance, const MipOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  MipResult result;
  result.status = "bound";
  mip::ModelOptions model_options;
  model_options.reduce = options.reduce;
  mip::ExactModel model = mip::BuildExactModel(instance, model_options);
  result.model_stats = model.stats;
  if (options.warm_start != nullptr) {
    Evaluation ev = Evaluate(instance, *options.warm_start);
    if (ev.feasible) {
      result.has_solution = true;
      result.solution = *options.warm_start;
      result.objective = ev.fitness;
    }
  }
  if (model.infeasible) {
    result.status = "infeasible";
    result.model_stats["infeasible_reason"] = model.infeasible_reason;
    result.seconds = Seconds(t0);
    return result;
  }
  const double loop_limit_s = options.time_limit_s * std::clamp(options.bound_time_share, 0.0, 1.0);
  const bool lp_fits = model.num_cols <= options.bound_lp_max_columns;
  result.model_stats["lp_phases"] = lp_fits;

  double best = -std::numeric_limits<double>::infinity();
  // The Lagrangian phase: all the time when no LP follows, a share of it otherwise.
  {
    mip::LagrangianOptions lo;
    const double share = lp_fits ? std::clamp(options.lagrangian_time_share, 0.0, 1.0) : 1.0;
    lo.time_limit_s = std::max(0.0, options.time_limit_s * share - Seconds(t0));
    if (result.has_solution) lo.target = result.objective;
    mip::LagrangianResult lr = mip::LagrangianLowerBound(model, lo);
    if (std::isfinite(lr.bound)) best = lr.bound;
    result.model_stats["lagrangian_bound"] = std::isfinite(lr.bound) ? lr.bound : -1.0;
    result.model_stats["lagrangian_iterations"] = lr.iterations;
    result.model_stats["lagrangian_cuts"] = lr.cuts;
    result.model_stats["lagrangian_seconds"] = lr.seconds;
    result.model_stats["lagrangian_stop"] = lr.stop;
  }
  if (!lp_fits) return Finish(model, best, t0, &result);
  // Phase 0: the arc-free relaxation (no tour variables).
  {
    mip::ExactModel relaxed = mip::ArcFreeRelaxation(instance, model);
    OsiClpSolverInterface lp0;
    SolveLp(relaxed, options.time_limit_s - Seconds(t0), &lp0);
    if (lp0.isProvenOptimal()) {
      const double arc_free = lp0.getObjValue() + relaxed.objective_constant;
      best = std::max(best, arc_free);
      result.model_stats["arc_free_bound"] = arc_free;
    }
    result.model_stats["arc_free_seconds"] = Seconds(t0);
  }
  // Phase 1: the full LP with rounds of subtour cuts.
  OsiClpSolverInterface lp;
  SolveLp(model, options.time_limit_s - Seconds(t0), &lp);
  long long rounds = 0, cuts_added = 0;
  bool converged = false;
  if (lp.isProvenOptimal()) {
    best = std::max(best, lp.getObjValue() + model.objective_constant);
    while (Seconds(t0) < loop_limit_s) {
      std::vector<mip::SubtourCut> cuts = mip::SeparateSubtours(model, lp.getColSolution(), 1e-6, 300);
      if (cuts.empty()) {
        converged = true;
        break;
      }
      OsiCuts cs;
      for (const auto& cut : cuts) cs.insert(mip::ToRowCut(model, cut));
      lp.applyCuts(cs);
      cuts_added += static_cast<long long>(cuts.size());
      ++rounds;
      lp.getModelPtr()->setMaximumWallSeconds(std::max(1.0, options.time_limit_s - Seconds(t0)));
      lp.resolve();
      if (!lp.isProvenOptimal()) break;
      best = std::max(best, lp.getObjValue() + model.objective_constant);
    }
  }
  result.model_stats["lp_rounds"] = rounds;
  result.model_stats["lp_subtour_cuts"] = cuts_added;
  result.model_stats["lp_converged"] = converged;
  result.model_stats["lp_bound"] = lp.isProvenOptimal() ? lp.getObjValue() + model.objective_constant : -1.0;

  // Phase 2: CBC's root node on the strengthened LP (no branching).
  const double left_s = options.time_limit_s - Seconds(t0);
  if (std::isfinite(best) && options.cbc_cuts && left_s > 1.0) {
    for (int c = 0; c < model.col_s; ++c) lp.setInteger(c);
    lp.setInteger(model.col_w);
    CbcModel cbc(lp);
    cbc.setLogLevel(options.verbose ? 1 : 0);
    cbc.messageHandler()->setLogLevel(options.verbose ? 1 : 0);
    cbc.setUseElapsedTime(true);
    cbc.setMaximumSeconds(left_s);
    cbc.setMaximumNodes(0);
    cbc.setRandomSeed(static_cast<int>(options.seed % 2147483647u));
    cbc.setNumberThreads(0);
    CglGomory gomory;
    gomory.setLimit(300);
    CglKnapsackCover knapsack;
    CglMixedIntegerRounding2 mir;
    CglZeroHalf zero_half;
    cbc.addCutGenerator(&gomory, -1, "Gomory");
    cbc.addCutGenerator(&knapsack, -1, "Knapsack");
    cbc.addCutGenerator(&mir, -1, "MixedIntegerRounding2");
    cbc.addCutGenerator(&zero_half, -1, "ZeroHalf");
    auto counter = std::make_shared<mip::CutCounter>();
    mip::SubtourCutGenerator subtours(&model, counter);
    cbc.addCutGenerator(&subtours, 1, "Subtour", true, true, false, -100, 1, -1);
    cbc.cutGenerator(cbc.numberCutGenerators() - 1)->setMustCallAgain(true);
    cbc.initialSolve();
    OsiBabSolver lazy_characteristics;
    lazy_characteristics.setSolverType(4);
    cbc.passInSolverCharacteristics(&lazy_characteristics);
    cbc.setSpecialOptions(cbc.specialOptions() | 4);
    // No incumbent is passed: with a node limit CBC may report the incumbent's value as its
    // "best possible" once the tree is empty. Only a root that proves optimality counts.
    cbc.branchAndBound();
    double root = cbc.isProvenOptimal() ? cbc.getObjValue() + model.objective_constant
                                        : -std::numeric_limits<double>::infinity();
    if (std::isfinite(root)) best = std::max(best, root);
    result.model_stats["root_bound"] = root;
    result.model_stats["root_subtour_cuts"] = counter->cuts.load();
  }
  return Finish(model, best, t0, &result);
}

}  // namespace viewtour
