// The working state and the operators shared by the GA and the greedy baseline.
#include "stages/optimize/work.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <unordered_map>

namespace viewtour {
namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kEps = 1e-12;
constexpr double kPenaltyPerMissingView = 10.0;

uint64_t SplitMix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}
}  // namespace

Rng MakeRng(uint64_t seed, uint64_t a, uint64_t b) {
  return Rng(SplitMix(SplitMix(SplitMix(seed) ^ a) ^ (b * 0x2545f4914f6cdd1dull)));
}

Helpers::Helpers(const Instance& instance, int neighbours) : in(&instance) {
  const Instance& I = instance;
  seeing_dirs.assign(I.num_viewpoints, 0);
  out_nbr.resize(I.num_viewpoints);
  in_nbr.resize(I.num_viewpoints);
  for (uint32_t k = 0; k < I.num_viewpoints; ++k) {
    if (!I.usable[k]) continue;
    usable_list.push_back(k);
    for (uint32_t a = 0; a < I.num_directions; ++a) {
      uint64_t p = static_cast<uint64_t>(k) * I.num_directions + a;
      if (I.pose_ptr[p + 1] > I.pose_ptr[p]) seeing_dirs[k] |= 1ull << a;
    }
    auto cheapest = [&](const std::vector<uint64_t>& ptr, const std::vector<uint32_t>& nbr,
                        const std::vector<double>& energy) {
      std::vector<std::pair<double, uint32_t>> list;
      for (uint64_t e = ptr[k]; e < ptr[k + 1]; ++e)
        if (I.usable[nbr[e]]) list.push_back({energy[e], nbr[e]});
      std::sort(list.begin(), list.end());
      if (static_cast<int>(list.size()) > neighbours) list.resize(neighbours);
      std::vector<uint32_t> out;
      for (auto& [e, j] : list) out.push_back(j);
      return out;
    };
    out_nbr[k] = cheapest(I.out_ptr, I.out_dst, I.out_energy);
    in_nbr[k] = cheapest(I.in_ptr, I.in_src, I.in_energy);
  }
}

Individual FromSolution(const Solution& solution) {
  Individual ind;
  ind.tour = solution.tour;
  ind.mask.assign(solution.tour.size(), 0);
  for (auto [k, a] : solution.photos)
    for (size_t i = 0; i < solution.tour.size(); ++i)
      if (solution.tour[i] == k) ind.mask[i] |= 1ull << a;
  return ind;
}

Work::Work(const Helpers& helpers) : h_(helpers), in_(*helpers.in) {
  pos_.assign(in_.num_viewpoints, -1);
  mask_.assign(in_.num_viewpoints, 0);
  count_.assign(in_.num_samples, 0);
  hcount_.assign(static_cast<size_t>(in_.num_samples) * in_.num_hemi, 0);
}

void Work::Load(const Individual& ind) {
  for (uint32_t k : touched_) mask_[k] = 0;
  for (uint32_t k : tour_) pos_[k] = -1;
  touched_.clear();
  std::fill(count_.begin(), count_.end(), 0);
  std::fill(hcount_.begin(), hcount_.end(), 0);
  coverage_ = 0;
  photos_ = 0;
  deficit_ = 0;
  const uint32_t kappa = static_cast<uint32_t>(in_.min_views);
  for (uint32_t l = 0; l < in_.num_samples; ++l)
    if (in_.constrained[l]) deficit_ += kappa;
  log_.clear();
  tour_ = ind.tour;
  if (tour_.empty()) tour_.push_back(0);
  RebuildPositions();
  energy_ = RecomputeEnergy();
  for (size_t i = 0; i < tour_.size(); ++i) {
    uint64_t m = i < ind.mask.size() ? ind.mask[i] : 0;
    while (m) {
      uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
      m &= m - 1;
      AddPose(tour_[i] * in_.num_directions + a, false);
    }
  }
}

double Work::RecomputeEnergy() const {
  double e = 0;
  if (tour_.size() < 2) return 0;
  for (size_t i = 0; i < tour_.size(); ++i) e += Edge(tour_[i], tour_[(i + 1) % tour_.size()]);
  return e;
}

void Work::RebuildPositions() {
  for (size_t i = 0; i < tour_.size(); ++i) pos_[tour_[i]] = static_cast<int32_t>(i);
}

Individual Work::Export() const {
  Individual ind;
  ind.tour = tour_;
  ind.mask.resize(tour_.size());
  for (size_t i = 0; i < tour_.size(); ++i) ind.mask[i] = mask_[tour_[i]];
  ind.deficit = deficit_;
  ind.penalized = Penalized();
  ind.fitness = Fitness();
  if (in_.limited() && h_.split_in_search) {
    ind.fitness = SplitFitness();
    const size_t s = tour_.size() - 1;
    if (s >= 4) {
      // Open the cycle elsewhere: stops from position r on, then the stops before r.
      std::vector<uint32_t> rotated(tour_.size());
      std::vector<uint64_t> masks(tour_.size());
      size_t best_r = 1;
      for (int q = 1; q < kRotations && !OutOfTime(); ++q) {
        size_t r = 1 + (static_cast<size_t>(q) * s) / kRotations;
        if (r <= 1 || r > s) continue;
        rotated[0] = 0;
        for (size_t i = 0; i < s; ++i) rotated[1 + i] = tour_[1 + (r - 1 + i) % s];
        std::vector<int> photos_at(rotated.size());
        for (size_t i = 0; i < rotated.size(); ++i) photos_at[i] = __builtin_popcountll(mask_[rotated[i]]);
        SortieSplit split = SplitTour(in_, rotated, photos_at);
        if (!split.ok) continue;
        double f = viewtour::Fitness(in_, split.energy_j, coverage_, static_cast<double>(photos_));
        if (f < ind.fitness - 1e-12) ind.fitness = f, best_r = r;
      }
      if (best_r != 1) {
        for (size_t i = 0; i < s; ++i) {
          ind.tour[1 + i] = tour_[1 + (best_r - 1 + i) % s];
          ind.mask[1 + i] = mask_[ind.tour[1 + i]];
        }
      }
    }
    double f = std::isfinite(ind.fitness) ? ind.fitness : 1e6;
    ind.penalized += f - Fitness();
  }
  return ind;
}

double Work::SplitFitness(SortieSplit* out) const {
  if (!in_.limited()) return Fitness();
  std::vector<int> photos_at(tour_.size());
  for (size_t i = 0; i < tour_.size(); ++i) photos_at[i] = __builtin_popcountll(mask_[tour_[i]]);
  SortieSplit split = SplitTour(in_, tour_, photos_at);
  double f = split.ok ? viewtour::Fitness(in_, split.energy_j, coverage_, static_cast<double>(photos_))
                      : std::numeric_limits<double>::infinity();
  if (out) *out = std::move(split);
  return f;
}

Solution Work::ToSolution() const {
  Solution s;
  s.tour = tour_;
  for (uint32_t k : tour_) {
    uint64_t m = mask_[k];
    while (m) {
      uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
      m &= m - 1;
      s.photos.push_back({k, static_cast<uint16_t>(a)});
    }
  }
  if (in_.limited()) {
    SortieSplit split;
    SplitFitness(&split);
    if (split.ok) {
      s.sortie_first = split.first;
      s.sortie_home = split.home;
    }
  }
  return s;
}

double Work::Fitness() const {
  double e = in_.hover_j_per_photo > 0 ? energy_ + in_.hover_j_per_photo * static_cast<double>(photos_) : energy_;
  return viewtour::Fitness(in_, e, coverage_, static_cast<double>(photos_));
}

double Work::Penalized() const {
  long long missing = deficit_;
  for (uint32_t k : in_.mandatory_list)
    if (pos_[k] < 0) missing += 1;
  for (uint32_t k : tour_)
    if (k != 0 && mask_[k] == 0) missing += 1;
  double f = Fitness();
  if (!std::isfinite(f)) f = 1e6;
  return f + kPenaltyPerMissingView * static_cast<double>(missing);
}

