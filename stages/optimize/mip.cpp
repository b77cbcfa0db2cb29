// The exact model with CBC: branch-and-cut with lazily separated subtour cuts (or the compact
// single-commodity flow), warm start, reductions. See mip.h and docs/exact.md.
#include "stages/optimize/mip.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include <CbcModel.hpp>  // before CbcCutGenerator.hpp, which needs CbcNode
#include <CbcCutGenerator.hpp>
#include <CbcEventHandler.hpp>
#include <CbcFeasibilityBase.hpp>
#include <CbcModel.hpp>
#include <CglClique.hpp>
#include <CglCutGenerator.hpp>
#include <CglFlowCover.hpp>
#include <CglGomory.hpp>
#include <CglKnapsackCover.hpp>
#include <CglMixedIntegerRounding2.hpp>
#include <CglProbing.hpp>
#include <CglZeroHalf.hpp>
#include <CoinMessageHandler.hpp>
#include <CoinMpsIO.hpp>
#include <OsiAuxInfo.hpp>
#include <OsiClpSolverInterface.hpp>
#include <OsiRowCut.hpp>

#include "common/error.h"
#include "stages/optimize/mip_internal.h"
#include "stages/optimize/mip_model.h"

namespace viewtour {
namespace mip {

OsiRowCut ToRowCut(const ExactModel& model, const SubtourCut& cut) {
  std::vector<int> index;
  std::vector<double> value;
  for (uint32_t a : cut.arcs) index.push_back(model.col_x + static_cast<int>(a)), value.push_back(1.0);
  index.push_back(model.col_y + static_cast<int>(cut.k));
  value.push_back(-1.0);
  OsiRowCut row;
  row.setRow(static_cast<int>(index.size()), index.data(), value.data());
  row.setLb(0.0);
  row.setUb(COIN_DBL_MAX);
  row.setGloballyValid(true);
  return row;
}

SubtourCutGenerator::SubtourCutGenerator(const ExactModel* model, std::shared_ptr<CutCounter> counter,
                                         std::chrono::steady_clock::time_point deadline)
    : model_(model), counter_(std::move(counter)), deadline_(deadline) {}

CglCutGenerator* SubtourCutGenerator::clone() const { return new SubtourCutGenerator(*this); }

void SubtourCutGenerator::generateCuts(const OsiSolverInterface& si, OsiCuts& cs, const CglTreeInfo info) {
  const double* cols = si.getColSolution();
  if (cols == nullptr || si.getNumCols() < model_->num_cols) return;
  if (std::chrono::steady_clock::now() > deadline_) {
    // Past the limit: separate integer points only (x and y integral).
    const int end = model_->col_y + static_cast<int>(model_->num_vertices());
    for (int c = model_->col_x; c < end; ++c)
      if (std::fabs(cols[c] - std::round(cols[c])) > 1e-6) return;
  }
  const size_t limit = info.inTree ? 50 : 200;
  std::vector<SubtourCut> cuts = SeparateSubtours(*model_, cols, 1e-6, limit);
  if (counter_) {
    ++counter_->calls;
    counter_->cuts += static_cast<long long>(cuts.size());
  }
  for (const SubtourCut& cut : cuts) cs.insert(ToRowCut(*model_, cut));
}

}  // namespace mip

namespace {

using mip::ExactModel;

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Integer solutions found while strong branching never went through the subtour generator:
// CBC's own recipe for lazy constraints refuses them (CBC examples, "CbcFeasibilityNoStrong").
class NoStrongFeasibility : public CbcFeasibilityBase {
 public:
  int feasible(CbcModel*, int mode) override { return mode; }
  CbcFeasibilityBase* clone() const override { return new NoStrongFeasibility(*this); }
};

// Last line of defence: a candidate incumbent with a subtour is refused.
class SubtourSolutionFilter : public CbcEventHandler {
 public:
  explicit SubtourSolutionFilter(const ExactModel* model) : model_(model) {}
  CbcEventHandler* clone() const override { return new SubtourSolutionFilter(*this); }
  CbcAction event(CbcEvent) override { return noAction; }
  CbcAction event(CbcEvent which, void* data) override {
    if ((which == beforeSolution1 || which == beforeSolution2) && data != nullptr) {
      const double* cols = static_cast<const double*>(data);
      if (!mip::SeparateSubtours(*model_, cols, 1e-6, 1).empty()) return killSolution;
    }
    return noAction;
  }

