// GA, greedy and the stage on synthetic instances: feasibility, agreement with the evaluator,
// the optimum on tiny instances (brute force, and CBC when it proves optimality), determinism
// across thread counts, and clear errors on bad input.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "common/artifacts.h"
#include "common/error.h"
#include "common/instance.h"
#include "stages/optimize/ga.h"
#include "stages/optimize/mip.h"
#include "stages/optimize/work.h"
#include "stages/optimize/test_fixtures.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;
using namespace testing_fixtures;

Instance Build(const Synthetic& s) { return BuildInstance(s.vp, s.vis, s.graph); }

// Exact optimum by enumeration: every photo set (n*A <= 20 poses), with the cheapest tour
// through its viewpoints from a Held-Karp table over all viewpoint subsets.
double BruteForceOptimum(const Instance& in) {
  const uint32_t n = in.num_viewpoints, A = in.num_directions, P = n * A;
  EXPECT_LE(P, 20u);
  const uint32_t others = n - 1, full = 1u << others;
  const double inf = std::numeric_limits<double>::infinity();
  // dp[S][j]: cheapest path 0 -> ... -> j visiting exactly S (bits over viewpoints 1..n-1), j in S.
  std::vector<double> dp(static_cast<size_t>(full) * others, inf);
  for (uint32_t j = 0; j < others; ++j) dp[(1u << j) * others + j] = in.EdgeEnergy(0, j + 1);
  for (uint32_t S = 1; S < full; ++S) {
    for (uint32_t j = 0; j < others; ++j) {
      double base = dp[static_cast<size_t>(S) * others + j];
      if (!(S >> j & 1u) || std::isinf(base)) continue;
      for (uint32_t k = 0; k < others; ++k) {
        if (S >> k & 1u) continue;
        double e = in.EdgeEnergy(j + 1, k + 1);
        size_t idx = static_cast<size_t>(S | (1u << k)) * others + k;
        dp[idx] = std::min(dp[idx], base + e);
      }
    }
  }
  std::vector<double> tour(full, inf);
  tour[0] = 0;
  for (uint32_t S = 1; S < full; ++S)
    for (uint32_t j = 0; j < others; ++j)
      if (S >> j & 1u) tour[S] = std::min(tour[S], dp[static_cast<size_t>(S) * others + j] + in.EdgeEnergy(j + 1, 0));
  double best = inf;
  uint32_t kappa = static_cast<uint32_t>(in.min_views);
  std::vector<uint32_t> count(in.num_samples), mask(in.num_samples);
  for (uint32_t Z = 0; Z < (1u << P); ++Z) {
    std::fill(count.begin(), count.end(), 0);
    std::fill(mask.begin(), mask.end(), 0);
    uint32_t Y = 0;
    for (uint32_t p = 0; p < P; ++p) {
      if (!(Z >> p & 1u)) continue;
      if (p / A > 0) Y |= 1u << (p / A - 1);
      for (uint64_t e = in.pose_ptr[p]; e < in.pose_ptr[p + 1]; ++e) {
        ++count[in.pose_sample[e]];
        mask[in.pose_sample[e]] |= in.pose_hemi[e];
      }
    }
    bool ok = true;
    for (uint32_t l = 0; l < in.num_samples && ok; ++l) ok = !in.constrained[l] || count[l] >= kappa;
    if (!ok || std::isinf(tour[Y])) continue;
    double c = 0;
    for (uint32_t l = 0; l < in.num_samples; ++l)
      for (uint32_t h = 0; h < in.num_hemi; ++h)
        if (mask[l] >> h & 1u) c += in.gamma[h];
    best = std::min(best, Fitness(in, tour[Y], c, __builtin_popcount(Z)));
  }
  return best;
}

GaOptions Preset(const std::string& name, uint64_t seed) {
  GaOptions o = GaPreset(name);
  o.seed = seed;
  return o;
}

TEST(Ga, RunningFiguresAgreeWithEvaluator) {
  Instance in = Build(MakeSynthetic(7, 40, 6, 80, 30, 0.08));
  for (const char* preset : {"default", "paper"}) {
    GaOptions o = Preset(preset, 3);
    o.generations = std::min(o.generations, 15);
    SolveResult r = RunGa(in, o);
    Evaluation ev = Evaluate(in, r.solution);
    EXPECT_TRUE(ev.feasible) << preset << ": " << (ev.violations.empty() ? "" : ev.violations[0]);
    EXPECT_NEAR(r.internal_fitness, ev.fitness, 1e-9) << preset;
    ASSERT_GE(r.history.size(), 8u);
    // The best F of the last history row is the returned solution's F.
    EXPECT_NEAR(r.history[r.history.size() - 3], ev.fitness, 1e-9) << preset;
  }
  SolveResult g = RunGreedy(in);
  Evaluation ev = Evaluate(in, g.solution);
  EXPECT_TRUE(ev.feasible);
  EXPECT_NEAR(g.internal_fitness, ev.fitness, 1e-9);
}

