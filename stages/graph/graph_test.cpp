// Tests of the graph stage: segment clearance, energies, closure paths, reachability,
// determinism, the Zeng figures and bad input.
#include "stages/graph/graph.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include "common/artifacts.h"
#include "common/error.h"
#include "common/hash.h"
#include "stages/graph/clearance.h"
#include "stages/graph/energy.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3d;

// A mesh built triangle by triangle.
struct Mesh {
  SurfaceData surface;
  uint32_t AddVertex(const Vec3& v) {
    surface.vertices.insert(surface.vertices.end(), {v.x(), v.y(), v.z()});
    return uint32_t(surface.num_vertices() - 1);
  }
  void AddQuad(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    uint32_t ia = AddVertex(a), ib = AddVertex(b), ic = AddVertex(c), id = AddVertex(d);
    surface.faces.insert(surface.faces.end(), {ia, ib, ic, ia, ic, id});
  }
  // A closed axis-aligned box.
  void AddBox(const Vec3& lo, const Vec3& hi) {
    auto p = [&](int x, int y, int z) {
      return Vec3(x ? hi.x() : lo.x(), y ? hi.y() : lo.y(), z ? hi.z() : lo.z());
    };
    AddQuad(p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(1, 0, 0));  // bottom
    AddQuad(p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1));  // top
    AddQuad(p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1));  // y = lo
    AddQuad(p(0, 1, 0), p(0, 1, 1), p(1, 1, 1), p(1, 1, 0));  // y = hi
    AddQuad(p(0, 0, 0), p(0, 0, 1), p(0, 1, 1), p(0, 1, 0));  // x = lo
    AddQuad(p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1));  // x = hi
  }
  // The wall x = 0, |y| <= 10, 0 <= z <= 30.
  void AddWall() { AddQuad(Vec3(0, -10, 0), Vec3(0, 10, 0), Vec3(0, 10, 30), Vec3(0, -10, 30)); }
};

ViewpointsData MakeViewpoints(const std::vector<Vec3>& points) {
  ViewpointsData v;
  for (const Vec3& p : points) v.positions.insert(v.positions.end(), {p.x(), p.y(), p.z()});
  v.mandatory = {0};
  v.directions = {1, 0, 0};
  v.yaw_deg = {0};
  v.pitch_deg = {0};
  return v;
}

// Index of edge (i, j) in the CSR, or -1.
long FindEdge(const GraphData& g, uint32_t i, uint32_t j) {
  for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e) {
    if (g.dst[e] == j) return long(e);
  }
  return -1;
}

bool IsClosure(const GraphData& g, long e) { return g.via_ptr[e + 1] > g.via_ptr[e]; }

GraphOptions StrictOptions(double radius, double clearance) {
  GraphOptions o;
  o.adjacency_radius = radius;
  o.clearance = clearance;
  o.path_closure_radius = 0.0;
  o.start_links = 0;
  o.component_links = 0;
  return o;
}

// --- clearance --------------------------------------------------------------------------------

TEST(SegmentClearance, SegmentThroughWallIsRejected) {
  Mesh m;
  m.AddWall();
  SegmentClearance c(m.surface.vertices, m.surface.faces);
  EXPECT_FALSE(c.Clear(Vec3(-5, 0, 10), Vec3(5, 0, 10), 0.0));
  EXPECT_FALSE(c.Clear(Vec3(-5, 0, 10), Vec3(5, 0, 10), 2.0));
  EXPECT_DOUBLE_EQ(c.Distance(Vec3(-5, 0, 10), Vec3(5, 0, 10), 10.0), 0.0);
}

TEST(SegmentClearance, SegmentCloserThanClearanceIsRejected) {
  Mesh m;
  m.AddWall();
  SegmentClearance c(m.surface.vertices, m.surface.faces);
  // Passes 1 m beside the wall's edge at y = 10: misses the wall, but not by 2 m.
  Vec3 a(-5, 11, 10), b(5, 11, 10);
  EXPECT_TRUE(c.Clear(a, b, 0.0));
  EXPECT_TRUE(c.Clear(a, b, 0.9));
  EXPECT_FALSE(c.Clear(a, b, 2.0));
  EXPECT_NEAR(c.Distance(a, b, 10.0), 1.0, 1e-9);
  // 1.5 m over the top edge, diagonally: an offset ray could miss the corner, the exact test not.
  EXPECT_FALSE(c.Clear(Vec3(-5, 3, 31.5), Vec3(5, -3, 31.5), 2.0));
  EXPECT_NEAR(c.Distance(Vec3(-5, 3, 31.5), Vec3(5, -3, 31.5), 10.0), 1.5, 1e-9);
}

TEST(SegmentClearance, SegmentWithRoomToSpareIsKept) {
  Mesh m;
  m.AddWall();
  SegmentClearance c(m.surface.vertices, m.surface.faces);
  EXPECT_TRUE(c.Clear(Vec3(-5, 15, 10), Vec3(5, 15, 10), 2.0));
  EXPECT_NEAR(c.Distance(Vec3(-5, 15, 10), Vec3(5, 15, 10), 10.0), 5.0, 1e-9);
  // Parallel to the wall, 4 m from it, for 200 m (many point-query pieces).
  EXPECT_TRUE(c.Clear(Vec3(-4, -100, 10), Vec3(-4, 100, 10), 3.0));
  EXPECT_FALSE(c.Clear(Vec3(-4, -100, 10), Vec3(-4, 100, 10), 4.5));
}

