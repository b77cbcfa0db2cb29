// The instance and the evaluator on a hand-made instance whose figures are computed by hand.
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "common/error.h"
#include "common/instance.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;

// 4 viewpoints (3 dropped), 2 directions, 3 samples, 2 hemisphere points (gamma 1, 0.5),
// kappa 2. Poses p = 2k + a:
//   p0 (0,0): s0 h{0}    p2 (1,0): s0 h{1}, s1 h{0}   p3 (1,1): s1 h{0,1}
//   p4 (2,0): s0 h{0}, s1 h{1}, s2 h{0}               p6 (3,0): s2 h{0,1}   p7 (3,1): s2 h{1}
// Edges (J): 0->1 10, 0->2 20, 1->0 12, 1->2 15, 2->0 25, 2->3 100, 3->2 100 (no 2->1).
struct HandMade {
  ViewpointsData vp;
  VisibilityData vis;
  GraphData graph;
  HandMade() {
    vp.positions = {0, 0, 0, 10, 0, 0, 20, 0, 0, 30, 0, 0};
    vp.mandatory = {0};
    vp.directions = {1, 0, 0, 0, 1, 0};
    vp.yaw_deg = {0, 90};
    vp.pitch_deg = {0, 0};
    vis.num_viewpoints = 4;
    vis.num_directions = 2;
    vis.num_samples = 3;
    vis.pose_ptr = {0, 1, 1, 3, 4, 7, 7, 8, 9};
    vis.sample = {0, 0, 1, 1, 0, 1, 2, 2, 2};
    vis.hemi = {1, 2, 1, 3, 1, 2, 1, 3, 2};
    vis.hemi_directions = {0, 0, 1, 1, 0, 0};
    vis.hemi_gamma = {1.0f, 0.5f};
    vis.view_count = {3, 3, 3};
    vis.constrained = {1, 1, 1};
    vis.min_views = 2;
    graph.src_ptr = {0, 2, 4, 6, 7};
    graph.dst = {1, 2, 0, 2, 0, 3, 2};
    graph.energy = {10, 20, 12, 15, 25, 100, 100};
    graph.length = {1, 1, 1, 1, 1, 1, 1};
    graph.via_ptr = {0, 0, 0, 0, 0, 0, 0, 0};
    graph.kept = {1, 1, 1, 0};
  }
  Instance Build() const { return BuildInstance(vp, vis, graph); }
};

bool HasViolation(const Evaluation& ev, const std::string& text) {
  for (const auto& v : ev.violations)
    if (v.find(text) != std::string::npos) return true;
  return false;
}

TEST(Instance, NormalizersAndTranspose) {
  Instance in = HandMade().Build();
  EXPECT_DOUBLE_EQ(in.E_norm, 20 + 15 + 25);  // edges to the dropped viewpoint 3 do not count
  EXPECT_DOUBLE_EQ(in.C_max, 1.5 + 1.5 + 1.0);
  EXPECT_DOUBLE_EQ(in.P_norm, 4);
  EXPECT_EQ(in.constrained, (std::vector<uint8_t>{1, 1, 0}));
  EXPECT_EQ(in.lost_samples, (std::vector<uint32_t>{2}));
  EXPECT_EQ(in.sample_pose, (std::vector<uint32_t>{0, 2, 4, 2, 3, 4, 4}));
  EXPECT_EQ(in.sample_ptr, (std::vector<uint64_t>{0, 3, 6, 7}));
  EXPECT_DOUBLE_EQ(in.EdgeEnergy(1, 2), 15);
  EXPECT_TRUE(std::isinf(in.EdgeEnergy(2, 1)));
  EXPECT_TRUE(std::isinf(in.EdgeEnergy(2, 3)));
  EXPECT_EQ(in.out_edge_id[in.EdgeIndex(2, 0)], 4u);
  EXPECT_EQ(in.usable, (std::vector<uint8_t>{1, 1, 1, 0}));
  EXPECT_TRUE(InfeasibilityReasons(in).empty());
}

