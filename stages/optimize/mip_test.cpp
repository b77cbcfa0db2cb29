// Tests of the exact solver: branch-and-cut == compact flow == brute force on tiny instances,
// reductions keep the optimum, separation on a hand-made two-subtour point, bounds, warm start,
// MIP objective == Evaluate's F.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <CbcModel.hpp>
#include <CoinMessageHandler.hpp>
#include <OsiClpSolverInterface.hpp>
#include <gtest/gtest.h>

#include "common/instance.h"
#include "stages/optimize/mip.h"
#include "stages/optimize/mip_model.h"

namespace viewtour {
namespace {

struct TinySpec {
  uint32_t n = 6;          // viewpoints (0 = start)
  uint32_t dirs = 2;       // |A|
  uint32_t samples = 8;
  uint32_t hemi = 4;
  double see_probability = 0.35;
  double radius = 1e9;     // edge iff distance <= radius (the start links to everything)
  int kappa = 2;
  std::vector<uint32_t> mandatory;  // besides the start
  std::vector<uint32_t> blind;      // viewpoints whose poses see nothing
  uint64_t seed = 1;
};

// A random instance through the real BuildInstance (so the normalizers are SPEC §2.5's).
Instance MakeInstance(const TinySpec& spec) {
  std::mt19937_64 rng(spec.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ViewpointsData vp;
  for (uint32_t k = 0; k < spec.n; ++k) {
    vp.positions.push_back(100 * unit(rng));
    vp.positions.push_back(100 * unit(rng));
    vp.positions.push_back(k == 0 ? 2.0 : 10 + 30 * unit(rng));
  }
  vp.mandatory = {0};
  for (uint32_t k : spec.mandatory) vp.mandatory.push_back(k);
  for (uint32_t a = 0; a < spec.dirs; ++a) {
    vp.directions.insert(vp.directions.end(), {1.0f, 0.0f, 0.0f});
    vp.yaw_deg.push_back(static_cast<float>(a * 90));
    vp.pitch_deg.push_back(-45.0f);
  }
  VisibilityData vis;
  vis.num_viewpoints = spec.n;
  vis.num_directions = spec.dirs;
  vis.num_samples = spec.samples;
  vis.min_views = spec.kappa;
  vis.pose_ptr.push_back(0);
  for (uint32_t k = 0; k < spec.n; ++k) {
    const bool blind = std::find(spec.blind.begin(), spec.blind.end(), k) != spec.blind.end();
    for (uint32_t a = 0; a < spec.dirs; ++a) {
      for (uint32_t l = 0; l < spec.samples; ++l) {
        if (blind || unit(rng) >= spec.see_probability) continue;
        vis.sample.push_back(l);
        vis.hemi.push_back(static_cast<uint32_t>(rng() & ((1u << spec.hemi) - 1u)));
      }
      vis.pose_ptr.push_back(vis.sample.size());
    }
  }
  for (uint32_t h = 0; h < spec.hemi; ++h) {
    vis.hemi_directions.insert(vis.hemi_directions.end(), {0.0f, 0.0f, 1.0f});
    vis.hemi_gamma.push_back(0.3f + 0.7f * static_cast<float>(unit(rng)));
  }
  vis.view_count.assign(spec.samples, 0);
  vis.constrained.assign(spec.samples, 0);
  GraphData g;
  g.src_ptr.push_back(0);
  for (uint32_t i = 0; i < spec.n; ++i) {
    for (uint32_t j = 0; j < spec.n; ++j) {
      if (i == j) continue;
      const double* a = &vp.positions[3 * i];
      const double* b = &vp.positions[3 * j];
      double d = std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                           (a[2] - b[2]) * (a[2] - b[2]));
      if (d > spec.radius && i != 0 && j != 0) continue;
      double dz = b[2] - a[2];
      g.dst.push_back(j);
      g.energy.push_back(20 * d + 119 * std::max(dz, 0.0) + 166 * std::max(-dz, 0.0));
      g.length.push_back(d);
    }
    g.src_ptr.push_back(g.dst.size());
  }
  g.via_ptr.assign(g.dst.size() + 1, 0);
  g.kept.assign(spec.n, 1);
  return BuildInstance(vp, vis, g);
}

// Brute force over viewpoint subsets, tours and photo subsets (tiny instances only).
double BruteForce(const Instance& in, Solution* best_solution) {
  const uint32_t n = in.num_viewpoints, num_dirs = in.num_directions;
  double best = std::numeric_limits<double>::infinity();
  for (uint32_t mask = 1; mask < (1u << n); mask += 2) {  // always contains the start
    bool ok = true;
    for (uint32_t k : in.mandatory_list) ok = ok && (mask >> k & 1u);
    if (!ok) continue;
    std::vector<uint32_t> rest;
    for (uint32_t k = 1; k < n; ++k)
      if (mask >> k & 1u) rest.push_back(k);
    // Cheapest tour through the subset.
    double best_e = rest.empty() ? 0 : std::numeric_limits<double>::infinity();
    std::vector<uint32_t> best_tour{0};
    if (!rest.empty()) {
      std::sort(rest.begin(), rest.end());
      do {
        double e = 0;
        uint32_t prev = 0;
        for (uint32_t k : rest) e += in.EdgeEnergy(prev, k), prev = k;
        e += in.EdgeEnergy(prev, 0);
        if (e < best_e) {
          best_e = e;
          best_tour = {0};
          best_tour.insert(best_tour.end(), rest.begin(), rest.end());
        }
      } while (std::next_permutation(rest.begin(), rest.end()));
    }
    if (!std::isfinite(best_e)) continue;
    std::vector<std::pair<uint32_t, uint16_t>> poses;
    for (uint32_t k : best_tour)
      for (uint32_t a = 0; a < num_dirs; ++a) poses.emplace_back(k, static_cast<uint16_t>(a));
    for (uint64_t pm = 0; pm < (uint64_t{1} << poses.size()); ++pm) {
      Solution s;
      s.tour = best_tour;
      for (size_t i = 0; i < poses.size(); ++i)
        if (pm >> i & 1u) s.photos.push_back(poses[i]);
      Evaluation ev = Evaluate(in, s);
      if (ev.feasible && ev.fitness < best) {
        best = ev.fitness;
        if (best_solution) *best_solution = s;
      }
    }
  }
  return best;
}

// A feasible (poor) solution: every usable viewpoint in index order (complete graphs only),
// every pose that sees something, one photo at any viewpoint still without one.
Solution AllSolution(const Instance& in) {
  Solution s;
  for (uint32_t k = 0; k < in.num_viewpoints; ++k)
    if (in.usable[k]) s.tour.push_back(k);
  for (uint32_t k : s.tour) {
    bool any = false;
    for (uint32_t a = 0; a < in.num_directions; ++a) {
      uint64_t p = uint64_t{k} * in.num_directions + a;
      if (in.pose_ptr[p + 1] > in.pose_ptr[p]) s.photos.emplace_back(k, static_cast<uint16_t>(a)), any = true;
    }
    if (!any && k != 0) s.photos.emplace_back(k, static_cast<uint16_t>(0));
  }
  return s;
}

MipOptions Options(bool branch_and_cut, bool reduce) {
  MipOptions o;
  o.time_limit_s = 60;
  o.branch_and_cut = branch_and_cut;
  o.reduce = reduce;
  o.verbose = std::getenv("VIEWTOUR_MIP_VERBOSE") != nullptr;  // CBC's log, for debugging only
  return o;
}

// A random instance of n viewpoints with 3 directions and `samples` samples.
TinySpec SmallSpec(uint32_t n, uint32_t samples, uint64_t seed) {
  TinySpec spec;
  spec.n = n;
  spec.dirs = 3;
  spec.samples = samples;
  spec.seed = seed;
  return spec;
}

TEST(Mip, BranchAndCutEqualsCompactAndBruteForceOnTinyInstances) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    TinySpec spec;
    spec.seed = seed;
    spec.radius = seed % 2 ? 1e9 : 75;  // sparse graphs too
    if (seed == 3) spec.blind = {2};
    if (seed == 4) spec.mandatory = {5};
    Instance in = MakeInstance(spec);
    double brute = BruteForce(in, nullptr);
    for (bool bc : {true, false}) {
      for (bool reduce : {true, false}) {
        MipResult r = SolveMip(in, Options(bc, reduce));
        if (!std::isfinite(brute)) {  // no feasible solution exists: both models must say so
          EXPECT_EQ(r.status, "infeasible") << "seed " << seed;
          EXPECT_FALSE(r.has_solution);
          continue;
        }
        ASSERT_TRUE(r.has_solution) << "seed " << seed << " bc " << bc << " reduce " << reduce;
        EXPECT_EQ(r.status, "optimal");
        EXPECT_NEAR(r.objective, brute, 1e-9) << "seed " << seed << " bc " << bc << " reduce " << reduce;
        EXPECT_LE(r.bound, r.objective + 1e-9);
        Evaluation ev = Evaluate(in, r.solution);
        EXPECT_TRUE(ev.feasible);
        EXPECT_NEAR(ev.fitness, r.objective, 1e-12);
      }
    }
  }
}