 private:
  const ExactModel* model_;
};

std::string ModelSummary(const ExactModel& m) {
  return std::to_string(m.num_vertices()) + " viewpoints, " + std::to_string(m.num_arcs()) + " arcs, " +
         std::to_string(m.num_poses()) + " poses, " + std::to_string(m.num_classes()) + " coverage classes";
}

// Evaluates a solution; returns +inf when infeasible.
double FeasibleF(const Instance& instance, const Solution& s) {
  Evaluation ev = Evaluate(instance, s);
  return ev.feasible ? ev.fitness : std::numeric_limits<double>::infinity();
}

}  // namespace

namespace mip {

void WriteModelMps(const ExactModel& model, const std::string& path) {
  OsiClpSolverInterface solver;
  LoadModel(model, solver, true);
  // The objective's constant as a column fixed at 1, so every solver reads F itself.
  solver.addCol(0, nullptr, nullptr, 1.0, 1.0, model.objective_constant);
  std::vector<std::string> col_names, row_names;
  for (uint32_t a = 0; a < model.num_arcs(); ++a)
    col_names.push_back("x_" + std::to_string(model.vertex_viewpoint[model.arc_from[a]]) + "_" +
                        std::to_string(model.vertex_viewpoint[model.arc_to[a]]));
  for (uint32_t v = 0; v < model.num_vertices(); ++v) col_names.push_back("y_" + std::to_string(model.vertex_viewpoint[v]));
  for (uint32_t q = 0; q < model.num_poses(); ++q) col_names.push_back("z_" + std::to_string(model.pose_id[q]));
  for (uint32_t c = 0; c < model.num_classes(); ++c) col_names.push_back("s_" + std::to_string(c));
  col_names.push_back("w");
  if (model.compact_flow)
    for (uint32_t a = 0; a < model.num_arcs(); ++a) col_names.push_back("f_" + std::to_string(a));
  col_names.push_back("objective_constant");
  for (int r = 0; r < solver.getNumRows(); ++r) row_names.push_back("r" + std::to_string(r));
  std::vector<char> integrality(solver.getNumCols(), 0);
  for (int c = 0; c < solver.getNumCols(); ++c) integrality[c] = solver.isInteger(c) ? 1 : 0;
  CoinMpsIO writer;
  writer.setMpsData(*solver.getMatrixByCol(), solver.getInfinity(), solver.getColLower(),
                    solver.getColUpper(), solver.getObjCoefficients(), integrality.data(),
                    solver.getRowLower(), solver.getRowUpper(), col_names, row_names);
  writer.setProblemName("viewtour");
  // OSI's own writer always gzips; CoinMpsIO with compression 0 writes plain MPS.
  const std::string tmp = path + ".part";
  if (writer.writeMps(tmp.c_str(), 0, 1, 2) != 0 || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(path + ": cannot write the MPS model");
  }
}

}  // namespace mip

MipResult SolveMip(const Instance& instance, const MipOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t cpu0 = std::clock();
  MipResult result;
  mip::ModelOptions model_options;
  model_options.reduce = options.reduce;
  model_options.compact_flow = !options.branch_and_cut;
  ExactModel model = mip::BuildExactModel(instance, model_options);
  result.model_stats = model.stats;
  if (!options.write_mps.empty()) {
    // The file must stand alone, so it always carries the compact flow (no lazy cuts there).
    if (model.compact_flow) {
      mip::WriteModelMps(model, options.write_mps);
    } else {
      mip::ModelOptions full = model_options;
      full.compact_flow = true;
      mip::WriteModelMps(mip::BuildExactModel(instance, full), options.write_mps);
    }
  }

  // The warm start, projected into the reduced model (never worse: docs/exact.md).
  double warm_f = std::numeric_limits<double>::infinity();
  std::vector<double> warm_cols;
  Solution warm_projected;
  if (options.warm_start != nullptr) {
    warm_f = FeasibleF(instance, *options.warm_start);
    if (std::isfinite(warm_f)) {
      warm_cols = mip::EncodeSolution(instance, model, *options.warm_start, &warm_projected);
      if (!warm_cols.empty()) {
        double projected_f = FeasibleF(instance, warm_projected);
        if (!(projected_f <= warm_f + 1e-12)) warm_cols.clear();
      }
    }
  }
  auto finish_with_warm = [&](const std::string& status) {
    if (std::isfinite(warm_f)) {
      result.has_solution = true;
      result.solution = *options.warm_start;
      result.objective = warm_f;
    }
    result.status = status;
  };

  if (model.infeasible) {
    result.status = "infeasible";
    result.model_stats["infeasible_reason"] = model.infeasible_reason;
    result.seconds = Seconds(t0);
    return result;
  }

  OsiClpSolverInterface solver;
  mip::LoadModel(model, solver, true);
  solver.messageHandler()->setLogLevel(0);
  solver.setHintParam(OsiDoReducePrint, true, OsiHintTry);
  CbcModel cbc(solver);
  cbc.setLogLevel(options.verbose ? 1 : 0);
  cbc.messageHandler()->setLogLevel(options.verbose ? 1 : 0);
  cbc.setUseElapsedTime(true);  // the limit is wall-clock, as the option says
  cbc.setMaximumSeconds(std::max(0.0, options.time_limit_s - Seconds(t0)));
  cbc.setRandomSeed(static_cast<int>(options.seed % 2147483647u));
  // CBC's threaded search does not promise the same tree for every thread count; viewtour's
  // determinism rule wins, so the search runs in one thread (docs/exact.md).
  cbc.setNumberThreads(0);
  cbc.setAllowableGap(1e-10);
  cbc.setAllowableFractionGap(std::max(0.0, options.relative_gap));

  CglProbing probing;
  probing.setUsingObjective(1);
  probing.setMaxPass(1);
  probing.setMaxPassRoot(3);
  probing.setMaxProbe(10);
  probing.setMaxProbeRoot(50);
  probing.setMaxLook(10);
  probing.setMaxLookRoot(50);
  probing.setMaxElements(200);
  probing.setRowCuts(3);
  CglGomory gomory;
  gomory.setLimit(300);
  CglKnapsackCover knapsack;
  CglClique clique;
  clique.setStarCliqueReport(false);
  clique.setRowCliqueReport(false);
  CglMixedIntegerRounding2 mir;
  CglFlowCover flow_cover;
  CglZeroHalf zero_half;
  if (options.cbc_cuts) {
    cbc.addCutGenerator(&probing, -1, "Probing");
    cbc.addCutGenerator(&gomory, -1, "Gomory");
    cbc.addCutGenerator(&knapsack, -1, "Knapsack");
    cbc.addCutGenerator(&clique, -1, "Clique");
    cbc.addCutGenerator(&mir, -1, "MixedIntegerRounding2");
    cbc.addCutGenerator(&flow_cover, -1, "FlowCover");
    cbc.addCutGenerator(&zero_half, -1, "ZeroHalf");
  }
  auto counter = std::make_shared<mip::CutCounter>();
  const auto deadline = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                  std::chrono::duration<double>(options.time_limit_s));
  mip::SubtourCutGenerator subtours(&model, counter, deadline);
  if (options.branch_and_cut) {
    cbc.addCutGenerator(&subtours, 1, "Subtour", true, true, false, -100, 1, -1);
    cbc.cutGenerator(cbc.numberCutGenerators() - 1)->setMustCallAgain(true);
  }
  cbc.initialSolve();
  OsiBabSolver lazy_characteristics;
  NoStrongFeasibility no_strong;
  SubtourSolutionFilter filter(&model);
  if (options.branch_and_cut) {
    // CBC's recipe for constraints that the matrix lacks (CBC examples): cuts are needed at
    // integer points, strong-branching solutions are refused, solutions are not recomputed.
    lazy_characteristics.setSolverType(4);
    cbc.passInSolverCharacteristics(&lazy_characteristics);
    cbc.setProblemFeasibility(no_strong);
    cbc.setSpecialOptions(cbc.specialOptions() | 4);
    cbc.passInEventHandler(&filter);
  }
  if (!warm_cols.empty()) {
    double value = mip::ModelObjective(model, warm_cols.data()) - model.objective_constant;
    cbc.setBestSolution(warm_cols.data(), model.num_cols, value, true);
  }
  cbc.branchAndBound();