TEST(Evaluate, HandComputedFitness) {
  Instance in = HandMade().Build();
  Solution s{{0, 1, 2}, {{1, 0}, {2, 0}}};
  Evaluation ev = Evaluate(in, s);
  EXPECT_TRUE(ev.feasible) << (ev.violations.empty() ? "" : ev.violations[0]);
  EXPECT_DOUBLE_EQ(ev.energy_j, 10 + 15 + 25);
  EXPECT_DOUBLE_EQ(ev.coverage, 4.0);
  EXPECT_EQ(ev.photos, 2);
  EXPECT_NEAR(ev.fitness, 50.0 / 60.0 + 0.0 + 2.0 / 4.0, 1e-12);
  // Weights enter F.
  in.weights = {2, 1, 0};
  EXPECT_NEAR(Evaluate(in, s).fitness, 100.0 / 60.0, 1e-12);
  // A start-only tour has no energy.
  in.weights = {1, 1, 1};
  Evaluation lone = Evaluate(in, Solution{{0}, {{0, 0}}});
  EXPECT_EQ(lone.energy_j, 0);
  EXPECT_TRUE(HasViolation(lone, "under-covered constrained sample 0"));
}

TEST(Evaluate, EachViolationKind) {
  HandMade hm;
  Instance in = hm.Build();
  auto check = [&](const Solution& s, const std::string& text) {
    Evaluation ev = Evaluate(in, s);
    EXPECT_FALSE(ev.feasible) << text;
    EXPECT_TRUE(HasViolation(ev, text)) << "expected '" << text << "'";
  };
  check({{0, 2, 1}, {{1, 0}, {2, 0}}}, "non-edge step 2 -> 1");
  check({{0, 1, 1, 2}, {{1, 0}, {2, 0}}}, "repeated viewpoint 1");
  check({{0, 1, 2}, {{1, 0}, {1, 1}, {0, 0}}}, "selected viewpoint without photo 2");
  check({{0, 1}, {{1, 0}, {2, 0}, {0, 0}}}, "photo at unselected viewpoint 2");
  check({{0, 1, 2}, {{1, 1}, {2, 0}}}, "under-covered constrained sample 0");
  check({{0, 7}, {{1, 0}, {2, 0}}}, "bad indices");
  check({{0, 1, 2}, {{1, 0}, {2, 5}}}, "bad indices");
  check({{1, 0, 2}, {{1, 0}, {2, 0}}}, "bad indices");
  check({{0, 1, 2}, {{1, 0}, {2, 0}, {2, 0}}}, "repeated photo");
  hm.vp.mandatory = {0, 2};
  in = hm.Build();
  check({{0, 1}, {{1, 0}, {1, 1}, {0, 0}}}, "missing mandatory viewpoint 2");
}

TEST(Instance, InfeasibleInstancesNameTheCulprit) {
  HandMade hm;
  hm.vp.mandatory = {0, 3};
  auto reasons = InfeasibilityReasons(hm.Build());
  ASSERT_EQ(reasons.size(), 1u);
  EXPECT_NE(reasons[0].find("mandatory viewpoint 3 is dropped"), std::string::npos);
  EXPECT_THROW(CheckInstanceFeasible(hm.Build(), "x"), InputError);

  // kappa 3: sample 1 has poses p2, p3, p4 but viewpoint 1 is cut off (no edges): only 1 usable.
  HandMade cut;
  cut.vis.min_views = 3;
  cut.graph.src_ptr = {0, 1, 1, 2, 3};
  cut.graph.dst = {2, 0, 2};
  cut.graph.energy = {20, 25, 100};
  cut.graph.length = {1, 1, 1};
  cut.graph.via_ptr = {0, 0, 0, 0};
  Instance in = cut.Build();
  EXPECT_EQ(in.usable[1], 0);
  reasons = InfeasibilityReasons(in);
  ASSERT_EQ(reasons.size(), 1u);
  EXPECT_NE(reasons[0].find("sample (usable poses) 0 (2), 1 (1)"), std::string::npos) << reasons[0];

  // Strict adjacency: viewpoint 3 kept with the single neighbour 2 cannot lie on a tour.
  HandMade leaf;
  leaf.graph.kept = {1, 1, 1, 1};
  leaf.vp.mandatory = {0, 3};
  in = leaf.Build();
  EXPECT_EQ(in.usable[3], 0);
  reasons = InfeasibilityReasons(in);
  ASSERT_FALSE(reasons.empty());
  EXPECT_NE(reasons[0].find("mandatory viewpoint 3 cannot lie on a tour"), std::string::npos);
}

