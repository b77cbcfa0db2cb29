// The decomposition of docs/decomposition.md: regions, region instances, the stitch.
#include "stages/optimize/decompose.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>
#include <unordered_map>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "common/artifact.h"
#include "common/error.h"
#include "common/log.h"
#include "stages/optimize/work.h"

namespace viewtour {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Recursive coordinate bisection over (x, y): `ids` split at the share of regions each half
// gets, along the longer side of their bounding box; regions numbered in leaf order (left
// first), so consecutive regions are neighbours.
void Bisect(const Instance& in, std::vector<uint32_t> ids, int regions, int first_region,
            std::vector<int32_t>& region_of) {
  if (regions <= 1 || ids.size() <= 1) {
    for (uint32_t k : ids) region_of[k] = first_region;
    return;
  }
  double lo[2] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  double hi[2] = {-lo[0], -lo[1]};
  for (uint32_t k : ids)
    for (int d = 0; d < 2; ++d) {
      lo[d] = std::min(lo[d], in.positions[3 * k + d]);
      hi[d] = std::max(hi[d], in.positions[3 * k + d]);
    }
  const int axis = (hi[1] - lo[1]) > (hi[0] - lo[0]) ? 1 : 0;
  std::sort(ids.begin(), ids.end(), [&](uint32_t a, uint32_t b) {
    double pa = in.positions[3 * a + axis], pb = in.positions[3 * b + axis];
    return pa < pb || (pa == pb && a < b);
  });
  const int left = regions / 2;
  const size_t cut = ids.size() * static_cast<size_t>(left) / static_cast<size_t>(regions);
  std::vector<uint32_t> a(ids.begin(), ids.begin() + static_cast<std::ptrdiff_t>(cut));
  std::vector<uint32_t> b(ids.begin() + static_cast<std::ptrdiff_t>(cut), ids.end());
  Bisect(in, std::move(a), left, first_region, region_of);
  Bisect(in, std::move(b), regions - left, first_region + left, region_of);
}

// The transpose of a CSR (ptr, idx, value) with `cols` columns: for each column the rows holding
// it, ascending, with their values.
template <typename V>
void Transpose(const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& idx, const std::vector<V>& value,
               uint32_t cols, std::vector<uint64_t>* tptr, std::vector<uint32_t>* tidx, std::vector<V>* tvalue) {
  tptr->assign(static_cast<size_t>(cols) + 1, 0);
  for (uint32_t c : idx) ++(*tptr)[c + 1];
  for (uint32_t c = 0; c < cols; ++c) (*tptr)[c + 1] += (*tptr)[c];
  tidx->resize(idx.size());
  tvalue->resize(idx.size());
  std::vector<uint64_t> fill(tptr->begin(), tptr->end() - 1);
  for (size_t row = 0; row + 1 < ptr.size(); ++row)
    for (uint64_t e = ptr[row]; e < ptr[row + 1]; ++e) {
      const uint64_t slot = fill[idx[e]]++;
      (*tidx)[slot] = static_cast<uint32_t>(row);
      (*tvalue)[slot] = value[e];
    }
}

// The graph part of a region instance over the local viewpoints `L` (local i = L[i]): kept,
// mandatory, edges among them (global edge ids kept for /graph/via), incoming CSR, positions,
// homes and legs. Coverage is left empty.
Instance RegionGraph(const Instance& in, const std::vector<uint32_t>& L, bool homes_first) {
  Instance s;
  const uint32_t nl = static_cast<uint32_t>(L.size());
  s.num_viewpoints = nl;
  s.num_directions = in.num_directions;
  s.num_hemi = in.num_hemi;
  s.min_views = in.min_views;
  s.weights = in.weights;
  s.gamma = in.gamma;
  s.kept.assign(nl, 1);
  s.mandatory.assign(nl, 0);
  s.positions.resize(3 * static_cast<size_t>(nl));
  std::unordered_map<uint32_t, uint32_t> local;
  local.reserve(nl * 2);
  for (uint32_t i = 0; i < nl; ++i) {
    local[L[i]] = i;
    s.mandatory[i] = i == 0 ? 1 : in.mandatory[L[i]];
    for (int d = 0; d < 3; ++d) s.positions[3 * i + d] = in.positions[3 * L[i] + d];
  }
  for (uint32_t i = 0; i < nl; ++i)
    if (s.mandatory[i]) s.mandatory_list.push_back(i);
  s.out_ptr.assign(nl + 1, 0);
  std::vector<std::tuple<uint32_t, double, uint32_t>> row;
  for (uint32_t i = 0; i < nl; ++i) {
    row.clear();
    const uint32_t g = L[i];
    for (uint64_t e = in.out_ptr[g]; e < in.out_ptr[g + 1]; ++e) {
      auto it = local.find(in.out_dst[e]);
      if (it != local.end()) row.emplace_back(it->second, in.out_energy[e], in.out_edge_id[e]);
    }
    std::sort(row.begin(), row.end());
    for (auto& [j, energy, id] : row) {
      s.out_dst.push_back(j);
      s.out_energy.push_back(energy);
      s.out_edge_id.push_back(id);
    }
    s.out_ptr[i + 1] = s.out_dst.size();
  }
  Transpose(s.out_ptr, s.out_dst, s.out_energy, nl, &s.in_ptr, &s.in_src, &s.in_energy);
  s.budget_j = in.budget_j;
  s.hover_j_per_photo = in.hover_j_per_photo;
  s.E_norm = in.E_norm, s.C_max = in.C_max, s.P_norm = in.P_norm;
  s.is_home.assign(nl, 0);
  if (homes_first) {
    // Limited battery: every home, with its legs over the whole graph.
    s.homes.clear();
    for (size_t h = 0; h < in.homes.size(); ++h) {
      s.homes.push_back(static_cast<uint32_t>(h));
      s.is_home[h] = 1;
      std::vector<double> out(nl), back(nl);
      for (uint32_t i = 0; i < nl; ++i) out[i] = in.leg_out[h][L[i]], back[i] = in.leg_back[h][L[i]];
      s.leg_out.push_back(std::move(out));
      s.leg_back.push_back(std::move(back));
    }
    s.usable.assign(nl, 0);
    for (uint32_t i = 0; i < nl; ++i) s.usable[i] = (i == 0 || !s.is_home[i]) ? in.usable[L[i]] : 0;
  } else {
    s.homes = {0};
    s.is_home[0] = 1;
    s.usable = UsableViewpoints(s, std::vector<uint8_t>(nl, 1));
  }
  return s;
}

}  // namespace