TEST(SegmentClearance, ExactDistanceMatchesDenseSampling) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-3, 3);
  auto rv = [&] { return Vec3(u(rng), u(rng), u(rng)); };
  for (int trial = 0; trial < 60; ++trial) {
    Vec3 p = rv(), q = rv(), a = rv(), b = rv(), c = rv();
    double exact = SegmentTriangleDistance(p, q, a, b, c);
    double sampled = 1e9;
    const int ns = 60, nt = 40;
    for (int i = 0; i <= ns; ++i) {
      Vec3 s = p + (q - p) * (double(i) / ns);
      for (int j = 0; j <= nt; ++j) {
        for (int k = 0; j + k <= nt; ++k) {
          Vec3 t = a + (b - a) * (double(j) / nt) + (c - a) * (double(k) / nt);
          sampled = std::min(sampled, (s - t).norm());
        }
      }
    }
    // The exact distance is a lower bound of the samples, and the grid is fine enough.
    EXPECT_LE(exact, sampled + 1e-12) << "trial " << trial;
    EXPECT_NEAR(exact, sampled, 0.2) << "trial " << trial;
  }
  EXPECT_NEAR(
      SegmentSegmentDistance(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 1, 2), Vec3(0.5, -1, 2)), 2.0,
      1e-12);
}

// --- the stage: edges -------------------------------------------------------------------------

TEST(RunGraph, WallBlocksEdgeAndCloseEdgeIsRejected) {
  Mesh m;
  m.AddWall();
  // 0 and 1 across the wall; 2 and 3 pass 1 m beside its edge; 4 and 5 pass 5 m beside it.
  ViewpointsData v = MakeViewpoints(
      {{-5, 0, 10}, {5, 0, 10}, {-5, 11, 10}, {5, 11, 10}, {-5, 15, 10}, {5, 15, 10}});
  GraphOptions o = StrictOptions(10.5, 2.0);
  o.start_links = 5;  // joins the start to the rest
  GraphData g = RunGraph(o, m.surface, v);
  EXPECT_EQ(FindEdge(g, 0, 1), -1);
  EXPECT_EQ(FindEdge(g, 2, 3), -1);
  EXPECT_EQ(FindEdge(g, 3, 2), -1);
  EXPECT_GE(FindEdge(g, 4, 5), 0);
  EXPECT_GE(FindEdge(g, 5, 4), 0);
  // A smaller clearance lets the 1 m pass.
  o.clearance = 0.5;
  GraphData loose = RunGraph(o, m.surface, v);
  EXPECT_GE(FindEdge(loose, 2, 3), 0);
  EXPECT_EQ(FindEdge(loose, 0, 1), -1);
  // dst sorted per source, no self loops, no edge beyond the radius.
  for (size_t i = 0; i < g.num_viewpoints(); ++i) {
    for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e) {
      EXPECT_NE(g.dst[e], i);
      if (e > g.src_ptr[i]) EXPECT_LT(g.dst[e - 1], g.dst[e]);
      if (i != 0 && g.dst[e] != 0) EXPECT_LE(g.length[e], 10.5);
    }
  }
}

TEST(RunGraph, EnergiesMatchHandComputationAndAreAsymmetric) {
  Mesh m;  // no mesh: every pair within the radius is an edge
  ViewpointsData v = MakeViewpoints({{0, 0, 10}, {10, 0, 20}, {10, 10, 20}});
  GraphData g = RunGraph(StrictOptions(15, 2.0), m.surface, v);
  long up = FindEdge(g, 0, 1), down = FindEdge(g, 1, 0), level = FindEdge(g, 1, 2);
  ASSERT_GE(up, 0);
  ASSERT_GE(down, 0);
  ASSERT_GE(level, 0);
  // Climb: d = sqrt(10² + 10²), 10 m up. Descent: the same d, 10 m down. Level: 10 m.
  EXPECT_NEAR(g.energy[up], 20 * std::sqrt(200.0) + 119 * 10, 1e-9);
  EXPECT_NEAR(g.energy[down], 20 * std::sqrt(200.0) + 166 * 10, 1e-9);
  EXPECT_NEAR(g.energy[level], 20 * 10.0, 1e-9);
  EXPECT_NEAR(g.length[up], std::sqrt(200.0), 1e-12);
  EXPECT_NE(g.energy[up], g.energy[down]);
  EXPECT_EQ(g.energy_model, "measured");
  EXPECT_EQ(g.c_h_j_per_m, 20);
  EXPECT_EQ(g.c_up_j_per_m, 119);
  EXPECT_EQ(g.c_down_j_per_m, 166);
  // Other coefficients are used as given.
  GraphOptions o = StrictOptions(15, 2.0);
  o.measured = {10, 50, 30};
  GraphData g2 = RunGraph(o, m.surface, v);
  EXPECT_NEAR(g2.energy[FindEdge(g2, 1, 0)], 10 * std::sqrt(200.0) + 30 * 10, 1e-9);
}