TEST(Ga, ReachesTheOptimumOnTinyInstances) {
  for (uint64_t inst = 1; inst <= 3; ++inst) {
    Instance in = Build(MakeSynthetic(100 + inst, 8, 2, 12, 100, 0.35));
    ASSERT_TRUE(InfeasibilityReasons(in).empty());
    double opt = BruteForceOptimum(in);
    ASSERT_TRUE(std::isfinite(opt)) ;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      SolveResult r = RunGa(in, Preset("default", seed));
      Evaluation ev = Evaluate(in, r.solution);
      EXPECT_TRUE(ev.feasible);
      EXPECT_NEAR(ev.fitness, opt, 1e-9) << "instance " << inst << " seed " << seed;
      SolveResult p = RunGa(in, Preset("paper", seed));
      Evaluation pe = Evaluate(in, p.solution);
      EXPECT_TRUE(pe.feasible);
      EXPECT_GE(pe.fitness, opt - 1e-9);
    }
    Evaluation ge = Evaluate(in, RunGreedy(in).solution);
    EXPECT_TRUE(ge.feasible);
    EXPECT_GE(ge.fitness, opt - 1e-9);
  }
}

// Against CBC on instances too large for enumeration (<= 15 viewpoints), when it proves optimality.
TEST(Ga, MatchesCbcProvenOptimum) {
  int compared = 0;
  for (uint64_t inst = 1; inst <= 2; ++inst) {
    Instance in = Build(MakeSynthetic(200 + inst, 14, 4, 30, 30, 0.2));
    if (!InfeasibilityReasons(in).empty()) continue;
    MipOptions m;
    m.time_limit_s = 60;
    MipResult exact = SolveMip(in, m);
    if (exact.status != "optimal") continue;
    ++compared;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      Evaluation ev = Evaluate(in, RunGa(in, Preset("default", seed)).solution);
      EXPECT_TRUE(ev.feasible);
      EXPECT_NEAR(ev.fitness, exact.objective, 1e-9) << "instance " << inst << " seed " << seed;
      Evaluation pe = Evaluate(in, RunGa(in, Preset("paper", seed)).solution);
      EXPECT_GE(pe.fitness, exact.objective - 1e-9);
    }
    EXPECT_GE(Evaluate(in, RunGreedy(in).solution).fitness, exact.objective - 1e-9);
  }
  if (compared == 0) GTEST_SKIP() << "SolveMip proved no optimum here (not available yet?)";
}

TEST(Ga, SameSeedSameSolutionForAnyThreadCount) {
  Instance in = Build(MakeSynthetic(11, 40, 6, 80, 30, 0.08));
  GaOptions o = Preset("default", 5);
  o.generations = 10;
  o.stagnation = 0;
  Solution one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = RunGa(in, o).solution;
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = RunGa(in, o).solution;
  }
  EXPECT_EQ(one.tour, two.tour);
  EXPECT_EQ(one.photos, two.photos);
}

// The stamped overlap lists of the swap search are a speed-up only: same solution as without.
TEST(Ga, FastSwapsChangeNothingButSpeed) {
  Instance in = Build(MakeSynthetic(13, 40, 6, 80, 30, 0.08));
  GaOptions o = Preset("default", 4);
  o.generations = 6;
  o.stagnation = 0;
  Solution fast = RunGa(in, o).solution;
  o.fast_swaps = false;
  Solution slow = RunGa(in, o).solution;
  EXPECT_EQ(fast.tour, slow.tour);
  EXPECT_EQ(fast.photos, slow.photos);
}

