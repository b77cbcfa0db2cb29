// The reduced exact model, its rows, the subtour separation and Solution <-> columns.
#include "stages/optimize/mip_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

#include <CoinPackedMatrix.hpp>
#include <CoinPackedVector.hpp>
#include <OsiSolverInterface.hpp>

namespace viewtour {
namespace mip {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

uint64_t HashSet(const uint32_t* begin, const uint32_t* end) {
  uint64_t h = 1469598103934665603ull;
  for (const uint32_t* it = begin; it != end; ++it) {
    h ^= *it + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    h *= 1099511628211ull;
  }
  return h ^ static_cast<uint64_t>(end - begin);
}

// Interns pose sets: identical sets get the same index when `merge` is true.
class SetInterner {
 public:
  SetInterner(std::vector<uint64_t>& ptr, std::vector<uint32_t>& items, bool merge)
      : ptr_(ptr), items_(items), merge_(merge) {
    ptr_.assign(1, 0);
    items_.clear();
  }
  // Returns (index, is_new).
  std::pair<uint32_t, bool> Add(const std::vector<uint32_t>& set) {
    const uint64_t h = HashSet(set.data(), set.data() + set.size());
    if (merge_) {
      auto range = index_.equal_range(h);
      for (auto it = range.first; it != range.second; ++it) {
        uint32_t c = it->second;
        if (ptr_[c + 1] - ptr_[c] == set.size() &&
            std::equal(set.begin(), set.end(), items_.begin() + static_cast<std::ptrdiff_t>(ptr_[c])))
          return {c, false};
      }
    }
    uint32_t c = static_cast<uint32_t>(ptr_.size() - 1);
    items_.insert(items_.end(), set.begin(), set.end());
    ptr_.push_back(items_.size());
    if (merge_) index_.emplace(h, c);
    return {c, true};
  }

 private:
  std::vector<uint64_t>& ptr_;
  std::vector<uint32_t>& items_;
  bool merge_;
  std::unordered_multimap<uint64_t, uint32_t> index_;
};

// Dinic max-flow on the support graph of x, from the start to `sink`, stopping at `limit`.
class MaxFlow {
 public:
  explicit MaxFlow(uint32_t n) : n_(n), head_(n, -1), level_(n), it_(n) {}
  void AddArc(uint32_t u, uint32_t v, double cap) {
    to_.push_back(v), cap_.push_back(cap), next_.push_back(head_[u]), head_[u] = static_cast<int>(to_.size()) - 1;
    to_.push_back(u), cap_.push_back(0), next_.push_back(head_[v]), head_[v] = static_cast<int>(to_.size()) - 1;
  }
  void Reset() { flow_.assign(cap_.size(), 0.0); }
  double Run(uint32_t s, uint32_t t, double limit) {
    flow_.assign(cap_.size(), 0.0);
    double total = 0;
    // Stops within kEps of the limit: with less than kEps left no augmentation counts, and the
    // phases would repeat forever (seen on a real instance: CBC's first node never ended).
    while (total < limit - kEps && Bfs(s, t)) {
      for (uint32_t v = 0; v < n_; ++v) it_[v] = head_[v];
      double pushed, phase = 0;
      while (total < limit - kEps && (pushed = Dfs(s, t, limit - total)) > kEps) total += pushed, phase += pushed;
      if (phase <= 0) break;
    }
    return total;
  }
  // Vertices reachable from s in the residual graph of the last Run.
  std::vector<uint8_t> SourceSide(uint32_t s) const {
    std::vector<uint8_t> seen(n_, 0);
    std::vector<uint32_t> stack{s};
    seen[s] = 1;
    while (!stack.empty()) {
      uint32_t u = stack.back();
      stack.pop_back();
      for (int e = head_[u]; e >= 0; e = next_[e]) {
        if (cap_[e] - flow_[e] > kEps && !seen[to_[e]]) {
          seen[to_[e]] = 1;
          stack.push_back(to_[e]);
        }
      }
    }
    return seen;
  }