TEST(Mip, BranchAndCutEqualsCompactOnLargerInstances) {
  for (uint64_t seed = 11; seed <= 12; ++seed) {
    TinySpec spec = SmallSpec(10, 14, seed);
    spec.radius = 55;
    spec.see_probability = 0.2;
    Instance in = MakeInstance(spec);
    MipResult bc = SolveMip(in, Options(true, true));
    MipResult compact = SolveMip(in, Options(false, false));
    ASSERT_TRUE(bc.has_solution && compact.has_solution) << "seed " << seed;
    EXPECT_EQ(bc.status, "optimal");
    EXPECT_EQ(compact.status, "optimal");
    EXPECT_NEAR(bc.objective, compact.objective, 1e-9) << "seed " << seed;
    EXPECT_GT(bc.solution.tour.size(), 2u);  // the instances need a real tour
  }
}

TEST(Mip, ModelObjectiveEqualsEvaluate) {
  TinySpec spec;
  spec.n = 9;
  spec.dirs = 3;
  spec.samples = 12;
  spec.seed = 21;
  spec.blind = {4};
  Instance in = MakeInstance(spec);
  for (bool reduce : {true, false}) {
    for (bool compact : {true, false}) {
      mip::ModelOptions mo;
      mo.reduce = reduce;
      mo.compact_flow = compact;
      mip::ExactModel model = mip::BuildExactModel(in, mo);
      Solution all = AllSolution(in);
      Evaluation ev_all = Evaluate(in, all);
      ASSERT_TRUE(ev_all.feasible);
      Solution projected;
      std::vector<double> cols = mip::EncodeSolution(in, model, all, &projected);
      ASSERT_FALSE(cols.empty());
      Evaluation ev = Evaluate(in, projected);
      ASSERT_TRUE(ev.feasible);
      EXPECT_LE(ev.fitness, ev_all.fitness + 1e-12);  // projection never makes it worse
      EXPECT_NEAR(mip::ModelObjective(model, cols.data()), ev.fitness, 1e-12);
    }
  }
  MipResult r = SolveMip(in, Options(true, true));
  ASSERT_TRUE(r.has_solution);
  mip::ExactModel model = mip::BuildExactModel(in, {});
  std::vector<double> cols = mip::EncodeSolution(in, model, r.solution, nullptr);
  ASSERT_FALSE(cols.empty());
  EXPECT_NEAR(mip::ModelObjective(model, cols.data()), Evaluate(in, r.solution).fitness, 1e-12);
  EXPECT_NEAR(r.objective, Evaluate(in, r.solution).fitness, 1e-12);
}

