// viewtour-tour-reopt: measures how far a plan's tour is from what the strongest tour method
// reaches with much more time (issue 15). Loads the instance and a solution.h5, keeps the stops
// and their photos, re-optimizes the giant tour's order with the iterated scalable tour search
// (Work::TourKicksScalable: local double bridges + or-opt / 2-opt / or-3opt with don't-look bits)
// for --seconds (or exactly --kicks kicks: deterministic for a seed), and prints the energy
// before and after and the improvement in percent. Nothing is written.
//
// --synthetic N instead times one TourLocalSearch call, classic and scalable, from the same
// start tour on a synthetic instance of N stops (jittered grid, asymmetric SPEC §2.4 energies).
//
// Exit codes: 0 ok, 2 usage, 3 bad input file, 1 other.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "common/artifacts.h"
#include "common/error.h"
#include "common/instance.h"
#include "stages/optimize/work.h"

namespace viewtour {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

const char* kUsage =
    "usage: viewtour-tour-reopt --viewpoints V.h5 --visibility VIS.h5 --graph G.h5 --solution S.h5\n"
    "                           [--seconds T | --kicks K] [--seed N] [--neighbours 10]\n"
    "       viewtour-tour-reopt --synthetic N [--seed N] [--neighbours 10]\n";

struct Args {
  std::string viewpoints, visibility, graph, solution;
  double seconds = 60;
  long long kicks = -1;
  long long synthetic = 0;
  uint64_t seed = 1;
  int neighbours = 10;
};

Args Parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    std::string k = argv[i];
    if (k == "--help" || k == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    }
    if (i + 1 >= argc) throw UsageError(k + " needs a value");
    std::string v = argv[++i];
    auto number = [&](double lo, double hi) {
      char* end = nullptr;
      double x = std::strtod(v.c_str(), &end);
      if (end == v.c_str() || *end != '\0' || !(x >= lo && x <= hi))
        throw UsageError(k + ": expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
      return x;
    };
    if (k == "--viewpoints") a.viewpoints = v;
    else if (k == "--visibility") a.visibility = v;
    else if (k == "--graph") a.graph = v;
    else if (k == "--solution") a.solution = v;
    else if (k == "--seconds") a.seconds = number(0, 1e7);
    else if (k == "--kicks") a.kicks = static_cast<long long>(number(0, 1e12));
    else if (k == "--synthetic") a.synthetic = static_cast<long long>(number(10, 1e7));
    else if (k == "--seed") a.seed = static_cast<uint64_t>(number(0, 9e18));
    else if (k == "--neighbours") a.neighbours = static_cast<int>(number(1, 1000));
    else throw UsageError("unknown option " + k);
  }
  if (a.synthetic == 0 && (a.viewpoints.empty() || a.visibility.empty() || a.graph.empty() || a.solution.empty()))
    throw UsageError("--viewpoints, --visibility, --graph and --solution are required (or --synthetic N)");
  return a;
}