TEST(RunGraph, StartLinksToNearestCollisionFreeViewpoints) {
  Mesh m;
  m.AddQuad(Vec3(-60, -10, 0), Vec3(-60, 10, 0), Vec3(-60, 10, 30), Vec3(-60, -10, 30));
  // The start far west; viewpoint 1 is the nearest but hidden behind the wall x = -60.
  ViewpointsData v = MakeViewpoints(
      {{-100, 0, 10}, {-50, 0, 10}, {-50, 20, 10}, {-50, -20, 10}, {-30, 20, 10}, {-10, 0, 10}});
  GraphOptions o = StrictOptions(25, 2.0);
  o.start_links = 2;
  GraphData g = RunGraph(o, m.surface, v);
  EXPECT_EQ(FindEdge(g, 0, 1), -1);
  EXPECT_GE(FindEdge(g, 0, 2), 0);
  EXPECT_GE(FindEdge(g, 0, 3), 0);
  EXPECT_GE(FindEdge(g, 2, 0), 0);
  EXPECT_GE(FindEdge(g, 3, 0), 0);
  EXPECT_EQ(g.src_ptr[1] - g.src_ptr[0], 2u);
  EXPECT_EQ(g.stats.at("start_links"), 2);
}

TEST(RunGraph, StartCloserToTheGroundThanTheClearanceStillGetsEdges) {
  Mesh m;
  m.AddQuad(Vec3(-100, -100, 0), Vec3(100, -100, 0), Vec3(100, 100, 0), Vec3(-100, 100, 0));
  // The start 1 m over the ground: with the 3 m clearance it would have no edge at all. Within
  // 2 x 3 m of it its edges keep 0.9 m, farther on 3 m: climbing away is allowed, skimming the
  // ground to viewpoint 3 (itself 1.5 m up) is not.
  ViewpointsData v = MakeViewpoints({{0, 0, 1}, {10, 0, 10}, {0, 10, 10}, {-20, 0, 1.5}});
  GraphOptions o = StrictOptions(21, 3.0);
  GraphData g = RunGraph(o, m.surface, v);
  EXPECT_GE(FindEdge(g, 0, 1), 0);
  EXPECT_GE(FindEdge(g, 1, 0), 0);
  EXPECT_GE(FindEdge(g, 0, 2), 0);
  EXPECT_EQ(g.stats.at("tight_viewpoints"), 2);
  EXPECT_EQ(g.kept, (std::vector<uint8_t>{1, 1, 1, 0}));
  // With a clearance of 0.8 m nobody is tight, and the low pass is fine.
  o.clearance = 0.8;
  GraphData low = RunGraph(o, m.surface, v);
  EXPECT_GE(FindEdge(low, 0, 3), 0);
  EXPECT_EQ(low.stats.at("tight_viewpoints"), 0);
}

TEST(RunGraph, ComponentLinksJoinScatteredBuildings) {
  Mesh m;
  m.AddBox(Vec3(-10, -10, 0), Vec3(10, 10, 20));
  m.AddBox(Vec3(190, -10, 0), Vec3(210, 10, 20));
  // A ring of viewpoints round each building, 200 m apart: far beyond the radius.
  std::vector<Vec3> points;
  for (double cx : {0.0, 200.0}) {
    for (int k = 0; k < 8; ++k) {
      double a = k * M_PI / 4;
      points.emplace_back(cx + 18 * std::cos(a), 18 * std::sin(a), 15);
    }
  }
  GraphOptions o = StrictOptions(16, 3.0);
  GraphData strict = RunGraph(o, m.surface, MakeViewpoints(points));
  EXPECT_EQ(strict.stats.at("dropped"), 8);  // the SPEC's radius rule loses the second building
  o.component_links = 2;
  GraphData g = RunGraph(o, m.surface, MakeViewpoints(points));
  EXPECT_EQ(g.stats.at("dropped"), 0);
  EXPECT_EQ(g.stats.at("components"), 2);
  EXPECT_EQ(g.stats.at("component_links"), 2);
  // Two links facing each other (the shortest: 0° ring point of the first building to the 180°
  // one of the second, then the next shortest with unused ends), both directions.
  std::vector<std::pair<uint32_t, uint32_t>> links;
  for (uint32_t i = 0; i < 8; ++i) {
    for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e) {
      if (g.dst[e] >= 8) {
        links.emplace_back(i, g.dst[e]);
        EXPECT_GE(FindEdge(g, g.dst[e], i), 0);
      }
    }
  }
  ASSERT_EQ(links.size(), 2u);
  EXPECT_EQ(links[0], std::make_pair(0u, 12u));
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    GraphData serial = RunGraph(o, m.surface, MakeViewpoints(points));
    EXPECT_EQ(serial.dst, g.dst);
    EXPECT_EQ(serial.energy, g.energy);
  }
  EXPECT_NE(links[1].first, links[0].first);
  EXPECT_NE(links[1].second, links[0].second);
}

