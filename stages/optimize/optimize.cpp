// Stage optimize: options, solver dispatch, solution.h5, --evaluate.
#include "stages/optimize/optimize.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "common/drone.h"
#include "common/error.h"
#include "common/hash.h"
#include "common/stage_main.h"
#include "common/log.h"
#include "stages/optimize/ga.h"
#include "stages/optimize/mip.h"

namespace viewtour {
namespace {

using Clock = std::chrono::steady_clock;

GaOptions GaFromOptions(const Options& o, const std::string& preset) {
  GaOptions ga = GaPreset(preset);
  auto set_int = [&](const char* name, int& field) {
    if (o.IsSet(name)) field = static_cast<int>(o.GetInt(name));
  };
  auto set_double = [&](const char* name, double& field) {
    if (o.IsSet(name)) field = o.GetDouble(name);
  };
  auto set_bool = [&](const char* name, bool& field) {
    if (o.IsSet(name)) field = o.GetBool(name);
  };
  set_int("population", ga.population);
  set_int("generations", ga.generations);
  set_double("p_crossover", ga.p_crossover);
  set_double("p_mutation", ga.p_mutation);
  set_double("p_select", ga.p_select);
  set_int("elite", ga.elite);
  set_bool("ls_photos", ga.ls_photos);
  set_bool("ls_swaps", ga.ls_swaps);
  set_bool("ls_viewpoints", ga.ls_viewpoints);
  set_int("lns_steps", ga.lns_steps);
  set_int("stagnation", ga.stagnation);
  set_int("restart_after", ga.restart_after);
  set_int("neighbours", ga.neighbours);
  set_int("tour_kicks", ga.tour_kicks);
  set_bool("fast_swaps", ga.fast_swaps);
  set_bool("seed_greedy", ga.seed_greedy);
  ga.split_in_search = o.GetString("sortie_split") == "joint";
  ga.time_limit_s = o.GetDouble("time_limit");
  ga.seed = static_cast<uint64_t>(o.GetInt("seed"));
  return ga;
}

void FillFromEvaluation(const Instance& in, const Solution& s, SolutionData& d) {
  Evaluation ev = Evaluate(in, s);
  d.tour = s.tour;
  d.photo_viewpoint.clear();
  d.photo_direction.clear();
  for (auto [k, a] : s.photos) {
    d.photo_viewpoint.push_back(k);
    d.photo_direction.push_back(a);
  }
  d.fitness = ev.fitness;
  d.energy_j = ev.energy_j;
  d.coverage = ev.coverage_ratio;
  d.photos = ev.photos;
  d.feasible = ev.feasible;
  d.w_e = in.weights.w_e, d.w_c = in.weights.w_c, d.w_p = in.weights.w_p;
  d.E_norm = in.E_norm, d.C_max = in.C_max, d.P_norm = in.P_norm;
  d.battery_budget_j = in.budget_j;
  d.hover_j_per_photo = in.hover_j_per_photo;
  d.sortie_first = ev.sortie_first;
  d.sortie_home = ev.sortie_home;
  d.sortie_energy_j = ev.sortie_energy_j;
  for (size_t i = 0; i < ev.violations.size() && i < 5; ++i) spdlog::warn("violation: {}", ev.violations[i]);
  if (in.limited()) {
    double worst = 0;
    for (double e : ev.sortie_energy_j) worst = std::max(worst, e);
    spdlog::info("sorties: {} (budget {:.0f} J, largest {:.0f} J = {:.1f}%, lower bound ceil(E/B) = {})",
                 ev.sortie_home.size(), in.budget_j, worst, 100.0 * worst / in.budget_j,
                 static_cast<long long>(std::ceil(ev.energy_j / in.budget_j - 1e-9)));
  }
}

MipOptions MipFromOptions(const Options& o) {
  MipOptions m;
  m.time_limit_s = o.GetDouble("time_limit") > 0 ? o.GetDouble("time_limit") : 600;
  m.threads = static_cast<int>(o.GetInt("threads") > 0 ? o.GetInt("threads") : 1);
  m.branch_and_cut = o.GetBool("branch_and_cut");
  m.reduce = o.GetBool("reduce");
  m.write_mps = o.GetString("write_mps");
  m.seed = static_cast<uint64_t>(o.GetInt("seed"));
  m.bound_lp_max_columns = static_cast<int>(o.GetInt("bound_lp_max_columns"));
  m.verbose = std::getenv("VIEWTOUR_MIP_VERBOSE") != nullptr;  // CBC's own log, for debugging
  return m;
}

}  // namespace

void AddOptimizeOptions(Options& o) {
  AddCommonOptions(o);
  o.AddInput("viewpoints", "viewpoints.h5 (candidate viewpoints, directions, mandatory set)");
  o.AddInput("visibility", "visibility.h5 (coverage of every pose)");
  o.AddInput("graph", "graph.h5 (directed edges with energies, kept viewpoints)");
  OptionSpec out;
  out.name = "output", out.type = OptionType::kOutputPath, out.affects_output = false;
  out.help = "solution.h5 to write (not needed with --evaluate)";
  o.Add(out);
  o.AddInput("evaluate", "re-check this solution.h5 against the instance instead of solving", false);
  o.AddString("solver", "ga", {"ga", "greedy", "mip", "bound"},
              "ga (dual-layer GA), greedy (sequential baseline), mip (CBC), bound (lower bound)");
  o.AddString("preset", "default", {"default", "paper"},
              "GA preset: paper = Table II and nothing added; default adds local search, LNS, restarts");
  o.AddInt("seed", 1, 0, 9.2e18, "random seed (same seed, same solution for any --threads)");
  o.AddDouble("time_limit", 0, 0, 1e7,
              "wall-clock limit in seconds (GA: stop after the generation that passes it; mip: "
              "CBC limit, 0 = 600 s). Part of params_json and the cache key: a longer limit "
              "can give a better plan, so changing it reruns the stage");
  o.AddDouble("w_e", 1, 0, 1e6, "weight of the energy term");
  o.AddDouble("w_c", 1, 0, 1e6, "weight of the coverage term");
  o.AddDouble("w_p", 1, 0, 1e6, "weight of the photo term");
  GaOptions d = GaPreset("default");
  o.AddInt("population", d.population, 2, 100000, "GA population N (paper preset: 100)");
  o.AddInt("generations", d.generations, 0, 1e9, "GA generations G (paper preset: 300)");
  o.AddDouble("p_crossover", d.p_crossover, 0, 1, "crossover probability p_c");
  o.AddDouble("p_mutation", d.p_mutation, 0, 1, "mutation probability p_m per offspring (paper: 0.05)");
  o.AddDouble("p_select", d.p_select, 0, 1, "share p_sel of viewpoints replaced / re-oriented");
  o.AddInt("elite", d.elite, 0, 100000, "individuals kept unchanged each generation");
  o.AddBool("ls_photos", d.ls_photos, "default-preset addition: drop redundant / add improving photos");
  o.AddBool("ls_swaps", d.ls_swaps, "default-preset addition: add-then-drop photo swaps (1-for-1, 2-for-1)");
  o.AddBool("ls_viewpoints", d.ls_viewpoints, "default-preset addition: viewpoint removal / insertion moves");
  o.AddInt("lns_steps", d.lns_steps, 0, 100000, "default-preset addition: LNS steps on the best per generation");
  o.AddInt("stagnation", d.stagnation, 0, 1e9, "stop after this many generations without improvement (0: never)");
  o.AddInt("restart_after", d.restart_after, 0, 1e9, "restart all but the best after this many stale generations");
  o.AddBool("seed_greedy", d.seed_greedy, "default-preset addition: the greedy solution joins the initial population");
  o.AddInt("tour_kicks", d.tour_kicks, 0, 1e9,
           "default-preset addition: double-bridge kicks of the iterated tour search per improved individual");
  o.AddBool("fast_swaps", d.fast_swaps, "faster overlap lists in the swap search (same results; speed only)");
  o.AddInt("neighbours", d.neighbours, 1, 1000, "neighbour-list length for tour moves");
  o.AddString("write_mps", "", {}, "mip: also write the model to this MPS file", false);
  o.AddBool("branch_and_cut", true, "mip: lazy subtour cuts (true) or the single-commodity flow");
  o.AddBool("reduce", true, "mip: optimum-preserving reductions");
  o.AddInt("bound_lp_max_columns", 100000, 0, 2e9,
           "bound: LP phases only for models up to this many columns (the Lagrangian bound always runs)");
  AddDroneOptions(o, DroneUse::kOptimize);
  o.AddString("sortie_split", "joint", {"joint", "posthoc"},
              "limited battery: split the tour into sorties inside the search (joint) or once "
              "after it (posthoc, the benchmark's baseline)");
  o.AddDouble("warm_start_time", 10, 0, 1e6,
              "mip/bound: seconds of GA (default preset) whose best solution warm-starts CBC (0: none)");
}

SolutionData SolveInstance(const Instance& in, const Options& o) {
  auto t0 = Clock::now();
  const std::string solver = o.GetString("solver"), preset = o.GetString("preset");
  SolutionData d;
  d.solver = solver;
  d.preset = solver == "ga" ? preset : "";
  d.seed = o.GetInt("seed");
  if (solver == "ga") {
    SolveResult r = RunGa(in, GaFromOptions(o, preset));
    FillFromEvaluation(in, r.solution, d);
    d.history = r.history;
    d.status = r.status;
    d.stats = r.stats;
    spdlog::info("ga: F={:.9g} E={:.1f} J C={:.4f} P={} generations={} status={}", d.fitness,
                 d.energy_j, d.coverage, d.photos, r.stats["generations"], r.status);
  } else if (solver == "greedy") {
    SolveResult r = RunGreedy(in);
    FillFromEvaluation(in, r.solution, d);
    d.status = r.status;
    d.stats = r.stats;
    spdlog::info("greedy: F={:.9g} E={:.1f} J C={:.4f} P={}", d.fitness, d.energy_j, d.coverage, d.photos);
  } else {
    MipOptions m = MipFromOptions(o);
    Solution warm;
    bool have_warm = false;
    if (o.GetDouble("warm_start_time") > 0) {
      GaOptions ga = GaFromOptions(o, "default");
      ga.time_limit_s = o.GetDouble("warm_start_time");
      SolveResult r = RunGa(in, ga);
      if (Evaluate(in, r.solution).feasible) {
        warm = r.solution;
        have_warm = true;
        m.warm_start = &warm;
      }
    }
    MipResult r = solver == "mip" ? SolveMip(in, m) : ComputeLowerBound(in, m);
    spdlog::info("{}", MipStatusLine(r));
    Solution s = r.has_solution ? r.solution : warm;
    if (!r.has_solution && !have_warm) s.tour = {0};
    FillFromEvaluation(in, s, d);
    d.status = r.status;
    d.bound = r.bound;
    d.has_bound = true;
    d.gap = d.fitness != 0 ? (d.fitness - r.bound) / std::max(std::fabs(d.fitness), 1e-12) : 0;
    if (r.status == "optimal") d.gap = r.gap;
    d.stats["nodes"] = static_cast<double>(r.nodes);
    d.stats["mip_seconds"] = RecordedSeconds(r.seconds);
  }
  d.seconds = RecordedSeconds(std::chrono::duration<double>(Clock::now() - t0).count());
  return d;
}

Evaluation EvaluateSolutionFile(const Instance& in, const std::string& path) {
  SolutionData s = ReadSolution(path);
  Solution sol;
  sol.tour = s.tour;
  if (s.photo_viewpoint.size() != s.photo_direction.size())
    throw InputError(path + ": /photos/viewpoint and /photos/direction differ in length");
  for (size_t i = 0; i < s.photo_viewpoint.size(); ++i)
    sol.photos.push_back({s.photo_viewpoint[i], s.photo_direction[i]});
  sol.sortie_first = s.sortie_first;
  sol.sortie_home = s.sortie_home;
  Evaluation ev = Evaluate(in, sol);
  std::printf("solution: %s\nfeasible: %s\nF: %.12g (recorded %.12g)\nE_j: %.6f\nC/C_max: %.9f\n"
              "P: %lld\nviolations: %zu\n",
              path.c_str(), ev.feasible ? "yes" : "no", ev.fitness, s.fitness, ev.energy_j,
              ev.coverage_ratio, ev.photos, ev.violations.size());
  std::printf("sorties: %zu budget_j: %.3f\n", ev.sortie_home.size(), in.budget_j);
  for (size_t q = 0; q < ev.sortie_home.size(); ++q)
    std::printf("  sortie %zu: home %u stops %u energy_j %.6f (recorded %.6f)\n", q + 1, ev.sortie_home[q],
                ev.sortie_first[q + 1] - ev.sortie_first[q], ev.sortie_energy_j[q],
                q < s.sortie_energy_j.size() ? s.sortie_energy_j[q] : 0.0);
  for (const auto& v : ev.violations) std::printf("  %s\n", v.c_str());
  std::fflush(stdout);
  return ev;
}

SortieParams ResolveSorties(const Options& o) {
  DroneParams drone = ResolveDrone(o);
  const std::string solver = o.GetString("solver");
  // Single-tour solvers: the paper's GA (SPEC §2.7: --preset paper implies an unlimited battery
  // and no hover term), the exact model and the bound (they model §2.5 only).
  const bool single_tour = solver == "mip" || solver == "bound" || (solver == "ga" && o.GetString("preset") == "paper");
  if (single_tour) {
    const std::string what = solver == "ga" ? "--preset paper (the paper's single-tour GA)" : "--solver " + solver;
    if (o.IsSet("battery_wh") && o.GetDouble("battery_wh") > 0)
      throw UsageError(what + " does not plan battery-limited sorties; use --battery_wh 0 or --solver ga / greedy");
    if (o.IsSet("hover_power_w") && o.GetDouble("hover_power_w") > 0)
      throw UsageError(what + " has no hover-energy term; use --hover_power_w 0 or --solver ga / greedy");
    return {};
  }
  return {drone.BudgetJ(), drone.HoverJPerPhoto()};
}

void RunOptimize(const Options& o) {
  ObjectiveWeights w{o.GetDouble("w_e"), o.GetDouble("w_c"), o.GetDouble("w_p")};
  const std::string vp = o.GetString("viewpoints"), vis = o.GetString("visibility"),
                    graph = o.GetString("graph");
  SortieParams sorties = ResolveSorties(o);
  if (o.IsSet("evaluate") && !o.GetString("evaluate").empty() && !o.IsSet("battery_wh") &&
      !o.IsSet("hover_power_w") && !o.IsSet("profile")) {
    // Re-check under the budget the solution was planned for, unless told otherwise.
    SolutionData recorded = ReadSolution(o.GetString("evaluate"));
    sorties = {recorded.battery_budget_j, recorded.hover_j_per_photo};
  }
  Instance in = LoadInstance(vp, vis, graph, w, sorties);
  if (!in.lost_samples.empty()) {
    std::string list;
    for (size_t i = 0; i < in.lost_samples.size() && i < 20; ++i)
      list += (i ? ", " : "") + std::to_string(in.lost_samples[i]);
    spdlog::warn("{} sample(s) fall below {} views because the graph dropped viewpoints and are "
                 "excluded from the multi-view constraint: {}{}",
                 in.lost_samples.size(), in.min_views, list, in.lost_samples.size() > 20 ? ", ..." : "");
  }
  if (o.IsSet("evaluate") && !o.GetString("evaluate").empty()) {
    Evaluation ev = EvaluateSolutionFile(in, o.GetString("evaluate"));
    if (!ev.feasible)
      throw InputError(o.GetString("evaluate") + ": infeasible solution (" +
                       std::to_string(ev.violations.size()) + " violations listed above)");
    return;
  }
  if (!o.IsSet("output") || o.GetString("output").empty())
    throw UsageError("--output: required (or --evaluate solution.h5)");
  CheckInstanceFeasible(in, vp + " + " + vis + " + " + graph);
  long long constrained = 0;
  for (uint8_t c : in.constrained) constrained += c;
  spdlog::info("instance: n={} |A|={} m={} constrained={} edges={} E_norm={:.1f} C_max={:.3f} P_norm={}",
               in.num_viewpoints, in.num_directions, in.num_samples, constrained, in.out_dst.size(),
               in.E_norm, in.C_max, in.P_norm);
  if (in.limited())
    spdlog::info("sorties: budget B={:.0f} J per battery, hover {:.1f} J per photo, {} home(s)", in.budget_j,
                 in.hover_j_per_photo, in.homes.size());
  SolutionData d = SolveInstance(in, o);
  d.stats["lost_samples"] = static_cast<double>(in.lost_samples.size());
  ArtifactHeader header;
  header.producer = std::string("viewtour-optimize ") + kOptimizeVersion;
  header.params = o.OutputParams();
  header.inputs = nlohmann::json::array(
      {InputEntry("viewpoints", vp), InputEntry("visibility", vis), InputEntry("graph", graph)});
  WriteSolution(o.GetString("output"), header, d);
  std::printf("%s: solver=%s preset=%s F=%.9g E_j=%.3f coverage=%.6f photos=%lld feasible=%s "
              "status=%s seconds=%.3f generations=%.0f gen_per_s=%.3f bound=%.9g sorties=%zu budget_j=%.1f giant_j=%.3f\n",
              o.GetString("output").c_str(), d.solver.c_str(), d.preset.c_str(), d.fitness, d.energy_j,
              d.coverage, d.photos, d.feasible ? "yes" : "no", d.status.c_str(), d.seconds,
              d.stats.count("generations") ? d.stats.at("generations") : 0.0,
              d.stats.count("generations_per_second") ? d.stats.at("generations_per_second") : 0.0,
              d.has_bound ? d.bound : 0.0, d.num_sorties(), d.battery_budget_j,
              d.stats.count("giant_tour_energy_j") ? d.stats.at("giant_tour_energy_j") : d.energy_j);
  if (!d.feasible) throw Error("the " + d.solver + " solver returned an infeasible solution (written for inspection)");
}

}  // namespace viewtour