// N stops on a jittered 20 m grid at 30-60 m height, edges within 45 m (SPEC §2.4 energies:
// climbing dearer than descending), the start at a corner joined to every stop; one direction,
// each pose sees its own sample (no coverage constraint binds).
Instance Synthetic(uint32_t n, uint64_t seed, std::vector<uint32_t>* start_tour) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  const uint32_t side = static_cast<uint32_t>(std::ceil(std::sqrt(static_cast<double>(n))));
  ViewpointsData vp;
  vp.positions = {-10, -10, 2};
  std::vector<std::pair<uint32_t, uint32_t>> cell(n);
  for (uint32_t k = 1; k < n; ++k) {
    uint32_t r = (k - 1) / side, c = (k - 1) % side;
    cell[k] = {r, c};
    vp.positions.insert(vp.positions.end(), {20.0 * c + 10 * (U(rng) - 0.5), 20.0 * r + 10 * (U(rng) - 0.5), 30 + 30 * U(rng)});
  }
  vp.mandatory = {0};
  vp.directions = {1, 0, 0};
  vp.yaw_deg = {0};
  vp.pitch_deg = {-45};
  VisibilityData vis;
  vis.num_viewpoints = n;
  vis.num_directions = 1;
  vis.num_samples = n;
  vis.pose_ptr = {0};
  for (uint32_t k = 0; k < n; ++k) {
    vis.sample.push_back(k);
    vis.hemi.push_back(1);
    vis.pose_ptr.push_back(vis.sample.size());
  }
  vis.hemi_directions = {0, 0, 1};
  vis.hemi_gamma = {1};
  vis.view_count.assign(n, 1);
  vis.constrained.assign(n, 0);
  vis.min_views = 3;
  GraphData g;
  g.src_ptr = {0};
  auto P = [&](uint32_t k, int c) { return vp.positions[3 * k + c]; };
  auto add = [&](uint32_t i, uint32_t j) {
    double dx = P(j, 0) - P(i, 0), dy = P(j, 1) - P(i, 1), dz = P(j, 2) - P(i, 2);
    double d = std::sqrt(dx * dx + dy * dy + dz * dz);
    g.dst.push_back(j);
    g.energy.push_back(20 * d + 119 * std::max(dz, 0.0) + 166 * std::max(-dz, 0.0));
    g.length.push_back(d);
  };
  auto index = [&](long r, long c) -> long {
    if (r < 0 || c < 0 || c >= static_cast<long>(side)) return -1;
    long k = 1 + r * static_cast<long>(side) + c;
    return k < static_cast<long>(n) ? k : -1;
  };
  // The grid's rows in serpentine order (each step an edge: the step into a short last row may be
  // longer than 45 m and is added).
  std::vector<uint32_t>& t = *start_tour;
  t = {0};
  for (uint32_t r = 0; r * side + 1 < n; ++r)
    for (uint32_t c = 0; c < side; ++c) {
      long k = index(r, (r % 2 == 0) ? c : side - 1 - c);
      if (k > 0) t.push_back(static_cast<uint32_t>(k));
    }
  std::vector<uint32_t> serpentine_next(n, 0);
  for (size_t i = 1; i + 1 < t.size(); ++i) serpentine_next[t[i]] = t[i + 1];
  for (uint32_t k = 1; k < n; ++k) add(0, k);
  g.src_ptr.push_back(g.dst.size());
  for (uint32_t i = 1; i < n; ++i) {
    add(i, 0);
    std::vector<uint32_t> near;
    if (serpentine_next[i]) near.push_back(serpentine_next[i]);
    for (long dr = -2; dr <= 2; ++dr)
      for (long dc = -2; dc <= 2; ++dc) {
        long j = index(static_cast<long>(cell[i].first) + dr, static_cast<long>(cell[i].second) + dc);
        if (j > 0 && static_cast<uint32_t>(j) != i) near.push_back(static_cast<uint32_t>(j));
      }
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
    for (uint32_t j : near) {
      double dx = P(j, 0) - P(i, 0), dy = P(j, 1) - P(i, 1);
      if (dx * dx + dy * dy <= 45.0 * 45.0 || j == serpentine_next[i]) add(i, j);
    }
    g.src_ptr.push_back(g.dst.size());
  }
  g.via_ptr.assign(g.dst.size() + 1, 0);
  g.kept.assign(n, 1);
  Instance in = BuildInstance(vp, vis, g);
  // Start tour: the serpentine with n / 20 random swaps t[i] <-> t[i+2] (each keeping every
  // step an edge).
  auto ok = [&](size_t i) {  // steps around positions i-1..i+1 exist
    const size_t s = t.size();
    for (size_t u = i - 1; u <= i + 1; ++u)
      if (!std::isfinite(in.StepEnergy(t[u % s], t[(u + 1) % s]))) return false;
    return true;
  };
  for (uint32_t swaps = 0; swaps < n / 20; ++swaps) {
    size_t i = 1 + rng() % (t.size() - 3);
    std::swap(t[i], t[i + 2]);
    if (!ok(i) || !ok(i + 2)) std::swap(t[i], t[i + 2]);
  }
  return in;
}