  result.nodes = cbc.getNodeCount();
  result.bound = cbc.getBestPossibleObjValue() + model.objective_constant;
  if (cbc.isProvenInfeasible() && warm_cols.empty()) {
    result.status = "infeasible";
  } else if (cbc.isProvenOptimal()) {
    result.status = "optimal";
  } else if (cbc.isSecondsLimitReached()) {
    result.status = "time_limit";
  } else {
    result.status = "stopped";
  }
  bool have = false;
  if (cbc.bestSolution() != nullptr) {
    Solution decoded;
    if (mip::DecodeSolution(instance, model, cbc.bestSolution(), &decoded)) {
      double f = FeasibleF(instance, decoded);
      if (std::isfinite(f)) {
        result.solution = std::move(decoded);
        result.objective = f;
        have = true;
      }
    }
    if (!have) result.model_stats["warning"] = "CBC's incumbent did not decode to a feasible tour";
  }
  if (std::isfinite(warm_f) && (!have || warm_f < result.objective)) {
    const std::string status = result.status;
    finish_with_warm(status);
    have = true;
  }
  result.has_solution = have;
  // Without a proof CBC's "best possible" can be the incumbent (an empty tree after a stop);
  // then fall back to the root LP, a relaxation and so a valid bound.
  if (have && result.status != "optimal" && !(result.bound < result.objective - 1e-12)) {
    result.bound = std::min(result.objective, cbc.getContinuousObjective() + model.objective_constant);
    result.model_stats["bound_from"] = "root LP (CBC reported no bound below the incumbent)";
  }
  if (have) {
    if (result.status == "optimal") result.bound = std::min(result.bound, result.objective);
    result.bound = std::min(result.bound, result.objective);
    result.gap = std::max(0.0, (result.objective - result.bound) / std::max(std::fabs(result.objective), 1e-12));
  } else if (result.status == "time_limit" || result.status == "stopped") {
    result.status = "no_solution";
  }
  result.model_stats["rows"] = solver.getNumRows();
  result.model_stats["subtour_separations"] = counter->calls.load();
  result.model_stats["subtour_cuts"] = counter->cuts.load();
  result.model_stats["summary"] = ModelSummary(model);
  result.model_stats["cpu_seconds"] = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  result.seconds = Seconds(t0);
  return result;
}

