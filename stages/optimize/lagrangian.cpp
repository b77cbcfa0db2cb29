// A Lagrangian lower bound on F for instances too large for any LP (--solver bound at city scale).
//
// Relaxed into the objective: the multi-view rows (multipliers lambda >= 0), the coverage rows
// s_c <= sum z (mu >= 0) and the in-degree rows sum_in x = y (pi, free). What is left decomposes:
// each coverage variable alone, and each viewpoint alone — on or off; when on, it pays its cost,
// one out-arc (the cheapest under the potentials pi) and its photos (every pose with a negative
// reduced cost, or the least positive one: a visited viewpoint needs a photo). Each piece is solved
// exactly, so for any multipliers the value L is a valid lower bound on F; subgradient steps
// (Polyak's rule towards the warm start's F) raise it. The per-viewpoint problems have the
// integrality property, so the best L approaches the LP bound of the degree model (SPEC §2.6
// without subtour rows) — with O(nonzeros) work per step and no LP solver. docs/exact.md.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <set>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "stages/optimize/mip_model.h"

namespace viewtour {
namespace mip {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Transposes a CSR list (row -> members) into member -> rows.
void Transpose(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& members, uint32_t count,
               std::vector<uint64_t>* out_ptr, std::vector<uint32_t>* out_rows) {
  out_ptr->assign(count + 1, 0);
  for (uint32_t m : members) ++(*out_ptr)[m + 1];
  for (uint32_t i = 0; i < count; ++i) (*out_ptr)[i + 1] += (*out_ptr)[i];
  out_rows->assign(members.size(), 0);
  std::vector<uint64_t> fill(out_ptr->begin(), out_ptr->end() - 1);
  const size_t rows = ptr.empty() ? 0 : ptr.size() - 1;
  for (size_t r = 0; r < rows; ++r)
    for (uint64_t e = ptr[r]; e < ptr[r + 1]; ++e) (*out_rows)[fill[members[e]]++] = static_cast<uint32_t>(r);
}

struct TourCut {
  std::vector<uint32_t> set;   // S, ascending (kept only to find duplicates)
  std::vector<uint32_t> arcs;  // arcs entering S
  uint32_t k = 0;              // the vertex of S on the right-hand side
};

// Subtours of a relaxed solution: every selected vertex has one out-arc, so following them ends
// in a cycle. A cycle without the start, together with every vertex whose path runs into it
// (its basin), is a set S that no chosen arc enters although y_k = 1 for its vertices: the cut
// sum_{a entering S} x_a >= y_k (k: the cycle's smallest vertex) is violated.
std::vector<TourCut> FindSubtours(const ExactModel& m, const std::vector<uint8_t>& selected,
                                  const std::vector<uint32_t>& out_choice) {
  const uint32_t nv = m.num_vertices();
  constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
  auto next = [&](uint32_t v) {  // the start ends every walk: S never contains it
    const uint32_t to = m.arc_to[out_choice[v]];
    return selected[to] && to != 0 ? to : kNone;
  };
  std::vector<uint32_t> state(nv, 0);  // 0 unseen, else 1 + the walk that reached it
  std::vector<uint32_t> cycle_of(nv, kNone);  // vertex -> cycle index (cycle vertices and basins)
  std::vector<std::vector<uint32_t>> cycles;
  for (uint32_t s = 1; s < nv; ++s) {
    if (!selected[s] || state[s]) continue;
    const uint32_t walk = s + 1;
    uint32_t v = s;
    while (v != kNone && !state[v]) state[v] = walk, v = next(v);
    if (v != kNone && state[v] == walk) {  // a new cycle through v
      std::vector<uint32_t> cycle;
      uint32_t u = v;
      do cycle.push_back(u), u = next(u); while (u != v);
      for (uint32_t c : cycle) cycle_of[c] = static_cast<uint32_t>(cycles.size());
      cycles.push_back(std::move(cycle));
    }
  }
  if (cycles.empty()) return {};
  // Basins: a vertex belongs to the cycle its path runs into.
  for (uint32_t s = 1; s < nv; ++s) {
    if (!selected[s] || cycle_of[s] != kNone) continue;
    std::vector<uint32_t> path;
    uint32_t v = s;
    while (v != kNone && cycle_of[v] == kNone && std::find(path.begin(), path.end(), v) == path.end())
      path.push_back(v), v = next(v);
    const uint32_t c = v != kNone ? cycle_of[v] : kNone;
    if (c == kNone) continue;  // runs into the start or an unselected vertex
    for (uint32_t u : path) cycle_of[u] = c;
  }
  std::vector<TourCut> cuts(cycles.size());
  for (uint32_t v = 0; v < nv; ++v)
    if (selected[v] && cycle_of[v] != kNone) cuts[cycle_of[v]].set.push_back(v);
  std::vector<uint8_t> in_set(nv, 0);
  for (size_t c = 0; c < cycles.size(); ++c) {
    TourCut& cut = cuts[c];
    cut.k = *std::min_element(cycles[c].begin(), cycles[c].end());
    for (uint32_t v : cut.set) in_set[v] = 1;
    for (uint32_t v : cut.set)
      for (uint64_t e = m.in_ptr[v]; e < m.in_ptr[v + 1]; ++e)
        if (!in_set[m.arc_from[m.in_arc[e]]]) cut.arcs.push_back(m.in_arc[e]);
    for (uint32_t v : cut.set) in_set[v] = 0;
  }
  return cuts;
}

template <typename Body>
void ParallelIndices(size_t count, const Body& body) {
  // Every index is written by exactly one task: the result does not depend on the thread count.
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) body(i);
  });
}

}  // namespace