int RunSynthetic(const Args& a) {
  std::vector<uint32_t> tour;
  Instance in = Synthetic(static_cast<uint32_t>(a.synthetic), a.seed, &tour);
  Helpers helpers(in, a.neighbours);
  Work w(helpers);
  Individual ind;
  ind.tour = tour;
  ind.mask.assign(tour.size(), 0);
  for (size_t i = 1; i < tour.size(); ++i) ind.mask[i] = 1;
  w.Load(ind);
  const double e0 = w.energy();
  std::printf("synthetic: %zu stops (%u viewpoints, %zu edges), start tour %.1f J\n", tour.size() - 1,
              in.num_viewpoints, in.out_dst.size(), e0);
  auto pct = [&](double e) { return 100 * (e0 - e) / e0; };
  // Classic: one call (at most 100 moves), then calls until one changes nothing (capped).
  auto t0 = Clock::now();
  w.TourLocalSearchClassic();
  std::printf("classic  one call from the start: %.4f s, energy %.1f J (-%.2f%%)\n", Since(t0), w.energy(), pct(w.energy()));
  int calls = 1;
  while (Since(t0) < 120 && w.TourLocalSearchClassic()) ++calls;
  std::printf("classic  to its local optimum: %.3f s (%d calls%s), energy %.1f J (-%.2f%%)\n", Since(t0), calls,
              Since(t0) >= 120 ? ", stopped at 120 s" : "", w.energy(), pct(w.energy()));
  w.Load(ind);
  long long m0 = w.tour_moves();
  t0 = Clock::now();
  w.TourLocalSearchScalable();
  std::printf("scalable to its local optimum: %.4f s (%lld moves), energy %.1f J (-%.2f%%)\n", Since(t0),
              w.tour_moves() - m0, w.energy(), pct(w.energy()));
  // One pass that finds nothing (the cost of confirming a local optimum), each on the scalable
  // search's optimum.
  Individual opt = w.Export();
  t0 = Clock::now();
  w.TourLocalSearchScalable();
  double scalable_pass = Since(t0);
  w.Load(opt);
  t0 = Clock::now();
  bool changed = w.TourLocalSearchClassic();
  double classic_pass = Since(t0);
  std::printf("one pass over the local optimum: classic %.4f s%s, scalable %.4f s\n", classic_pass,
              changed ? " (found a move)" : "", scalable_pass);
  return 0;
}