TEST(Mip, ReductionsShrinkTheModel) {
  TinySpec spec;
  spec.n = 8;
  spec.samples = 6;
  spec.hemi = 2;  // few hemisphere points: many (l, h) pairs share a pose set
  spec.blind = {3, 6};
  spec.seed = 5;
  Instance in = MakeInstance(spec);
  mip::ModelOptions full;
  full.reduce = false;
  mip::ExactModel a = mip::BuildExactModel(in, full);
  mip::ExactModel b = mip::BuildExactModel(in, {});
  EXPECT_LT(b.num_vertices(), a.num_vertices());  // blind viewpoints shortcut (complete graph)
  EXPECT_LT(b.num_poses(), a.num_poses());
  EXPECT_LE(b.num_classes(), a.num_classes());
  EXPECT_EQ(a.stats["before"]["viewpoints"], 8);
  double brute = BruteForce(in, nullptr);
  MipResult r = SolveMip(in, Options(true, true));
  EXPECT_NEAR(r.objective, brute, 1e-9);
}

// A complete digraph on n vertices (no reductions) and a column vector to set points in.
struct SeparationPoint {
  explicit SeparationPoint(uint32_t n) {
    TinySpec spec;
    spec.n = n;
    spec.seed = 7;
    spec.see_probability = 1.0;
    in = MakeInstance(spec);
    mip::ModelOptions mo;
    mo.reduce = false;
    m = mip::BuildExactModel(in, mo);
    cols.assign(m.num_cols, 0.0);
  }
  void SetArc(uint32_t i, uint32_t j, double value) {
    for (uint32_t a = 0; a < m.num_arcs(); ++a)
      if (m.arc_from[a] == i && m.arc_to[a] == j) cols[m.col_x + a] = value;
  }
  Instance in;
  mip::ExactModel m;
  std::vector<double> cols;
};

// Vertices 0..5 of a complete digraph; the point is two cycles 0->1->2->0 and 3->4->5->3.
TEST(Mip, SeparationFindsTheSubtourOfATwoCyclePoint) {
  SeparationPoint point(6);
  const Instance& in = point.in;
  const mip::ExactModel& m = point.m;
  std::vector<double>& cols = point.cols;
  ASSERT_EQ(m.num_vertices(), 6u);
  auto set_arc = [&](uint32_t i, uint32_t j, double value) { point.SetArc(i, j, value); };
  set_arc(0, 1, 1), set_arc(1, 2, 1), set_arc(2, 0, 1);
  set_arc(3, 4, 1), set_arc(4, 5, 1), set_arc(5, 3, 1);
  for (uint32_t v = 0; v < 6; ++v) cols[m.col_y + v] = 1;
  cols[m.col_w] = 1;
  auto cuts = mip::SeparateSubtours(m, cols.data());
  ASSERT_EQ(cuts.size(), 1u);
  EXPECT_EQ(cuts[0].set, (std::vector<uint32_t>{3, 4, 5}));
  EXPECT_NEAR(cuts[0].violation, 1.0, 1e-12);
  EXPECT_EQ(cuts[0].arcs.size(), 9u);  // arcs from {0,1,2} into {3,4,5}
  Solution decoded;
  EXPECT_FALSE(mip::DecodeSolution(in, m, cols.data(), &decoded));

  // A fractional point connected to the start but with too little flow into {3,4,5}:
  // half a tour 0->1->2->0 plus half a tour 0->3->4->5->0 plus half a subtour 3->4->5->3,
  // and y = 1 on 3..5: flow from 0 to 3 is 0.5 < 1.
  std::fill(cols.begin(), cols.end(), 0.0);
  set_arc(0, 1, 0.5), set_arc(1, 2, 0.5), set_arc(2, 0, 0.5);
  set_arc(0, 3, 0.5), set_arc(3, 4, 1.0), set_arc(4, 5, 1.0), set_arc(5, 0, 0.5), set_arc(5, 3, 0.5);
  cols[m.col_y + 0] = 1, cols[m.col_y + 1] = 0.5, cols[m.col_y + 2] = 0.5;
  cols[m.col_y + 3] = 1, cols[m.col_y + 4] = 1, cols[m.col_y + 5] = 1;
  cuts = mip::SeparateSubtours(m, cols.data());
  ASSERT_FALSE(cuts.empty());
  EXPECT_EQ(cuts[0].set, (std::vector<uint32_t>{3, 4, 5}));
  EXPECT_NEAR(cuts[0].violation, 0.5, 1e-9);

  // A single tour has no violated cut.
  std::fill(cols.begin(), cols.end(), 0.0);
  set_arc(0, 1, 1), set_arc(1, 2, 1), set_arc(2, 3, 1), set_arc(3, 4, 1), set_arc(4, 5, 1), set_arc(5, 0, 1);
  for (uint32_t v = 0; v < 6; ++v) cols[m.col_y + v] = 1;
  EXPECT_TRUE(mip::SeparateSubtours(m, cols.data()).empty());
}