// --- closure ----------------------------------------------------------------------------------

// The wall at x = 0 between A (0) and B (1); the way round: A - C - D - B.
ViewpointsData AroundTheWall() {
  return MakeViewpoints({{-5, 0, 10}, {5, 0, 11}, {-5, 15, 12}, {5, 15, 14}});
}

void ExpectClosureEdgesFollowRealEdges(const GraphData& g) {
  for (uint32_t i = 0; i < g.num_viewpoints(); ++i) {
    for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e) {
      if (!IsClosure(g, long(e))) continue;
      std::vector<uint32_t> path{i};
      path.insert(path.end(), g.via.begin() + g.via_ptr[e], g.via.begin() + g.via_ptr[e + 1]);
      path.push_back(g.dst[e]);
      double energy = 0, length = 0;
      for (size_t k = 0; k + 1 < path.size(); ++k) {
        long hop = FindEdge(g, path[k], path[k + 1]);
        ASSERT_GE(hop, 0) << "closure " << i << "->" << g.dst[e] << " uses a missing edge";
        ASSERT_FALSE(IsClosure(g, hop)) << "closure paths use adjacency edges only";
        energy += g.energy[hop];
        length += g.length[hop];
      }
      EXPECT_EQ(g.energy[e], energy);
      EXPECT_NEAR(g.length[e], length, 1e-9);
    }
  }
}

TEST(RunGraph, ClosureEdgeCostIsTheSumAlongItsPath) {
  Mesh m;
  m.AddWall();
  GraphOptions o = StrictOptions(16, 2.0);
  o.path_closure_radius = 20.0;
  o.closure_max_detour = 10;  // the way round costs ~5.6 x the blocked straight line
  GraphData g = RunGraph(o, m.surface, AroundTheWall());
  long ab = FindEdge(g, 0, 1), ba = FindEdge(g, 1, 0);
  ASSERT_GE(ab, 0);
  ASSERT_GE(ba, 0);
  ASSERT_TRUE(IsClosure(g, ab));
  std::vector<uint32_t> via(g.via.begin() + g.via_ptr[ab], g.via.begin() + g.via_ptr[ab + 1]);
  EXPECT_EQ(via, (std::vector<uint32_t>{2, 3}));
  // By hand: A->C climbs 2 m over sqrt(15² + 2²), C->D climbs 2 m over sqrt(10² + 2²), D->B
  // descends 3 m over sqrt(15² + 3²).
  double hand = 20 * std::sqrt(229.0) + 119 * 2 + 20 * std::sqrt(104.0) + 119 * 2 +
                20 * std::sqrt(234.0) + 166 * 3;
  EXPECT_NEAR(g.energy[ab], hand, 1e-9);
  EXPECT_NE(g.energy[ab], g.energy[ba]);
  ExpectClosureEdgesFollowRealEdges(g);
  EXPECT_GT(g.stats.at("closure_edges"), 0);
  // The default detour limit (2 x the straight line's energy) refuses the 40 m way round.
  o.closure_max_detour = 2;
  GraphData strict = RunGraph(o, m.surface, AroundTheWall());
  EXPECT_EQ(FindEdge(strict, 0, 1), -1);
  // Radius 0: the paper's strict adjacency, no closure at all.
  o.path_closure_radius = 0.0;
  GraphData none = RunGraph(o, m.surface, AroundTheWall());
  EXPECT_TRUE(none.via.empty());
  EXPECT_EQ(none.stats.at("closure_edges"), 0);
}

TEST(RunGraph, ClosureOnALineOfViewpoints) {
  Mesh m;
  std::vector<Vec3> points;
  for (int k = 0; k < 8; ++k) points.emplace_back(10.0 * k, 0, 10 + (k % 2));
  GraphOptions o = StrictOptions(12, 2.0);  // only neighbours on the line are adjacent
  o.path_closure_radius = 35.0;
  GraphData g = RunGraph(o, m.surface, MakeViewpoints(points));
  long e = FindEdge(g, 1, 4);
  ASSERT_GE(e, 0);
  EXPECT_EQ(g.via_ptr[e + 1] - g.via_ptr[e], 2u);
  EXPECT_EQ(FindEdge(g, 1, 5), -1);  // 40 m > r_c
  ExpectClosureEdgesFollowRealEdges(g);
}

// --- reachability -----------------------------------------------------------------------------

TEST(RunGraph, ViewpointWalledOffFromTheStartIsDropped) {
  Mesh m;
  m.AddBox(Vec3(40, -10, 0), Vec3(60, 10, 20));
  // 3 sits inside the closed box, 10 m from every face; the others are outside it.
  ViewpointsData v =
      MakeViewpoints({{0, 0, 10}, {20, 0, 10}, {20, 20, 10}, {50, 0, 10}, {40, 25, 10}});
  v.mandatory = {0, 3};
  GraphOptions o = StrictOptions(30, 2.0);
  o.start_links = 3;
  o.component_links = 2;  // no collision-free link at any distance gets into the box
  o.path_closure_radius = std::nullopt;  // auto
  GraphData g = RunGraph(o, m.surface, v);
  ASSERT_EQ(g.kept.size(), 5u);
  EXPECT_EQ(g.kept[3], 0);
  EXPECT_EQ(g.kept[0] + g.kept[1] + g.kept[2] + g.kept[4], 4);
  EXPECT_EQ(g.stats.at("dropped"), 1);
  EXPECT_EQ(g.stats.at("dropped_mandatory"), 1);
  EXPECT_EQ(g.src_ptr[4], g.src_ptr[3]);  // nothing out of 3
  for (uint32_t d : g.dst) EXPECT_NE(d, 3u);
  for (uint32_t d : g.via) EXPECT_NE(d, 3u);
}

TEST(RunGraph, HomesAreLinkedLikeTheStartAndKeepWhatTheyReach) {
  // A wall 1 km long and high at x = 0: nothing crosses it. The start is west of it; the
  // viewpoints east of it are kept only when a home east of it is given (SPEC 2.7).
  Mesh m;
  m.AddQuad(Vec3(0, -1000, 0), Vec3(0, 1000, 0), Vec3(0, 1000, 1000), Vec3(0, -1000, 1000));
  ViewpointsData v = MakeViewpoints({{-30, 0, 10},                             // 0 start
                                     {-20, 0, 10}, {-20, 10, 10}, {-10, 5, 10},  // 1-3 west
                                     {20, 0, 10}, {20, 10, 10}, {10, 5, 10},     // 4-6 east
                                     {60, 0, 10},                                // 7 home, east
                                     {-70, 0, 10}});                             // 8 home, west
  GraphOptions o = StrictOptions(25, 2.0);
  o.start_links = 2;
  GraphData before = RunGraph(o, m.surface, v);
  EXPECT_EQ(before.kept, (std::vector<uint8_t>{1, 1, 1, 1, 0, 0, 0, 0, 0}));
  EXPECT_EQ(before.stats.at("homes"), 1);
  EXPECT_EQ(before.stats.at("kept_only_by_extra_homes"), 0);
  v.homes = {0, 7, 8};
  GraphData g = RunGraph(o, m.surface, v);
  EXPECT_EQ(g.kept, std::vector<uint8_t>(9, 1));
  EXPECT_EQ(g.stats.at("dropped"), 0);
  EXPECT_EQ(g.stats.at("kept_by_start"), 5);             // 0-3, and home 8 through its links
  EXPECT_EQ(g.stats.at("kept_only_by_extra_homes"), 3);  // 4, 5, 6 (homes not counted)
  EXPECT_EQ(g.stats.at("homes"), 3);
  EXPECT_EQ(g.stats.at("home_links"), 4);
  // Home 7 (40 m from the nearest viewpoint, beyond the radius): linked both ways to its two
  // nearest viewpoints, 4 and 5.
  EXPECT_EQ(g.src_ptr[8] - g.src_ptr[7], 2u);
  EXPECT_GE(FindEdge(g, 7, 4), 0);
  EXPECT_GE(FindEdge(g, 7, 5), 0);
  EXPECT_GE(FindEdge(g, 4, 7), 0);
  EXPECT_GE(FindEdge(g, 5, 7), 0);
  // Home 8: its nearest is the start, another home, which its links skip: 1 and 2 instead.
  EXPECT_EQ(FindEdge(g, 8, 0), -1);
  EXPECT_GE(FindEdge(g, 8, 1), 0);
  EXPECT_GE(FindEdge(g, 8, 2), 0);
  // The start's links are what they were.
  for (uint32_t j : {1u, 2u}) EXPECT_GE(FindEdge(g, 0, j), 0);
  EXPECT_EQ(g.src_ptr[1] - g.src_ptr[0], before.src_ptr[1] - before.src_ptr[0]);
  // A second home west of the wall keeps nothing east of it: 4-6 stay dropped.
  v.positions[3 * 7] = -60;
  v.homes = {0, 7};
  g = RunGraph(o, m.surface, v);
  EXPECT_EQ(g.kept, (std::vector<uint8_t>{1, 1, 1, 1, 0, 0, 0, 1, 1}));
  EXPECT_EQ(g.stats.at("kept_only_by_extra_homes"), 0);
  EXPECT_EQ(g.stats.at("dropped"), 3);
}

TEST(RunGraph, HomesIndexOutOfRangeIsRefused) {
  Mesh m;
  m.AddWall();
  ViewpointsData v = MakeViewpoints({{-5, 0, 10}, {-15, 0, 10}});
  v.homes = {0, 2};
  EXPECT_THROW(RunGraph(GraphOptions(), m.surface, v), InputError);
}