int RegionCount(const Instance& in, int regions, int region_viewpoints) {
  size_t usable = 0;
  for (uint32_t k = 0; k < in.num_viewpoints; ++k) usable += in.usable[k] && !in.is_home[k];
  if (regions == 1 || usable < 2) return 1;
  if (regions >= 2) return static_cast<int>(std::min<size_t>(static_cast<size_t>(regions), usable));
  const size_t per = static_cast<size_t>(std::max(region_viewpoints, 2));
  return static_cast<int>(std::max<size_t>(1, (usable + per - 1) / per));
}

Decomposition::Decomposition(const Instance& in, int num_regions) : in_(in), num_regions_(num_regions) {
  const uint32_t n = in.num_viewpoints;
  if (in.positions.size() != 3 * static_cast<size_t>(n))
    throw Error("decomposition: the instance has no viewpoint positions");
  region_of_.assign(n, -1);
  std::vector<uint32_t> ids;
  for (uint32_t k = 0; k < n; ++k)
    if (in.usable[k] && (!in.is_home[k] || (k == 0 && !in.limited()))) ids.push_back(k);
  Bisect(in, ids, num_regions_, 0, region_of_);
  members_.assign(num_regions_, {});
  for (uint32_t k : ids) members_[region_of_[k]].push_back(k);
  anchor_.assign(num_regions_, UINT32_MAX);
  // Unlimited battery: each region is a cycle through its anchor (the start in the start's region;
  // elsewhere the member with most edges inside the region), and only the members on such a
  // cycle stay in it.
  tbb::parallel_for(0, num_regions_, [&](int r) {
    auto& m = members_[r];
    if (m.empty()) return;
    if (in.limited()) return;
    uint32_t anchor = m[0];
    if (region_of_[0] == r) {
      anchor = 0;
    } else {
      long long best = -1;
      for (uint32_t k : m) {
        long long d = 0;
        for (uint64_t e = in.out_ptr[k]; e < in.out_ptr[k + 1]; ++e) d += region_of_[in.out_dst[e]] == r;
        if (d > best) best = d, anchor = k;
      }
    }
    std::vector<uint32_t> L{anchor};
    for (uint32_t k : m)
      if (k != anchor) L.push_back(k);
    Instance g = RegionGraph(in, L, false);
    std::vector<uint32_t> kept;
    for (uint32_t i = 0; i < L.size(); ++i)
      if (g.usable[i]) kept.push_back(L[i]);
    std::sort(kept.begin(), kept.end());
    m = std::move(kept);
    anchor_[r] = anchor;
  });
  std::fill(region_of_.begin(), region_of_.end(), -1);
  for (int r = 0; r < num_regions_; ++r)
    for (uint32_t k : members_[r]) region_of_[k] = r;
  // Each sample goes to the region with most poses for it; it stays constrained there when that
  // region alone has kappa of them, else it is a seam sample for the stitch's repair.
  const uint32_t m = in.num_samples, A = in.num_directions;
  sample_region_.assign(m, -1);
  sample_constrained_.assign(m, 0);
  std::vector<uint8_t> seam(m, 0);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, m), [&](const tbb::blocked_range<uint32_t>& range) {
    std::vector<std::pair<int32_t, int>> counts;
    for (uint32_t l = range.begin(); l != range.end(); ++l) {
      counts.clear();
      for (uint64_t e = in.sample_ptr[l]; e < in.sample_ptr[l + 1]; ++e) {
        int32_t r = region_of_[in.sample_pose[e] / A];
        if (r < 0) continue;
        auto it = std::find_if(counts.begin(), counts.end(), [&](auto& c) { return c.first == r; });
        if (it == counts.end()) counts.push_back({r, 1});
        else ++it->second;
      }
      int32_t best = -1;
      int most = 0;
      for (auto [r, c] : counts)
        if (c > most || (c == most && r < best)) best = r, most = c;
      sample_region_[l] = best;
      const bool fits = most >= in.min_views;
      sample_constrained_[l] = in.constrained[l] && fits;
      seam[l] = in.constrained[l] && !fits;
    }
  });
  for (uint8_t s : seam) seam_samples_ += s;
}