void Work::AddPose(uint32_t pose, bool log) {
  const uint32_t k = pose / in_.num_directions, a = pose % in_.num_directions;
  if (mask_[k] >> a & 1ull) return;
  if (mask_[k] == 0) touched_.push_back(k);
  mask_[k] |= 1ull << a;
  ++photos_;
  const uint32_t K = in_.num_hemi;
  const int kappa = in_.min_views;
  for (uint64_t e = in_.pose_ptr[pose]; e < in_.pose_ptr[pose + 1]; ++e) {
    uint32_t l = in_.pose_sample[e];
    if (in_.constrained[l] && count_[l] < kappa) --deficit_;
    ++count_[l];
    uint32_t m = in_.pose_hemi[e];
    uint16_t* hc = &hcount_[static_cast<size_t>(l) * K];
    while (m) {
      uint32_t h = static_cast<uint32_t>(__builtin_ctz(m));
      m &= m - 1;
      if (hc[h]++ == 0) coverage_ += static_cast<double>(in_.gamma[h]);
    }
  }
  if (log) log_.push_back({kAdd, pose, 0});
}

void Work::RemovePose(uint32_t pose, bool log) {
  const uint32_t k = pose / in_.num_directions, a = pose % in_.num_directions;
  if (!(mask_[k] >> a & 1ull)) return;
  mask_[k] &= ~(1ull << a);
  --photos_;
  const uint32_t K = in_.num_hemi;
  const int kappa = in_.min_views;
  for (uint64_t e = in_.pose_ptr[pose]; e < in_.pose_ptr[pose + 1]; ++e) {
    uint32_t l = in_.pose_sample[e];
    --count_[l];
    if (in_.constrained[l] && count_[l] < kappa) ++deficit_;
    uint32_t m = in_.pose_hemi[e];
    uint16_t* hc = &hcount_[static_cast<size_t>(l) * K];
    while (m) {
      uint32_t h = static_cast<uint32_t>(__builtin_ctz(m));
      m &= m - 1;
      if (--hc[h] == 0) coverage_ -= static_cast<double>(in_.gamma[h]);
    }
  }
  if (log) log_.push_back({kRemove, pose, 0});
}

void Work::InsertRaw(uint32_t k, size_t position, bool log) {
  const size_t s = tour_.size();
  if (position < 1) position = 1;
  if (position > s) position = s;
  uint32_t pred = tour_[position - 1], succ = tour_[position % s];
  if (s == 1) {
    energy_ = Edge(0, k) + Edge(k, 0);
  } else {
    energy_ += Edge(pred, k) + Edge(k, succ) - Edge(pred, succ);
  }
  tour_.insert(tour_.begin() + static_cast<std::ptrdiff_t>(position), k);
  for (size_t i = position; i < tour_.size(); ++i) pos_[tour_[i]] = static_cast<int32_t>(i);
  if (log) log_.push_back({kInsert, k, static_cast<uint32_t>(position)});
}

void Work::EraseRaw(uint32_t k, bool log) {
  const size_t s = tour_.size();
  const size_t p = static_cast<size_t>(pos_[k]);
  uint32_t pred = tour_[p - 1], succ = tour_[(p + 1) % s];
  if (s == 2) {
    energy_ = 0;
  } else {
    energy_ += Edge(pred, succ) - Edge(pred, k) - Edge(k, succ);
  }
  tour_.erase(tour_.begin() + static_cast<std::ptrdiff_t>(p));
  pos_[k] = -1;
  for (size_t i = p; i < tour_.size(); ++i) pos_[tour_[i]] = static_cast<int32_t>(i);
  if (log) log_.push_back({kErase, k, static_cast<uint32_t>(p)});
}

void Work::AddPhoto(uint32_t k, uint32_t a) { AddPose(k * in_.num_directions + a, true); }
void Work::RemovePhoto(uint32_t k, uint32_t a) { RemovePose(k * in_.num_directions + a, true); }
void Work::InsertAt(uint32_t k, size_t position) { InsertRaw(k, position, true); }

void Work::RemoveViewpoint(uint32_t k) {
  uint64_t m = mask_[k];
  while (m) {
    uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
    m &= m - 1;
    RemovePhoto(k, a);
  }
  if (pos_[k] > 0) EraseRaw(k, true);
}

void Work::Rollback(size_t checkpoint) {
  while (log_.size() > checkpoint) {
    Entry e = log_.back();
    log_.pop_back();
    switch (e.op) {
      case kAdd: RemovePose(e.a, false); break;
      case kRemove: AddPose(e.a, false); break;
      case kInsert: EraseRaw(e.a, false); break;
      case kErase: InsertRaw(e.a, e.b, false); break;
    }
  }
}

// Weighted hemisphere points of `pose` whose cover count equals `count`: 0 = what a new photo
// would add, 1 = what removing the photo would lose.
double Work::CoverageAtCount(uint32_t pose, uint16_t count) const {
  const uint32_t K = in_.num_hemi;
  double sum = 0;
  for (uint64_t e = in_.pose_ptr[pose]; e < in_.pose_ptr[pose + 1]; ++e) {
    uint32_t l = in_.pose_sample[e], m = in_.pose_hemi[e];
    const uint16_t* hc = &hcount_[static_cast<size_t>(l) * K];
    while (m) {
      uint32_t h = static_cast<uint32_t>(__builtin_ctz(m));
      m &= m - 1;
      if (hc[h] == count) sum += static_cast<double>(in_.gamma[h]);
    }
  }
  return sum;
}

double Work::CoverageGain(uint32_t pose) const { return CoverageAtCount(pose, 0); }

double Work::CoverageLoss(uint32_t pose) const { return CoverageAtCount(pose, 1); }

int Work::DeficitHelp(uint32_t pose) const {
  int help = 0;
  for (uint64_t e = in_.pose_ptr[pose]; e < in_.pose_ptr[pose + 1]; ++e) {
    uint32_t l = in_.pose_sample[e];
    if (in_.constrained[l] && count_[l] < in_.min_views) ++help;
  }
  return help;
}

bool Work::RemovalKeepsFeasible(uint32_t pose) const {
  for (uint64_t e = in_.pose_ptr[pose]; e < in_.pose_ptr[pose + 1]; ++e) {
    uint32_t l = in_.pose_sample[e];
    if (in_.constrained[l] && count_[l] <= in_.min_views) return false;
  }
  return true;
}

double Work::CheapestInsertion(uint32_t k, size_t* position) const {
  double best = kInf;
  size_t best_pos = SIZE_MAX;
  const size_t s = tour_.size();
  if (s == 1) {
    double e = Edge(0, k) + Edge(k, 0);
    if (std::isfinite(e)) {
      best = e;
      best_pos = 1;
    }
  } else {
    for (uint64_t e = in_.in_ptr[k]; e < in_.in_ptr[k + 1]; ++e) {
      uint32_t pred = in_.in_src[e];
      if (pos_[pred] < 0) continue;
      size_t p = static_cast<size_t>(pos_[pred]);
      uint32_t succ = tour_[(p + 1) % s];
      double out = Edge(k, succ);
      if (!std::isfinite(out)) continue;
      double delta = in_.in_energy[e] + out - Edge(pred, succ);
      if (delta < best - kEps || (delta <= best + kEps && p + 1 < best_pos)) {
        best = delta;
        best_pos = p + 1;
      }
    }
    if (!std::isfinite(best) && in_.limited()) {
      // No edge joins k to the tour: every position, with landings at a home where needed.
      for (size_t p = 0; p < s; ++p) {
        double delta = Edge(tour_[p], k) + Edge(k, tour_[(p + 1) % s]) - Edge(tour_[p], tour_[(p + 1) % s]);
        if (delta < best - kEps) {
          best = delta;
          best_pos = p + 1;
        }
      }
    }
  }
  if (position) *position = best_pos;
  return best;
}