 private:
  static constexpr double kEps = 1e-9;
  bool Bfs(uint32_t s, uint32_t t) {
    std::fill(level_.begin(), level_.end(), -1);
    std::vector<uint32_t> queue{s};
    level_[s] = 0;
    for (size_t q = 0; q < queue.size(); ++q) {
      uint32_t u = queue[q];
      for (int e = head_[u]; e >= 0; e = next_[e]) {
        if (cap_[e] - flow_[e] > kEps && level_[to_[e]] < 0) {
          level_[to_[e]] = level_[u] + 1;
          queue.push_back(to_[e]);
        }
      }
    }
    return level_[t] >= 0;
  }
  double Dfs(uint32_t u, uint32_t t, double pushed) {
    if (u == t) return pushed;
    for (int& e = it_[u]; e >= 0; e = next_[e]) {
      uint32_t v = to_[e];
      double residual = cap_[e] - flow_[e];
      if (residual > kEps && level_[v] == level_[u] + 1) {
        double d = Dfs(v, t, std::min(pushed, residual));
        if (d > kEps) {
          flow_[e] += d;
          flow_[e ^ 1] -= d;
          return d;
        }
      }
    }
    return 0;
  }
  uint32_t n_;
  std::vector<int> head_, level_, it_;
  std::vector<uint32_t> to_;
  std::vector<double> cap_, flow_;
  std::vector<int> next_;
};

struct RowBuilder {
  CoinPackedMatrix matrix{false, 0, 0};
  std::vector<double> lower, upper;
  std::vector<int> index;
  std::vector<double> value;
  explicit RowBuilder(int num_cols) { matrix.setDimensions(0, num_cols); }
  void Term(int col, double v) { index.push_back(col), value.push_back(v); }
  void End(double lo, double hi) {
    matrix.appendRow(static_cast<int>(index.size()), index.data(), value.data());
    lower.push_back(lo), upper.push_back(hi);
    index.clear(), value.clear();
  }
};

}  // namespace

ExactModel BuildExactModel(const Instance& in, const ModelOptions& options) {
  ExactModel m;
  const uint32_t n = in.num_viewpoints;
  const uint32_t num_dirs = in.num_directions;
  const bool reduce = options.reduce;
  auto useful_pose = [&](uint64_t p) { return in.pose_ptr[p + 1] > in.pose_ptr[p]; };
  nlohmann::json before, after;
  {
    long long kept = 0, useful = 0, arcs = 0, pairs = 0, constrained = 0;
    for (uint32_t k = 0; k < n; ++k) {
      if (!in.kept[k]) continue;
      ++kept;
      for (uint32_t a = 0; a < num_dirs; ++a) useful += useful_pose(uint64_t{k} * num_dirs + a);
    }
    arcs = static_cast<long long>(in.out_dst.size());
    for (uint32_t l = 0; l < in.num_samples; ++l) {
      pairs += __builtin_popcount(in.sample_coverable[l]);
      constrained += in.constrained[l];
    }
    before = {{"viewpoints", kept}, {"poses", kept * num_dirs}, {"useful_poses", useful},
              {"arcs", arcs}, {"coverable_pairs", pairs}, {"constrained_samples", constrained}};
  }

  // 1. Vertices: kept viewpoints (reduce: only those that can lie on a tour through the start,
  // then viewpoints with no useful pose that every tour can shortcut).
  std::vector<uint8_t> in_model(n, 0);
  for (uint32_t k = 0; k < n; ++k) {
    in_model[k] = in.kept[k];
    if (reduce && !in.usable.empty()) in_model[k] = in.usable[k];
  }
  if (n > 0) in_model[0] = 1;
  std::vector<uint8_t> has_useful(n, 0);
  for (uint32_t k = 0; k < n; ++k)
    for (uint32_t a = 0; a < num_dirs && !has_useful[k]; ++a)
      has_useful[k] = useful_pose(uint64_t{k} * num_dirs + a);
  long long shortcut_removed = 0;
  if (reduce) {
    for (uint32_t k = 1; k < n; ++k) {
      if (!in_model[k] || has_useful[k] || in.mandatory[k]) continue;
      // Removable iff every in-neighbour i and out-neighbour j != i (still in the model) have an
      // edge i -> j no dearer than i -> k -> j: a tour through k can then skip k and its photo.
      bool ok = true;
      for (uint64_t e = in.in_ptr[k]; e < in.in_ptr[k + 1] && ok; ++e) {
        uint32_t i = in.in_src[e];
        if (!in_model[i]) continue;
        for (uint64_t f = in.out_ptr[k]; f < in.out_ptr[k + 1] && ok; ++f) {
          uint32_t j = in.out_dst[f];
          if (!in_model[j] || j == i) continue;
          double direct = in.EdgeEnergy(i, j);
          if (!(direct <= in.in_energy[e] + in.out_energy[f] + 1e-12)) ok = false;
        }
      }
      if (ok) {
        in_model[k] = 0;
        ++shortcut_removed;
      }
    }
  }
  m.viewpoint_vertex.assign(n, -1);
  for (uint32_t k = 0; k < n; ++k) {
    if (!in_model[k]) continue;
    m.viewpoint_vertex[k] = static_cast<int32_t>(m.vertex_viewpoint.size());
    m.vertex_viewpoint.push_back(k);
    m.vertex_mandatory.push_back(in.mandatory[k]);
  }
  const uint32_t nv = m.num_vertices();
  // 2. Arcs.
  for (uint32_t v = 0; v < nv; ++v) {
    uint32_t k = m.vertex_viewpoint[v];
    for (uint64_t e = in.out_ptr[k]; e < in.out_ptr[k + 1]; ++e) {
      int32_t w = m.viewpoint_vertex[in.out_dst[e]];
      if (w < 0) continue;
      m.arc_from.push_back(v);
      m.arc_to.push_back(static_cast<uint32_t>(w));
      m.arc_energy_j.push_back(in.out_energy[e]);
    }
  }
  const uint32_t na = m.num_arcs();
  m.out_ptr.assign(nv + 1, 0);
  m.in_ptr.assign(nv + 1, 0);
  for (uint32_t a = 0; a < na; ++a) ++m.out_ptr[m.arc_from[a] + 1], ++m.in_ptr[m.arc_to[a] + 1];
  for (uint32_t v = 0; v < nv; ++v) m.out_ptr[v + 1] += m.out_ptr[v], m.in_ptr[v + 1] += m.in_ptr[v];
  m.out_arc.resize(na);
  m.in_arc.resize(na);
  {
    std::vector<uint64_t> fo(m.out_ptr.begin(), m.out_ptr.end() - 1), fi(m.in_ptr.begin(), m.in_ptr.end() - 1);
    for (uint32_t a = 0; a < na; ++a) m.out_arc[fo[m.arc_from[a]]++] = a, m.in_arc[fi[m.arc_to[a]]++] = a;
  }
  // 3. Poses: reduce keeps useful poses only, plus one stand-in photo at a vertex with none.
  std::vector<int32_t> pose_index(static_cast<size_t>(n) * num_dirs, -1);
  long long dummy_poses = 0;
  for (uint32_t v = 0; v < nv; ++v) {
    uint32_t k = m.vertex_viewpoint[v];
    bool any = false;
    for (uint32_t a = 0; a < num_dirs; ++a) {
      uint64_t p = uint64_t{k} * num_dirs + a;
      if (reduce && !useful_pose(p)) continue;
      pose_index[p] = static_cast<int32_t>(m.pose_vertex.size());
      m.pose_vertex.push_back(v);
      m.pose_id.push_back(p);
      any = true;
    }
    if (!any && v != 0 && num_dirs > 0) {
      uint64_t p = uint64_t{k} * num_dirs;
      pose_index[p] = static_cast<int32_t>(m.pose_vertex.size());
      m.pose_vertex.push_back(v);
      m.pose_id.push_back(p);
      ++dummy_poses;
    }
  }
  // 4. Coverage classes and multi-view rows.
  SetInterner classes(m.class_ptr, m.class_pose, reduce);
  SetInterner views(m.view_ptr, m.view_pose, reduce);
  m.kappa = std::max(in.min_views, 0);
  std::vector<uint32_t> set;
  long long pairs_in_model = 0, view_rows_total = 0;
  for (uint32_t l = 0; l < in.num_samples; ++l) {
    uint32_t mask = in.sample_coverable[l];
    for (uint32_t h = 0; h < in.num_hemi && h < 32; ++h) {
      if (!(mask >> h & 1u)) continue;
      set.clear();
      for (uint64_t e = in.sample_ptr[l]; e < in.sample_ptr[l + 1]; ++e) {
        if (!(in.sample_hemi[e] >> h & 1u)) continue;
        int32_t q = pose_index[in.sample_pose[e]];
        if (q >= 0) set.push_back(static_cast<uint32_t>(q));
      }
      if (set.empty()) continue;  // coverable only from outside the model: never covered
      ++pairs_in_model;
      auto [c, fresh] = classes.Add(set);
      if (fresh) m.class_weight.push_back(0);
      m.class_weight[c] += static_cast<double>(in.gamma[h]);
    }
    if (in.constrained[l] && m.kappa > 0) {
      set.clear();
      for (uint64_t e = in.sample_ptr[l]; e < in.sample_ptr[l + 1]; ++e) {
        int32_t q = pose_index[in.sample_pose[e]];
        if (q >= 0) set.push_back(static_cast<uint32_t>(q));
      }
      if (set.size() < static_cast<size_t>(m.kappa) && !m.infeasible) {
        m.infeasible = true;
        m.infeasible_reason = "constrained sample " + std::to_string(l) + " has " +
                              std::to_string(set.size()) + " poses at usable viewpoints, needs " +
                              std::to_string(m.kappa);
      }
      ++view_rows_total;
      views.Add(set);
    }
  }
  for (uint32_t k = 0; k < n; ++k) {
    if (in.mandatory[k] && m.viewpoint_vertex[k] < 0 && !m.infeasible) {
      m.infeasible = true;
      m.infeasible_reason = "mandatory viewpoint " + std::to_string(k) + " cannot lie on a tour";
    }
  }
  m.start_alone_allowed = in.mandatory_list.size() <= 1;
  for (uint32_t k = 1; k < n; ++k)
    if (in.mandatory[k]) m.start_alone_allowed = false;

  // 5. Columns and costs.
  m.compact_flow = options.compact_flow;
  m.two_cycle_rows = options.two_cycle_rows;
  m.col_x = 0;
  m.col_y = m.col_x + static_cast<int>(na);
  m.col_z = m.col_y + static_cast<int>(nv);
  m.col_s = m.col_z + static_cast<int>(m.num_poses());
  m.col_w = m.col_s + static_cast<int>(m.num_classes());
  m.num_cols = m.col_w + 1;
  if (m.compact_flow) {
    m.col_f = m.num_cols;
    m.num_cols += static_cast<int>(na);
  }
  m.cost.assign(m.num_cols, 0.0);
  const auto& w = in.weights;
  for (uint32_t a = 0; a < na; ++a) m.cost[m.col_x + a] = w.w_e * m.arc_energy_j[a] / in.E_norm;
  for (uint32_t q = 0; q < m.num_poses(); ++q) m.cost[m.col_z + q] = w.w_p / in.P_norm;
  for (uint32_t c = 0; c < m.num_classes(); ++c) m.cost[m.col_s + c] = -w.w_c * m.class_weight[c] / in.C_max;
  m.objective_constant = w.w_c;

  after = {{"vertices", nv}, {"arcs", na}, {"poses", m.num_poses()}, {"stand_in_poses", dummy_poses},
           {"shortcut_viewpoints_removed", shortcut_removed}, {"coverable_pairs_in_model", pairs_in_model},
           {"coverage_classes", m.num_classes()},
           {"multiview_rows", m.view_ptr.size() - 1}, {"constrained_samples_in_model", view_rows_total},
           {"columns", m.num_cols}};
  m.stats = {{"reduce", reduce}, {"compact_flow", m.compact_flow}, {"before", before}, {"after", after}};
  return m;
}

ExactModel ArcFreeRelaxation(const Instance& in, const ExactModel& model) {
  ExactModel m = model;
  const uint32_t nv = m.num_vertices(), na = m.num_arcs();
  // E = sum over selected k of the energy of k's in-arc = ... of its out-arc, so
  // E >= sum over selected k of (cheapest in + cheapest out) / 2; the start only when w = 1.
  std::vector<double> half(nv, 0.0);
  for (uint32_t v = 0; v < nv; ++v) {
    double best_in = kInf, best_out = kInf;
    for (uint64_t e = m.in_ptr[v]; e < m.in_ptr[v + 1]; ++e) best_in = std::min(best_in, m.arc_energy_j[m.in_arc[e]]);
    for (uint64_t e = m.out_ptr[v]; e < m.out_ptr[v + 1]; ++e) best_out = std::min(best_out, m.arc_energy_j[m.out_arc[e]]);
    half[v] = std::isfinite(best_in) && std::isfinite(best_out) ? 0.5 * (best_in + best_out) : 0.0;
  }
  const int shift = -static_cast<int>(na);  // the x columns disappear
  std::vector<double> cost(m.num_cols + shift, 0.0);
  for (int c = m.col_y; c < m.col_w + 1; ++c) cost[c + shift] = m.cost[c];
  for (uint32_t v = 1; v < nv; ++v) cost[m.col_y + v + shift] += in.weights.w_e * half[v] / in.E_norm;
  cost[m.col_w + shift] += in.weights.w_e * half[0] / in.E_norm;
  m.col_y += shift, m.col_z += shift, m.col_s += shift, m.col_w += shift;
  m.col_x = 0;
  m.num_cols = m.col_w + 1;
  m.col_f = -1;
  m.compact_flow = false;
  m.cost = std::move(cost);
  m.arc_from.clear(), m.arc_to.clear(), m.arc_energy_j.clear(), m.out_arc.clear(), m.in_arc.clear();
  m.out_ptr.assign(nv + 1, 0), m.in_ptr.assign(nv + 1, 0);
  m.arc_free = true;
  return m;
}

void LoadModel(const ExactModel& m, OsiSolverInterface& solver, bool integer) {
  const uint32_t nv = m.num_vertices(), na = m.num_arcs();
  RowBuilder rows(m.num_cols);
  auto x = [&](uint32_t a) { return m.col_x + static_cast<int>(a); };
  auto y = [&](uint32_t v) { return m.col_y + static_cast<int>(v); };
  // Degrees: in = out = y_v (the start: = w).
  for (int dir = 0; dir < 2 && !m.arc_free; ++dir) {
    for (uint32_t v = 0; v < nv; ++v) {
      const auto& ptr = dir == 0 ? m.out_ptr : m.in_ptr;
      const auto& arcs = dir == 0 ? m.out_arc : m.in_arc;
      for (uint64_t e = ptr[v]; e < ptr[v + 1]; ++e) rows.Term(x(arcs[e]), 1.0);
      rows.Term(v == 0 ? m.col_w : y(v), -1.0);
      rows.End(0, 0);
    }
  }
  if (m.start_alone_allowed) {
    for (uint32_t v = 1; v < nv; ++v) {
      rows.Term(y(v), 1), rows.Term(m.col_w, -1);
      rows.End(-kInf, 0);
    }
  }
  // Photos only at selected viewpoints; at least one at each selected viewpoint but the start.
  std::vector<uint64_t> vptr(nv + 1, 0);
  for (uint32_t q = 0; q < m.num_poses(); ++q) ++vptr[m.pose_vertex[q] + 1];
  for (uint32_t v = 0; v < nv; ++v) vptr[v + 1] += vptr[v];
  for (uint32_t q = 0; q < m.num_poses(); ++q) {
    if (m.pose_vertex[q] == 0) continue;
    rows.Term(m.col_z + static_cast<int>(q), 1), rows.Term(y(m.pose_vertex[q]), -1);
    rows.End(-kInf, 0);
  }
  for (uint32_t v = 1; v < nv; ++v) {
    for (uint64_t q = vptr[v]; q < vptr[v + 1]; ++q) rows.Term(m.col_z + static_cast<int>(q), 1);
    rows.Term(y(v), -1);
    rows.End(0, kInf);
  }
  // Coverage classes: s_c <= sum of z over the class's poses.
  for (uint32_t c = 0; c < m.num_classes(); ++c) {
    rows.Term(m.col_s + static_cast<int>(c), 1);
    for (uint64_t e = m.class_ptr[c]; e < m.class_ptr[c + 1]; ++e)
      rows.Term(m.col_z + static_cast<int>(m.class_pose[e]), -1);
    rows.End(-kInf, 0);
  }
  // Multi-view.
  for (size_t r = 0; r + 1 < m.view_ptr.size(); ++r) {
    for (uint64_t e = m.view_ptr[r]; e < m.view_ptr[r + 1]; ++e)
      rows.Term(m.col_z + static_cast<int>(m.view_pose[e]), 1);
    rows.End(m.kappa, kInf);
  }
  // Subtour cuts of size two: x_ij + x_ji <= y_i and <= y_j.
  if (m.two_cycle_rows) {
    for (uint32_t a = 0; a < na; ++a) {
      uint32_t i = m.arc_from[a], j = m.arc_to[a];
      if (i == 0 || j == 0 || i > j) continue;
      for (uint64_t e = m.out_ptr[j]; e < m.out_ptr[j + 1]; ++e) {
        uint32_t b = m.out_arc[e];
        if (m.arc_to[b] != i) continue;
        for (uint32_t end : {i, j}) {
          rows.Term(x(a), 1), rows.Term(x(b), 1), rows.Term(y(end), -1);
          rows.End(-kInf, 0);
        }
      }
    }
  }
  // Compact single-commodity flow: the start sends one unit to each selected viewpoint.
  if (m.compact_flow) {
    const double big = nv > 1 ? nv - 1 : 1;
    for (uint32_t a = 0; a < na; ++a) {
      rows.Term(m.col_f + static_cast<int>(a), 1), rows.Term(x(a), -big);
      rows.End(-kInf, 0);
    }
    for (uint32_t v = 1; v < nv; ++v) {
      for (uint64_t e = m.in_ptr[v]; e < m.in_ptr[v + 1]; ++e) rows.Term(m.col_f + static_cast<int>(m.in_arc[e]), 1);
      for (uint64_t e = m.out_ptr[v]; e < m.out_ptr[v + 1]; ++e) rows.Term(m.col_f + static_cast<int>(m.out_arc[e]), -1);
      rows.Term(y(v), -1);
      rows.End(0, 0);
    }
  }
  std::vector<double> col_lo(m.num_cols, 0.0), col_hi(m.num_cols, 1.0);
  col_lo[y(0)] = 1;
  for (uint32_t v = 0; v < nv; ++v)
    if (m.vertex_mandatory[v]) col_lo[y(v)] = 1;
  if (!m.start_alone_allowed) col_lo[m.col_w] = 1;
  if (m.compact_flow)
    for (uint32_t a = 0; a < na; ++a) col_hi[m.col_f + a] = nv > 1 ? nv - 1 : 1;
  solver.loadProblem(rows.matrix, col_lo.data(), col_hi.data(), m.cost.data(), rows.lower.data(),
                     rows.upper.data());
  solver.setObjSense(1.0);
  if (integer) {
    for (int c = 0; c < m.col_s; ++c) solver.setInteger(c);
    solver.setInteger(m.col_w);
  }
}

std::vector<SubtourCut> SeparateSubtours(const ExactModel& m, const double* cols, double eps,
                                         size_t max_cuts) {
  const uint32_t nv = m.num_vertices(), na = m.num_arcs();
  std::vector<SubtourCut> cuts;
  if (nv < 2) return cuts;
  const double* xv = cols + m.col_x;
  const double* yv = cols + m.col_y;
  std::vector<uint8_t> covered(nv, 0);  // already inside a found set
  auto make_cut = [&](const std::vector<uint8_t>& in_set) {
    SubtourCut cut;
    double best_y = -1, entering = 0;
    for (uint32_t v = 1; v < nv; ++v) {
      if (!in_set[v]) continue;
      cut.set.push_back(v);
      if (yv[v] > best_y) best_y = yv[v], cut.k = v;
    }
    for (uint32_t v : cut.set) {
      for (uint64_t e = m.in_ptr[v]; e < m.in_ptr[v + 1]; ++e) {
        uint32_t a = m.in_arc[e];
        if (!in_set[m.arc_from[a]]) cut.arcs.push_back(a), entering += xv[a];
      }
    }
    cut.violation = best_y - entering;
    return cut;
  };
  // Components of the support graph (undirected, x > eps) that miss the start.
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (uint32_t a = 0; a < na; ++a)
    if (xv[a] > eps) parent[find(m.arc_from[a])] = find(m.arc_to[a]);
  {
    std::vector<std::vector<uint32_t>> comps(nv);
    for (uint32_t v = 0; v < nv; ++v) comps[find(v)].push_back(v);
    const uint32_t root0 = find(0);
    std::vector<uint8_t> in_set(nv, 0);
    for (uint32_t r = 0; r < nv; ++r) {
      if (comps[r].empty() || r == root0) continue;
      double ymax = 0;
      for (uint32_t v : comps[r]) ymax = std::max(ymax, yv[v]);
      if (ymax <= eps) continue;
      for (uint32_t v : comps[r]) in_set[v] = 1;
      SubtourCut cut = make_cut(in_set);
      for (uint32_t v : comps[r]) in_set[v] = 0, covered[v] = 1;
      if (cut.violation > eps) cuts.push_back(std::move(cut));
    }
  }
  // Minimum cuts from the start by max-flow, most promising vertices first.
  std::vector<uint32_t> order;
  for (uint32_t v = 1; v < nv; ++v)
    if (!covered[v] && yv[v] > eps) order.push_back(v);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return yv[a] > yv[b]; });
  if (!order.empty()) {
    MaxFlow flow(nv);
    for (uint32_t a = 0; a < na; ++a)
      if (xv[a] > eps) flow.AddArc(m.arc_from[a], m.arc_to[a], xv[a]);
    for (uint32_t k : order) {
      if (covered[k] || cuts.size() >= 4 * max_cuts) continue;
      double value = flow.Run(0, k, yv[k]);
      if (value >= yv[k] - eps) continue;
      std::vector<uint8_t> source = flow.SourceSide(0);
      std::vector<uint8_t> in_set(nv, 0);
      for (uint32_t v = 1; v < nv; ++v) in_set[v] = !source[v];
      SubtourCut cut = make_cut(in_set);
      for (uint32_t v : cut.set) covered[v] = 1;
      if (cut.violation > eps) cuts.push_back(std::move(cut));
    }
  }
  std::stable_sort(cuts.begin(), cuts.end(),
                   [](const SubtourCut& a, const SubtourCut& b) { return a.violation > b.violation; });
  if (cuts.size() > max_cuts) cuts.resize(max_cuts);
  return cuts;
}