int RunReopt(const Args& a) {
  ArtifactHeader header;
  SolutionData sd = ReadSolution(a.solution, &header);
  ObjectiveWeights weights{sd.w_e, sd.w_c, sd.w_p};
  Instance in = LoadInstance(a.viewpoints, a.visibility, a.graph, weights,
                             SortieParams{sd.battery_budget_j, sd.hover_j_per_photo});
  Solution sol;
  sol.tour = sd.tour;
  for (size_t i = 0; i < sd.photo_viewpoint.size(); ++i) sol.photos.push_back({sd.photo_viewpoint[i], sd.photo_direction[i]});
  sol.sortie_first = sd.sortie_first;
  sol.sortie_home = sd.sortie_home;
  Evaluation before = Evaluate(in, sol);
  Helpers helpers(in, a.neighbours);
  Work w(helpers);
  w.Load(FromSolution(sol));
  const double hover = in.hover_j_per_photo * static_cast<double>(w.photos());
  const double giant0 = w.energy() + hover;
  {
    // One call of each tour search on the plan's tour (timing; the kicks below start from the
    // scalable search's result anyway).
    Work c(helpers);
    c.Load(FromSolution(sol));
    auto t1 = Clock::now();
    c.TourLocalSearchClassic();
    std::printf("classic TourLocalSearch, one call: %.3f s, giant tour %.1f J\n", Since(t1), c.energy() + hover);
    const long long m1 = w.tour_moves();
    t1 = Clock::now();
    w.TourLocalSearchScalable();
    std::printf("scalable TourLocalSearch, one call (to a local optimum): %.3f s, %lld moves, giant tour %.1f J\n",
                Since(t1), w.tour_moves() - m1, w.energy() + hover);
  }
  std::optional<Deadline> deadline;
  if (a.kicks < 0) {
    deadline.emplace(Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.seconds)));
    w.set_deadline(&*deadline);
  }
  Rng rng = MakeRng(a.seed, 15, 0);
  auto t0 = Clock::now();
  long long kicks = 0;
  const long long m0 = w.tour_moves(), k0 = w.tour_kicks();
  // In rounds of kicks (the deadline is polled inside each). With a limited battery the moves
  // lower the giant tour's energy but the plan's energy is its optimal split's: each round
  // starts from the best tour so far and is kept only when its split (at the best of
  // Work::kRotations openings of the cycle) is cheaper, so the figure is the plan's energy.
  const long long total = a.kicks < 0 ? (1LL << 62) : a.kicks;
  Individual best;
  if (in.limited()) {
    w.Load(FromSolution(sol));
    best = w.Export();
  }
  int rounds = 0, kept = 0;
  while (kicks < total && !w.OutOfTime()) {
    int round = static_cast<int>(std::min<long long>(in.limited() ? 1000 : 10000, total - kicks));
    if (in.limited()) w.Load(best);
    w.TourKicksScalable(rng, round);
    kicks += round;
    ++rounds;
    if (in.limited()) {
      Individual next = w.Export();
      if (next.fitness < best.fitness - 1e-12) best = std::move(next), ++kept;
    }
  }
  if (in.limited()) w.Load(best);
  const double seconds = Since(t0);
  const double giant1 = w.energy() + hover;
  Solution after_sol = w.ToSolution();
  Evaluation after = Evaluate(in, after_sol);
  std::printf("tour-reopt: %s: %zu stops, %lld photos, %s battery\n", a.solution.c_str(), sd.tour.size() - 1,
              static_cast<long long>(w.photos()), in.limited() ? "limited" : "unlimited");
  std::printf("method: iterated scalable tour search, %lld kicks in %.1f s (%lld moves), seed %llu\n",
              w.tour_kicks() - k0, seconds, w.tour_moves() - m0, static_cast<unsigned long long>(a.seed));
  if (in.limited())
    std::printf("limited battery: %d rounds of 1,000 kicks, %d kept (their optimal split cheaper)\n", rounds, kept);
  std::printf("giant tour energy (closed, hover included): before %.1f J, after %.1f J, improvement %.3f%%\n", giant0,
              giant1, 100 * (giant0 - giant1) / giant0);
  std::printf("evaluated plan (%s): E before %.1f J, after %.1f J (%.3f%%); F before %.9f, after %.9f; feasible %s -> %s\n",
              in.limited() ? "optimal sortie split" : "one tour", before.energy_j, after.energy_j,
              100 * (before.energy_j - after.energy_j) / before.energy_j, before.fitness, after.fitness,
              before.feasible ? "yes" : "no", after.feasible ? "yes" : "no");
  // The figure: the plan's energy (unlimited: the tour; limited: the optimal split).
  std::printf("improvement_pct=%.4f\n", in.limited() ? 100 * (before.energy_j - after.energy_j) / before.energy_j
                                                       : 100 * (giant0 - giant1) / giant0);
  return 0;
}

}  // namespace
}  // namespace viewtour

int main(int argc, char** argv) {
  try {
    viewtour::Args a = viewtour::Parse(argc, argv);
    return a.synthetic > 0 ? viewtour::RunSynthetic(a) : viewtour::RunReopt(a);
  } catch (const viewtour::Error& e) {
    std::fprintf(stderr, "viewtour-tour-reopt: %s\n", e.what());
    if (e.exit_code() == 2) std::fputs(viewtour::kUsage, stderr);
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "viewtour-tour-reopt: %s\n", e.what());
    return 1;
  }
}
