// Stage optimize: options, solver dispatch, solution.h5, --evaluate.
#include "stages/optimize/optimize.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "common/artifact.h"
#include "common/drone.h"
#include "common/error.h"
#include "common/hash.h"
#include "common/stage_main.h"
#include "common/log.h"
#include "stages/optimize/decompose.h"
#include "stages/optimize/ga.h"
#include "stages/optimize/mip.h"

namespace viewtour {
namespace {

using Clock = std::chrono::steady_clock;

// The stage's start: the time limit counts from it (loading the instance included).
Clock::time_point g_stage_start{};

GaOptions GaFromOptions(const Options& o, const std::string& preset) {
  GaOptions ga = GaPreset(preset);
  ga.clock_start = g_stage_start;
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

// Regions of the decomposition in force: the GA only; auto (regions 0) for the default preset
// only (the paper preset is the paper's monolithic algorithm unless told otherwise).
int RegionsFor(const Instance& in, const Options& o) {
  if (o.GetString("solver") != "ga") return 1;
  const int regions = static_cast<int>(o.GetInt("regions"));
  if (regions == 0 && o.GetString("preset") == "paper") return 1;
  return RegionCount(in, regions, static_cast<int>(o.GetInt("region_viewpoints")));
}

void FillGa(const Instance& in, SolveResult& r, SolutionData& d) {
  FillFromEvaluation(in, r.solution, d);
  d.history = r.history;
  d.status = r.status;
  d.stats = r.stats;
  spdlog::info("ga: F={:.9g} E={:.1f} J C={:.4f} P={} generations={} status={}", d.fitness,
               d.energy_j, d.coverage, d.photos, r.stats["generations"], r.status);
}

// Part files of --region_task (schema solution_part): the plans of some regions.
constexpr const char* kPartSchema = "solution_part";

void WritePart(const std::string& path, ArtifactHeader header, int regions, int task, int tasks,
               const std::vector<RegionPlan>& plans) {
  header.schema = kPartSchema;
  header.schema_version = "1.0";
  ArtifactWriter w(path, header);
  std::vector<uint32_t> index, tour, photo_k;
  std::vector<uint16_t> photo_a;
  std::vector<uint64_t> tour_ptr{0}, photo_ptr{0};
  std::vector<double> fitness, generations;
  nlohmann::json status = nlohmann::json::array();
  for (const auto& p : plans) {
    index.push_back(static_cast<uint32_t>(p.region));
    tour.insert(tour.end(), p.tour.begin(), p.tour.end());
    tour_ptr.push_back(tour.size());
    for (auto [k, a] : p.photos) photo_k.push_back(k), photo_a.push_back(a);
    photo_ptr.push_back(photo_k.size());
    fitness.push_back(p.fitness);
    generations.push_back(p.generations);
    status.push_back(p.status);
  }
  w.Write("/regions/index", index);
  w.Write("/regions/tour_ptr", tour_ptr);
  w.Write("/regions/tour", tour);
  w.Write("/regions/photo_ptr", photo_ptr);
  w.Write("/regions/photo_viewpoint", photo_k);
  w.Write("/regions/photo_direction", photo_a);
  w.Write("/regions/fitness", fitness);
  w.Write("/regions/generations", generations);
  w.Attr("regions", static_cast<long long>(regions));
  w.Attr("task", static_cast<long long>(task));
  w.Attr("tasks", static_cast<long long>(tasks));
  w.Attr("status_json", status.dump());
  w.Commit();
}

// "I/T" of --region_task.
std::pair<int, int> ParseTask(const std::string& text) {
  int i = -1, t = 0;
  char slash = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &i, &slash, &t, &extra) != 3 || slash != '/' || t < 1 || i < 0 || i >= t)
    throw UsageError("--region_task: '" + text + "' is not I/T with 0 <= I < T (e.g. 0/4)");
  return {i, t};
}

// Same inputs (by content) and options as this run, or an InputError naming the file.
void CheckPartHeader(const ArtifactReader& r, const ArtifactHeader& header) {
  if (r.params() != header.params)
    throw InputError(r.path() + ": made with other optimize options than this merge (params_json differs)");
  for (const auto& entry : header.inputs) {
    const std::string role = entry.value("role", "");
    if (r.InputHash(role) != entry.value("sha256", ""))
      throw InputError(r.path() + ": made from a different " + role + " file than this merge");
  }
}

// The region plans of every part; refuses partial input.
std::vector<RegionPlan> ReadParts(const std::string& list, const ArtifactHeader& header, int regions) {
  std::vector<std::string> paths;
  std::stringstream ss(list);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) paths.push_back(item);
  std::vector<RegionPlan> plans;
  std::vector<std::string> holder(regions);
  for (const auto& path : paths) {
    if (!std::filesystem::exists(path))
      throw InputError(path + ": part file missing (its region task did not finish); the merge needs every part");
    ArtifactReader r(path, kPartSchema, 1);
    CheckPartHeader(r, header);
    if (r.AttrInt("regions") != regions)
      throw InputError(path + ": holds a decomposition into " + std::to_string(r.AttrInt("regions")) +
                       " regions, expected " + std::to_string(regions));
    auto index = r.Read<uint32_t>("/regions/index");
    auto tour_ptr = r.ReadVector<uint64_t>("/regions/tour_ptr", index.size() + 1);
    auto tour = r.Read<uint32_t>("/regions/tour");
    auto photo_ptr = r.ReadVector<uint64_t>("/regions/photo_ptr", index.size() + 1);
    auto photo_k = r.Read<uint32_t>("/regions/photo_viewpoint");
    auto photo_a = r.ReadVector<uint16_t>("/regions/photo_direction", photo_k.size());
    auto fitness = r.ReadVector<double>("/regions/fitness", index.size());
    auto generations = r.ReadVector<double>("/regions/generations", index.size());
    auto status = nlohmann::json::parse(r.AttrString("status_json"), nullptr, false);
    if (tour_ptr.back() != tour.size() || photo_ptr.back() != photo_k.size() || !status.is_array() ||
        status.size() != index.size())
      throw InputError(path + ": inconsistent /regions datasets");
    for (size_t i = 0; i < index.size(); ++i) {
      const uint32_t g = index[i];
      if (g >= static_cast<uint32_t>(regions)) throw InputError(path + ": region " + std::to_string(g) + " out of range");
      if (!holder[g].empty())
        throw InputError(path + ": region " + std::to_string(g) + " is also in " + holder[g]);
      holder[g] = path;
      RegionPlan p;
      p.region = static_cast<int>(g);
      if (tour_ptr[i] > tour_ptr[i + 1] || photo_ptr[i] > photo_ptr[i + 1])
        throw InputError(path + ": inconsistent /regions datasets");
      p.tour.assign(tour.begin() + static_cast<std::ptrdiff_t>(tour_ptr[i]),
                    tour.begin() + static_cast<std::ptrdiff_t>(tour_ptr[i + 1]));
      for (uint64_t q = photo_ptr[i]; q < photo_ptr[i + 1]; ++q) p.photos.push_back({photo_k[q], photo_a[q]});
      p.fitness = fitness[i];
      p.generations = generations[i];
      p.status = status[i].get<std::string>();
      plans.push_back(std::move(p));
    }
  }
  for (int g = 0; g < regions && regions > 1; ++g)
    if (holder[g].empty())
      throw InputError("--merge_parts: region " + std::to_string(g) + " of " + std::to_string(regions) +
                       " is missing (no part among " + std::to_string(paths.size()) +
                       " file(s) holds it); rerun its region task");
  return plans;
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
  o.AddInt("regions", 0, 0, 1e6,
           "ga: decomposition into regions solved independently and stitched (0 = auto: one region "
           "per --region_viewpoints usable viewpoints, default preset only; 1 = never)");
  o.AddInt("region_viewpoints", 1500, 2, 1e9, "ga, regions 0: usable viewpoints per region");
  o.AddString("region_task", "", {},
              "I/T: solve only the regions r with r % T == I and write them to --output as a part "
              "file for --merge_parts (the Slurm array task of the runner)", false);
  o.AddString("merge_parts", "", {},
              "comma-separated part files of every --region_task: stitch them and write the "
              "solution (the same bytes as the run in one process)", false);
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
    const int regions = RegionsFor(in, o);
    SolveResult r = regions > 1 ? RunDecomposed(in, GaFromOptions(o, preset), regions)
                                : RunGa(in, GaFromOptions(o, preset));
    FillGa(in, r, d);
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
  g_stage_start = Clock::now();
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
  ArtifactHeader header;
  header.producer = std::string("viewtour-optimize ") + kOptimizeVersion;
  header.params = o.OutputParams();
  header.inputs = nlohmann::json::array(
      {InputEntry("viewpoints", vp), InputEntry("visibility", vis), InputEntry("graph", graph)});
  const std::string task = o.GetString("region_task"), parts = o.GetString("merge_parts");
  if (!task.empty() && !parts.empty()) throw UsageError("--region_task and --merge_parts: give one of them");
  const int regions = RegionsFor(in, o);
  if (!task.empty()) {
    // One array task: the regions r % T == I (with one region, the merge solves it alone).
    auto [i, t] = ParseTask(task);
    if (o.GetString("solver") != "ga") throw UsageError("--region_task: only --solver ga decomposes");
    std::vector<RegionPlan> plans;
    if (regions > 1) {
      Decomposition dec(in, regions);
      std::vector<int> mine;
      for (int r = i; r < regions; r += t) mine.push_back(r);
      GaOptions ga = GaFromOptions(o, o.GetString("preset"));
      if (ga.time_limit_s > 0)  // the regions share what the loading left of the limit
        ga.time_limit_s = std::max(0.5, ga.time_limit_s - std::chrono::duration<double>(Clock::now() - g_stage_start).count());
      plans = SolveRegions(dec, mine, ga);
    }
    WritePart(o.GetString("output"), header, regions, i, t, plans);
    std::printf("%s: region task %d/%d: %zu of %d region(s)\n", o.GetString("output").c_str(), i, t,
                plans.size(), regions);
    return;
  }
  SolutionData d;
  if (!parts.empty() && regions > 1) {
    if (o.GetString("solver") != "ga") throw UsageError("--merge_parts: only --solver ga decomposes");
    auto t0 = std::chrono::steady_clock::now();
    Decomposition dec(in, regions);
    std::vector<RegionPlan> plans = ReadParts(parts, header, regions);
    GaOptions ga = GaFromOptions(o, o.GetString("preset"));
    const double used = std::chrono::duration<double>(Clock::now() - g_stage_start).count();
    SolveResult r = dec.Stitch(std::move(plans), ga,
                               ga.time_limit_s > 0 ? std::max(0.1, (1 - kRegionShare) * ga.time_limit_s - used) : 0);
    d.solver = "ga";
    d.preset = o.GetString("preset");
    d.seed = o.GetInt("seed");
    FillGa(in, r, d);
    d.seconds = RecordedSeconds(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  } else {
    if (!parts.empty()) ReadParts(parts, header, 1);  // one region: checked, then solved here
    d = SolveInstance(in, o);
  }
  d.stats["lost_samples"] = static_cast<double>(in.lost_samples.size());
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