Instance Decomposition::RegionInstance(int r, std::vector<uint32_t>* local_to_global) const {
  const Instance& in = in_;
  std::vector<uint32_t> L;
  if (in.limited()) {
    L = in.homes;
    L.insert(L.end(), members_[r].begin(), members_[r].end());
  } else {
    L.push_back(anchor_[r]);
    for (uint32_t k : members_[r])
      if (k != anchor_[r]) L.push_back(k);
  }
  Instance s = RegionGraph(in, L, in.limited());
  // Coverage: the region's samples only, local indices ascending with the global ones.
  const uint32_t A = in.num_directions;
  std::vector<uint32_t> samples;
  for (uint32_t l = 0; l < in.num_samples; ++l)
    if (sample_region_[l] == r) samples.push_back(l);
  std::unordered_map<uint32_t, uint32_t> local;
  local.reserve(samples.size() * 2);
  for (uint32_t i = 0; i < samples.size(); ++i) local[samples[i]] = i;
  const uint32_t ml = static_cast<uint32_t>(samples.size());
  s.num_samples = ml;
  const uint64_t poses = static_cast<uint64_t>(L.size()) * A;
  s.pose_ptr.assign(poses + 1, 0);
  s.sample_coverable.assign(ml, 0);
  for (uint64_t p = 0; p < poses; ++p) {
    s.pose_ptr[p + 1] = s.pose_ptr[p];
    const uint32_t li = static_cast<uint32_t>(p / A);
    if (in.limited() && s.is_home[li]) continue;
    const uint64_t gp = static_cast<uint64_t>(L[li]) * A + p % A;
    for (uint64_t e = in.pose_ptr[gp]; e < in.pose_ptr[gp + 1]; ++e) {
      const uint32_t l = in.pose_sample[e];
      if (sample_region_[l] != r) continue;
      const uint32_t ll = local.at(l);
      s.pose_sample.push_back(ll);
      s.pose_hemi.push_back(in.pose_hemi[e]);
      s.sample_coverable[ll] |= in.pose_hemi[e];
      ++s.pose_ptr[p + 1];
    }
  }
  Transpose(s.pose_ptr, s.pose_sample, s.pose_hemi, ml, &s.sample_ptr, &s.sample_pose, &s.sample_hemi);
  s.constrained.assign(ml, 0);
  for (uint32_t i = 0; i < ml; ++i) s.constrained[i] = sample_constrained_[samples[i]];
  if (local_to_global) *local_to_global = std::move(L);
  return s;
}