std::string MipStatusLine(const MipResult& result) {
  char buffer[320];
  std::snprintf(buffer, sizeof buffer,
                "mip: status=%s F=%.9f bound=%.9f gap=%.4f%% nodes=%lld seconds=%.2f",
                result.status.c_str(), result.objective, result.bound, 100 * result.gap,
                result.nodes, result.seconds);
  std::string line = buffer;
  const nlohmann::json& st = result.model_stats;
  auto figure = [&](const char* group, const char* key) -> std::string {
    if (!st.contains(group) || !st[group].contains(key)) return "?";
    return st[group][key].dump();
  };
  if (st.contains("before") && st.contains("after")) {
    line += " viewpoints=" + figure("after", "vertices") + "/" + figure("before", "viewpoints") +
            " poses=" + figure("after", "poses") + "/" + figure("before", "poses") +
            " coverage_vars=" + figure("after", "coverage_classes") + "/" + figure("before", "coverable_pairs") +
            " arcs=" + figure("after", "arcs") + "/" + figure("before", "arcs");
  }
  if (st.contains("subtour_cuts")) line += " subtour_cuts=" + st["subtour_cuts"].dump();
  for (const char* key : {"lagrangian_bound", "lagrangian_iterations", "lagrangian_cuts", "arc_free_bound", "lp_bound",
                          "lp_rounds", "lp_converged"})
    if (st.contains(key)) line += std::string(" ") + key + "=" + st[key].dump();
  if (st.contains("cpu_seconds")) {
    std::snprintf(buffer, sizeof buffer, " cpu_seconds=%.2f", st["cpu_seconds"].get<double>());
    line += buffer;
  }
  return line;
}

}  // namespace viewtour
