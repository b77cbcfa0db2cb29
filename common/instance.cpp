// The optimization instance (SPEC §2.5) and the one evaluator.
#include "common/instance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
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

// Usable viewpoints: kept, in the start's strongly connected component, in a block with the
// start, and able to sit between two different neighbours (or on a 2-cycle with the start).
// Iterated to a fixed point because removing one viewpoint can strand another.
std::vector<uint8_t> UsableViewpoints(const Instance& in) {
  std::vector<uint8_t> usable = in.kept;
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

}  // namespace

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

Instance BuildInstance(const ViewpointsData& viewpoints, const VisibilityData& visibility,
                       const GraphData& graph, const ObjectiveWeights& weights) {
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
  in.mandatory.assign(n, 0);
  if (n > 0) in.mandatory[0] = 1;
  for (uint32_t k : viewpoints.mandatory) {
    if (k >= n) throw InputError("viewpoints: mandatory viewpoint " + std::to_string(k) + " out of range");
    in.mandatory[k] = 1;
  }
  for (uint32_t k = 0; k < n; ++k)
    if (in.mandatory[k]) in.mandatory_list.push_back(k);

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
    const bool keep = in.kept[p / num_dirs] != 0;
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
  in.usable = UsableViewpoints(in);
  return in;
}

Instance LoadInstance(const std::string& viewpoints_path, const std::string& visibility_path,
                      const std::string& graph_path, const ObjectiveWeights& weights) {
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
    return BuildInstance(viewpoints, visibility, graph, weights);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + " (" + viewpoints_path + ", " + visibility_path + ", " +
                     graph_path + ")");
  }
}

std::vector<std::string> InfeasibilityReasons(const Instance& in) {
  std::vector<std::string> reasons;
  for (uint32_t k : in.mandatory_list) {
    if (!in.kept[k]) {
      reasons.push_back("mandatory viewpoint " + std::to_string(k) +
                        " is dropped by the graph (unreachable from the start)");
    } else if (!in.usable[k]) {
      reasons.push_back("mandatory viewpoint " + std::to_string(k) +
                        " cannot lie on a tour through the start (no return path, or a single "
                        "neighbour under strict adjacency)");
    }
  }
  {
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
  // Energy over the tour as given (valid indices), closing back to its first stop.
  double energy = 0;
  if (tour.size() >= 2) {
    for (size_t i = 0; i < tour.size(); ++i) {
      uint32_t a = tour[i], b = tour[(i + 1) % tour.size()];
      double e = in.EdgeEnergy(a, b);
      if (std::isinf(e)) {
        AddViolation(v, total, "non-edge step " + std::to_string(a) + " -> " + std::to_string(b));
      } else {
        energy += e;
      }
    }
  }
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