std::vector<double> EncodeSolution(const Instance& in, const ExactModel& m, const Solution& sol,
                                   Solution* projected) {
  const uint32_t nv = m.num_vertices();
  const uint32_t num_dirs = in.num_directions;
  std::vector<uint32_t> tour;  // vertices
  for (uint32_t k : sol.tour) {
    if (k >= in.num_viewpoints) return {};
    int32_t v = m.viewpoint_vertex[k];
    if (v >= 0) {
      tour.push_back(static_cast<uint32_t>(v));
    } else if (!in.kept[k] || in.mandatory[k]) {
      return {};
    }
    // Else: a viewpoint the reductions removed; the tour skips it (docs/exact.md).
  }
  if (tour.empty() || tour[0] != 0) return {};
  std::vector<double> cols(m.num_cols, 0.0);
  std::vector<int64_t> arc_of_step;
  if (tour.size() > 1) {
    for (size_t i = 0; i < tour.size(); ++i) {
      uint32_t a = tour[i], b = tour[(i + 1) % tour.size()];
      int64_t found = -1;
      for (uint64_t e = m.out_ptr[a]; e < m.out_ptr[a + 1]; ++e)
        if (m.arc_to[m.out_arc[e]] == b) found = m.out_arc[e];
      if (found < 0) return {};
      cols[m.col_x + found] = 1;
      arc_of_step.push_back(found);
    }
    cols[m.col_w] = 1;
  }
  std::vector<int64_t> position(nv, -1);
  for (size_t i = 0; i < tour.size(); ++i) {
    if (position[tour[i]] >= 0) return {};
    position[tour[i]] = static_cast<int64_t>(i);
    cols[m.col_y + tour[i]] = 1;
  }
  // Photos: model poses of the given photos; a vertex left without one gets its first pose.
  std::unordered_map<uint64_t, uint32_t> pose_of;
  for (uint32_t q = 0; q < m.num_poses(); ++q) pose_of.emplace(m.pose_id[q], q);
  std::vector<uint8_t> has_photo(nv, 0);
  for (auto [k, a] : sol.photos) {
    if (k >= in.num_viewpoints || a >= num_dirs) return {};
    auto it = pose_of.find(uint64_t{k} * num_dirs + a);
    if (it == pose_of.end()) continue;  // a photo that sees nothing, or at a removed viewpoint
    if (position[m.pose_vertex[it->second]] < 0) return {};
    cols[m.col_z + it->second] = 1;
    has_photo[m.pose_vertex[it->second]] = 1;
  }
  for (uint32_t v : tour) {
    if (v == 0 || has_photo[v]) continue;
    for (uint32_t q = 0; q < m.num_poses(); ++q) {
      if (m.pose_vertex[q] == v) {
        cols[m.col_z + q] = 1;
        has_photo[v] = 1;
        break;
      }
    }
    if (!has_photo[v]) return {};
  }
  for (uint32_t c = 0; c < m.num_classes(); ++c) {
    for (uint64_t e = m.class_ptr[c]; e < m.class_ptr[c + 1]; ++e) {
      if (cols[m.col_z + m.class_pose[e]] > 0.5) {
        cols[m.col_s + c] = 1;
        break;
      }
    }
  }
  if (m.compact_flow && tour.size() > 1) {
    const double s = static_cast<double>(tour.size() - 1);
    for (size_t i = 0; i < arc_of_step.size(); ++i) cols[m.col_f + arc_of_step[i]] = s - static_cast<double>(i);
  }
  if (projected != nullptr) {
    if (!DecodeSolution(in, m, cols.data(), projected)) return {};
  }
  return cols;
}