// Regression: the max-flow behind the separation looped forever when the flow stopped less than
// its tolerance short of y_k while another augmenting path remained (CBC's first node on a real
// instance never ended). Two disjoint paths 0->1 and 0->2->1 of 0.5 each, y_1 = 0.5 + 5e-10:
// whichever path goes first fills 0.5, the other still has room.
TEST(Mip, SeparationEndsWhenTheFlowStopsJustShortOfTheLimit) {
  SeparationPoint point(4);
  const mip::ExactModel& m = point.m;
  ASSERT_EQ(m.num_vertices(), 4u);
  point.SetArc(0, 1, 0.5), point.SetArc(0, 2, 0.5), point.SetArc(2, 1, 0.5), point.SetArc(1, 0, 1.0);
  point.cols[m.col_y + 0] = 1, point.cols[m.col_y + 1] = 0.5 + 5e-10, point.cols[m.col_y + 2] = 0.5;
  point.cols[m.col_w] = 1;
  // Returns (it used to hang); 0.5 + 5e-10 of demand against a flow of 1 violates nothing.
  EXPECT_TRUE(mip::SeparateSubtours(m, point.cols.data(), 1e-6).empty());
}

TEST(Bound, NeverAboveAFeasibleFAndAtMostTheOptimum) {
  for (uint64_t seed = 31; seed <= 33; ++seed) {
    TinySpec spec = SmallSpec(10, 12, seed);
    spec.radius = seed % 2 ? 1e9 : 60;
    Instance in = MakeInstance(spec);
    MipResult opt = SolveMip(in, Options(true, true));
    ASSERT_EQ(opt.status, "optimal");
    Solution all = AllSolution(in);
    MipOptions o = Options(true, true);
    o.time_limit_s = 20;
    for (bool root : {false, true}) {
      o.cbc_cuts = root;
      o.warm_start = seed % 2 ? &all : nullptr;
      MipResult b = ComputeLowerBound(in, o);
      ASSERT_EQ(b.status, "bound");
      EXPECT_LE(b.bound, opt.objective + 1e-7) << "seed " << seed;
      if (seed % 2) EXPECT_LE(b.bound, Evaluate(in, all).fitness + 1e-7);
      EXPECT_GT(b.bound, 0.0);  // some energy, photos and missing coverage are unavoidable
      EXPECT_TRUE(b.model_stats["lp_converged"].get<bool>());
      ASSERT_TRUE(b.model_stats.contains("arc_free_bound"));
      EXPECT_LE(b.model_stats["arc_free_bound"].get<double>(), opt.objective + 1e-7);
      EXPECT_LE(b.model_stats["arc_free_bound"].get<double>(), b.bound + 1e-9);
      ASSERT_TRUE(b.model_stats.contains("lagrangian_bound"));
      EXPECT_LE(b.model_stats["lagrangian_bound"].get<double>(), opt.objective + 1e-7) << "seed " << seed;
      EXPECT_LE(b.model_stats["lagrangian_bound"].get<double>(), b.bound + 1e-9);
    }
  }
}

// The Lagrangian bound alone (the only phase at city scale). Without its subtour cuts it
// approaches the LP bound of the model it relaxes (degrees, photos, coverage and multi-view rows);
// with them (relax-and-cut) it lies between that and the LP with every subtour cut, and never above
// the optimum.
TEST(Bound, LagrangianIsValidAndApproachesItsLp) {
  int tried = 0;
  for (uint64_t seed = 51; seed <= 58; ++seed) {
    TinySpec spec = SmallSpec(12, 14, seed);
    spec.radius = seed % 2 ? 1e9 : 60;
    if (seed % 3 == 0) spec.mandatory = {3};
    Instance in = MakeInstance(spec);
    MipResult opt = SolveMip(in, Options(true, true));
    if (opt.status != "optimal") continue;
    ++tried;
    // The degree-model LP: the full LP without its size-2 subtour rows.
    mip::ModelOptions no_two;
    no_two.two_cycle_rows = false;
    mip::ExactModel degree = mip::BuildExactModel(in, no_two);
    OsiClpSolverInterface lp;
    mip::LoadModel(degree, lp, false);
    lp.messageHandler()->setLogLevel(0);
    lp.initialSolve();
    ASSERT_TRUE(lp.isProvenOptimal());
    const double degree_lp = lp.getObjValue() + degree.objective_constant;
    // The LP with every violated subtour cut (the bound's phase 1, converged).
    MipOptions bo = Options(true, true);
    bo.cbc_cuts = false;
    MipResult full = ComputeLowerBound(in, bo);
    ASSERT_TRUE(full.model_stats["lp_converged"].get<bool>());
    const double cut_lp = full.model_stats["lp_bound"].get<double>();

    mip::ExactModel model = mip::BuildExactModel(in, mip::ModelOptions());
    mip::LagrangianOptions lo;
    lo.time_limit_s = 20;
    lo.target = opt.objective;
    lo.min_step = 1e-6;
    lo.subtour_cuts = false;
    mip::LagrangianResult plain = mip::LagrangianLowerBound(model, lo);
    EXPECT_LE(plain.bound, degree_lp + 1e-6) << "seed " << seed << ": a Lagrangian value above its LP";
    EXPECT_GE(plain.bound, degree_lp - 0.01 * std::fabs(degree_lp))
        << "seed " << seed << " (" << plain.stop << ", " << plain.iterations << " steps)";
    EXPECT_EQ(plain.cuts, 0);
    lo.subtour_cuts = true;
    mip::LagrangianResult cut = mip::LagrangianLowerBound(model, lo);
    EXPECT_LE(cut.bound, opt.objective + 1e-9) << "seed " << seed;
    EXPECT_LE(cut.bound, cut_lp + 1e-6) << "seed " << seed;
    EXPECT_GE(cut.bound, degree_lp - 0.01 * std::fabs(degree_lp)) << "seed " << seed;
    // Without a target (no warm start) it still gives a valid bound.
    lo.target = std::numeric_limits<double>::infinity();
    EXPECT_LE(mip::LagrangianLowerBound(model, lo).bound, opt.objective + 1e-9) << "seed " << seed;
  }
  EXPECT_GE(tried, 6);
}