LagrangianResult LagrangianLowerBound(const ExactModel& m, const LagrangianOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  LagrangianResult result;
  const uint32_t nv = m.num_vertices(), np = m.num_poses(), nc = m.num_classes();
  const uint32_t nr = m.view_ptr.empty() ? 0 : static_cast<uint32_t>(m.view_ptr.size() - 1);
  if (nv == 0 || m.arc_free || m.infeasible) return result;

  std::vector<uint64_t> vptr(nv + 1, 0);  // poses are stored grouped by vertex
  for (uint32_t q = 0; q < np; ++q) ++vptr[m.pose_vertex[q] + 1];
  for (uint32_t v = 0; v < nv; ++v) vptr[v + 1] += vptr[v];
  std::vector<uint64_t> pc_ptr, pr_ptr;
  std::vector<uint32_t> pc_class, pr_row;
  Transpose(m.class_ptr, m.class_pose, np, &pc_ptr, &pc_class);
  Transpose(m.view_ptr, m.view_pose, np, &pr_ptr, &pr_row);

  const double* cost_x = m.cost.data() + m.col_x;
  const double* cost_y = m.cost.data() + m.col_y;
  const double* cost_z = m.cost.data() + m.col_z;
  const double* cost_s = m.cost.data() + m.col_s;
  const double cost_w = m.cost[m.col_w];

  // Multipliers. mu starts with each class's value shared among the poses that cover it.
  std::vector<double> lambda(nr, 0.0), mu(nc, 0.0), pi(nv, 0.0);
  for (uint32_t c = 0; c < nc; ++c) {
    const uint64_t size = m.class_ptr[c + 1] - m.class_ptr[c];
    mu[c] = size > 0 ? -cost_s[c] / static_cast<double>(size) : 0.0;
  }
  std::vector<double> reduced(np), g_lambda(nr), g_mu(nc), g_pi(nv);
  std::vector<double> d_lambda(nr, 0.0), d_mu(nc, 0.0), d_pi(nv, 0.0);  // the step direction
  std::vector<uint8_t> z(np), selected(nv);
  std::vector<uint32_t> out_choice(nv);
  std::vector<double> vertex_value(nv);
  // Relax-and-cut: subtour cuts found on the relaxed solutions, relaxed in turn (sigma >= 0).
  const uint32_t na = m.num_arcs();
  std::vector<TourCut> cuts;
  std::set<std::vector<uint32_t>> cut_sets;
  uint64_t cut_arcs = 0;
  std::vector<double> sigma, g_sigma, d_sigma;
  std::vector<double> arc_adjust(na, 0.0), vertex_adjust(nv, 0.0);

  double target = options.target;
  double theta = options.initial_step;
  double best = -kInf;
  int since_improvement = 0;
  long long iteration = 0;
  for (; iteration < options.max_iterations; ++iteration) {
    if (iteration > 0 && seconds() >= options.time_limit_s) {
      result.stop = "time_limit";
      break;
    }
    if (!cuts.empty()) {
      std::fill(arc_adjust.begin(), arc_adjust.end(), 0.0);
      std::fill(vertex_adjust.begin(), vertex_adjust.end(), 0.0);
      for (size_t j = 0; j < cuts.size(); ++j) {
        if (sigma[j] <= 0) continue;
        for (uint32_t a : cuts[j].arcs) arc_adjust[a] += sigma[j];
        vertex_adjust[cuts[j].k] += sigma[j];
      }
    }
    // Reduced costs of the photos.
    ParallelIndices(np, [&](size_t q) {
      double r = cost_z[q];
      for (uint64_t e = pr_ptr[q]; e < pr_ptr[q + 1]; ++e) r -= lambda[pr_row[e]];
      for (uint64_t e = pc_ptr[q]; e < pc_ptr[q + 1]; ++e) r -= mu[pc_class[e]];
      reduced[q] = r;
    });
    // Each viewpoint alone: its cheapest out-arc under the potentials and its photos.
    ParallelIndices(nv, [&](size_t vi) {
      const uint32_t v = static_cast<uint32_t>(vi);
      double out = kInf;
      uint32_t arg = 0;
      for (uint64_t e = m.out_ptr[v]; e < m.out_ptr[v + 1]; ++e) {
        const uint32_t a = m.out_arc[e];
        const double c = cost_x[a] + pi[m.arc_to[a]] - arc_adjust[a];
        if (c < out) out = c, arg = a;
      }
      out_choice[v] = arg;
      double photos = 0, least = kInf;
      uint64_t least_q = vptr[v];
      bool any_negative = false;
      for (uint64_t q = vptr[v]; q < vptr[v + 1]; ++q) {
        if (reduced[q] < 0) photos += reduced[q], any_negative = true;
        if (reduced[q] < least) least = reduced[q], least_q = q;
      }
      if (v == 0) {
        // The start takes every photo that pays, whether the tour leaves it or not.
        for (uint64_t q = vptr[v]; q < vptr[v + 1]; ++q) z[q] = reduced[q] < 0;
        vertex_value[v] = cost_w - pi[0] + out;  // the cost of leaving the start (w = 1)
        return;
      }
      if (!any_negative) photos = least;  // a visited viewpoint takes at least one photo
      const double value = cost_y[v] - pi[v] + vertex_adjust[v] + out + photos;
      vertex_value[v] = value;
      const bool on = std::isfinite(value) && (m.vertex_mandatory[v] || value < 0);
      selected[v] = on;
      for (uint64_t q = vptr[v]; q < vptr[v + 1]; ++q)
        z[q] = on && (any_negative ? reduced[q] < 0 : q == least_q);
    });
    // The start: w = 1 (leave it) unless staying costs less and is allowed.
    double tour_value = vertex_value[0];
    for (uint32_t v = 1; v < nv; ++v)
      if (selected[v]) tour_value += vertex_value[v];
    bool leave = true;
    if (m.start_alone_allowed && !(tour_value < 0)) {
      leave = false;
      tour_value = 0;
      for (uint32_t v = 1; v < nv; ++v) {
        selected[v] = 0;
        for (uint64_t q = vptr[v]; q < vptr[v + 1]; ++q) z[q] = 0;
      }
    }
    selected[0] = leave;
    if (!std::isfinite(tour_value)) break;  // a mandatory viewpoint without an out-arc
    double start_photos = 0;
    for (uint64_t q = vptr[0]; q < vptr[1]; ++q)
      if (z[q]) start_photos += reduced[q];
    double value = m.objective_constant + tour_value + start_photos;
    for (uint32_t r = 0; r < nr; ++r) value += m.kappa * lambda[r];
    for (uint32_t c = 0; c < nc; ++c) value += std::min(0.0, cost_s[c] + mu[c]);  // s_c = 1 iff it pays
    if (!std::isfinite(best) || value > best + 1e-12 * std::max(1.0, std::fabs(best))) {
      best = value;
      since_improvement = 0;
    } else if (++since_improvement >= options.patience) {
      theta *= 0.5;
      since_improvement = 0;
      if (theta < options.min_step) {
        result.stop = "step";
        ++iteration;
        break;
      }
    }
    if (!std::isfinite(target)) target = best + std::max(0.05 * std::fabs(best), 1e-3);
    if (target <= best) {  // the bound meets the target solution: nothing left to prove
      result.stop = "target";
      ++iteration;
      break;
    }
    // Subgradients, projected for multipliers at their bound 0.
    ParallelIndices(nr, [&](size_t r) {
      double count = 0;
      for (uint64_t e = m.view_ptr[r]; e < m.view_ptr[r + 1]; ++e) count += z[m.view_pose[e]];
      const double g = m.kappa - count;
      g_lambda[r] = lambda[r] <= 0 && g < 0 ? 0.0 : g;
    });
    ParallelIndices(nc, [&](size_t c) {
      double count = 0;
      for (uint64_t e = m.class_ptr[c]; e < m.class_ptr[c + 1]; ++e) count += z[m.class_pose[e]];
      const double g = (cost_s[c] + mu[c] < 0 ? 1.0 : 0.0) - count;
      g_mu[c] = mu[c] <= 0 && g < 0 ? 0.0 : g;
    });
    std::fill(g_pi.begin(), g_pi.end(), 0.0);
    for (uint32_t v = 0; v < nv; ++v)
      if (selected[v]) g_pi[m.arc_to[out_choice[v]]] += 1.0;  // in-degree
    for (uint32_t v = 0; v < nv; ++v) g_pi[v] -= selected[v];
    for (size_t j = 0; j < cuts.size(); ++j) {
      double entering = 0;
      for (uint32_t a : cuts[j].arcs) entering += selected[m.arc_from[a]] && out_choice[m.arc_from[a]] == a;
      const double g = selected[cuts[j].k] - entering;
      g_sigma[j] = sigma[j] <= 0 && g < 0 ? 0.0 : g;
    }
    if (options.subtour_cuts && cuts.size() < options.max_cuts && cut_arcs < options.max_cut_arcs) {
      for (TourCut& cut : FindSubtours(m, selected, out_choice)) {
        if (!cut_sets.insert(cut.set).second) continue;
        cut_arcs += cut.arcs.size();
        cut.set.clear();
        cut.set.shrink_to_fit();
        cuts.push_back(std::move(cut));
        sigma.push_back(0.0), d_sigma.push_back(0.0);
        g_sigma.push_back(1.0);  // violated by the current point: y_k = 1, nothing enters
        if (cuts.size() >= options.max_cuts || cut_arcs >= options.max_cut_arcs) break;
      }
    }
    // Deflected subgradient (Camerini, Fratta and Maffioli): d = g + beta * d_previous when the
    // new subgradient turns back against the previous direction, which damps the zig-zag.
    double dot = 0, previous_norm = 0, g_norm = 0;
    for (double g : g_lambda) g_norm += g * g;
    for (double g : g_mu) g_norm += g * g;
    for (double g : g_pi) g_norm += g * g;
    for (double g : g_sigma) g_norm += g * g;
    for (uint32_t r = 0; r < nr; ++r) dot += g_lambda[r] * d_lambda[r], previous_norm += d_lambda[r] * d_lambda[r];
    for (uint32_t c = 0; c < nc; ++c) dot += g_mu[c] * d_mu[c], previous_norm += d_mu[c] * d_mu[c];
    for (uint32_t v = 0; v < nv; ++v) dot += g_pi[v] * d_pi[v], previous_norm += d_pi[v] * d_pi[v];
    for (size_t j = 0; j < cuts.size(); ++j) dot += g_sigma[j] * d_sigma[j], previous_norm += d_sigma[j] * d_sigma[j];
    const double beta = options.deflection > 0 && dot < 0 && previous_norm > 0
                            ? -options.deflection * dot / previous_norm : 0.0;
    double norm = 0;
    for (uint32_t r = 0; r < nr; ++r) d_lambda[r] = g_lambda[r] + beta * d_lambda[r], norm += d_lambda[r] * d_lambda[r];
    for (uint32_t c = 0; c < nc; ++c) d_mu[c] = g_mu[c] + beta * d_mu[c], norm += d_mu[c] * d_mu[c];
    for (uint32_t v = 0; v < nv; ++v) d_pi[v] = g_pi[v] + beta * d_pi[v], norm += d_pi[v] * d_pi[v];
    for (size_t j = 0; j < cuts.size(); ++j) d_sigma[j] = g_sigma[j] + beta * d_sigma[j], norm += d_sigma[j] * d_sigma[j];
    if (g_norm <= 0) {  // the relaxed solution satisfies every relaxed row: L is the relaxation's optimum
      result.stop = "optimal";
      ++iteration;
      break;
    }
    const double step = theta * (target - value) / norm;
    for (uint32_t r = 0; r < nr; ++r) lambda[r] = std::max(0.0, lambda[r] + step * d_lambda[r]);
    for (uint32_t c = 0; c < nc; ++c) mu[c] = std::max(0.0, mu[c] + step * d_mu[c]);
    for (uint32_t v = 0; v < nv; ++v) pi[v] += step * d_pi[v];
    for (size_t j = 0; j < cuts.size(); ++j) sigma[j] = std::max(0.0, sigma[j] + step * d_sigma[j]);
  }
  if (result.stop.empty()) result.stop = "iterations";
  result.iterations = iteration;
  result.cuts = static_cast<long long>(cuts.size());
  // A hair below the best value: the pieces are sums of many floating-point terms.
  result.bound = std::isfinite(best) ? best - 1e-9 * std::max(1.0, std::fabs(best)) : -kInf;
  result.seconds = seconds();
  return result;
}

}  // namespace mip
}  // namespace viewtour
