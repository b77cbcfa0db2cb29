// The optimization instance (SPEC §2.5) and the one evaluator.
#include "common/instance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <sstream>

#include "common/error.h"
#include "common/hash.h"

namespace viewtour {
namespace {

constexpr size_t kMaxViolations = 50;

void AddViolation(std::vector<std::string>& list, size_t& total, std::string message) {
  ++total;
  if (list.size() < kMaxViolations) list.push_back(std::move(message));
}

// Forward (or backward) reachability from `root` over the instance's edges.
std::vector<uint8_t> Reach(const Instance& in, uint32_t root, bool forward,
                           const std::vector<uint8_t>& allowed) {
  std::vector<uint8_t> seen(in.num_viewpoints, 0);
  if (root >= in.num_viewpoints || !allowed[root]) return seen;
  std::vector<uint32_t> stack{root};
  seen[root] = 1;
  while (!stack.empty()) {
    uint32_t k = stack.back();
    stack.pop_back();
    const auto& ptr = forward ? in.out_ptr : in.in_ptr;
    const auto& nbr = forward ? in.out_dst : in.in_src;
    for (uint64_t e = ptr[k]; e < ptr[k + 1]; ++e) {
      uint32_t j = nbr[e];
      if (!seen[j] && allowed[j]) {
        seen[j] = 1;
        stack.push_back(j);
      }
    }
  }
  return seen;
}

// Blocks (biconnected components) of the undirected graph over `allowed` viewpoints that contain
// the start: block[k] = index of the start's block holding k, or -1. A simple cycle through the
// start stays inside one such block (exact for symmetric edge sets; a necessary condition
// otherwise). Iterative Tarjan rooted at the start: every DFS child subtree of the root closes
// one block containing the root.
std::vector<int32_t> StartBlocks(const Instance& in, const std::vector<uint8_t>& allowed,
                                 std::vector<uint32_t>* block_size) {
  const uint32_t n = in.num_viewpoints;
  std::vector<int32_t> block(n, -1);
  block_size->clear();
  if (n == 0 || !allowed[0]) return block;
  std::vector<std::vector<uint32_t>> adj(n);
  for (uint32_t i = 0; i < n; ++i) {
    if (!allowed[i]) continue;
    for (uint64_t e = in.out_ptr[i]; e < in.out_ptr[i + 1]; ++e) {
      uint32_t j = in.out_dst[e];
      if (allowed[j]) {
        adj[i].push_back(j);
        adj[j].push_back(i);
      }
    }
  }
  for (auto& a : adj) {
    std::sort(a.begin(), a.end());
    a.erase(std::unique(a.begin(), a.end()), a.end());
  }
  std::vector<int64_t> disc(n, -1), low(n, 0);
  std::vector<uint32_t> parent(n, UINT32_MAX);
  std::vector<size_t> next(n, 0);
  std::vector<uint32_t> vstack;  // vertices in DFS order since the current root child started
  int64_t time = 0;
  disc[0] = low[0] = time++;
  for (uint32_t child : adj[0]) {
    if (disc[child] >= 0) continue;
    vstack.clear();
    std::vector<uint32_t> stack{child};
    parent[child] = 0;
    disc[child] = low[child] = time++;
    vstack.push_back(child);
    while (!stack.empty()) {
      uint32_t v = stack.back();
      if (next[v] < adj[v].size()) {
        uint32_t w = adj[v][next[v]++];
        if (disc[w] < 0) {
          parent[w] = v;
          disc[w] = low[w] = time++;
          vstack.push_back(w);
          stack.push_back(w);
        } else if (w != parent[v]) {
          low[v] = std::min(low[v], disc[w]);
        }
      } else {
        stack.pop_back();
        if (!stack.empty()) low[stack.back()] = std::min(low[stack.back()], low[v]);
      }
    }
    // The root's block with this child: vertices whose path to the root avoids an articulation
    // point, i.e. the child and every descendant not cut off below an inner vertex.
    const int32_t id = static_cast<int32_t>(block_size->size());
    uint32_t size = 1;
    for (uint32_t v : vstack) {
      uint32_t p = parent[v];
      bool in_block = (p == 0) || (block[p] == id && low[v] < disc[p]);
      if (in_block) {
        block[v] = id;
        ++size;
      }
    }
    block_size->push_back(size);
  }
  block[0] = -1;
  return block;
}

}  // namespace

// Usable viewpoints: kept, in the start's strongly connected component, in a block with the
// start, and able to sit between two different neighbours (or on a 2-cycle with the start).
// Iterated to a fixed point because removing one viewpoint can strand another.
std::vector<uint8_t> UsableViewpoints(const Instance& in, std::vector<uint8_t> usable) {
  if (in.num_viewpoints == 0) return usable;
  for (int iter = 0; iter < 1000; ++iter) {
    bool changed = false;
    auto fwd = Reach(in, 0, true, usable);
    auto bwd = Reach(in, 0, false, usable);
    for (uint32_t k = 0; k < in.num_viewpoints; ++k) {
      if (usable[k] && !(fwd[k] && bwd[k])) {
        usable[k] = 0;
        changed = true;
      }
    }
    for (uint32_t k = 1; k < in.num_viewpoints; ++k) {
      if (!usable[k]) continue;
      std::vector<uint32_t> preds, succs;
      for (uint64_t e = in.in_ptr[k]; e < in.in_ptr[k + 1]; ++e)
        if (usable[in.in_src[e]]) preds.push_back(in.in_src[e]);
      for (uint64_t e = in.out_ptr[k]; e < in.out_ptr[k + 1]; ++e)
        if (usable[in.out_dst[e]]) succs.push_back(in.out_dst[e]);
      bool two_cycle = std::find(preds.begin(), preds.end(), 0u) != preds.end() &&
                       std::find(succs.begin(), succs.end(), 0u) != succs.end();
      bool distinct = false;
      for (uint32_t i : preds) {
        for (uint32_t j : succs) {
          if (i != j) {
            distinct = true;
            break;
          }
        }
        if (distinct) break;
      }
      if (!distinct && !two_cycle) {
        usable[k] = 0;
        changed = true;
      }
    }
    std::vector<uint32_t> sizes;
    auto block = StartBlocks(in, usable, &sizes);
    for (uint32_t k = 1; k < in.num_viewpoints; ++k) {
      if (!usable[k]) continue;
      // A block of two is a bridge: only the 2-stop tour (0, k), kept by the 2-cycle test above.
      if (block[k] < 0 || (sizes[block[k]] < 3 && !(std::isfinite(in.EdgeEnergy(0, k)) &&
                                                     std::isfinite(in.EdgeEnergy(k, 0))))) {
        usable[k] = 0;
        changed = true;
      }
    }
    if (!changed) break;
  }
  return usable;
}

uint64_t Instance::EdgeIndex(uint32_t i, uint32_t j) const {
  if (i >= num_viewpoints) return UINT64_MAX;
  auto begin = out_dst.begin() + static_cast<std::ptrdiff_t>(out_ptr[i]);
  auto end = out_dst.begin() + static_cast<std::ptrdiff_t>(out_ptr[i + 1]);
  auto it = std::lower_bound(begin, end, j);
  if (it == end || *it != j) return UINT64_MAX;
  return static_cast<uint64_t>(it - out_dst.begin());
}

double Instance::EdgeEnergy(uint32_t i, uint32_t j) const {
  uint64_t e = EdgeIndex(i, j);
  return e == UINT64_MAX ? std::numeric_limits<double>::infinity() : out_energy[e];
}

double Instance::StepEnergy(uint32_t i, uint32_t j) const {
  uint64_t e = EdgeIndex(i, j);
  if (e != UINT64_MAX) return out_energy[e];
  double best = std::numeric_limits<double>::infinity();
  if (!limited()) return best;
  for (size_t h = 0; h < homes.size(); ++h) best = std::min(best, leg_back[h][i] + leg_out[h][j]);
  return best;
}

double Instance::LegsEnergy(uint32_t first, uint32_t last, uint32_t* home) const {
  double best = std::numeric_limits<double>::infinity();
  uint32_t arg = 0;
  for (size_t h = 0; h < homes.size(); ++h) {
    double e = leg_out[h][first] + leg_back[h][last];
    if (e < best) best = e, arg = static_cast<uint32_t>(h);
  }
  if (home) *home = arg;
  return best;
}

namespace {
// Dijkstra by energy from `root` over CSR (ptr, nbr, energy); stops once `target` is settled
// (UINT32_MAX: never). prev (optional) gets each node's predecessor, the lower index on ties.
std::vector<double> Dijkstra(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& nbr,
                             const std::vector<double>& energy, uint32_t root, uint32_t target,
                             std::vector<uint32_t>* prev) {
  const size_t n = ptr.size() - 1;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  if (prev) prev->assign(n, UINT32_MAX);
  if (root >= n) return dist;
  using Item = std::pair<double, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  dist[root] = 0;
  queue.push({0.0, root});
  while (!queue.empty()) {
    auto [d, k] = queue.top();
    queue.pop();
    if (d > dist[k]) continue;
    if (k == target) break;
    for (uint64_t e = ptr[k]; e < ptr[k + 1]; ++e) {
      const uint32_t j = nbr[e];
      const double nd = d + energy[e];
      if (nd < dist[j]) {
        dist[j] = nd;
        if (prev) (*prev)[j] = k;
        queue.push({nd, j});
      } else if (prev && nd == dist[j] && k < (*prev)[j]) {
        (*prev)[j] = k;
      }
    }
  }
  return dist;
}
}  // namespace

std::vector<double> CheapestDistances(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& nbr,
                                      const std::vector<double>& energy, uint32_t root) {
  return Dijkstra(ptr, nbr, energy, root, UINT32_MAX, nullptr);
}

std::vector<uint32_t> CheapestPath(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& dst,
                                   const std::vector<double>& energy, uint32_t from, uint32_t to) {
  const size_t n = ptr.size() - 1;
  if (from >= n || to >= n) return {};
  if (from == to) return {from};
  std::vector<uint32_t> prev;
  std::vector<double> dist = Dijkstra(ptr, dst, energy, from, to, &prev);
  if (!std::isfinite(dist[to])) return {};
  std::vector<uint32_t> path{to};
  while (path.back() != from) path.push_back(prev[path.back()]);
  std::reverse(path.begin(), path.end());
  return path;
}

SortieSplit SplitTour(const Instance& in, const std::vector<uint32_t>& tour,
                      const std::vector<int>& photos_at) {
  SortieSplit out;
  const size_t s = tour.size() > 0 ? tour.size() - 1 : 0;  // stops at positions 1..s
  auto photos = [&](size_t i) { return i < photos_at.size() ? photos_at[i] : 0; };
  if (s == 0) {
    out.ok = true;
    out.first = {1};
    return out;
  }
  const double hover = in.hover_j_per_photo;
  if (!in.limited()) {
    double e = 0;
    bool ok = true;
    for (size_t i = 0; i <= s; ++i) {
      double step = in.EdgeEnergy(tour[i], tour[(i + 1) % (s + 1)]);
      if (!std::isfinite(step)) ok = false;
      e += step;
      e += hover * photos(i);
    }
    out.ok = ok;
    out.energy_j = e;
    out.first = {1, static_cast<uint32_t>(s + 1)};
    out.home = {0};
    out.energy = {e};
    return out;
  }
  const double B = in.budget_j;
  constexpr double kInfinity = std::numeric_limits<double>::infinity();
  // f[b]: least energy of sorties covering stops 1..b; from[b]: first stop of the last sortie.
  std::vector<double> f(s + 1, kInfinity), cost(s + 1, 0);
  std::vector<int> count(s + 1, 0);
  std::vector<uint32_t> from(s + 1, 0), home(s + 1, 0);
  f[0] = 0;
  for (size_t b = 1; b <= s; ++b) {
    double inner = 0;  // edges between stops a..b, plus hover
    inner += hover * photos(b);
    for (size_t a = b; a >= 1; --a) {
      if (a < b) {
        double step = in.EdgeEnergy(tour[a], tour[a + 1]);
        if (!std::isfinite(step)) break;  // no edge: a cut is forced before a + 1
        inner += step + hover * photos(a);
      }
      if (inner > B) break;
      if (std::isfinite(f[a - 1])) {
        uint32_t h = 0;
        double e = in.LegsEnergy(tour[a], tour[b], &h) + inner;
        if (e <= B) {
          double total = f[a - 1] + e;
          // Least energy, then fewest sorties; ties keep the longer last sortie found first.
          if (total < f[b] - 1e-9 || (total <= f[b] + 1e-9 && count[a - 1] + 1 < count[b])) {
            f[b] = total;
            cost[b] = e;
            count[b] = count[a - 1] + 1;
            from[b] = static_cast<uint32_t>(a);
            home[b] = h;
          }
        }
      }
      if (a == 1) break;
    }
  }
  if (!std::isfinite(f[s])) return out;
  out.ok = true;
  out.energy_j = f[s];
  std::vector<size_t> ends;
  for (size_t b = s; b >= 1; b = from[b] - 1) {
    ends.push_back(b);
    if (from[b] == 1) break;
  }
  std::reverse(ends.begin(), ends.end());
  for (size_t b : ends) {
    out.first.push_back(from[b]);
    out.home.push_back(in.homes[home[b]]);
    out.energy.push_back(cost[b]);
  }
  out.first.push_back(static_cast<uint32_t>(s + 1));
  return out;
}

Instance BuildInstance(const ViewpointsData& viewpoints, const VisibilityData& visibility,
                       const GraphData& graph, const ObjectiveWeights& weights,
                       const SortieParams& sorties) {
  Instance in;
  const uint32_t n = static_cast<uint32_t>(viewpoints.num_viewpoints());
  const uint32_t num_dirs = static_cast<uint32_t>(viewpoints.num_directions());
  if (visibility.num_viewpoints != n || visibility.num_directions != num_dirs) {
    throw InputError("visibility: has " + std::to_string(visibility.num_viewpoints) + " x " +
                     std::to_string(visibility.num_directions) + " poses, expected " +
                     std::to_string(n) + " viewpoints x " + std::to_string(num_dirs) +
                     " directions as in viewpoints");
  }
  if (graph.kept.size() != n || graph.src_ptr.size() != static_cast<size_t>(n) + 1) {
    throw InputError("graph: has " + std::to_string(graph.kept.size()) +
                     " viewpoints, expected " + std::to_string(n) + " as in viewpoints");
  }
  if (num_dirs > 64) throw InputError("viewpoints: more than 64 directions");
  if (visibility.hemi_gamma.size() > 32) throw InputError("visibility: more than 32 hemisphere points");
  in.num_viewpoints = n;
  in.num_directions = num_dirs;
  in.num_samples = visibility.num_samples;
  in.num_hemi = static_cast<uint32_t>(visibility.hemi_gamma.size());
  in.min_views = static_cast<int>(visibility.min_views);
  in.weights = weights;
  in.gamma = visibility.hemi_gamma;
  in.kept = graph.kept;
  in.positions = viewpoints.positions;
  in.mandatory.assign(n, 0);
  if (n > 0) in.mandatory[0] = 1;
  for (uint32_t k : viewpoints.mandatory) {
    if (k >= n) throw InputError("viewpoints: mandatory viewpoint " + std::to_string(k) + " out of range");
    in.mandatory[k] = 1;
  }
  for (uint32_t k = 0; k < n; ++k)
    if (in.mandatory[k]) in.mandatory_list.push_back(k);
  in.budget_j = sorties.budget_j;
  in.hover_j_per_photo = sorties.hover_j_per_photo;
  in.homes = viewpoints.homes.empty() ? std::vector<uint32_t>{0} : viewpoints.homes;
  in.is_home.assign(n, 0);
  for (uint32_t h : in.homes) {
    if (h >= n) throw InputError("viewpoints: home " + std::to_string(h) + " out of range");
    if (h != 0 && in.mandatory[h])
      throw InputError("viewpoints: home " + std::to_string(h) + " is also a mandatory viewpoint");
    in.is_home[h] = 1;
  }
  if (in.homes.empty() || in.homes[0] != 0) throw InputError("viewpoints: /viewpoints/homes must start with 0");

  // Edges between kept viewpoints only.
  in.out_ptr.assign(n + 1, 0);
  for (uint32_t i = 0; i < n; ++i) {
    in.out_ptr[i + 1] = in.out_ptr[i];
    if (!in.kept[i]) continue;
    for (uint64_t e = graph.src_ptr[i]; e < graph.src_ptr[i + 1]; ++e) {
      uint32_t j = graph.dst[e];
      if (j >= n) throw InputError("graph: edge destination " + std::to_string(j) + " out of range");
      if (j == i || !in.kept[j]) continue;
      in.out_dst.push_back(j);
      in.out_energy.push_back(graph.energy[e]);
      in.out_edge_id.push_back(static_cast<uint32_t>(e));
      ++in.out_ptr[i + 1];
    }
  }
  // Incoming CSR.
  in.in_ptr.assign(n + 1, 0);
  for (uint32_t j : in.out_dst) ++in.in_ptr[j + 1];
  for (uint32_t j = 0; j < n; ++j) in.in_ptr[j + 1] += in.in_ptr[j];
  in.in_src.resize(in.out_dst.size());
  in.in_energy.resize(in.out_dst.size());
  {
    std::vector<uint64_t> fill(in.in_ptr.begin(), in.in_ptr.end() - 1);
    for (uint32_t i = 0; i < n; ++i) {
      for (uint64_t e = in.out_ptr[i]; e < in.out_ptr[i + 1]; ++e) {
        uint64_t slot = fill[in.out_dst[e]]++;
        in.in_src[slot] = i;
        in.in_energy[slot] = in.out_energy[e];
      }
    }
  }

  // Coverage over kept poses; counts over all poses to find the samples lost to dropping.
  const uint64_t num_poses = static_cast<uint64_t>(n) * num_dirs;
  if (visibility.pose_ptr.size() != num_poses + 1)
    throw InputError("visibility: /coverage/pose_ptr has wrong size");
  const uint32_t m = in.num_samples;
  std::vector<uint32_t> count_all(m, 0), count_kept(m, 0);
  in.pose_ptr.assign(num_poses + 1, 0);
  in.sample_coverable.assign(m, 0);
  for (uint64_t p = 0; p < num_poses; ++p) {
    // Homes take no photos (SPEC §2.7); the start keeps its §2.5 poses with an unlimited battery.
    const uint32_t pk = static_cast<uint32_t>(p / num_dirs);
    const bool keep = in.kept[pk] != 0 && !(in.is_home[pk] && (pk != 0 || in.limited()));
    in.pose_ptr[p + 1] = in.pose_ptr[p];
    for (uint64_t e = visibility.pose_ptr[p]; e < visibility.pose_ptr[p + 1]; ++e) {
      uint32_t l = visibility.sample[e];
      if (l >= m) throw InputError("visibility: sample index " + std::to_string(l) + " out of range");
      ++count_all[l];
      if (!keep) continue;
      ++count_kept[l];
      uint32_t mask = visibility.hemi[e];
      if (in.num_hemi < 32) mask &= (1u << in.num_hemi) - 1u;
      in.pose_sample.push_back(l);
      in.pose_hemi.push_back(mask);
      in.sample_coverable[l] |= mask;
      ++in.pose_ptr[p + 1];
    }
  }
  // Transpose (poses ascending per sample since p runs ascending).
  in.sample_ptr.assign(m + 1, 0);
  for (uint32_t l : in.pose_sample) ++in.sample_ptr[l + 1];
  for (uint32_t l = 0; l < m; ++l) in.sample_ptr[l + 1] += in.sample_ptr[l];
  in.sample_pose.resize(in.pose_sample.size());
  in.sample_hemi.resize(in.pose_sample.size());
  {
    std::vector<uint64_t> fill(in.sample_ptr.begin(), in.sample_ptr.end() - 1);
    for (uint64_t p = 0; p < num_poses; ++p) {
      for (uint64_t e = in.pose_ptr[p]; e < in.pose_ptr[p + 1]; ++e) {
        uint64_t slot = fill[in.pose_sample[e]]++;
        in.sample_pose[slot] = static_cast<uint32_t>(p);
        in.sample_hemi[slot] = in.pose_hemi[e];
      }
    }
  }
  in.constrained.assign(m, 0);
  const uint32_t kappa = static_cast<uint32_t>(std::max(in.min_views, 0));
  for (uint32_t l = 0; l < m; ++l) {
    in.constrained[l] = count_kept[l] >= kappa ? 1 : 0;
    if (count_all[l] >= kappa && count_kept[l] < kappa) in.lost_samples.push_back(l);
  }

  // Normalizers.
  double e_norm = 0;
  for (uint32_t k = 0; k < n; ++k) {
    if (!in.kept[k]) continue;
    double best = 0;
    for (uint64_t e = in.out_ptr[k]; e < in.out_ptr[k + 1]; ++e) best = std::max(best, in.out_energy[e]);
    e_norm += best;
  }
  double c_max = 0;
  for (uint32_t l = 0; l < m; ++l) {
    uint32_t mask = in.sample_coverable[l];
    for (uint32_t h = 0; h < in.num_hemi; ++h)
      if (mask >> h & 1u) c_max += static_cast<double>(in.gamma[h]);
  }
  long long p_norm = 0;
  for (uint64_t p = 0; p < num_poses; ++p)
    if (in.pose_ptr[p + 1] > in.pose_ptr[p]) ++p_norm;
  // Degenerate instances (one viewpoint, nothing seen) keep a normalizer of 1.
  in.E_norm = e_norm > 0 ? e_norm : 1;
  in.C_max = c_max > 0 ? c_max : 1;
  in.P_norm = p_norm > 0 ? static_cast<double>(p_norm) : 1;
  std::vector<uint8_t> allowed = in.kept;
  for (uint32_t h : in.homes)
    if (h != 0) allowed[h] = 0;
  if (!in.limited()) {
    in.usable = UsableViewpoints(in, allowed);
    return in;
  }
  // Limited battery: a viewpoint is usable when some home flies out to it and back (cheapest
  // graph paths), within the budget with one photo.
  for (uint32_t h : in.homes) {
    in.leg_out.push_back(CheapestDistances(in.out_ptr, in.out_dst, in.out_energy, h));
    in.leg_back.push_back(CheapestDistances(in.in_ptr, in.in_src, in.in_energy, h));
  }
  in.usable = allowed;
  for (uint32_t k = 1; k < n; ++k) {
    if (!in.usable[k]) continue;
    double need = in.LegsEnergy(k, k, nullptr);
    if (!std::isfinite(need)) {
      in.usable[k] = 0;
    } else if (need + in.hover_j_per_photo > in.budget_j) {
      in.usable[k] = 0;
      in.over_budget.push_back({k, need + in.hover_j_per_photo});
    }
  }
  return in;
}

Instance LoadInstance(const std::string& viewpoints_path, const std::string& visibility_path,
                      const std::string& graph_path, const ObjectiveWeights& weights,
                      const SortieParams& sorties) {
  ArtifactHeader vis_header, graph_header;
  ViewpointsData viewpoints = ReadViewpoints(viewpoints_path);
  VisibilityData visibility = ReadVisibility(visibility_path, &vis_header);
  GraphData graph = ReadGraph(graph_path, &graph_header);
  const std::string hash = Sha256File(viewpoints_path);
  auto check = [&](const std::string& path, const ArtifactHeader& header) {
    std::string recorded;
    if (header.inputs.is_array()) {
      for (const auto& entry : header.inputs)
        if (entry.value("role", "") == "viewpoints") recorded = entry.value("sha256", "");
    }
    if (recorded.empty())
      throw InputError(path + ": records no 'viewpoints' input in inputs_json, expected one made from " +
                       viewpoints_path);
    if (recorded != hash)
      throw InputError(path + " was made from a different viewpoints file than " + viewpoints_path +
                       " (content hash differs); rebuild it from that file");
  };
  check(visibility_path, vis_header);
  check(graph_path, graph_header);
  try {
    return BuildInstance(viewpoints, visibility, graph, weights, sorties);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + " (" + viewpoints_path + ", " + visibility_path + ", " +
                     graph_path + ")");
  }
}