TEST(Mip, WarmStartNeverMakesTheResultWorse) {
  for (uint64_t seed = 41; seed <= 42; ++seed) {
    TinySpec spec = SmallSpec(10, 12, seed);
    Instance in = MakeInstance(spec);
    Solution all = AllSolution(in);
    double start_f = Evaluate(in, all).fitness;
    MipResult cold = SolveMip(in, Options(true, true));
    ASSERT_EQ(cold.status, "optimal");
    for (double limit : {0.0, 0.05, 1.0}) {
      MipOptions o = Options(true, true);
      o.time_limit_s = limit;
      o.warm_start = &all;
      MipResult r = SolveMip(in, o);
      ASSERT_TRUE(r.has_solution);
      EXPECT_LE(r.objective, start_f + 1e-12);
      Evaluation ev = Evaluate(in, r.solution);
      EXPECT_TRUE(ev.feasible);
      EXPECT_NEAR(ev.fitness, r.objective, 1e-12);
      EXPECT_LE(r.bound, r.objective + 1e-9);
      EXPECT_LE(r.bound, cold.objective + 1e-9);  // a stopped search still reports a true bound
    }
    // With time to finish, the warm-started solve reaches the cold optimum.
    MipOptions o = Options(true, true);
    o.warm_start = &all;
    MipResult warm = SolveMip(in, o);
    EXPECT_NEAR(warm.objective, cold.objective, 1e-9);
  }
}

TEST(Mip, InfeasibleInstanceIsReported) {
  TinySpec spec;
  spec.n = 5;
  spec.seed = 3;
  Instance in = MakeInstance(spec);
  // A constrained sample that no pose of the model can see any more: drop its viewpoints.
  in.usable.assign(in.num_viewpoints, 0);
  in.usable[0] = 1;
  bool any_constrained = false;
  for (uint32_t l = 0; l < in.num_samples; ++l) any_constrained |= in.constrained[l] != 0;
  ASSERT_TRUE(any_constrained);
  MipResult r = SolveMip(in, Options(true, true));
  EXPECT_EQ(r.status, "infeasible");
  EXPECT_FALSE(r.has_solution);
}

TEST(Mip, WritesAStandAloneMpsFile) {
  TinySpec spec;
  spec.seed = 9;
  Instance in = MakeInstance(spec);
  MipOptions o = Options(true, true);
  o.write_mps = testing::TempDir() + "/exact_model.mps";
  MipResult r = SolveMip(in, o);
  ASSERT_TRUE(r.has_solution);
  std::ifstream file(o.write_mps);
  ASSERT_TRUE(file.good());
  std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("ROWS"), std::string::npos);
  EXPECT_NE(text.find("objective_constant"), std::string::npos);
  EXPECT_NE(text.find("f_0"), std::string::npos);  // the compact flow makes it stand alone
  // Any MIP solver reading the file finds F's optimum (here: CBC through the file alone).
  OsiClpSolverInterface reader;
  reader.messageHandler()->setLogLevel(0);
  ASSERT_EQ(reader.readMps(o.write_mps.c_str(), ""), 0);
  CbcModel cbc(reader);
  cbc.setLogLevel(0);
  cbc.branchAndBound();
  ASSERT_TRUE(cbc.isProvenOptimal());
  EXPECT_NEAR(cbc.getObjValue(), r.objective, 1e-7);
  std::remove(o.write_mps.c_str());
  EXPECT_NE(MipStatusLine(r).find("status=optimal"), std::string::npos);
}

}  // namespace
}  // namespace viewtour

namespace viewtour {
namespace {

TEST(Mip, SameSeedSameSolutionForAnyThreads) {
  TinySpec spec;
  spec.n = 9;
  spec.dirs = 3;
  spec.samples = 10;
  spec.seed = 51;
  Instance in = MakeInstance(spec);
  MipOptions o = Options(true, true);
  MipResult a = SolveMip(in, o);
  o.threads = 2;
  MipResult b = SolveMip(in, o);
  ASSERT_TRUE(a.has_solution && b.has_solution);
  EXPECT_EQ(a.solution.tour, b.solution.tour);
  EXPECT_EQ(a.solution.photos, b.solution.photos);
  EXPECT_EQ(a.nodes, b.nodes);
}

}  // namespace
}  // namespace viewtour