TEST(RunGraph, OnlyTheStartGivesAnEmptyGraphThatRoundTrips) {
  Mesh m;
  m.AddWall();
  GraphData g = RunGraph(GraphOptions(), m.surface, MakeViewpoints({{-5, 0, 10}}));
  EXPECT_EQ(g.kept, (std::vector<uint8_t>{1}));
  EXPECT_TRUE(g.dst.empty());
  EXPECT_EQ(g.src_ptr, (std::vector<uint64_t>{0, 0}));
  EXPECT_EQ(g.via_ptr, (std::vector<uint64_t>{0}));
  fs::path path = fs::temp_directory_path() / ("viewtour_graph_empty_" +
                                               std::to_string(::getpid()) + ".h5");
  ArtifactHeader h;
  h.producer = "graph_test";
  WriteGraph(path.string(), h, g);
  GraphData back = ReadGraph(path.string());
  fs::remove(path);
  EXPECT_EQ(back.kept, g.kept);
  EXPECT_TRUE(back.dst.empty());
}

// --- determinism ------------------------------------------------------------------------------

struct RandomScene {
  Mesh mesh;
  ViewpointsData viewpoints;
};

RandomScene MakeRandomScene() {
  RandomScene s;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  for (int b = 0; b < 12; ++b) {
    Vec3 lo(200 * u(rng), 200 * u(rng), 0);
    s.mesh.AddBox(lo, lo + Vec3(10 + 20 * u(rng), 10 + 20 * u(rng), 5 + 30 * u(rng)));
  }
  s.mesh.AddQuad(Vec3(-20, -20, 0), Vec3(240, -20, 0), Vec3(240, 240, 0), Vec3(-20, 240, 0));
  std::vector<Vec3> points{{-15, -15, 10}};
  SegmentClearance c(s.mesh.surface.vertices, s.mesh.surface.faces);
  while (points.size() < 400) {
    Vec3 p(230 * u(rng), 230 * u(rng), 6 + 50 * u(rng));
    if (c.PointDistance(p, 5) >= 5) points.push_back(p);
  }
  s.viewpoints = MakeViewpoints(points);
  return s;
}

GraphData RunWithThreads(const RandomScene& s, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  GraphOptions o;  // defaults: auto radius, closure 2 x radius
  return RunGraph(o, s.mesh.surface, s.viewpoints);
}

TEST(RunGraph, OneAndTwoThreadsGiveTheSameGraphWithHomes) {
  RandomScene s = MakeRandomScene();
  s.viewpoints.homes = {0, 17, 230, 399};
  GraphData a = RunWithThreads(s, 1), b = RunWithThreads(s, 2);
  EXPECT_EQ(a.dst, b.dst);
  EXPECT_EQ(a.energy, b.energy);
  EXPECT_EQ(a.via, b.via);
  EXPECT_EQ(a.kept, b.kept);
  EXPECT_EQ(a.stats.at("homes"), 4);
  for (uint32_t h : {17u, 230u, 399u}) EXPECT_GE(a.src_ptr[h + 1] - a.src_ptr[h], 4u);
}

TEST(RunGraph, OneAndTwoThreadsGiveTheSameGraph) {
  RandomScene s = MakeRandomScene();
  GraphData a = RunWithThreads(s, 1), b = RunWithThreads(s, 2);
  EXPECT_EQ(a.src_ptr, b.src_ptr);
  EXPECT_EQ(a.dst, b.dst);
  EXPECT_EQ(a.energy, b.energy);
  EXPECT_EQ(a.length, b.length);
  EXPECT_EQ(a.via_ptr, b.via_ptr);
  EXPECT_EQ(a.via, b.via);
  EXPECT_EQ(a.kept, b.kept);
  EXPECT_GT(a.stats.at("closure_edges"), 0);
  EXPECT_GT(a.stats.at("direct_edges"), 400);
  ExpectClosureEdgesFollowRealEdges(a);
}

// --- Zeng -------------------------------------------------------------------------------------

TEST(Zeng, ReproducesTheFiguresOfFormatsMd) {
  ZengAirframe z;
  EXPECT_NEAR(z.ProfilePowerW(), 79.86, 0.005);
  EXPECT_NEAR(z.InducedPowerW(), 88.63, 0.005);
  EXPECT_NEAR(z.HoverInducedVelocity(), 4.03, 0.005);
  EXPECT_NEAR(z.HoverPowerW(), 168.5, 0.05);
  EXPECT_NEAR(z.LevelPowerW(0), z.HoverPowerW(), 1e-9);
  EXPECT_NEAR(z.LevelPowerW(10) / 10, 12.6, 0.05);
  // Vertical flight meets hover at speed 0; climbing costs more power, descending less.
  EXPECT_NEAR(z.ClimbPowerW(0), z.HoverPowerW(), 1e-9);
  EXPECT_NEAR(z.DescentPowerW(0), z.HoverPowerW(), 1e-9);
  EXPECT_GT(z.ClimbPowerW(3), z.HoverPowerW());
  EXPECT_LT(z.DescentPowerW(2), z.HoverPowerW());
  EnergyCoefficients c = ZengCoefficients(z);
  EXPECT_NEAR(c.c_h_j_per_m, z.LevelPowerW(10) / 10, 1e-12);
  EXPECT_NEAR(c.c_h_j_per_m + c.c_up_j_per_m, z.ClimbPowerW(3) / 3, 1e-12);
  EXPECT_NEAR(c.c_h_j_per_m + c.c_down_j_per_m, z.DescentPowerW(2) / 2, 1e-12);
  EXPECT_GT(c.c_up_j_per_m, 0);
  EXPECT_GT(c.c_down_j_per_m, 0);
}