std::vector<std::string> InfeasibilityReasons(const Instance& in) {
  std::vector<std::string> reasons;
  if (!in.over_budget.empty()) {
    std::ostringstream list;
    for (size_t i = 0; i < in.over_budget.size() && i < 5; ++i)
      list << (i ? ", " : "") << "viewpoint " << in.over_budget[i].first << " needs "
           << static_cast<long long>(std::ceil(in.over_budget[i].second)) << " J";
    reasons.push_back(std::to_string(in.over_budget.size()) + " viewpoint(s) cannot be flown out to and back " +
                      "from any home within the sortie budget of " +
                      std::to_string(static_cast<long long>(in.budget_j)) + " J (" + list.str() +
                      (in.over_budget.size() > 5 ? ", ..." : "") +
                      "): add a home near them, a larger battery_wh or a smaller battery_reserve");
  }
  for (uint32_t k : in.mandatory_list) {
    if (!in.kept[k]) {
      reasons.push_back("mandatory viewpoint " + std::to_string(k) +
                        " is dropped by the graph (unreachable from every home)");
    } else if (!in.usable[k]) {
      reasons.push_back("mandatory viewpoint " + std::to_string(k) +
                        " cannot lie on a tour through the start (no return path, or a single "
                        "neighbour under strict adjacency)");
    }
  }
  if (!in.limited()) {
    std::vector<uint32_t> sizes;
    auto block = StartBlocks(in, in.usable, &sizes);
    uint32_t first = UINT32_MAX;
    for (uint32_t k : in.mandatory_list) {
      if (k == 0 || !in.usable[k]) continue;
      if (first == UINT32_MAX) {
        first = k;
      } else if (block[k] != block[first]) {
        reasons.push_back("mandatory viewpoints " + std::to_string(first) + " and " + std::to_string(k) +
                          " cannot lie on one tour: every route between them passes through the start");
      }
    }
  }
  const uint32_t kappa = static_cast<uint32_t>(std::max(in.min_views, 0));
  size_t bad = 0;
  std::ostringstream list;
  for (uint32_t l = 0; l < in.num_samples; ++l) {
    if (!in.constrained[l]) continue;
    uint32_t count = 0;
    for (uint64_t e = in.sample_ptr[l]; e < in.sample_ptr[l + 1]; ++e)
      if (in.usable[in.sample_pose[e] / in.num_directions]) ++count;
    if (count < kappa) {
      if (bad < 10) list << (bad ? ", " : "") << l << " (" << count << ")";
      ++bad;
    }
  }
  if (bad > 0) {
    reasons.push_back(std::to_string(bad) + " constrained sample(s) cannot get " +
                      std::to_string(kappa) +
                      " views from viewpoints that can lie on a tour: sample (usable poses) " +
                      list.str() + (bad > 10 ? ", ..." : ""));
  }
  return reasons;
}