Work::Reached Work::Reach(uint32_t k, bool backward, const std::vector<uint32_t>* avoid) const {
  const auto& ptr = backward ? in_.in_ptr : in_.out_ptr;
  const auto& nbr = backward ? in_.in_src : in_.out_dst;
  const auto& energy = backward ? in_.in_energy : in_.out_energy;
  struct Item {
    double d;
    uint32_t v;
    bool operator<(const Item& o) const { return d > o.d || (d == o.d && v > o.v); }
  };
  std::priority_queue<Item> queue;
  Reached best;
  best[k] = {0, UINT32_MAX};
  queue.push({0, k});
  int settled = 0, stops = 0;
  while (!queue.empty() && settled < 800 && stops < 40) {
    Item it = queue.top();
    queue.pop();
    auto found = best.find(it.v);
    if (found == best.end() || it.d > found->second.first) continue;
    ++settled;
    if (it.v != k && pos_[it.v] >= 0) {
      ++stops;
      continue;  // tour stops end paths: never route through the tour
    }
    for (uint64_t e = ptr[it.v]; e < ptr[it.v + 1]; ++e) {
      uint32_t w = nbr[e];
      if (w == k || !in_.usable[w]) continue;
      if (avoid && std::find(avoid->begin(), avoid->end(), w) != avoid->end()) continue;
      double nd = it.d + energy[e];
      auto b = best.find(w);
      if (b == best.end() || nd < b->second.first) {
        best[w] = {nd, it.v};
        queue.push({nd, w});
      }
    }
  }
  return best;
}

double Work::PathInsertion(uint32_t k, std::vector<uint32_t>* path, size_t* position) const {
  const size_t s = tour_.size();
  if (pos_[k] >= 0 || !in_.usable[k]) return kInf;
  // Replace a tour step u -> w by u ~> k ~> w: the cheapest paths from u to k and from k to w
  // through unvisited usable viewpoints (one Dijkstra each way; a direct edge is a path too).
  const Reached to_k = Reach(k, true), from_k = Reach(k, false);
  auto distance = [](const Reached& r, uint32_t v) {
    auto it = r.find(v);
    return it == r.end() ? kInf : it->second.first;
  };
  std::vector<std::pair<double, size_t>> steps;  // (energy delta, step index i: tour[i] -> tour[i+1])
  for (size_t i = 0; i < s; ++i) {
    const uint32_t u = tour_[i], w = tour_[(i + 1) % s];
    const double d = distance(to_k, u) + distance(from_k, w) - (s == 1 ? 0.0 : Edge(u, w));
    if (std::isfinite(d)) steps.push_back({d, i});
  }
  std::sort(steps.begin(), steps.end());
  auto chain_to_k = [&](const Reached& r, uint32_t u) {  // u ~> k without u, in flight order
    std::vector<uint32_t> chain;
    for (uint32_t v = r.at(u).second; v != UINT32_MAX; v = r.at(v).second) chain.push_back(v);
    return chain;
  };
  auto chain_from_k = [&](const Reached& r, uint32_t w) {  // k ~> w without k and w
    std::vector<uint32_t> chain;
    for (uint32_t v = r.at(w).second; v != k; v = r.at(v).second) chain.push_back(v);
    std::reverse(chain.begin(), chain.end());
    return chain;
  };
  auto shares = [](const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) {
    for (uint32_t v : b)
      if (std::find(a.begin(), a.end(), v) != a.end()) return true;
    return false;
  };
  // The steps in order of their (optimistic) delta. Both cheapest paths may pass the same
  // viewpoint, and a tour visits it once: then the way back is searched again around the way
  // there (a few steps only; not an exact disjoint-paths search).
  double best = kInf;
  int retries = 0;
  for (const auto& [delta, i] : steps) {
    if (delta >= best) break;
    const uint32_t u = tour_[i], w = tour_[(i + 1) % s];
    std::vector<uint32_t> chain = chain_to_k(to_k, u), after = chain_from_k(from_k, w);
    double d = delta;
    if (shares(chain, after)) {
      if (++retries > 4) continue;
      std::vector<uint32_t> avoid = chain;
      avoid.pop_back();  // k itself
      const Reached around = Reach(k, false, &avoid);
      auto it = around.find(w);
      if (it == around.end()) continue;
      d = to_k.at(u).first + it->second.first - (s == 1 ? 0.0 : Edge(u, w));
      if (d >= best) continue;
      after = chain_from_k(around, w);
    }
    best = d;
    chain.insert(chain.end(), after.begin(), after.end());
    if (path) *path = std::move(chain);
    if (position) *position = i + 1;
  }
  return best;
}

bool Work::InsertAnyhow(uint32_t k) {
  size_t at;
  if (std::isfinite(CheapestInsertion(k, &at))) {
    InsertAt(k, at);
    return true;
  }
  std::vector<uint32_t> path;
  if (!std::isfinite(PathInsertion(k, &path, &at))) return false;
  const uint32_t A = in_.num_directions;
  for (size_t i = 0; i < path.size(); ++i) InsertAt(path[i], at + i);
  for (uint32_t v : path)  // the stops along the path need a photo too
    if (v != k) AddPose(v * A + BestDirection(v), true);
  return true;
}

double Work::RemovalDelta(uint32_t k) const {
  if (pos_[k] <= 0) return kInf;
  const size_t s = tour_.size(), p = static_cast<size_t>(pos_[k]);
  uint32_t pred = tour_[p - 1], succ = tour_[(p + 1) % s];
  if (s == 2) return -energy_;
  return Edge(pred, succ) - Edge(pred, k) - Edge(k, succ);
}

double Work::BestAddScore(uint32_t pose) const {
  return 1e3 * DeficitHelp(pose) + in_.weights.w_c * CoverageGain(pose) / in_.C_max;
}

// The seeing direction of viewpoint k with the highest BestAddScore (first on ties; 0 when k
// sees nothing).
uint32_t Work::BestDirection(uint32_t k) const {
  const uint32_t A = in_.num_directions;
  uint64_t m = h_.seeing_dirs[k];
  double best = -kInf;
  uint32_t best_a = 0;
  while (m) {
    uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
    m &= m - 1;
    double score = BestAddScore(k * A + a);
    if (score > best) best = score, best_a = a;
  }
  return best_a;
}

