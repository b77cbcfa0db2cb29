// The decomposition (docs/decomposition.md): partition, sample ownership, stitched plans through
// the one evaluator, region tasks merged to the same bytes as one process, refused partial input.
#include "stages/optimize/decompose.h"

#include <gtest/gtest.h>

#include <set>

#include "stages/optimize/test_fixtures.h"

namespace viewtour {
namespace {

using namespace testing_fixtures;

Instance Build(const Synthetic& s, double budget_j = 0, double hover = 0) {
  return BuildInstance(s.vp, s.vis, s.graph, {}, {budget_j, hover});
}

std::string Args(const Files& f) {
  return std::string(VIEWTOUR_OPTIMIZE_EXE) + " --viewpoints " + f.vp + " --visibility " + f.vis + " --graph " + f.graph;
}

TEST(Decomposition, RegionsPartitionTheUsableViewpoints) {
  Synthetic syn = MakeSynthetic(5, 80, 4, 90, 25, 0.08);
  syn.vp.homes = {0, 9};
  for (double budget : {0.0, 1e9}) {
    Instance in = Build(syn, budget, budget > 0 ? 10 : 0);
    Decomposition d(in, 4);
    ASSERT_EQ(d.num_regions(), 4);
    std::set<uint32_t> seen;
    std::vector<size_t> sizes;
    for (int r = 0; r < 4; ++r) {
      sizes.push_back(d.members(r).size());
      for (uint32_t k : d.members(r)) {
        EXPECT_TRUE(seen.insert(k).second) << "viewpoint " << k << " in two regions";
        EXPECT_TRUE(in.usable[k]);
        EXPECT_FALSE(in.is_home[k] && (k != 0 || in.limited())) << "home " << k << " in a region";
      }
    }
    if (in.limited()) {
      // Nothing is pruned with a battery (sorties jump through homes): balanced to one viewpoint.
      size_t usable = 0;
      for (uint32_t k = 0; k < in.num_viewpoints; ++k) usable += in.usable[k] && !in.is_home[k];
      EXPECT_EQ(seen.size(), usable);
      EXPECT_LE(*std::max_element(sizes.begin(), sizes.end()) - *std::min_element(sizes.begin(), sizes.end()), 1u);
    }
  }
  EXPECT_EQ(RegionCount(Build(syn), 0, 1000), 1);
  EXPECT_EQ(RegionCount(Build(syn), 0, 20), 4);  // 78 usable non-home viewpoints
  EXPECT_EQ(RegionCount(Build(syn), 1, 2), 1);
  EXPECT_EQ(RegionCount(Build(syn), 7, 1000), 7);
}

// Samples 0..count-1 seen only from the first direction of the viewpoints nearest three corners
// of the box (so no region has kappa poses for them).
void MakeSeamSamples(Synthetic& s, uint32_t count) {
  const uint32_t n = static_cast<uint32_t>(s.vp.positions.size() / 3), A = s.vis.num_directions;
  auto nearest = [&](double x, double y) {
    uint32_t best = 1;
    double d = 1e300;
    for (uint32_t k = 1; k < n; ++k) {
      double dx = s.vp.positions[3 * k] - x, dy = s.vp.positions[3 * k + 1] - y;
      if (dx * dx + dy * dy < d) d = dx * dx + dy * dy, best = k;
    }
    return best;
  };
  std::set<uint32_t> corners{nearest(0, 0), nearest(60, 0), nearest(60, 60)};
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> lists(static_cast<size_t>(n) * A);
  for (uint64_t p = 0; p + 1 < s.vis.pose_ptr.size(); ++p)
    for (uint64_t e = s.vis.pose_ptr[p]; e < s.vis.pose_ptr[p + 1]; ++e)
      if (s.vis.sample[e] >= count) lists[p].push_back({s.vis.sample[e], s.vis.hemi[e]});
  for (uint32_t k : corners)
    for (uint32_t l = 0; l < count; ++l) lists[static_cast<size_t>(k) * A].push_back({l, 1});
  s.vis.pose_ptr = {0};
  s.vis.sample.clear();
  s.vis.hemi.clear();
  std::fill(s.vis.view_count.begin(), s.vis.view_count.end(), 0);
  for (auto& list : lists) {
    std::sort(list.begin(), list.end());
    for (auto [l, h] : list) s.vis.sample.push_back(l), s.vis.hemi.push_back(h), ++s.vis.view_count[l];
    s.vis.pose_ptr.push_back(s.vis.sample.size());
  }
  for (size_t l = 0; l < s.vis.view_count.size(); ++l) s.vis.constrained[l] = s.vis.view_count[l] >= 3;
}

TEST(Decomposition, EachConstrainedSampleIsOwnedWithKappaPosesOrIsASeamSample) {
  Synthetic syn = MakeSynthetic(6, 70, 4, 120, 25, 0.05);
  MakeSeamSamples(syn, 4);
  Instance in = Build(syn);
  Decomposition d(in, 3);
  size_t seam = 0;
  std::vector<std::vector<uint32_t>> locals(3);
  std::vector<Instance> regions;
  for (int r = 0; r < 3; ++r) regions.push_back(d.RegionInstance(r, &locals[r]));
  for (uint32_t l = 0; l < in.num_samples; ++l) {
    if (!in.constrained[l]) continue;
    const int32_t r = d.sample_region(l);
    bool constrained_there = false;
    if (r >= 0) {
      const Instance& s = regions[r];
      // The region's samples keep the global order: find l's local index by counting.
      uint32_t local = 0;
      for (uint32_t q = 0; q < l; ++q) local += d.sample_region(q) == r;
      ASSERT_LT(local, s.num_samples);
      constrained_there = s.constrained[local] != 0;
      if (constrained_there) {
        int poses = 0;
        for (uint64_t e = s.sample_ptr[local]; e < s.sample_ptr[local + 1]; ++e)
          poses += s.usable[s.sample_pose[e] / s.num_directions];
        EXPECT_GE(poses, in.min_views) << "sample " << l;
      }
    }
    seam += !constrained_there;
  }
  EXPECT_EQ(seam, d.seam_samples());
  EXPECT_GE(seam, 4u) << "the fixture's corner samples are seen from three regions";
}

TEST(Decomposition, StitchedPlansAreFeasibleAndAgreeWithTheEvaluator) {
  for (double budget : {0.0, 1.0}) {
    Synthetic syn = MakeSynthetic(7, 80, 4, 100, 25, 0.06);
    MakeSeamSamples(syn, 3);
    syn.vp.homes = {0, 11};
    Instance in = Build(syn);
    if (budget > 0) {
      // A battery for about a third of the unlimited plan: several sorties.
      double e = Evaluate(in, RunGreedy(in).solution).energy_j;
      in = Build(syn, e / 3, 20);
    }
    CheckInstanceFeasible(in, "synthetic");
    GaOptions ga = GaPreset("default");
    ga.generations = 4;
    SolveResult r = RunDecomposed(in, ga, 3);
    Evaluation ev = Evaluate(in, r.solution);
    EXPECT_TRUE(ev.feasible) << (ev.violations.empty() ? "" : ev.violations[0]);
    EXPECT_NEAR(ev.fitness, r.internal_fitness, 1e-9);
    EXPECT_EQ(r.stats["regions"], 3);
    EXPECT_GE(r.stats["seam_samples"], 3) << "the repair must have covered the seam samples";
    if (budget > 0) {
      EXPECT_GE(ev.sortie_energy_j.size(), 2u);
      for (double e : ev.sortie_energy_j) EXPECT_LE(e, in.budget_j);
    } else {
      EXPECT_EQ(r.stats["unjoined_regions"], 0) << "every region's cycle should be patched in";
    }
    // No worse than the greedy baseline on the whole instance.
    EXPECT_LT(ev.fitness, Evaluate(in, RunGreedy(in).solution).fitness);
  }
}

TEST(Decomposition, RegionTasksMergeToTheBytesOfOneProcess) {
  fs::path dir = TempDir() / "regions";
  fs::create_directories(dir);
  Files f = WriteArtifacts(MakeSynthetic(8, 70, 4, 90, 25, 0.06), dir, "d");
  auto out = [&](const std::string& name) { return (dir / name).string(); };
  const std::string common = "SOURCE_DATE_EPOCH=1700000000 " + Args(f) +
                             " --regions 3 --generations 3 --seed 5 --log_level warn";
  std::string log;
  ASSERT_EQ(RunCommand(common + " --threads 2 --output " + out("local.h5"), &log), 0) << log;
  ASSERT_EQ(RunCommand(common + " --threads 1 --region_task 0/2 --output " + out("p0.h5"), &log), 0) << log;
  ASSERT_EQ(RunCommand(common + " --threads 2 --region_task 1/2 --output " + out("p1.h5"), &log), 0) << log;
  ASSERT_EQ(RunCommand(common + " --merge_parts " + out("p0.h5") + "," + out("p1.h5") + " --output " +
                           out("merged.h5"), &log), 0) << log;
  EXPECT_EQ(Bytes(out("local.h5")), Bytes(out("merged.h5")));
  SolutionData d = ReadSolution(out("merged.h5"));
  EXPECT_EQ(d.stats["regions"], 3);
  // Partial input, or a part of other options: exit 3, one line, nothing written.
  EXPECT_EQ(RunCommand(common + " --merge_parts " + out("p0.h5") + " --output " + out("bad.h5"), &log), 3) << log;
  EXPECT_NE(log.find("region 1 of 3 is missing"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(common + " --merge_parts " + out("p0.h5") + "," + out("nosuch.h5") + " --output " +
                           out("bad.h5"), &log), 3) << log;
  EXPECT_NE(log.find("part file missing"), std::string::npos) << log;
  ASSERT_EQ(RunCommand(common + " --seed 6 --region_task 1/2 --output " + out("p1_other.h5"), &log), 0) << log;
  EXPECT_EQ(RunCommand(common + " --merge_parts " + out("p0.h5") + "," + out("p1_other.h5") + " --output " +
                           out("bad.h5"), &log), 3) << log;
  EXPECT_NE(log.find("params_json differs"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(common + " --region_task 2/2 --output " + out("bad.h5"), &log), 2) << log;
  EXPECT_FALSE(fs::exists(out("bad.h5")));
  // Below the threshold (auto, one region) the plan is the monolithic one.
  const std::string plain = "SOURCE_DATE_EPOCH=1700000000 " + Args(f) + " --generations 3 --seed 5 --log_level warn";
  ASSERT_EQ(RunCommand(plain + " --output " + out("auto.h5"), &log), 0) << log;
  ASSERT_EQ(RunCommand(plain + " --regions 1 --output " + out("mono.h5"), &log), 0) << log;
  SolutionData a = ReadSolution(out("auto.h5")), m = ReadSolution(out("mono.h5"));
  EXPECT_EQ(a.tour, m.tour);
  EXPECT_EQ(a.photo_viewpoint, m.photo_viewpoint);
  EXPECT_EQ(a.photo_direction, m.photo_direction);
  EXPECT_EQ(a.fitness, m.fitness);
  EXPECT_EQ(a.stats.count("regions"), 0u);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