RegionPlan Decomposition::SolveRegion(int r, const GaOptions& options) const {
  RegionPlan plan;
  plan.region = r;
  if (members_[r].empty()) {
    plan.status = "empty";
    return plan;
  }
  std::vector<uint32_t> L;
  Instance sub = RegionInstance(r, &L);
  GaOptions ga = options;
  ga.seed = options.seed ^ (0x9e3779b97f4a7c15ull * static_cast<uint64_t>(r + 1));
  SolveResult result = RunGa(sub, ga);
  plan.fitness = Evaluate(sub, result.solution).fitness;
  plan.generations = result.stats["generations"];
  plan.status = result.status;
  for (size_t i = in_.limited() ? 1 : 0; i < result.solution.tour.size(); ++i)
    plan.tour.push_back(L[result.solution.tour[i]]);
  for (auto [k, a] : result.solution.photos) plan.photos.push_back({L[k], a});
  return plan;
}

SolveResult Decomposition::Stitch(std::vector<RegionPlan> plans, const GaOptions& options,
                                  double time_limit_s) const {
  const auto t0 = Clock::now();
  const Instance& in = in_;
  std::sort(plans.begin(), plans.end(), [](const RegionPlan& a, const RegionPlan& b) { return a.region < b.region; });
  std::vector<uint64_t> mask(in.num_viewpoints, 0);
  for (const auto& p : plans)
    for (auto [k, a] : p.photos) mask[k] |= 1ull << a;
  std::vector<uint32_t> tour{0};
  size_t patched = 0, dropped_regions = 0;
  if (in.limited()) {
    // The giant tour: the regions' stops in region order (neighbours follow each other); the
    // sortie split cuts it, and a step without an edge lands at the best home in between.
    for (const auto& p : plans) tour.insert(tour.end(), p.tour.begin(), p.tour.end());
  } else {
    // Patching cycles (Karp): join the cycle of each remaining region into the merged one by the
    // cheapest 2-exchange a -> b' ... b -> a' (b = the predecessor of b' in its region's cycle).
    std::vector<int32_t> region_of_stop(in.num_viewpoints, -1);
    std::vector<uint32_t> pos_in_region(in.num_viewpoints, 0);
    for (const auto& p : plans) {
      if (p.tour.empty()) continue;
      if (p.tour[0] == 0) {  // the start's region: the merged cycle begins as its cycle
        tour = p.tour;
        continue;
      }
      for (size_t i = 0; i < p.tour.size(); ++i) {
        region_of_stop[p.tour[i]] = p.region;
        pos_in_region[p.tour[i]] = static_cast<uint32_t>(i);
      }
    }
    std::vector<const RegionPlan*> by_region(num_regions_, nullptr);
    for (const auto& p : plans)
      if (p.region >= 0 && p.region < num_regions_) by_region[p.region] = &p;
    for (;;) {
      double best = std::numeric_limits<double>::infinity();
      size_t best_i = 0;
      uint32_t best_b2 = 0;
      const size_t M = tour.size();
      for (size_t i = 0; i < M; ++i) {
        const uint32_t a = tour[i], a2 = tour[(i + 1) % M];
        const double base = M == 1 ? 0.0 : in.EdgeEnergy(a, a2);
        for (uint64_t e = in.out_ptr[a]; e < in.out_ptr[a + 1]; ++e) {
          const uint32_t b2 = in.out_dst[e];
          const int32_t r = region_of_stop[b2];
          if (r < 0) continue;
          const auto& c = by_region[r]->tour;
          const uint32_t pb2 = pos_in_region[b2];
          const uint32_t b = c[(pb2 + c.size() - 1) % c.size()];
          const double back = in.EdgeEnergy(b, a2);
          if (!std::isfinite(back)) continue;
          const double inner = c.size() == 1 ? 0.0 : in.EdgeEnergy(b, b2);
          const double delta = in.out_energy[e] + back - base - inner;
          if (delta < best - 1e-9) best = delta, best_i = i, best_b2 = b2;
        }
      }
      if (!std::isfinite(best)) break;
      const int32_t r = region_of_stop[best_b2];
      const auto& c = by_region[r]->tour;
      std::vector<uint32_t> joined(tour.begin(), tour.begin() + static_cast<std::ptrdiff_t>(best_i + 1));
      for (size_t q = 0; q < c.size(); ++q) joined.push_back(c[(pos_in_region[best_b2] + q) % c.size()]);
      joined.insert(joined.end(), tour.begin() + static_cast<std::ptrdiff_t>(best_i + 1), tour.end());
      tour = std::move(joined);
      for (uint32_t k : c) region_of_stop[k] = -1;
      ++patched;
    }
    for (const auto& p : plans)
      for (uint32_t k : p.tour)
        if (region_of_stop[k] >= 0) {
          ++dropped_regions;
          break;
        }
  }
  // The stitched plan in the whole instance; the repair restores >= kappa on the seams.
  Helpers helpers(in, options.neighbours);
  helpers.split_in_search = options.split_in_search;
  Work w(helpers);
  // The operators poll the stitch's deadline (none without a time limit).
  Deadline deadline = time_limit_s > 0 ? Deadline(t0 + std::chrono::duration_cast<Clock::duration>(
                                                           std::chrono::duration<double>(time_limit_s)))
                                       : Deadline();
  w.set_deadline(&deadline);
  Individual ind;
  std::vector<uint8_t> on(in.num_viewpoints, 0);
  for (uint32_t k : tour) {
    if (on[k]) continue;  // never twice (a region plan is a set of distinct stops)
    on[k] = 1;
    ind.tour.push_back(k);
    ind.mask.push_back(mask[k]);
  }
  w.Load(ind);
  spdlog::info("stitch: joined {} stops in {:.2f} s", ind.tour.size(), Since(t0));
  const double stitched = w.Penalized();
  const long long seam_deficit = w.deficit();
  w.Repair(nullptr);
  w.ClearLog();
  const double repaired = w.Penalized();
  spdlog::info("stitch: repaired at {:.2f} s", Since(t0));
  auto out_of_time = [&] { return time_limit_s > 0 && Since(t0) >= time_limit_s; };
  Rng rng = MakeRng(options.seed, 0x5345414dull, 0);
  int rounds = 0;
  // Without a time limit a fixed number of rounds (deterministic); with one, until nothing
  // changes or the time is up.
  const int max_rounds = time_limit_s > 0 ? 1000 : 4;
  for (; rounds < max_rounds && !out_of_time(); ++rounds) {
    bool changed = w.PhotoLocalSearch();
    if (!out_of_time()) changed |= w.ViewpointLocalSearch(rng, 60 * num_regions_);
    if (!out_of_time()) changed |= w.SwapLocalSearch(rng, 200 * num_regions_);
    w.ClearLog();
    if (!out_of_time()) changed |= w.TourLocalSearch();
    spdlog::info("stitch: round {} at {:.2f} s, F {:.6f}", rounds + 1, Since(t0), w.Penalized());
    if (!changed) break;
  }
  if (options.tour_kicks > 0 && !out_of_time()) w.TourKicks(rng, options.tour_kicks);
  w.ClearLog();
  Individual best = w.Export();
  w.Load(best);
  spdlog::info("stitch: exported at {:.2f} s", Since(t0));
  SolveResult result;
  result.solution = w.ToSolution();
  result.internal_fitness = best.fitness;
  result.status = out_of_time() ? "time_limit" : "regions";
  double generations = 0;
  for (const auto& p : plans) generations += p.generations;
  result.stats["generations"] = 0;
  result.stats["regions"] = num_regions_;
  result.stats["region_generations"] = generations;
  result.stats["seam_samples"] = static_cast<double>(seam_samples_);
  result.stats["seam_missing_views"] = static_cast<double>(seam_deficit);
  result.stats["patched_regions"] = static_cast<double>(patched);
  result.stats["unjoined_regions"] = static_cast<double>(dropped_regions);
  result.stats["stitch_rounds"] = rounds;
  result.stats["stitch_seconds"] = RecordedSeconds(Since(t0));
  result.stats["giant_tour_energy_j"] = w.energy() + in.hover_j_per_photo * static_cast<double>(w.photos());
  result.history = {0, stitched, stitched, 0, 1, repaired, repaired, RecordedSeconds(Since(t0)),
                    2, best.penalized, best.penalized, RecordedSeconds(Since(t0))};
  spdlog::info("decomposition: {} regions ({} region generations), {} seam samples ({} missing views "
               "after the join), stitched F {:.6f} -> repaired {:.6f} -> {:.6f} after {} seam rounds",
               num_regions_, generations, seam_samples_, seam_deficit, stitched, repaired, best.penalized, rounds);
  return result;
}