// The iterated tour search keeps the viewpoint set and the photos, never raises the energy, and
// its running energy is the evaluator's.
TEST(Ga, TourKicksNeverRaiseTheEnergy) {
  Instance in = Build(MakeSynthetic(17, 40, 6, 80, 40, 0.08));
  ASSERT_TRUE(InfeasibilityReasons(in).empty());
  Solution g = RunGreedy(in).solution;
  Helpers helpers(in, 10);
  Work w(helpers);
  w.Load(FromSolution(g));
  ASSERT_GE(w.tour().size(), 8u);
  double before = w.energy();
  std::vector<uint32_t> set_before(w.tour().begin(), w.tour().end());
  std::sort(set_before.begin(), set_before.end());
  Rng rng = MakeRng(1, 2, 3);
  w.TourKicks(rng, 100);
  EXPECT_LE(w.energy(), before + 1e-9);
  std::vector<uint32_t> set_after(w.tour().begin(), w.tour().end());
  std::sort(set_after.begin(), set_after.end());
  EXPECT_EQ(set_before, set_after);
  EXPECT_EQ(w.tour()[0], 0u);
  Evaluation ev = Evaluate(in, w.ToSolution());
  EXPECT_TRUE(ev.feasible) << (ev.violations.empty() ? "" : ev.violations[0]);
  EXPECT_NEAR(ev.energy_j, w.energy(), 1e-6 * std::max(1.0, w.energy()));
  EXPECT_NEAR(ev.fitness, w.Fitness(), 1e-9);
}

// A time limit that has already passed: every loop stops at its first poll, and what the GA
// returns still has the evaluator's F (a deadline leaves consistent states behind).
TEST(Ga, ExpiredDeadlineStillAgreesWithEvaluator) {
  Instance in = Build(MakeSynthetic(7, 40, 6, 80, 30, 0.08));
  for (const char* preset : {"default", "paper"}) {
    GaOptions o = Preset(preset, 5);
    o.time_limit_s = 1e-9;
    SolveResult r = RunGa(in, o);
    EXPECT_EQ(r.status, "time_limit") << preset;
    Evaluation ev = Evaluate(in, r.solution);
    EXPECT_NEAR(r.internal_fitness, ev.fitness, 1e-9) << preset;
    EXPECT_EQ(r.stats["generations"], 1) << preset;
  }
  Deadline past(Deadline::Clock::now());
  EXPECT_TRUE(past.Expired());
  EXPECT_FALSE(Deadline().Expired());
  GreedyOptions go;
  go.deadline = &past;
  SolveResult g = RunGreedy(in, go);
  EXPECT_NEAR(g.internal_fitness, Evaluate(in, g.solution).fitness, 1e-9);
}

// A time limit far away changes nothing: the same solution as without one.
TEST(Ga, DistantTimeLimitChangesNothing) {
  Instance in = Build(MakeSynthetic(21, 30, 4, 60, 30, 0.1));
  GaOptions o = Preset("default", 2);
  o.generations = 10;
  SolveResult a = RunGa(in, o);
  o.time_limit_s = 1e6;
  SolveResult b = RunGa(in, o);
  EXPECT_EQ(a.solution.tour, b.solution.tour);
  EXPECT_EQ(a.solution.photos, b.solution.photos);
  EXPECT_EQ(a.internal_fitness, b.internal_fitness);
}

// ---- The scalable tour search (tours of Work::kLargeTour stops or more).

// A tour through every usable viewpoint of a 320-viewpoint synthetic instance (cheapest
// insertion in index order, then random swaps t[i] <-> t[i+2] that keep every step an edge),
// one photo per stop.
struct BigTour {
  Instance in;
  Individual ind;
};
BigTour MakeBigTour(uint64_t seed) {
  BigTour b{Build(MakeSynthetic(seed, 320, 1, 4, 14, 0.05)), {}};
  Helpers helpers(b.in, 10);
  Work w(helpers);
  Individual empty;
  empty.tour = {0};
  empty.mask = {0};
  w.Load(empty);
  for (uint32_t k : helpers.usable_list)
    if (!w.OnTour(k)) w.InsertAnyhow(k);
  b.ind.tour = w.tour();
  std::vector<uint32_t>& t = b.ind.tour;
  Rng rng = MakeRng(seed, 1, 1);
  auto ok = [&](size_t i) {
    for (size_t u = i - 1; u <= i + 1; ++u)
      if (!std::isfinite(b.in.StepEnergy(t[u % t.size()], t[(u + 1) % t.size()]))) return false;
    return true;
  };
  for (int r = 0; r < 200; ++r) {
    size_t i = 1 + rng() % (t.size() - 3);
    std::swap(t[i], t[i + 2]);
    if (!ok(i) || !ok(i + 2)) std::swap(t[i], t[i + 2]);
  }
  b.ind.mask.assign(t.size(), 1);
  b.ind.mask[0] = 0;
  return b;
}

double TourEnergy(const Instance& in, const std::vector<uint32_t>& t) {
  double e = 0;
  for (size_t i = 0; i < t.size(); ++i) e += in.StepEnergy(t[i], t[(i + 1) % t.size()]);
  return e;
}

std::vector<uint32_t> Sorted(std::vector<uint32_t> v) {
  std::sort(v.begin(), v.end());
  return v;
}

