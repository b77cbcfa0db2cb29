// Battery-limited sorties on a real dataset through the real stages (issue 12's acceptance): every
// sortie of the GA's (joint and post-hoc split) and the greedy plan fits the budget, recomputed
// here from graph.h5 and solution.h5 alone, independent of the optimizer's code.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "tests/test_helpers.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;
using test::RunCommand;

// Cheapest energies from `root` (forward) or to `root` (backward) by a plain O(n^2) Dijkstra over
// graph.h5's edges: written here on purpose, independent of the optimizer's code.
std::vector<double> PlainDijkstra(const GraphData& g, uint32_t root, bool backward) {
  const size_t n = g.kept.size();
  std::vector<std::vector<std::pair<uint32_t, double>>> adj(n);
  for (uint32_t i = 0; i < n; ++i)
    for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e) {
      if (backward) adj[g.dst[e]].push_back({i, g.energy[e]});
      else adj[i].push_back({g.dst[e], g.energy[e]});
    }
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<uint8_t> done(n, 0);
  dist[root] = 0;
  for (;;) {
    size_t u = n;
    for (size_t k = 0; k < n; ++k)
      if (!done[k] && std::isfinite(dist[k]) && (u == n || dist[k] < dist[u])) u = k;
    if (u == n) break;
    done[u] = 1;
    for (auto [v, w] : adj[u]) dist[v] = std::min(dist[v], dist[u] + w);
  }
  return dist;
}

double GraphEdge(const GraphData& g, uint32_t i, uint32_t j) {
  for (uint64_t e = g.src_ptr[i]; e < g.src_ptr[i + 1]; ++e)
    if (g.dst[e] == j) return g.energy[e];
  return std::numeric_limits<double>::infinity();
}

// A real dataset through the real stages, with a battery that needs several sorties: every
// sortie of the GA's and the greedy plan fits the budget, recomputed here from graph.h5 alone.
TEST(Sorties, RealDatasetSortiesFitTheBudgetRecomputedIndependently) {
  const std::string bin = test::BinDir().string();
  for (const char* exe : {"viewtour-surface", "viewtour-viewpoints", "viewtour-visibility", "viewtour-graph",
                          "viewtour-optimize"})
    ASSERT_TRUE(fs::exists(bin + "/" + exe)) << exe << " not built in " << bin;
  const std::string mesh = test::Dataset("bag3d_multi_lod_10bldg/multi_lod.obj");
  fs::path dir = test::FreshTempDir("real-sorties");
  struct {
    std::string vp, vis, graph;
  } f{(dir / "viewpoints.h5").string(), (dir / "visibility.h5").string(), (dir / "graph.h5").string()};
  auto Args = [&](const decltype(f)& x) {
    return bin + "/viewtour-optimize --viewpoints " + x.vp + " --visibility " + x.vis + " --graph " + x.graph;
  };
  const std::string surface = (dir / "surface.h5").string();
  std::string out;
  ASSERT_EQ(RunCommand(bin + "/viewtour-surface --mesh " + mesh + " --output " + surface +
                           " --sample_spacing 2 --log_level warn", &out), 0) << out;
  ASSERT_EQ(RunCommand(bin + "/viewtour-viewpoints --surface " + surface + " --output " + f.vp +
                           " --viewpoint_spacing 16 --max_viewpoints 60 --log_level warn", &out), 0) << out;
  ASSERT_EQ(RunCommand(bin + "/viewtour-visibility --surface " + surface + " --viewpoints " + f.vp +
                           " --output " + f.vis + " --log_level warn", &out), 0) << out;
  ASSERT_EQ(RunCommand(bin + "/viewtour-graph --surface " + surface + " --viewpoints " + f.vp +
                           " --output " + f.graph + " --log_level warn", &out), 0) << out;
  const std::string drone = " --hover_power_w 100 --photo_time_s 2 --battery_reserve 0.25";
  const double hover = 100 * 2;
  const std::string probe = (dir / "probe.h5").string();
  ASSERT_EQ(RunCommand(Args(f) + " --solver greedy --battery_wh 0" + drone + " --log_level warn --output " + probe, &out), 0) << out;
  const double e_unlimited = ReadSolution(probe).energy_j;
  const double battery_wh = e_unlimited / 2.5 / (3600 * 0.75);
  const double budget = battery_wh * 3600 * 0.75;
  GraphData graph = ReadGraph(f.graph);
  ViewpointsData vp = ReadViewpoints(f.vp);
  std::vector<std::vector<double>> out_leg, back_leg;
  for (uint32_t h : vp.homes) {
    out_leg.push_back(PlainDijkstra(graph, h, false));
    back_leg.push_back(PlainDijkstra(graph, h, true));
  }
  int multi = 0;
  for (const char* solver : {"--solver greedy", "--solver ga --time_limit 3", "--solver ga --sortie_split posthoc --time_limit 2"}) {
    const std::string sol = (dir / "sol.h5").string();
    ASSERT_EQ(RunCommand(Args(f) + " " + solver + " --battery_wh " + std::to_string(battery_wh) + drone +
                             " --log_level warn --output " + sol, &out), 0) << solver << ": " << out;
    SolutionData d = ReadSolution(sol);
    ASSERT_TRUE(d.feasible) << solver;
    ASSERT_EQ(d.sortie_first.size(), d.num_sorties() + 1) << solver;
    EXPECT_NEAR(d.battery_budget_j, budget, 1e-6 * budget);
    std::map<uint32_t, int> photos;
    for (uint32_t k : d.photo_viewpoint) ++photos[k];
    double total = 0;
    for (size_t q = 0; q < d.num_sorties(); ++q) {
      size_t hi = std::find(vp.homes.begin(), vp.homes.end(), d.sortie_home[q]) - vp.homes.begin();
      ASSERT_LT(hi, vp.homes.size()) << solver << ": sortie " << q << " home " << d.sortie_home[q];
      const uint32_t a = d.sortie_first[q], b = d.sortie_first[q + 1] - 1;
      double e = out_leg[hi][d.tour[a]] + back_leg[hi][d.tour[b]];
      for (uint32_t i = a; i < b; ++i) e += GraphEdge(graph, d.tour[i], d.tour[i + 1]);
      for (uint32_t i = a; i <= b; ++i) e += hover * photos[d.tour[i]];
      EXPECT_LE(e, budget * (1 + 1e-9)) << solver << ": sortie " << q + 1;
      EXPECT_NEAR(e, d.sortie_energy_j[q], 1e-6 * e) << solver << ": sortie " << q + 1;
      total += e;
    }
    EXPECT_NEAR(total, d.energy_j, 1e-6 * total) << solver;
    EXPECT_GE(static_cast<double>(d.num_sorties()), std::ceil(total / budget - 1e-9));
    if (d.num_sorties() >= 2) ++multi;
  }
  EXPECT_EQ(multi, 3) << "the battery should need several sorties on every plan";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewtour
