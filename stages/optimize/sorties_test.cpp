// Sorties (SPEC §2.7): battery-limited plans, the split inside the search, and the promise that
// an unlimited battery with no hover cost reproduces the single-tour solutions of before.
#include <cmath>
#include <cstdlib>
#include <limits>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "common/instance.h"
#include "stages/optimize/ga.h"
#include "stages/optimize/test_fixtures.h"

namespace viewtour {
namespace {
using namespace testing_fixtures;

std::string Args(const Files& f) {
  return std::string(VIEWTOUR_OPTIMIZE_EXE) + " --viewpoints " + f.vp + " --visibility " + f.vis +
         " --graph " + f.graph;
}

// Tour and photos of a solution file, one line each.
std::string TourAndPhotos(const std::string& path) {
  SolutionData d = ReadSolution(path);
  std::ostringstream os;
  os << "tour";
  for (uint32_t k : d.tour) os << ' ' << k;
  os << "\nphotos";
  for (size_t i = 0; i < d.photo_viewpoint.size(); ++i) os << ' ' << d.photo_viewpoint[i] << ':' << d.photo_direction[i];
  os << '\n';
  return os.str();
}

// testdata/single_tour_golden.txt holds the tours and photos that viewtour-optimize 0.2.0 (commit
// bdb5574, before sorties existed) wrote for these runs. An unlimited battery without hover cost
// must give them back exactly. VIEWTOUR_WRITE_GOLDEN=1 rewrites the file (only ever from a build
// of that commit).
TEST(Sorties, UnlimitedBatteryReproducesTheSingleTourSolutions) {
  fs::path dir = TempDir() / "golden";
  fs::create_directories(dir);
  Files f = WriteArtifacts(MakeSynthetic(21, 30, 4, 60, 30, 0.1), dir, "g");
  Files f2 = WriteArtifacts(MakeSynthetic(7, 40, 6, 90, 28, 0.08), dir, "h");
  const bool write = std::getenv("VIEWTOUR_WRITE_GOLDEN") != nullptr;
  const std::string extra = write ? "" : " --battery_wh 0 --hover_power_w 0";
  std::string got, out;
  int run = 0;
  for (const Files* files : {&f, &f2}) {
    for (const char* solver : {"--solver ga --generations 12 --seed 4", "--solver greedy",
                               "--solver ga --preset paper --generations 6 --seed 9",
                               "--solver ga --time_limit 0 --generations 30 --seed 2"}) {
      std::string sol = (dir / ("s" + std::to_string(run++) + ".h5")).string();
      ASSERT_EQ(RunCommand("SOURCE_DATE_EPOCH=1700000000 " + Args(*files) + " " + solver + extra +
                               " --threads 2 --log_level warn --output " + sol, &out), 0) << out;
      got += std::string(solver) + "\n" + TourAndPhotos(sol);
    }
  }
  const std::string golden = std::string(VIEWTOUR_OPTIMIZE_TESTDATA) + "/single_tour_golden.txt";
  if (write) {
    std::ofstream(golden) << got;
    GTEST_SKIP() << "wrote " << golden;
  }
  EXPECT_EQ(got, Bytes(golden));
  fs::remove_all(dir);
}

// A limited-battery instance: the synthetic one with `homes` and a budget of `budget_j`.
Instance Limited(const Synthetic& syn, double budget_j, double hover_j = 50) {
  return BuildInstance(syn.vp, syn.vis, syn.graph, {}, SortieParams{budget_j, hover_j});
}

// Brute force over every set of cut points (s <= 14), each sortie at its best home.
double BruteForceSplit(const Instance& in, const std::vector<uint32_t>& tour, const std::vector<int>& photos) {
  const size_t s = tour.size() - 1;
  double best = std::numeric_limits<double>::infinity();
  for (uint32_t cuts = 0; cuts < (1u << (s - 1)); ++cuts) {
    double total = 0;
    size_t a = 1;
    bool ok = true;
    for (size_t b = 1; b <= s && ok; ++b) {
      if (b < s && !(cuts >> (b - 1) & 1u)) continue;  // no cut after stop b
      double e = std::numeric_limits<double>::infinity();
      for (size_t h = 0; h < in.homes.size(); ++h) {
        double x = in.leg_out[h][tour[a]] + in.leg_back[h][tour[b]];
        e = std::min(e, x);
      }
      for (size_t i = a; i < b; ++i) e += in.EdgeEnergy(tour[i], tour[i + 1]);
      for (size_t i = a; i <= b; ++i) e += in.hover_j_per_photo * photos[i];
      if (!(e <= in.budget_j)) ok = false;
      total += e;
      a = b + 1;
    }
    if (ok) best = std::min(best, total);
  }
  return best;
}

TEST(Sorties, SplitIsTheOptimalSplitOfTheTour) {
  int checked = 0, multi = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    Synthetic syn = MakeSynthetic(seed, 16, 3, 30, 35, 0.2);
    syn.vp.homes = {0, 1 + static_cast<uint32_t>(seed % 5)};
    Instance unlimited = BuildInstance(syn.vp, syn.vis, syn.graph);
    // A random tour along graph edges of usable viewpoints (a path; the split needs no closure).
    std::mt19937_64 rng(seed);
    std::vector<uint32_t> tour{0};
    std::vector<uint8_t> used(unlimited.num_viewpoints, 0);
    used[0] = 1;
    for (uint32_t home : syn.vp.homes) used[home] = 1;
    for (int step = 0; step < 12; ++step) {
      std::vector<uint32_t> next;
      for (uint64_t e = unlimited.out_ptr[tour.back()]; e < unlimited.out_ptr[tour.back() + 1]; ++e)
        if (!used[unlimited.out_dst[e]]) next.push_back(unlimited.out_dst[e]);
      if (next.empty()) break;
      uint32_t k = next[rng() % next.size()];
      used[k] = 1;
      tour.push_back(k);
    }
    if (tour.size() < 5) continue;
    std::vector<int> photos(tour.size(), 0);
    for (size_t i = 1; i < tour.size(); ++i) photos[i] = 1 + static_cast<int>(rng() % 3);
    Instance probe = Limited(syn, 1e12);
    double closed = 0;
    for (size_t i = 1; i + 1 < tour.size(); ++i) closed += probe.EdgeEnergy(tour[i], tour[i + 1]);
    for (double share : {0.35, 0.6, 1.5}) {
      Instance in = Limited(syn, share * closed + 4000);
      SortieSplit split = SplitTour(in, tour, photos);
      double brute = BruteForceSplit(in, tour, photos);
      ASSERT_EQ(split.ok, std::isfinite(brute)) << "seed " << seed;
      if (!split.ok) continue;
      EXPECT_NEAR(split.energy_j, brute, 1e-6 * brute) << "seed " << seed << " share " << share;
      ASSERT_EQ(split.first.size(), split.home.size() + 1);
      EXPECT_EQ(split.first.front(), 1u);
      EXPECT_EQ(split.first.back(), tour.size());
      double sum = 0;
      for (double e : split.energy) {
        EXPECT_LE(e, in.budget_j);
        sum += e;
      }
      EXPECT_NEAR(sum, split.energy_j, 1e-6 * sum);
      // The evaluator agrees with the split (photos at the stops as counted).
      Solution sol;
      sol.tour = tour;
      for (size_t i = 1; i < tour.size(); ++i)
        for (int a = 0; a < photos[i]; ++a) sol.photos.push_back({tour[i], static_cast<uint16_t>(a)});
      sol.sortie_first = split.first;
      sol.sortie_home = split.home;
      Evaluation ev = Evaluate(in, sol);
      EXPECT_NEAR(ev.energy_j, split.energy_j, 1e-6 * split.energy_j);
      ASSERT_EQ(ev.sortie_energy_j.size(), split.energy.size());
      for (size_t q = 0; q < split.energy.size(); ++q) EXPECT_NEAR(ev.sortie_energy_j[q], split.energy[q], 1e-6);
      for (const auto& v : ev.violations) EXPECT_EQ(v.find("sortie"), std::string::npos) << v;
      ++checked;
      if (split.home.size() > 1) ++multi;
    }
  }
  EXPECT_GE(checked, 20);
  EXPECT_GE(multi, 8) << "too few splits with several sorties: the test checks little";
}

TEST(Sorties, EvaluatorFlagsASortieOverBudgetAndABadHome) {
  Synthetic syn = MakeSynthetic(5, 20, 3, 40, 40, 0.25);
  Instance in = Limited(syn, 1e12);
  SolveResult r = RunGreedy(in);
  Evaluation ok = Evaluate(in, r.solution);
  ASSERT_TRUE(ok.feasible) << ok.violations[0];
  ASSERT_EQ(ok.sortie_energy_j.size(), 1u);
  Instance tight = Limited(syn, ok.sortie_energy_j[0] * 0.9);
  Evaluation over = Evaluate(tight, r.solution);  // the same single sortie, now over budget
  EXPECT_FALSE(over.feasible);
  bool flagged = false;
  for (const auto& v : over.violations) flagged |= v.find("above the budget") != std::string::npos;
  EXPECT_TRUE(flagged);
  Solution bad = r.solution;
  bad.sortie_first = {1, static_cast<uint32_t>(bad.tour.size())};
  bad.sortie_home = {3};  // not a home
  Evaluation nohome = Evaluate(in, bad);
  EXPECT_FALSE(nohome.feasible);
}

// Every sortie of the GA's and the greedy plan fits the budget, on instances that need several,
// and the split inside the search never loses to splitting the GA's best tour afterwards on the
// same individual (the joint fitness is the split's).
TEST(Sorties, GaAndGreedyPlansFitTheBudget) {
  int multi = 0;
  for (uint64_t seed : {3, 8, 13}) {
    Synthetic syn = MakeSynthetic(seed, 36, 4, 70, 30, 0.1);
    syn.vp.homes = {0, 7};
    Instance probe = Limited(syn, 1e12, 60);
    SolveResult g0 = RunGreedy(probe);
    double e_one = Evaluate(probe, g0.solution).energy_j;
    Instance in = Limited(syn, 0.4 * e_one, 60);
    CheckInstanceFeasible(in, "synthetic");
    GaOptions ga = GaPreset("default");
    ga.seed = seed;
    ga.generations = 15;
    for (int solver = 0; solver < 2; ++solver) {
      SolveResult r = solver == 0 ? RunGreedy(in) : RunGa(in, ga);
      Evaluation ev = Evaluate(in, r.solution);
      EXPECT_TRUE(ev.feasible) << (ev.violations.empty() ? "" : ev.violations[0]);
      ASSERT_FALSE(ev.sortie_energy_j.empty());
      for (double e : ev.sortie_energy_j) EXPECT_LE(e, in.budget_j);
      EXPECT_GE(static_cast<double>(ev.sortie_energy_j.size()), std::ceil(ev.energy_j / in.budget_j - 1e-9));
      if (ev.sortie_energy_j.size() > 1) ++multi;
      for (uint32_t h : ev.sortie_home) EXPECT_TRUE(h == 0 || h == 7);
      if (solver == 1) EXPECT_NEAR(ev.fitness, r.internal_fitness, 1e-9);
    }
  }
  EXPECT_GE(multi, 4);
}

TEST(Sorties, StageRefusesWhatItCannotPlan) {
  fs::path dir = TempDir() / "refuse";
  fs::create_directories(dir);
  Files f = WriteArtifacts(MakeSynthetic(11, 20, 3, 40, 40, 0.25), dir, "r");
  const std::string out = (dir / "x.h5").string();
  std::string log;
  for (const char* solver : {"--solver mip", "--solver bound", "--solver ga --preset paper"}) {
    EXPECT_EQ(RunCommand(Args(f) + " " + solver + " --battery_wh 50 --output " + out, &log), 2) << log;
    EXPECT_NE(log.find("does not plan battery-limited sorties"), std::string::npos) << log;
  }
  EXPECT_EQ(RunCommand(Args(f) + " --solver mip --hover_power_w 100 --output " + out, &log), 2) << log;
  EXPECT_EQ(RunCommand(Args(f) + " --profile nosuch --output " + out, &log), 2) << log;
  EXPECT_NE(log.find("'nosuch' is not one of mavic3e"), std::string::npos) << log;
  // A battery too small for any out-and-back flight: exit 3, the viewpoint and its energy named.
  EXPECT_EQ(RunCommand(Args(f) + " --battery_wh 0.05 --output " + out, &log), 3) << log;
  EXPECT_NE(log.find("cannot be flown out to and back from any home"), std::string::npos) << log;
  EXPECT_NE(log.find(" J"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  fs::remove_all(dir);
}

TEST(Sorties, LimitedPlansAreTheSameForAnyThreadCount) {
  fs::path dir = TempDir() / "threads";
  fs::create_directories(dir);
  Synthetic syn = MakeSynthetic(21, 30, 4, 60, 30, 0.1);
  syn.vp.homes = {0, 4};
  Files f = WriteArtifacts(syn, dir, "t");
  std::string log;
  const std::string common = "SOURCE_DATE_EPOCH=1700000000 " + Args(f) +
                             " --battery_wh 3 --battery_reserve 0 --generations 10 --seed 3 --log_level warn";
  ASSERT_EQ(RunCommand(common + " --threads 1 --output " + (dir / "a.h5").string(), &log), 0) << log;
  ASSERT_EQ(RunCommand(common + " --threads 2 --output " + (dir / "b.h5").string(), &log), 0) << log;
  EXPECT_EQ(Bytes((dir / "a.h5").string()), Bytes((dir / "b.h5").string()));
  SolutionData d = ReadSolution((dir / "a.h5").string());
  EXPECT_GE(d.num_sorties(), 2u) << "the budget should need several sorties";
  EXPECT_DOUBLE_EQ(d.battery_budget_j, 3.0 * 3600);
  ASSERT_EQ(RunCommand(Args(f) + " --evaluate " + (dir / "a.h5").string(), &log), 0) << log;
  EXPECT_NE(log.find("feasible: yes"), std::string::npos) << log;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