// The scalable search keeps the stops, lowers the energy, keeps its running energy exact, and
// ends where the classic search (first improvement over the whole tour) finds no move either.
TEST(TourSearch, ScalableSearchReachesALocalOptimumOfTheClassicMoves) {
  for (uint64_t seed : {3, 4}) {
    BigTour b = MakeBigTour(seed);
    ASSERT_GE(b.ind.tour.size(), Work::kLargeTour) << "the instance must exercise the scalable search";
    Helpers helpers(b.in, 10);
    Work w(helpers);
    w.Load(b.ind);
    const double before = w.energy();
    ASSERT_TRUE(std::isfinite(before));
    EXPECT_TRUE(w.TourLocalSearch());  // the dispatch takes the scalable search here
    EXPECT_GT(w.tour_moves(), 0);
    EXPECT_LT(w.energy(), before);
    EXPECT_EQ(w.tour()[0], 0u);
    EXPECT_EQ(Sorted(w.tour()), Sorted(b.ind.tour));
    EXPECT_NEAR(w.energy(), TourEnergy(b.in, w.tour()), 1e-6 * before);
    Evaluation ev = Evaluate(b.in, w.ToSolution());
    EXPECT_NEAR(ev.energy_j, w.energy(), 1e-6 * before);
    EXPECT_NEAR(ev.fitness, w.Fitness(), 1e-9);
    const std::vector<uint32_t> optimum = w.tour();
    EXPECT_FALSE(w.TourLocalSearchClassic()) << "seed " << seed;
    EXPECT_EQ(w.tour(), optimum);
    // From the same start the classic search (100 moves per call) stops far higher.
    Work c(helpers);
    c.Load(b.ind);
    c.TourLocalSearchClassic();
    EXPECT_GT(c.energy(), w.energy());
  }
}

// The scalable kicks never raise the energy, undo rejected kicks exactly (the running energy
// stays the recomputed one), and are deterministic for a seed.
TEST(TourSearch, ScalableKicksNeverRaiseTheEnergyAndRepeat) {
  BigTour b = MakeBigTour(5);
  Helpers helpers(b.in, 10);
  std::vector<uint32_t> first;
  for (int run = 0; run < 2; ++run) {
    Work w(helpers);
    w.Load(b.ind);
    w.TourLocalSearch();
    const double local = w.energy();
    Rng rng = MakeRng(9, 9, 9);
    w.TourKicks(rng, 3000);
    EXPECT_LE(w.energy(), local + 1e-9);
    EXPECT_EQ(Sorted(w.tour()), Sorted(b.ind.tour));
    EXPECT_EQ(w.tour()[0], 0u);
    EXPECT_NEAR(w.energy(), TourEnergy(b.in, w.tour()), 1e-6 * local);
    if (run == 0) first = w.tour();
    else EXPECT_EQ(w.tour(), first);
  }
}

// The GA on an instance whose tours take the scalable search and the final polish: its running
// figures still agree with the evaluator, with an unlimited and a limited battery.
TEST(TourSearch, GaWithLargeToursAgreesWithEvaluator) {
  Synthetic syn = MakeSynthetic(8, 400, 1, 400, 14, 0.0125);
  for (double budget : {0.0, 30000.0}) {
    Instance in = BuildInstance(syn.vp, syn.vis, syn.graph, {}, SortieParams{budget, 20});
    GaOptions o = Preset("default", 4);
    o.generations = 2;
    SolveResult r = RunGa(in, o);
    ASSERT_GE(r.solution.tour.size(), Work::kLargeTour) << "budget " << budget;
    Evaluation ev = Evaluate(in, r.solution);
    EXPECT_TRUE(ev.feasible) << budget << ": " << (ev.violations.empty() ? "" : ev.violations[0]);
    EXPECT_NEAR(r.internal_fitness, ev.fitness, 1e-9) << "budget " << budget;
    EXPECT_NEAR(r.history[r.history.size() - 3], ev.fitness, 1e-9) << "budget " << budget;
  }
}

// An expired deadline stops the scalable search and kicks at once, leaving the tour as it was.
TEST(TourSearch, ExpiredDeadlineStopsTheScalableSearch) {
  BigTour b = MakeBigTour(6);
  Helpers helpers(b.in, 10);
  Work w(helpers);
  Deadline past(Deadline::Clock::now());
  w.set_deadline(&past);
  w.Load(b.ind);
  const double before = w.energy();
  w.TourLocalSearch();
  Rng rng = MakeRng(1, 1, 1);
  w.TourKicks(rng, 100);
  // At most the first 63 queued stops were looked at before the first poll.
  EXPECT_LE(w.tour_moves(), 63);
  EXPECT_NEAR(w.energy(), TourEnergy(b.in, w.tour()), 1e-6 * before);
}