TEST(Zeng, StageStoresTheCoefficientsInForce) {
  Mesh m;
  ViewpointsData v = MakeViewpoints({{0, 0, 10}, {10, 0, 20}});
  GraphOptions o = StrictOptions(20, 2.0);
  o.energy_model = "zeng";
  GraphData g = RunGraph(o, m.surface, v);
  EnergyCoefficients c = ZengCoefficients(o.zeng);
  EXPECT_EQ(g.energy_model, "zeng");
  EXPECT_EQ(g.c_h_j_per_m, c.c_h_j_per_m);
  EXPECT_EQ(g.c_up_j_per_m, c.c_up_j_per_m);
  EXPECT_EQ(g.c_down_j_per_m, c.c_down_j_per_m);
  long up = FindEdge(g, 0, 1);
  ASSERT_GE(up, 0);
  EXPECT_NEAR(g.energy[up], c.c_h_j_per_m * std::sqrt(200.0) + c.c_up_j_per_m * 10, 1e-9);
}

// --- options ----------------------------------------------------------------------------------

Options Declared() {
  Options o("graph");
  DeclareGraphOptions(o);
  return o;
}

TEST(GraphOptions, AutoAndNumbersAndBadValues) {
  Options o = Declared();
  o.Parse({"--surface", "s.h5", "--viewpoints", "v.h5", "--output", "g.h5"});
  GraphOptions g = GraphOptionsFrom(o);
  EXPECT_FALSE(g.adjacency_radius.has_value());
  EXPECT_FALSE(g.path_closure_radius.has_value());
  EXPECT_EQ(g.clearance, 3.0);
  Options o2 = Declared();
  o2.Parse({"--adjacency_radius", "25", "--path_closure_radius", "0"});
  GraphOptions g2 = GraphOptionsFrom(o2);
  EXPECT_EQ(*g2.adjacency_radius, 25.0);
  EXPECT_EQ(*g2.path_closure_radius, 0.0);
  for (auto args :
       std::vector<std::vector<std::string>>{{"--adjacency_radius", "-5"},
                                             {"--adjacency_radius", "0"},
                                             {"--adjacency_radius", "wide"},
                                             {"--path_closure_radius", "-1"},
                                             {"--energy_model", "zeng", "--c_h_j_per_m", "30"}}) {
    Options bad = Declared();
    EXPECT_THROW(
        {
          bad.Parse(args);
          GraphOptionsFrom(bad);
        },
        UsageError)
        << args[0] << " " << args[1];
  }
  Options neg = Declared();
  EXPECT_THROW(neg.Parse({"--clearance", "-1"}), UsageError);
}

TEST(MedianSpacing, RegularGrid) {
  std::vector<double> p;
  for (int x = 0; x < 10; ++x) {
    for (int y = 0; y < 10; ++y) p.insert(p.end(), {12.0 * x, 12.0 * y, 30.0});
  }
  EXPECT_NEAR(MedianNearestNeighbourDistance(p), 12.0, 1e-9);
}

// --- the executable ---------------------------------------------------------------------------

class GraphExecutable : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("viewtour_graph_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    Mesh m;
    m.AddWall();
    m.surface.points = {-1, 0, 5};
    m.surface.normals = {-1, 0, 0};
    m.surface.sample_face = {0};
    m.surface.sample_spacing = 1;
    surface_ = (dir_ / "surface.h5").string();
    ArtifactHeader hs;
    hs.producer = "graph_test";
    WriteSurface(surface_, hs, m.surface);
    viewpoints_ = (dir_ / "viewpoints.h5").string();
    ArtifactHeader hv;
    hv.producer = "graph_test";
    hv.inputs = nlohmann::json::array({InputEntry("surface", surface_)});
    WriteViewpoints(viewpoints_, hv, AroundTheWall());
  }
  void TearDown() override { fs::remove_all(dir_); }

  int Run(const std::string& args, const std::string& env = "") {
    std::string cmd =
        env + " " + VIEWTOUR_GRAPH_EXE + " " + args + " > " + (dir_ / "log.txt").string() + " 2>&1";
    int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Log() {
    std::ifstream in(dir_ / "log.txt");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  std::string Inputs() { return "--surface " + surface_ + " --viewpoints " + viewpoints_; }
  std::string Bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  fs::path dir_;
  std::string surface_, viewpoints_;
};

TEST_F(GraphExecutable, WritesAGraphThatRecordsItsInputs) {
  std::string out = (dir_ / "graph.h5").string();
  ASSERT_EQ(Run(Inputs() + " --output " + out + " --adjacency_radius 16"), 0) << Log();
  ArtifactHeader h;
  GraphData g = ReadGraph(out, &h);
  EXPECT_EQ(g.kept.size(), 4u);
  EXPECT_EQ(g.adjacency_radius, 16);
  EXPECT_EQ(g.path_closure_radius, 32);
  ASSERT_EQ(h.inputs.size(), 2u);
  EXPECT_EQ(h.inputs[0]["role"], "surface");
  EXPECT_EQ(h.inputs[1]["role"], "viewpoints");
  EXPECT_EQ(h.inputs[1]["sha256"], Sha256File(viewpoints_));
  EXPECT_EQ(h.params["adjacency_radius"], 16);
}

TEST_F(GraphExecutable, HomesOfViewpointsH5AreLinkedAndReported) {
  // A home east of the wall (index 4) that only its links join to the rest: viewpoints.h5's
  // /viewpoints/homes reaches the stage, and graph.h5's stats and the log say what it keeps.
  ViewpointsData v = MakeViewpoints({{-5, 0, 10}, {5, 0, 11}, {-5, 15, 12}, {5, 15, 14}, {60, 0, 10},
                                     {40, 30, 10}});
  v.homes = {0, 4};
  ArtifactHeader hv;
  hv.producer = "graph_test";
  hv.inputs = nlohmann::json::array({InputEntry("surface", surface_)});
  WriteViewpoints(viewpoints_, hv, v);
  std::string out = (dir_ / "graph.h5").string();
  ASSERT_EQ(Run(Inputs() + " --output " + out + " --adjacency_radius 16 --start_links 1 "
                "--component_links 0"), 0) << Log();
  GraphData g = ReadGraph(out);
  EXPECT_EQ(g.kept, (std::vector<uint8_t>{1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(g.stats.at("homes"), 2);
  EXPECT_EQ(g.stats.at("home_links"), 1);
  EXPECT_EQ(g.stats.at("kept_only_by_extra_homes"), 1);  // 5: 36 m from the others, linked to home 4
  EXPECT_GE(FindEdge(g, 4, 5), 0);
  EXPECT_NE(Log().find("1 viewpoint(s) kept only thanks to them"), std::string::npos) << Log();
}

TEST_F(GraphExecutable, ByteIdenticalForOneAndTwoThreads) {
  // The random city of RunGraph.OneAndTwoThreadsGiveTheSameGraph, written as artifacts.
  RandomScene scene = MakeRandomScene();
  scene.mesh.surface.points = {0, 0, 0};
  scene.mesh.surface.normals = {0, 0, 1};
  scene.mesh.surface.sample_face = {0};
  scene.mesh.surface.sample_spacing = 1;
  std::string surface = (dir_ / "city_surface.h5").string();
  std::string viewpoints = (dir_ / "city_viewpoints.h5").string();
  ArtifactHeader hs;
  hs.producer = "graph_test";
  WriteSurface(surface, hs, scene.mesh.surface);
  ArtifactHeader hv;
  hv.producer = "graph_test";
  hv.inputs = nlohmann::json::array({InputEntry("surface", surface)});
  WriteViewpoints(viewpoints, hv, scene.viewpoints);
  std::string inputs = "--surface " + surface + " --viewpoints " + viewpoints;
  std::string a = (dir_ / "a.h5").string(), b = (dir_ / "b.h5").string();
  std::string env = "SOURCE_DATE_EPOCH=1700000000";
  ASSERT_EQ(Run(inputs + " --output " + a + " --threads 1", env), 0) << Log();
  ASSERT_EQ(Run(inputs + " --output " + b + " --threads 2", env), 0) << Log();
  EXPECT_EQ(Bytes(a), Bytes(b));
  GraphData g = ReadGraph(a);
  EXPECT_GT(g.stats.at("closure_edges"), 0);
  EXPECT_EQ(g.stats.at("seconds"), 0);  // timings are 0 in reproducible mode
}

TEST_F(GraphExecutable, WrongSchemaIsRefused) {
  std::string out = (dir_ / "graph.h5").string();
  EXPECT_EQ(Run("--surface " + surface_ + " --viewpoints " + surface_ + " --output " + out), 3);
  EXPECT_NE(Log().find("schema"), std::string::npos) << Log();
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(GraphExecutable, ViewpointsFromAnotherSurfaceAreRefused) {
  Mesh other;
  other.AddBox(Vec3(0, 0, 0), Vec3(1, 1, 1));
  other.surface.sample_spacing = 1;
  std::string other_surface = (dir_ / "other.h5").string();
  ArtifactHeader h;
  h.producer = "graph_test";
  WriteSurface(other_surface, h, other.surface);
  std::string out = (dir_ / "graph.h5").string();
  EXPECT_EQ(Run("--surface " + other_surface + " --viewpoints " + viewpoints_ + " --output " + out),
            3);
  EXPECT_NE(Log().find("different surface"), std::string::npos) << Log();
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(GraphExecutable, NegativeRadiusOrClearanceIsAUsageError) {
  std::string out = (dir_ / "graph.h5").string();
  for (const char* bad : {"--adjacency_radius -5", "--path_closure_radius -1", "--clearance -2"}) {
    EXPECT_EQ(Run(Inputs() + " --output " + out + " " + bad), 2) << bad;
    EXPECT_NE(Log().find(std::string(bad).substr(0, std::string(bad).find(' '))), std::string::npos)
        << Log();
    EXPECT_FALSE(fs::exists(out)) << bad;
  }
}

}  // namespace
}  // namespace viewtour