void CheckInstanceFeasible(const Instance& instance, const std::string& what) {
  auto reasons = InfeasibilityReasons(instance);
  if (reasons.empty()) return;
  std::string message = what + ": instance is infeasible: ";
  for (size_t i = 0; i < reasons.size(); ++i) message += (i ? "; " : "") + reasons[i];
  throw InputError(message);
}

double Fitness(const Instance& in, double energy_j, double coverage, double photos) {
  return in.weights.w_e * energy_j / in.E_norm + in.weights.w_c * (1.0 - coverage / in.C_max) +
         in.weights.w_p * photos / in.P_norm;
}

Evaluation Evaluate(const Instance& in, const Solution& s) {
  Evaluation ev;
  size_t total = 0;
  auto& v = ev.violations;
  const uint32_t n = in.num_viewpoints;
  std::vector<uint8_t> on_tour(n, 0);
  if (s.tour.empty() || s.tour[0] != 0) {
    AddViolation(v, total, "bad indices: the tour must start with the start viewpoint 0");
  }
  std::vector<uint32_t> tour;
  for (size_t i = 0; i < s.tour.size(); ++i) {
    uint32_t k = s.tour[i];
    if (k >= n) {
      AddViolation(v, total, "bad indices: tour position " + std::to_string(i) + " names viewpoint " +
                                 std::to_string(k) + ", n = " + std::to_string(n));
      continue;
    }
    if (on_tour[k]) {
      AddViolation(v, total, "repeated viewpoint " + std::to_string(k) + " in the tour");
      continue;
    }
    if (!in.kept[k]) AddViolation(v, total, "viewpoint " + std::to_string(k) + " is dropped by the graph");
    on_tour[k] = 1;
    tour.push_back(k);
  }
  for (uint32_t k : in.mandatory_list)
    if (!on_tour[k]) AddViolation(v, total, "missing mandatory viewpoint " + std::to_string(k));
  // Photos: distinct poses.
  const uint64_t num_poses = in.num_poses();
  std::vector<uint8_t> has_photo(n, 0);
  std::vector<uint64_t> poses;
  for (size_t i = 0; i < s.photos.size(); ++i) {
    auto [k, a] = s.photos[i];
    if (k >= n || a >= in.num_directions) {
      AddViolation(v, total, "bad indices: photo " + std::to_string(i) + " is (" + std::to_string(k) +
                                 ", " + std::to_string(a) + ")");
      continue;
    }
    if (!on_tour[k]) {
      AddViolation(v, total, "photo at unselected viewpoint " + std::to_string(k) + " direction " +
                                 std::to_string(a));
    }
    has_photo[k] = 1;
    poses.push_back(static_cast<uint64_t>(k) * in.num_directions + a);
  }
  std::sort(poses.begin(), poses.end());
  size_t distinct = std::unique(poses.begin(), poses.end()) - poses.begin();
  if (distinct != poses.size()) {
    AddViolation(v, total, "repeated photo: " + std::to_string(poses.size() - distinct) +
                               " pose(s) listed twice");
  }
  poses.resize(distinct);
  for (uint32_t k : tour)
    if (k != 0 && !has_photo[k])
      AddViolation(v, total, "selected viewpoint without photo " + std::to_string(k));
  // Energy per sortie (SPEC §2.7): legs, the edges between its stops, hover per photo.
  std::vector<int> photos_at_viewpoint(n, 0);
  for (uint64_t p : poses)
    if (p < num_poses) ++photos_at_viewpoint[p / in.num_directions];
  double energy = 0;
  const double hover = in.hover_j_per_photo;
  for (uint32_t k : tour)
    if (k != 0 && in.is_home[k]) AddViolation(v, total, "home " + std::to_string(k) + " is a stop of the tour");
  const size_t stops = tour.size() > 0 ? tour.size() - 1 : 0;
  std::vector<uint32_t> first = s.sortie_first, homes = s.sortie_home;
  if (homes.empty() && stops > 0) {
    first = {1, static_cast<uint32_t>(stops + 1)};
    homes = {0};
  }
  bool sorties_ok = true;
  if (!homes.empty()) {
    sorties_ok = first.size() == homes.size() + 1 && first.front() == 1 && first.back() == stops + 1;
    for (size_t i = 1; i < first.size() && sorties_ok; ++i) sorties_ok = first[i] > first[i - 1];
  }
  if (!sorties_ok || tour.size() != s.tour.size()) {
    AddViolation(v, total, "bad sorties: /sorties/first must rise from 1 to " + std::to_string(stops + 1) +
                               " with one home per sortie");
    homes.clear();
    first.clear();
  }
  if (!in.limited() && homes.size() > 1)
    AddViolation(v, total, "bad sorties: " + std::to_string(homes.size()) +
                               " sorties with an unlimited battery, expected one");
  for (size_t q = 0; q < homes.size(); ++q) {
    const uint32_t h = homes[q];
    size_t hi = std::find(in.homes.begin(), in.homes.end(), h) - in.homes.begin();
    if (hi == in.homes.size()) {
      AddViolation(v, total, "sortie " + std::to_string(q + 1) + " flies from viewpoint " + std::to_string(h) +
                                 ", which is no home");
      ev.sortie_energy_j.push_back(0);
      continue;
    }
    const size_t a = first[q], b = first[q + 1] - 1;  // stop positions
    double e = 0;
    bool steps_ok = true;
    auto step = [&](uint32_t x, uint32_t y) {
      double d = in.EdgeEnergy(x, y);
      if (std::isinf(d)) {
        AddViolation(v, total, "non-edge step " + std::to_string(x) + " -> " + std::to_string(y));
        steps_ok = false;
        return 0.0;
      }
      return d;
    };
    // Summed in flight order (out leg, edges, back leg), as the single tour always was.
    double back = 0;
    if (!in.limited()) {
      e += step(0, tour[a]);
      back = step(tour[b], 0);
    } else {
      double out = in.leg_out[hi][tour[a]];
      back = in.leg_back[hi][tour[b]];
      if (std::isinf(out) || std::isinf(back)) {
        AddViolation(v, total, "sortie " + std::to_string(q + 1) + ": no path from home " + std::to_string(h) +
                                   " to viewpoint " + std::to_string(tour[a]) + " or back from " +
                                   std::to_string(tour[b]));
        steps_ok = false;
        out = back = 0;
      }
      e += out;
    }
    for (size_t i = a; i < b; ++i) e += step(tour[i], tour[i + 1]);
    e += back;
    for (size_t i = a; i <= b; ++i) e += hover * photos_at_viewpoint[tour[i]];
    if (q == 0 && !in.limited()) e += hover * photos_at_viewpoint[0];  // the start's own photos
    if (in.limited() && steps_ok && e > in.budget_j * (1 + 1e-12)) {
      AddViolation(v, total, "sortie " + std::to_string(q + 1) + " needs " + std::to_string(e) +
                                 " J, above the budget of " + std::to_string(in.budget_j) + " J");
    }
    energy += e;
    ev.sortie_energy_j.push_back(e);
  }
  if (homes.empty() && photos_at_viewpoint.size() > 0) energy += hover * photos_at_viewpoint[0];
  ev.sortie_first = first;
  ev.sortie_home = homes;
  // Coverage: per-sample counts and hemisphere masks.
  std::vector<uint32_t> count(in.num_samples, 0), mask(in.num_samples, 0);
  for (uint64_t p : poses) {
    if (p >= num_poses) continue;
    for (uint64_t e = in.pose_ptr[p]; e < in.pose_ptr[p + 1]; ++e) {
      ++count[in.pose_sample[e]];
      mask[in.pose_sample[e]] |= in.pose_hemi[e];
    }
  }
  double coverage = 0;
  for (uint32_t l = 0; l < in.num_samples; ++l) {
    for (uint32_t h = 0; h < in.num_hemi; ++h)
      if (mask[l] >> h & 1u) coverage += static_cast<double>(in.gamma[h]);
    if (in.constrained[l] && count[l] < static_cast<uint32_t>(in.min_views)) {
      AddViolation(v, total, "under-covered constrained sample " + std::to_string(l) + ": " +
                                 std::to_string(count[l]) + " of " + std::to_string(in.min_views) +
                                 " views");
    }
  }
  if (total > v.size()) v.push_back("... and " + std::to_string(total - v.size()) + " more violations");
  ev.feasible = total == 0;
  ev.energy_j = energy;
  ev.coverage = coverage;
  ev.coverage_ratio = coverage / in.C_max;
  ev.photos = static_cast<long long>(poses.size());
  ev.fitness = Fitness(in, energy, coverage, static_cast<double>(poses.size()));
  return ev;
}

}  // namespace viewtour