// ---- The stage as a process.

std::string Args(const Files& f) {
  return std::string(VIEWTOUR_OPTIMIZE_EXE) + " --viewpoints " + f.vp + " --visibility " + f.vis +
         " --graph " + f.graph;
}

TEST(Stage, ThreadsOneAndTwoGiveIdenticalFilesAndEvaluateAgrees) {
  fs::path dir = TempDir();
  Files f = WriteArtifacts(MakeSynthetic(21, 30, 4, 60, 30, 0.1), dir, "a");
  std::string out;
  for (const char* solver : {"ga", "greedy"}) {
    std::string s1 = (dir / (std::string(solver) + "1.h5")).string();
    std::string s2 = (dir / (std::string(solver) + "2.h5")).string();
    std::string common = "SOURCE_DATE_EPOCH=1700000000 " + Args(f) + " --solver " + solver +
                         " --generations 12 --seed 4 --log_level warn";
    ASSERT_EQ(RunCommand(common + " --threads 1 --output " + s1, &out), 0) << out;
    ASSERT_EQ(RunCommand(common + " --threads 2 --output " + s2, &out), 0) << out;
    EXPECT_EQ(Bytes(s1), Bytes(s2)) << solver;
    ASSERT_EQ(RunCommand(Args(f) + " --evaluate " + s1, &out), 0) << out;
    EXPECT_NE(out.find("feasible: yes"), std::string::npos) << out;
    SolutionData d = ReadSolution(s1);
    EXPECT_TRUE(d.feasible);
    EXPECT_EQ(d.solver, solver);
    EXPECT_GT(d.E_norm, 0);
    if (std::string(solver) == "ga") {
      EXPECT_EQ(d.history.size() % 4, 0u);
      EXPECT_GE(d.history.size(), 8u);
    }
  }
  fs::remove_all(dir);
}

TEST(Stage, BadInputsGetClearErrors) {
  fs::path dir = TempDir();
  std::string out;
  Synthetic s = MakeSynthetic(31, 12, 3, 20, 30, 0.3);
  Files a = WriteArtifacts(s, dir, "a");
  Synthetic other = s;
  other.vp.positions[3] += 1;
  Files b = WriteArtifacts(other, dir, "b");
  // Mismatched: graph made from another viewpoints file.
  Files mixed{a.vp, a.vis, b.graph};
  EXPECT_EQ(RunCommand(Args(mixed) + " --output " + (dir / "x.h5").string(), &out), 3);
  EXPECT_NE(out.find("was made from a different viewpoints file"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "x.h5"));
  // A mandatory viewpoint that the graph drops.
  Synthetic dropped = s;
  dropped.vp.mandatory = {0, 5};
  dropped.graph.kept[5] = 0;
  Files c = WriteArtifacts(dropped, dir, "c");
  EXPECT_EQ(RunCommand(Args(c) + " --output " + (dir / "x.h5").string(), &out), 3);
  EXPECT_NE(out.find("mandatory viewpoint 5 is dropped"), std::string::npos) << out;
  // A constrained sample whose poses are at viewpoints no tour can reach (strict adjacency:
  // viewpoints 1 and 2 only linked to each other).
  Synthetic cut = MakeSynthetic(32, 6, 2, 8, 30, 0.0);
  cut.vis.pose_ptr = {0, 0, 0, 1, 2, 3, 4, 4, 4, 4, 4, 4, 4};
  cut.vis.sample = {0, 0, 0, 0};
  cut.vis.hemi = {1, 1, 1, 1};
  cut.vis.view_count = {4, 0, 0, 0, 0, 0, 0, 0};
  cut.vis.constrained = {1, 0, 0, 0, 0, 0, 0, 0};
  cut.graph.src_ptr = {0, 3, 4, 5, 6, 7, 8};
  cut.graph.dst = {3, 4, 5, 2, 1, 0, 0, 0};
  cut.graph.energy = {1, 1, 1, 1, 1, 1, 1, 1};
  cut.graph.length = cut.graph.energy;
  cut.graph.via_ptr.assign(9, 0);
  Files d = WriteArtifacts(cut, dir, "d");
  EXPECT_EQ(RunCommand(Args(d) + " --output " + (dir / "x.h5").string(), &out), 3);
  EXPECT_NE(out.find("cannot get 3 views"), std::string::npos) << out;
  EXPECT_NE(out.find("0 (0)"), std::string::npos) << out;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