double RegionTimeLimit(double time_limit_s, int regions) {
  if (time_limit_s <= 0 || regions <= 0) return 0;
  const int threads = std::max(1, tbb::this_task_arena::max_concurrency());
  return std::max(0.5, kRegionShare * time_limit_s * std::min(threads, regions) / regions);
}

std::vector<RegionPlan> SolveRegions(const Decomposition& d, const std::vector<int>& regions,
                                     const GaOptions& options) {
  GaOptions region = options;
  region.clock_start = {};  // each region's limit runs from its own start
  region.time_limit_s = RegionTimeLimit(options.time_limit_s, static_cast<int>(regions.size()));
  std::vector<RegionPlan> plans(regions.size());
  tbb::parallel_for(0, static_cast<int>(regions.size()), [&](int i) {
    // Isolated: a thread waiting inside one region's GA never picks up another region.
    tbb::this_task_arena::isolate([&] { plans[i] = d.SolveRegion(regions[i], region); });
  });
  return plans;
}

SolveResult RunDecomposed(const Instance& in, const GaOptions& options, int num_regions) {
  // The limit's clock: the stage's start when given (loading counts), else now.
  const auto t0 = options.clock_start == Clock::time_point{} ? Clock::now() : options.clock_start;
  Decomposition d(in, num_regions);
  const int R = d.num_regions();
  const double T = options.time_limit_s;
  spdlog::info("decomposition: {} regions, {} seam samples{}", R, d.seam_samples(),
               T > 0 ? fmt::format(", {:.1f} s per region", RegionTimeLimit(T, R)) : std::string());
  std::vector<int> all(R);
  std::iota(all.begin(), all.end(), 0);
  GaOptions regions = options;
  if (T > 0) regions.time_limit_s = std::max(0.5, T - Since(t0));  // what loading left
  std::vector<RegionPlan> plans = SolveRegions(d, all, regions);
  spdlog::info("decomposition: regions solved at {:.2f} s", Since(t0));
  const double left = T > 0 ? std::max(0.1, kTimeLimitShare * T - Since(t0)) : 0;
  return d.Stitch(std::move(plans), options, left);
}

}  // namespace viewtour