bool DecodeSolution(const Instance& in, const ExactModel& m, const double* cols, Solution* out) {
  const uint32_t nv = m.num_vertices(), na = m.num_arcs();
  std::vector<int64_t> succ(nv, -1);
  for (uint32_t a = 0; a < na; ++a) {
    if (cols[m.col_x + a] <= 0.5) continue;
    if (succ[m.arc_from[a]] >= 0) return false;
    succ[m.arc_from[a]] = m.arc_to[a];
  }
  size_t selected = 0;
  for (uint32_t v = 0; v < nv; ++v) selected += (v == 0 || cols[m.col_y + v] > 0.5);
  std::vector<uint32_t> tour{0};
  std::vector<int64_t> position(nv, -1);
  position[0] = 0;
  for (int64_t v = succ[0]; v > 0; v = succ[v]) {
    if (position[v] >= 0 || cols[m.col_y + v] <= 0.5) return false;
    position[v] = static_cast<int64_t>(tour.size());
    tour.push_back(static_cast<uint32_t>(v));
  }
  if (tour.size() != selected) return false;
  if (tour.size() > 1 && succ[tour.back()] != 0) return false;
  out->tour.clear();
  for (uint32_t v : tour) out->tour.push_back(m.vertex_viewpoint[v]);
  std::vector<std::pair<int64_t, uint64_t>> photos;  // (position, pose id)
  for (uint32_t q = 0; q < m.num_poses(); ++q) {
    if (cols[m.col_z + q] <= 0.5) continue;
    int64_t pos = position[m.pose_vertex[q]];
    if (pos < 0) return false;
    photos.emplace_back(pos, m.pose_id[q]);
  }
  std::sort(photos.begin(), photos.end());
  out->photos.clear();
  for (auto [pos, p] : photos)
    out->photos.emplace_back(static_cast<uint32_t>(p / in.num_directions),
                             static_cast<uint16_t>(p % in.num_directions));
  return true;
}

double ModelObjective(const ExactModel& m, const double* cols) {
  double value = m.objective_constant;
  for (int c = 0; c < m.num_cols; ++c) value += m.cost[c] * cols[c];
  return value;
}

}  // namespace mip
}  // namespace viewtour