void Work::Repair(Rng* rng, bool allow_insert) {
  const uint32_t A = in_.num_directions;
  // Mandatory viewpoints on the tour.
  for (uint32_t k : in_.mandatory_list) {
    if (pos_[k] >= 0) continue;
    InsertAnyhow(k);
  }
  // Every visited viewpoint but the start needs a photo.
  for (size_t i = 1; i < tour_.size(); ++i) {
    uint32_t k = tour_[i];
    if (mask_[k]) continue;
    AddPhoto(k, BestDirection(k));  // direction 0 when nothing is seen (keeps the tour feasible)
  }
  if (deficit_ == 0) return;
  std::vector<uint32_t> deficient;
  for (uint32_t l = 0; l < in_.num_samples; ++l)
    if (in_.constrained[l] && count_[l] < in_.min_views) deficient.push_back(l);
  if (rng) std::shuffle(deficient.begin(), deficient.end(), *rng);
  size_t polled = 0;
  for (uint32_t l : deficient) {
    if ((polled++ & 15) == 0 && OutOfTime()) break;
    while (count_[l] < in_.min_views) {
      // 1. A new direction at a visited viewpoint.
      double best = -kInf;
      uint32_t best_pose = UINT32_MAX;
      for (uint64_t e = in_.sample_ptr[l]; e < in_.sample_ptr[l + 1]; ++e) {
        uint32_t p = in_.sample_pose[e], k = p / A;
        if (pos_[k] < 0 || (mask_[k] >> (p % A) & 1ull)) continue;
        double s = BestAddScore(p);
        if (s > best) best = s, best_pose = p;
      }
      if (best_pose != UINT32_MAX) {
        AddPose(best_pose, true);
        continue;
      }
      if (!allow_insert) break;
      // 2. Insert the viewpoint of cheapest energy increment that can see l.
      double best_e = kInf, best_s = -kInf;
      size_t best_pos = SIZE_MAX;
      for (uint64_t e = in_.sample_ptr[l]; e < in_.sample_ptr[l + 1]; ++e) {
        uint32_t p = in_.sample_pose[e], k = p / A;
        if (pos_[k] >= 0 || !in_.usable[k]) continue;
        size_t at;
        double d = CheapestInsertion(k, &at);
        if (!std::isfinite(d)) continue;
        double s = BestAddScore(p);
        if (d < best_e - kEps || (d <= best_e + kEps && s > best_s)) {
          best_e = d, best_s = s, best_pose = p, best_pos = at;
        }
      }
      if (best_pose == UINT32_MAX) {
        // 3. No direct insertion: join a viewpoint that sees l through a path.
        double best_p = kInf;
        uint32_t via_pose = UINT32_MAX, last_k = UINT32_MAX;
        int tried = 0;
        for (uint64_t e = in_.sample_ptr[l]; e < in_.sample_ptr[l + 1] && (tried < 4 || via_pose == UINT32_MAX); ++e) {
          uint32_t p = in_.sample_pose[e], k = p / A;
          if (pos_[k] >= 0 || !in_.usable[k] || k == last_k) continue;
          last_k = k;
          ++tried;
          double d = PathInsertion(k, nullptr, nullptr);
          if (d < best_p) best_p = d, via_pose = p;  // the first 4 viewpoints, more while none works
        }
        if (via_pose == UINT32_MAX || !InsertAnyhow(via_pose / A)) break;
        AddPose(via_pose, true);
        continue;
      }
      InsertAt(best_pose / A, best_pos);
      AddPose(best_pose, true);
    }
  }
}

bool Work::TourLocalSearch() {
  return tour_.size() >= kLargeTour ? TourLocalSearchScalable() : TourLocalSearchClassic();
}

bool Work::TourLocalSearchClassic() {
  const size_t s = tour_.size();
  log_.clear();
  if (s < 3) return false;
  std::vector<uint32_t>& t = tour_;
  auto E = [&](uint32_t i, uint32_t j) { return Edge(i, j); };
  bool changed_any = false;
  std::vector<double> fwd(s), bwd(s);
  std::vector<int> bwd_inf(s);
  auto prefix = [&]() {
    fwd[0] = bwd[0] = 0;
    bwd_inf[0] = 0;
    for (size_t r = 0; r + 1 < s; ++r) {
      fwd[r + 1] = fwd[r] + E(t[r], t[r + 1]);
      double b = E(t[r + 1], t[r]);
      bwd_inf[r + 1] = bwd_inf[r] + (std::isfinite(b) ? 0 : 1);
      bwd[r + 1] = bwd[r] + (std::isfinite(b) ? b : 0);
    }
  };
  auto apply = [&](std::vector<uint32_t>&& next) {
    t = std::move(next);
    RebuildPositions();
    changed_any = true;
  };
  // Out of time: stop between candidates (`poll` every 256 positions), the tour stays valid.
  bool out = false;
  auto poll = [&](size_t i) { return (i & 255) == 0 && (out = OutOfTime()); };
  for (int pass = 0; pass < 100 && !out && !OutOfTime(); ++pass) {
    bool improved = false;
    // 2-opt with reversal: t[i+1..j] reversed; t[j] must be a cheap out-neighbour of t[i].
    prefix();
    for (size_t i = 0; i + 2 < s && !improved && !poll(i); ++i) {
      uint32_t ti = t[i], ti1 = t[i + 1];
      for (uint32_t y : h_.out_nbr[ti]) {
        if (pos_[y] < 0) continue;
        size_t j = static_cast<size_t>(pos_[y]);
        if (j <= i + 1) continue;
        if (bwd_inf[j] - bwd_inf[i + 1] > 0) continue;
        uint32_t tj1 = t[(j + 1) % s];
        double add = E(ti, y) + E(ti1, tj1) + (bwd[j] - bwd[i + 1]);
        double rem = E(ti, ti1) + E(y, tj1) + (fwd[j] - fwd[i + 1]);
        if (std::isfinite(add) && add < rem - 1e-9) {
          std::vector<uint32_t> next(t);
          std::reverse(next.begin() + static_cast<std::ptrdiff_t>(i + 1),
                       next.begin() + static_cast<std::ptrdiff_t>(j + 1));
          apply(std::move(next));
          improved = true;
          break;
        }
      }
    }
    if (improved) continue;
    if (out) break;
    // Or-3opt segment swap (no reversal): t_i | t[i+1..j] | t[j+1..k] | t_{k+1}
    // -> t_i, t[j+1..k], t[i+1..j], t_{k+1}. Candidates: t[j+1] near t_i, t_k near t[i+1].
    for (size_t i = 0; i + 2 < s && !improved && !poll(i); ++i) {
      uint32_t ti = t[i], ti1 = t[i + 1];
      for (uint32_t y : h_.out_nbr[ti]) {
        if (pos_[y] < 0) continue;
        size_t q = static_cast<size_t>(pos_[y]);  // q = j + 1
        if (q <= i + 1) continue;
        size_t j = q - 1;
        double e_iq = E(ti, y);
        for (uint32_t z : h_.in_nbr[ti1]) {
          if (pos_[z] < 0) continue;
          size_t k = static_cast<size_t>(pos_[z]);
          if (k < q) continue;
          uint32_t tk1 = t[(k + 1) % s];
          double add = e_iq + E(z, ti1) + E(t[j], tk1);
          double rem = E(ti, ti1) + E(t[j], y) + E(z, tk1);
          if (std::isfinite(add) && add < rem - 1e-9) {
            std::vector<uint32_t> next(t.begin(), t.begin() + static_cast<std::ptrdiff_t>(i + 1));
            next.insert(next.end(), t.begin() + static_cast<std::ptrdiff_t>(q),
                        t.begin() + static_cast<std::ptrdiff_t>(k + 1));
            next.insert(next.end(), t.begin() + static_cast<std::ptrdiff_t>(i + 1),
                        t.begin() + static_cast<std::ptrdiff_t>(q));
            next.insert(next.end(), t.begin() + static_cast<std::ptrdiff_t>(k + 1), t.end());
            apply(std::move(next));
            improved = true;
            break;
          }
        }
        if (improved) break;
      }
    }
    if (improved) continue;
    if (out) break;
    // Or-opt: move a segment of 1-3 stops (not the start) after a cheap in-neighbour of its head.
    for (size_t len = 1; len <= 3 && !improved && !out; ++len) {
      for (size_t i = 1; i + len <= s && !improved && !poll(i); ++i) {
        uint32_t a = t[i], b = t[i + len - 1], p = t[i - 1], nx = t[(i + len) % s];
        double close = E(p, nx);
        if (!std::isfinite(close)) continue;
        double gain = E(p, a) + E(b, nx) - close;
        for (uint32_t x : h_.in_nbr[a]) {
          if (pos_[x] < 0) continue;
          size_t j = static_cast<size_t>(pos_[x]);
          if (j + 1 >= i && j < i + len) continue;  // inside or right before the segment
          uint32_t y = t[(j + 1) % s];
          double cost = E(x, a) + E(b, y) - E(x, y);
          if (std::isfinite(cost) && cost < gain - 1e-9) {
            std::vector<uint32_t> seg(t.begin() + static_cast<std::ptrdiff_t>(i),
                                      t.begin() + static_cast<std::ptrdiff_t>(i + len));
            std::vector<uint32_t> rest;
            rest.reserve(s);
            for (size_t r = 0; r < s; ++r)
              if (r < i || r >= i + len) rest.push_back(t[r]);
            auto at = std::find(rest.begin(), rest.end(), x) + 1;
            rest.insert(at, seg.begin(), seg.end());
            apply(std::move(rest));
            improved = true;
            break;
          }
        }
      }
    }
    if (!improved) break;
  }
  energy_ = RecomputeEnergy();
  return changed_any;
}

bool Work::TourKicks(Rng& rng, int kicks) {
  const size_t s = tour_.size();
  if (s >= kLargeTour) return TourKicksScalable(rng, kicks);
  if (s < 8 || kicks <= 0) return false;
  TourLocalSearch();
  std::vector<uint32_t> best = tour_;
  double best_e = energy_;
  bool any = false;
  for (int kick = 0; kick < kicks && !OutOfTime(); ++kick) {
    // Double bridge without reversal (valid for asymmetric costs): t0..ti | B | C | rest ->
    // t0..ti | C | B | rest, with B and C of 1 to max(3, s/4) stops each.
    const size_t max_len = std::max<size_t>(3, s / 4);
    size_t lb = 1 + rng() % max_len, lc = 1 + rng() % max_len;
    if (lb + lc >= s) continue;
    size_t i = rng() % (s - lb - lc);  // B = [i+1, i+lb], C = [i+lb+1, i+lb+lc]
    size_t j = i + lb, k = i + lb + lc;
    uint32_t ti = tour_[i], tj = tour_[j], tk = tour_[k], tk1 = tour_[(k + 1) % s];
    if (!std::isfinite(Edge(ti, tour_[j + 1])) || !std::isfinite(Edge(tk, tour_[i + 1])) ||
        !std::isfinite(Edge(tj, tk1)))
      continue;
    std::vector<uint32_t> next(tour_.begin(), tour_.begin() + static_cast<std::ptrdiff_t>(i + 1));
    next.insert(next.end(), tour_.begin() + static_cast<std::ptrdiff_t>(j + 1),
                tour_.begin() + static_cast<std::ptrdiff_t>(k + 1));
    next.insert(next.end(), tour_.begin() + static_cast<std::ptrdiff_t>(i + 1),
                tour_.begin() + static_cast<std::ptrdiff_t>(j + 1));
    next.insert(next.end(), tour_.begin() + static_cast<std::ptrdiff_t>(k + 1), tour_.end());
    tour_ = std::move(next);
    RebuildPositions();
    TourLocalSearch();
    if (energy_ < best_e - 1e-9) {
      best = tour_;
      best_e = energy_;
      any = true;
    } else {
      tour_ = best;
      RebuildPositions();
      energy_ = best_e;
    }
  }
  log_.clear();
  return any;
}

// ---- The scalable tour search ----------------------------------------------------------------
namespace {
constexpr double kTourEps = 1e-6;  // J: a move must gain more (prefix-sum rounding stays far below)
}  // namespace

double Work::TsEdge(uint32_t i, uint32_t j) {
  const uint64_t key = static_cast<uint64_t>(i) << 32 | j;
  auto& slot = ts_.cache[(key * 0x9e3779b97f4a7c15ull) >> 49];  // 2^15 slots
  if (slot.first != key) slot = {key, Edge(i, j)};
  return slot.second;
}

void Work::TsBegin() {
  if (ts_.cache.empty()) ts_.cache.assign(size_t{1} << 15, {UINT64_MAX, 0.0});
  ts_.queued.assign(in_.num_viewpoints, 0);
  ts_.queue.clear();
  ts_.head = 0;
  ts_.logging = false;
  ts_.undo.clear();
  ts_.undo_values.clear();
  ts_.undo_len.clear();
  TsRebuild();
}

// Exact prefix sums from scratch (the Fenwick trees emptied).
void Work::TsRebuild() {
  const std::vector<uint32_t>& t = tour_;
  const size_t s = t.size();
  for (int c = 0; c < 3; ++c) {
    ts_.base[c].assign(s, 0);
    ts_.fen[c].assign(s + 1, 0);
    ts_.add[c].assign(s + 1, 0);
  }
  for (size_t r = 1; r < s; ++r) {
    double f = TsEdge(t[r - 1], t[r]), b = TsEdge(t[r], t[r - 1]);
    bool finite = std::isfinite(b);
    ts_.base[0][r] = ts_.base[0][r - 1] + f;
    ts_.base[1][r] = ts_.base[1][r - 1] + (finite ? b : 0.0);
    ts_.base[2][r] = ts_.base[2][r - 1] + (finite ? 0.0 : 1.0);
  }
  ts_.refreshes = 0;
}

double Work::TsValue(int c, size_t r) const {
  double v = ts_.base[c][r];
  for (size_t x = r + 1; x > 0; x -= x & (~x + 1)) v += ts_.fen[c][x];
  return v;
}

void Work::TsNext(size_t hi, double out[3]) const {
  for (int c = 0; c < 3; ++c) out[c] = hi + 1 < tour_.size() ? TsValue(c, hi + 1) : 0.0;
}

// Positions lo..hi (lo >= 1) have new stops: their prefix values from the one before, then the
// steps after hi shift by the change at hi + 1 (one Fenwick update per sum).
void Work::TsRefresh(size_t lo, size_t hi, const double old_next[3]) {
  const std::vector<uint32_t>& t = tour_;
  const size_t s = t.size();
  if (++ts_.refreshes >= 4096) {  // bounds the rounding the updates accumulate
    TsRebuild();
    return;
  }
  double prev[3], shift[3];  // shift: the Fenwick prefix at r, walked along the range
  for (int c = 0; c < 3; ++c) {
    prev[c] = TsValue(c, lo - 1);
    shift[c] = prev[c] - ts_.base[c][lo - 1];
  }
  auto step = [&](size_t r, double out[3]) {  // the step into position r
    double f = TsEdge(t[r - 1], t[r]), b = TsEdge(t[r], t[r - 1]);
    bool finite = std::isfinite(b);
    out[0] = f, out[1] = finite ? b : 0.0, out[2] = finite ? 0.0 : 1.0;
  };
  double d[3];
  for (size_t r = lo; r <= hi; ++r) {
    step(r, d);
    for (int c = 0; c < 3; ++c) {
      prev[c] += d[c];
      shift[c] += ts_.add[c][r + 1];
      ts_.base[c][r] = prev[c] - shift[c];
    }
  }
  if (hi + 1 < s) {
    step(hi + 1, d);
    for (int c = 0; c < 3; ++c) {
      double delta = prev[c] + d[c] - old_next[c];
      if (delta == 0) continue;
      ts_.add[c][hi + 2] += delta;
      for (size_t x = hi + 2; x <= s; x += x & (~x + 1)) ts_.fen[c][x] += delta;
    }
  }
}

void Work::TsPush(uint32_t k) {
  if (ts_.queued[k]) return;
  ts_.queued[k] = 1;
  ts_.queue.push_back(k);
}

// Positions lo..hi are about to change.
void Work::TsSave(size_t lo, size_t hi) {
  if (ts_.logging) {
    ts_.undo.push_back({lo, ts_.undo_values.size()});
    ts_.undo_len.push_back(hi - lo + 1);
    ts_.undo_values.insert(ts_.undo_values.end(), tour_.begin() + static_cast<std::ptrdiff_t>(lo),
                           tour_.begin() + static_cast<std::ptrdiff_t>(hi + 1));
  }
  TsNext(hi, ts_.pending);
  ++ts_.moves;
}

// Positions lo..hi have changed (after TsSave(lo, hi)).
void Work::TsPositions(size_t lo, size_t hi) {
  for (size_t r = lo; r <= hi; ++r) pos_[tour_[r]] = static_cast<int32_t>(r);
  TsRefresh(lo, hi, ts_.pending);
}

void Work::TsUndo() {
  for (size_t u = ts_.undo.size(); u-- > 0;) {
    auto [lo, offset] = ts_.undo[u];
    const size_t len = ts_.undo_len[u];
    TsNext(lo + len - 1, ts_.pending);
    std::copy(ts_.undo_values.begin() + static_cast<std::ptrdiff_t>(offset),
              ts_.undo_values.begin() + static_cast<std::ptrdiff_t>(offset + len),
              tour_.begin() + static_cast<std::ptrdiff_t>(lo));
    TsPositions(lo, lo + len - 1);
  }
  ts_.undo.clear();
  ts_.undo_values.clear();
  ts_.undo_len.clear();
}

// The moves at stop a, first improvement; applies one and queues the stops whose edges changed.
bool Work::TsImprove(uint32_t a) {
  std::vector<uint32_t>& t = tour_;
  const size_t s = t.size();
  const size_t i = static_cast<size_t>(pos_[a]);
  auto E = [&](uint32_t x, uint32_t y) { return TsEdge(x, y); };
  auto push = [&](std::initializer_list<uint32_t> list) {
    for (uint32_t k : list) TsPush(k);
  };

  // Or-opt: the segment t[i0..j0] (1 <= i0 <= j0 < s, at most 3 stops) moved between t[g] and
  // t[g+1], forwards or reversed.
  auto or_opt = [&](size_t i0, size_t j0, size_t only_g) {
    const uint32_t h = t[i0], e = t[j0], pv = t[i0 - 1], nx = t[(j0 + 1) % s];
    const double close = E(pv, nx);
    if (!std::isfinite(close)) return false;
    const double gain = E(pv, h) + E(e, nx) - close;
    if (!(gain > kTourEps)) return false;
    double inner_f = 0, inner_b = 0;
    for (size_t r = i0; r < j0; ++r) inner_f += E(t[r], t[r + 1]), inner_b += E(t[r + 1], t[r]);
    const double rev_extra = inner_b - inner_f;
    auto try_at = [&](size_t g) {
      if (g + 1 >= i0 && g <= j0) return false;  // inside or right before the segment
      const uint32_t tg = t[g], tg1 = t[(g + 1) % s];
      const double base = E(tg, tg1);
      double cost = E(tg, h) + E(e, tg1) - base;
      bool rev = false;
      if (j0 > i0 && std::isfinite(rev_extra)) {
        double rc = E(tg, e) + E(h, tg1) - base + rev_extra;
        if (rc < cost) cost = rc, rev = true;
      }
      if (!(std::isfinite(cost) && cost < gain - kTourEps)) return false;
      const size_t len = j0 - i0 + 1;
      size_t lo, hi, at;
      if (g < i0) {
        lo = g + 1, hi = j0, at = g + 1;
        TsSave(lo, hi);
        std::rotate(t.begin() + static_cast<std::ptrdiff_t>(g + 1), t.begin() + static_cast<std::ptrdiff_t>(i0),
                    t.begin() + static_cast<std::ptrdiff_t>(j0 + 1));
      } else {
        lo = i0, hi = g, at = g + 1 - len;
        TsSave(lo, hi);
        std::rotate(t.begin() + static_cast<std::ptrdiff_t>(i0), t.begin() + static_cast<std::ptrdiff_t>(j0 + 1),
                    t.begin() + static_cast<std::ptrdiff_t>(g + 1));
      }
      if (rev)
        std::reverse(t.begin() + static_cast<std::ptrdiff_t>(at), t.begin() + static_cast<std::ptrdiff_t>(at + len));
      TsPositions(lo, hi);
      energy_ += cost - gain;
      push({pv, nx, h, e, tg, tg1});
      return true;
    };
    if (only_g != SIZE_MAX) return try_at(only_g);
    auto before = [&](uint32_t y) {  // g such that t[g + 1] == y
      return pos_[y] == 0 ? s - 1 : static_cast<size_t>(pos_[y]) - 1;
    };
    for (uint32_t x : h_.in_nbr[h]) {
      if (pos_[x] >= 0 && try_at(static_cast<size_t>(pos_[x]))) return true;
    }
    for (uint32_t y : h_.out_nbr[e]) {
      if (pos_[y] >= 0 && try_at(before(y))) return true;
    }
    if (j0 > i0) {
      for (uint32_t x : h_.in_nbr[e]) {
        if (pos_[x] >= 0 && try_at(static_cast<size_t>(pos_[x]))) return true;
      }
      for (uint32_t y : h_.out_nbr[h]) {
        if (pos_[y] >= 0 && try_at(before(y))) return true;
      }
    }
    return false;
  };
  if (i >= 1) {
    for (size_t len = 1; len <= 3; ++len) {
      if (i + len - 1 < s && or_opt(i, i + len - 1, SIZE_MAX)) return true;     // a heads the segment
      if (len > 1 && i >= len && or_opt(i - len + 1, i, SIZE_MAX)) return true;  // a ends it
    }
  }
  // ... and a as the insertion point: a segment whose first stop (flown forwards) or last stop
  // (flown reversed) is a cheap out-neighbour y of a, moved between a and its successor.
  for (uint32_t y : h_.out_nbr[a]) {
    if (pos_[y] <= 0) continue;
    const size_t j = static_cast<size_t>(pos_[y]);
    for (size_t len = 1; len <= 3; ++len) {
      if (j + len - 1 < s && or_opt(j, j + len - 1, i)) return true;
      if (len > 1 && j >= len && or_opt(j - len + 1, j, i)) return true;
    }
  }

  // 2-opt: drop t_p -> t_{p+1} and t_q -> t_{q+1} (0 <= p, p + 2 <= q < s), reverse t[p+1..q].
  auto two_opt = [&](size_t p, size_t q) {
    if (TsValue(2, q) - TsValue(2, p + 1) > 0.5) return false;
    const uint32_t tp = t[p], tp1 = t[p + 1], tq = t[q], tq1 = t[(q + 1) % s];
    const double add = E(tp, tq) + E(tp1, tq1) + (TsValue(1, q) - TsValue(1, p + 1));
    const double rem = E(tp, tp1) + E(tq, tq1) + (TsValue(0, q) - TsValue(0, p + 1));
    if (!(std::isfinite(add) && add < rem - kTourEps)) return false;
    TsSave(p + 1, q);
    std::reverse(t.begin() + static_cast<std::ptrdiff_t>(p + 1), t.begin() + static_cast<std::ptrdiff_t>(q + 1));
    TsPositions(p + 1, q);
    energy_ += add - rem;
    push({tp, tp1, tq, tq1});
    return true;
  };
  for (uint32_t y : h_.out_nbr[a]) {  // a = t_p, y = t_q
    if (pos_[y] < 0) continue;
    size_t q = static_cast<size_t>(pos_[y]);
    if (q >= i + 2 && two_opt(i, q)) return true;
  }
  if (i >= 1) {
    for (uint32_t y : h_.out_nbr[a]) {  // a = t_{p+1}, y = t_{q+1}
      if (pos_[y] < 0) continue;
      size_t q = pos_[y] == 0 ? s - 1 : static_cast<size_t>(pos_[y]) - 1;
      if (q >= i + 1 && two_opt(i - 1, q)) return true;
    }
  }
  for (uint32_t x : h_.in_nbr[a]) {  // a = t_q, x = t_p
    if (pos_[x] < 0 || i < 2) continue;
    size_t p = static_cast<size_t>(pos_[x]);
    if (p + 2 <= i && two_opt(p, i)) return true;
  }
  {
    const size_t q = i == 0 ? s - 1 : i - 1;  // a = t_{q+1}, x = t_{p+1}
    for (uint32_t x : h_.in_nbr[a]) {
      if (pos_[x] <= 0) continue;
      size_t p = static_cast<size_t>(pos_[x]) - 1;
      if (p + 2 <= q && two_opt(p, q)) return true;
    }
  }

  // Or-3opt segment swap: a | t[i+1..q-1] | t[q..k] | t[k+1] -> a, t[q..k], t[i+1..q-1], t[k+1]
  // (no reversal), with y = t_q a cheap out-neighbour of a and z = t_k a cheap in-neighbour of
  // t_{i+1}; the first partial gain must be positive.
  if (i + 2 < s) {
    const uint32_t a1 = t[i + 1];
    const double e_a_a1 = E(a, a1);
    for (uint32_t y : h_.out_nbr[a]) {
      if (pos_[y] < 0) continue;
      const size_t q = static_cast<size_t>(pos_[y]);
      if (q < i + 2) continue;
      const uint32_t tq0 = t[q - 1];
      const double g1 = e_a_a1 + E(tq0, y) - E(a, y);
      if (!(g1 > kTourEps)) continue;
      for (uint32_t z : h_.in_nbr[a1]) {
        if (pos_[z] < 0) continue;
        const size_t k = static_cast<size_t>(pos_[z]);
        if (k < q) continue;
        const uint32_t tk1 = t[(k + 1) % s];
        const double delta = E(z, a1) + E(tq0, tk1) - E(z, tk1) - g1;
        if (!(std::isfinite(delta) && delta < -kTourEps)) continue;
        TsSave(i + 1, k);
        std::rotate(t.begin() + static_cast<std::ptrdiff_t>(i + 1), t.begin() + static_cast<std::ptrdiff_t>(q),
                    t.begin() + static_cast<std::ptrdiff_t>(k + 1));
        TsPositions(i + 1, k);
        energy_ += delta;
        push({a, a1, tq0, y, z, tk1});
        return true;
      }
    }
  }
  return false;
}

void Work::TsRun() {
  size_t polled = 0;
  // A safety cap on the moves of one run (each strictly lowers the energy, so it never binds in
  // practice).
  long long cap = 100LL * static_cast<long long>(tour_.size()) + 10000;
  while (ts_.head < ts_.queue.size()) {
    if ((++polled & 63) == 0 && OutOfTime()) break;
    const uint32_t a = ts_.queue[ts_.head++];
    ts_.queued[a] = 0;
    if (pos_[a] >= 0 && TsImprove(a) && --cap <= 0) break;
    if (ts_.head > 4096 && ts_.head * 2 > ts_.queue.size()) {
      ts_.queue.erase(ts_.queue.begin(), ts_.queue.begin() + static_cast<std::ptrdiff_t>(ts_.head));
      ts_.head = 0;
    }
  }
  for (size_t r = ts_.head; r < ts_.queue.size(); ++r) ts_.queued[ts_.queue[r]] = 0;
  ts_.queue.clear();
  ts_.head = 0;
}

bool Work::TourLocalSearchScalable() {
  log_.clear();
  if (tour_.size() < 4) return false;
  TsBegin();
  const long long moves0 = ts_.moves;
  // Passes over every stop until one applies no move (don't-look bits within a pass; the next
  // pass catches moves whose stops were not queued).
  for (int pass = 0; pass < 20 && !OutOfTime(); ++pass) {
    const long long before = ts_.moves;
    for (uint32_t k : tour_) TsPush(k);
    TsRun();
    if (ts_.moves == before) break;
  }
  energy_ = RecomputeEnergy();
  return ts_.moves != moves0;
}

bool Work::TourKicksScalable(Rng& rng, int kicks) {
  const size_t s = tour_.size();
  if (s < 8 || kicks <= 0) return false;
  TourLocalSearchScalable();
  TsBegin();
  bool any = false;
  std::vector<uint32_t>& t = tour_;
  const size_t max_len = std::min<size_t>(50, std::max<size_t>(3, s / 4));
  // `kicks` counts the kicks tried; a draw whose new steps cannot be flown is drawn again (at
  // most 100 draws per kick).
  long long draws = 100LL * kicks;
  for (int kick = 0; kick < kicks && draws > 0 && !OutOfTime(); --draws) {
    // Double bridge without reversal: t_i | B | C | t_{k+1} -> t_i, C, B, t_{k+1}, B = t[i+1..j]
    // and C = t[j+1..k] of 1 to max_len stops each, at a random place. Its three new steps must
    // have a finite cost (an edge; with a limited battery also a landing between sorties); most
    // random draws on a sparse graph fail that test, which costs three lookups.
    const size_t lb = 1 + rng() % max_len, lc = 1 + rng() % max_len;
    if (lb + lc + 1 >= s) continue;
    const size_t i = rng() % (s - lb - lc), j = i + lb, k = j + lc;
    const uint32_t ti = t[i], ti1 = t[i + 1], tj = t[j], tj1 = t[j + 1], tk = t[k], tk1 = t[(k + 1) % s];
    const double add = TsEdge(ti, tj1) + TsEdge(tk, ti1) + TsEdge(tj, tk1);
    if (!std::isfinite(add)) continue;
    ++kick;
    ++ts_.kicks;
    const double rem = TsEdge(ti, ti1) + TsEdge(tj, tj1) + TsEdge(tk, tk1);
    const double e_before = energy_;
    ts_.logging = true;
    TsSave(i + 1, k);
    std::rotate(t.begin() + static_cast<std::ptrdiff_t>(i + 1), t.begin() + static_cast<std::ptrdiff_t>(j + 1),
                t.begin() + static_cast<std::ptrdiff_t>(k + 1));
    TsPositions(i + 1, k);
    energy_ += add - rem;
    for (uint32_t v : {ti, ti1, tj, tj1, tk, tk1}) TsPush(v);
    TsRun();
    if (energy_ < e_before - kTourEps) {
      any = true;
    } else {
      TsUndo();
      energy_ = e_before;
    }
    ts_.logging = false;
    ts_.undo.clear();
    ts_.undo_values.clear();
    ts_.undo_len.clear();
  }
  energy_ = RecomputeEnergy();
  log_.clear();
  return any;
}

void Work::DropRedundant(const std::vector<uint32_t>& poses) {
  const uint32_t A = in_.num_directions;
  const auto& w = in_.weights;
  size_t polled = 0;
  for (uint32_t p : poses) {
    if ((polled++ & 63) == 0 && OutOfTime()) break;
    uint32_t k = p / A, a = p % A;
    if (!(mask_[k] >> a & 1ull) || !RemovalKeepsFeasible(p)) continue;
    double delta = w.w_c * CoverageLoss(p) / in_.C_max - w.w_p / in_.P_norm;
    bool last = mask_[k] == (1ull << a) && k != 0;
    if (last) {
      if (in_.mandatory[k]) continue;
      double de = RemovalDelta(k);
      if (!std::isfinite(de)) continue;
      delta += w.w_e * de / in_.E_norm;
    }
    if (delta < -kEps) {
      if (last) RemoveViewpoint(k);
      else RemovePose(p, true);
    }
  }
}

bool Work::PhotoLocalSearch() {
  const uint32_t A = in_.num_directions;
  const auto& w = in_.weights;
  bool any = false;
  for (int pass = 0; pass < 20 && !OutOfTime(); ++pass) {
    bool changed = false;
    long long before = photos_;
    double f_before = Fitness();
    std::vector<uint32_t> selected;
    for (uint32_t k : tour_) {
      uint64_t m = mask_[k];
      while (m) {
        uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
        m &= m - 1;
        selected.push_back(k * A + a);
      }
    }
    DropRedundant(selected);
    for (size_t i = 0; i < tour_.size(); ++i) {
      if ((i & 63) == 0 && OutOfTime()) break;
      uint32_t k = tour_[i];
      uint64_t m = h_.seeing_dirs[k] & ~mask_[k];
      while (m) {
        uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
        m &= m - 1;
        double delta = w.w_p / in_.P_norm - w.w_c * CoverageGain(k * A + a) / in_.C_max;
        if (delta < -kEps) AddPose(k * A + a, true);
      }
    }
    if (photos_ != before || Fitness() < f_before - kEps) changed = true;
    if (!changed) break;
    any = true;
  }
  return any;
}

bool Work::SwapLocalSearch(Rng& rng, int max_tries) {
  const uint32_t A = in_.num_directions;
  std::vector<uint32_t> candidates;
  for (uint32_t k : tour_) {
    uint64_t m = h_.seeing_dirs[k] & ~mask_[k];
    while (m) {
      uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
      m &= m - 1;
      candidates.push_back(k * A + a);
    }
  }
  std::shuffle(candidates.begin(), candidates.end(), rng);
  if (static_cast<int>(candidates.size()) > max_tries) candidates.resize(max_tries);
  bool any = false;
  std::vector<uint32_t> overlap;
  std::vector<std::pair<double, uint32_t>> order;
  for (uint32_t q : candidates) {
    if (OutOfTime()) break;
    uint32_t kq = q / A;
    if (pos_[kq] < 0 || (mask_[kq] >> (q % A) & 1ull)) continue;
    double f0 = Fitness();
    long long d0 = deficit_;
    size_t cp = Checkpoint();
    AddPose(q, true);
    CollectOverlap(q, UINT32_MAX, &overlap);
    // Drop the photos whose loss is smallest first. Only photos removable now can be dropped
    // (drops never make another photo removable), so the others are skipped before the
    // costly loss computation (fast_swaps; without it every overlapping photo is scored).
    order.clear();
    for (uint32_t p : overlap)
      if (!fast_swaps_ || RemovalKeepsFeasible(p)) order.push_back({CoverageLoss(p), p});
    if (fast_swaps_ && order.empty()) {
      // Nothing can be dropped: keep q only if it pays for itself (as the slow path would).
      if (deficit_ <= d0 && Fitness() < f0 - kEps) any = true;
      else Rollback(cp);
      continue;
    }
    std::sort(order.begin(), order.end());
    overlap.clear();
    for (auto& [loss, p] : order) overlap.push_back(p);
    DropRedundant(overlap);
    if (deficit_ <= d0 && Fitness() < f0 - kEps) {
      any = true;
    } else {
      Rollback(cp);
    }
  }
  return any;
}

void Work::CollectOverlap(uint32_t q, uint32_t skip_viewpoint, std::vector<uint32_t>* out) {
  const uint32_t A = in_.num_directions;
  out->clear();
  if (!fast_swaps_) {
    for (uint64_t e = in_.pose_ptr[q]; e < in_.pose_ptr[q + 1]; ++e) {
      uint32_t l = in_.pose_sample[e];
      for (uint64_t f = in_.sample_ptr[l]; f < in_.sample_ptr[l + 1]; ++f) {
        uint32_t p = in_.sample_pose[f];
        if (p != q && p / A != skip_viewpoint && (mask_[p / A] >> (p % A) & 1ull)) out->push_back(p);
      }
    }
    std::sort(out->begin(), out->end());
    out->erase(std::unique(out->begin(), out->end()), out->end());
    return;
  }
  // Stamps instead of sort + unique; a sample seen by q alone (count 1 after adding q) has no
  // other selected pose and is skipped.
  if (pose_stamp_.size() != in_.pose_ptr.size()) pose_stamp_.assign(in_.pose_ptr.size(), 0);
  if (++stamp_ == 0) {
    std::fill(pose_stamp_.begin(), pose_stamp_.end(), 0);
    stamp_ = 1;
  }
  const uint32_t own = (mask_[q / A] >> (q % A) & 1ull) ? 1u : 0u;
  for (uint64_t e = in_.pose_ptr[q]; e < in_.pose_ptr[q + 1]; ++e) {
    uint32_t l = in_.pose_sample[e];
    if (count_[l] <= own) continue;
    uint32_t found = own;
    for (uint64_t f = in_.sample_ptr[l]; f < in_.sample_ptr[l + 1] && found < count_[l]; ++f) {
      uint32_t p = in_.sample_pose[f];
      uint32_t k = p / A;
      if (!(mask_[k] >> (p - k * A) & 1ull) || p == q) continue;
      ++found;
      if (k == skip_viewpoint || pose_stamp_[p] == stamp_) continue;
      pose_stamp_[p] = stamp_;
      out->push_back(p);
    }
  }
  std::sort(out->begin(), out->end());  // the order of the slow path (ascending pose)
}

bool Work::ViewpointLocalSearch(Rng& rng, int max_tries) {
  const uint32_t A = in_.num_directions;
  const auto& w = in_.weights;
  bool any = false;
  // Removal (and, through the repair's insertion, replacement).
  std::vector<uint32_t> on(tour_.begin() + 1, tour_.end());
  std::shuffle(on.begin(), on.end(), rng);
  if (static_cast<int>(on.size()) > max_tries) on.resize(max_tries);
  for (uint32_t k : on) {
    if (OutOfTime()) break;
    if (pos_[k] <= 0 || in_.mandatory[k] || !std::isfinite(RemovalDelta(k))) continue;
    double f0 = Fitness();
    long long d0 = deficit_;
    size_t cp = Checkpoint();
    RemoveViewpoint(k);
    Repair(nullptr, false);
    if (deficit_ > d0) Repair(nullptr, true);
    if (deficit_ <= d0 && Fitness() < f0 - kEps) {
      any = true;
    } else {
      Rollback(cp);
    }
  }
  // Insertion of unvisited viewpoints near the tour.
  std::vector<uint32_t> cand;
  for (uint32_t x : tour_)
    for (uint32_t u : h_.out_nbr[x])
      if (pos_[u] < 0 && h_.seeing_dirs[u]) cand.push_back(u);
  std::sort(cand.begin(), cand.end());
  cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
  std::shuffle(cand.begin(), cand.end(), rng);
  if (static_cast<int>(cand.size()) > max_tries) cand.resize(max_tries);
  std::vector<uint32_t> overlap;
  for (uint32_t u : cand) {
    if (OutOfTime()) break;
    if (pos_[u] >= 0) continue;
    size_t at;
    double de = CheapestInsertion(u, &at);
    if (!std::isfinite(de)) continue;
    double f0 = Fitness();
    long long d0 = deficit_;
    size_t cp = Checkpoint();
    InsertAt(u, at);
    // Photos at u: best first while F improves (at least one).
    for (int added = 0;; ++added) {
      uint64_t m = h_.seeing_dirs[u] & ~mask_[u];
      double best = kInf;
      uint32_t best_a = UINT32_MAX;
      while (m) {
        uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
        m &= m - 1;
        double d = w.w_p / in_.P_norm - w.w_c * CoverageGain(u * A + a) / in_.C_max -
                   1e-3 * DeficitHelp(u * A + a);
        if (d < best) best = d, best_a = a;
      }
      if (best_a == UINT32_MAX || (added > 0 && best >= -kEps)) break;
      AddPose(u * A + best_a, true);
    }
    overlap.clear();
    uint64_t m = mask_[u];
    std::vector<uint32_t> part;
    while (m) {
      uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
      m &= m - 1;
      CollectOverlap(u * A + a, u, &part);
      overlap.insert(overlap.end(), part.begin(), part.end());
    }
    std::sort(overlap.begin(), overlap.end());
    overlap.erase(std::unique(overlap.begin(), overlap.end()), overlap.end());
    DropRedundant(overlap);
    if (deficit_ <= d0 && Fitness() < f0 - kEps) {
      any = true;
    } else {
      Rollback(cp);
    }
  }
  return any;
}

}  // namespace viewtour