// Viewpoints 3 and 4 form a triangle with 2, which is a cut vertex: no simple tour through the
// start can reach them, although each has two distinct neighbours.
TEST(Instance, ViewpointsBehindACutVertexAreNotUsable) {
  ViewpointsData vp;
  vp.positions.assign(15, 0);
  vp.mandatory = {0};
  vp.directions = {1, 0, 0};
  vp.yaw_deg = {0};
  vp.pitch_deg = {0};
  VisibilityData vis;
  vis.num_viewpoints = 5;
  vis.num_directions = 1;
  vis.num_samples = 1;
  vis.pose_ptr = {0, 0, 1, 2, 3, 4};
  vis.sample = {0, 0, 0, 0};
  vis.hemi = {1, 1, 1, 1};
  vis.hemi_gamma = {1.0f};
  vis.hemi_directions = {0, 0, 1};
  vis.view_count = {4};
  vis.constrained = {1};
  vis.min_views = 3;
  GraphData g;
  // 0-1, 0-2, 1-2, 2-3, 2-4, 3-4, both directions.
  g.src_ptr = {0, 2, 4, 8, 10, 12};
  g.dst = {1, 2, 0, 2, 0, 1, 3, 4, 2, 4, 2, 3};
  g.energy.assign(12, 1.0);
  g.length.assign(12, 1.0);
  g.via_ptr.assign(13, 0);
  g.kept.assign(5, 1);
  Instance in = BuildInstance(vp, vis, g);
  EXPECT_EQ(in.usable, (std::vector<uint8_t>{1, 1, 1, 0, 0}));
  auto reasons = InfeasibilityReasons(in);
  ASSERT_EQ(reasons.size(), 1u);
  EXPECT_NE(reasons[0].find("sample (usable poses) 0 (2)"), std::string::npos) << reasons[0];
  // Closing the cut (edge 1-3) makes them usable.
  g.src_ptr = {0, 2, 5, 9, 12, 14};
  g.dst = {1, 2, 0, 2, 3, 0, 1, 3, 4, 1, 2, 4, 2, 3};
  g.energy.assign(14, 1.0);
  g.length.assign(14, 1.0);
  g.via_ptr.assign(15, 0);
  in = BuildInstance(vp, vis, g);
  EXPECT_EQ(in.usable, (std::vector<uint8_t>{1, 1, 1, 1, 1}));
  EXPECT_TRUE(InfeasibilityReasons(in).empty());
}

TEST(Instance, LoadChecksArtifactsBelongTogether) {
  fs::path dir = fs::temp_directory_path() / ("viewtour_instance_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  HandMade hm;
  std::string vp1 = (dir / "a_viewpoints.h5").string(), vp2 = (dir / "b_viewpoints.h5").string();
  std::string vis = (dir / "visibility.h5").string(), graph = (dir / "graph.h5").string();
  ArtifactHeader header;
  header.producer = "test";
  WriteViewpoints(vp1, header, hm.vp);
  hm.vp.positions[0] = 1;  // different content
  WriteViewpoints(vp2, header, hm.vp);
  ArtifactHeader vis_header = header, graph_header = header;
  vis_header.inputs = nlohmann::json::array({InputEntry("viewpoints", vp1)});
  graph_header.inputs = nlohmann::json::array({InputEntry("viewpoints", vp2)});
  WriteVisibility(vis, vis_header, hm.vis);
  WriteGraph(graph, graph_header, hm.graph);
  try {
    LoadInstance(vp1, vis, graph);
    FAIL() << "mismatched artifacts accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("graph.h5 was made from a different viewpoints"),
              std::string::npos)
        << e.what();
  }
  graph_header.inputs = nlohmann::json::array({InputEntry("viewpoints", vp1)});
  WriteGraph(graph, graph_header, hm.graph);
  Instance in = LoadInstance(vp1, vis, graph);
  EXPECT_EQ(in.num_viewpoints, 4u);
  EXPECT_DOUBLE_EQ(in.C_max, 4.0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
