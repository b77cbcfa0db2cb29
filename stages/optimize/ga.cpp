// The dual-layer GA (paper §IV) and the sequential greedy baseline.
#include "stages/optimize/ga.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "common/error.h"
#include "common/log.h"
#include "stages/optimize/work.h"

namespace viewtour {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

uint32_t RandomBit(uint64_t m, Rng& rng) {
  int count = __builtin_popcountll(m);
  if (count == 0) return UINT32_MAX;
  int pick = static_cast<int>(rng() % static_cast<uint64_t>(count));
  while (pick-- > 0) m &= m - 1;
  return static_cast<uint32_t>(__builtin_ctzll(m));
}

// 1-3 random directions among `seeing`.
uint64_t RandomDirections(uint64_t seeing, Rng& rng) {
  uint64_t out = 0;
  int want = 1 + static_cast<int>(rng() % 3);
  for (int i = 0; i < want && (seeing & ~out); ++i) out |= 1ull << RandomBit(seeing & ~out, rng);
  return out;
}

Clock::time_point StartOf(const GaOptions& o) {
  return o.clock_start == Clock::time_point{} ? Clock::now() : o.clock_start;
}

Deadline DeadlineOf(const GaOptions& o, Clock::time_point t0) {
  if (!(o.time_limit_s > 0)) return Deadline();
  return Deadline(t0 + std::chrono::duration_cast<Clock::duration>(
                           std::chrono::duration<double>(kTimeLimitShare * o.time_limit_s)));
}

struct Ga {
  const Instance& in;
  const GaOptions& opt;
  Clock::time_point t0;  // the time limit's clock (before the helpers are built)
  Deadline deadline;     // never expires without a time limit
  Helpers helpers;
  tbb::enumerable_thread_specific<Work> works;
  std::vector<int32_t> scratch_pos;

  Ga(const Instance& instance, const GaOptions& options)
      : in(instance), opt(options), t0(StartOf(options)), deadline(DeadlineOf(options, t0)),
        helpers(instance, options.neighbours),
        works([this] {
          Work w(helpers);
          w.set_fast_swaps(opt.fast_swaps);
          w.set_deadline(&deadline);
          return w;
        }) {
    helpers.split_in_search = opt.split_in_search;
  }

  bool additions() const { return opt.ls_photos || opt.ls_swaps || opt.ls_viewpoints; }

  bool OutOfTime() const { return deadline.Expired(); }

  // The default preset's local search on one individual (in `w`).

  void Improve(Work& w, Rng& rng) {
    for (int round = 0; round < 4 && !OutOfTime(); ++round) {
      bool changed = false;
      if (opt.ls_photos) changed |= w.PhotoLocalSearch();
      if (opt.ls_viewpoints) changed |= w.ViewpointLocalSearch(rng, 60);
      if (opt.ls_swaps) changed |= w.SwapLocalSearch(rng, 200);
      w.ClearLog();
      changed |= w.TourLocalSearch();
      if (!changed) break;
    }
    if (opt.tour_kicks > 0 && !OutOfTime()) w.TourKicks(rng, opt.tour_kicks);
  }

  Individual greedy_seed;  // set when seed_greedy: later initial individuals perturb it

  Individual Initial(uint64_t index) {
    Rng rng = MakeRng(opt.seed, 0, index);
    if (!greedy_seed.tour.empty()) return Lns(greedy_seed, rng);
    Work& w = works.local();
    Individual empty;
    empty.tour = {0};
    empty.mask = {0};
    // Seed tours differ by a few random viewpoints with random directions before the repair.
    w.Load(empty);
    const auto& list = helpers.usable_list;
    int extra = list.empty() ? 0 : static_cast<int>(rng() % 4);
    for (int i = 0; i < extra; ++i) {
      uint32_t u = list[rng() % list.size()];
      if (w.OnTour(u) || !helpers.seeing_dirs[u]) continue;
      size_t at;
      if (!std::isfinite(w.CheapestInsertion(u, &at))) continue;
      w.InsertAt(u, at);
      uint64_t m = RandomDirections(helpers.seeing_dirs[u], rng);
      while (m) {
        w.AddPhoto(u, static_cast<uint32_t>(__builtin_ctzll(m)));
        m &= m - 1;
      }
    }
    w.Repair(&rng);
    w.ClearLog();
    w.TourLocalSearch();
    if (additions()) Improve(w, rng);
    return w.Export();
  }

  // Adjacency-aware ERX on the successor genes, then orientation fusion.
  Individual Crossover(const Individual& a, const Individual& b, Rng& rng) {
    const uint32_t n = in.num_viewpoints;
    std::vector<uint32_t> succ_a(n, UINT32_MAX), succ_b(n, UINT32_MAX);
    std::vector<uint64_t> mask_a(n, 0), mask_b(n, 0);
    std::vector<uint8_t> in_a(n, 0), in_b(n, 0);
    for (size_t i = 0; i < a.tour.size(); ++i) {
      succ_a[a.tour[i]] = a.tour[(i + 1) % a.tour.size()];
      mask_a[a.tour[i]] = a.mask[i];
      in_a[a.tour[i]] = 1;
    }
    for (size_t i = 0; i < b.tour.size(); ++i) {
      succ_b[b.tour[i]] = b.tour[(i + 1) % b.tour.size()];
      mask_b[b.tour[i]] = b.mask[i];
      in_b[b.tour[i]] = 1;
    }
    // The child's viewpoints: those of both parents, and each of the others with probability 1/2.
    std::vector<uint8_t> member(n, 0);
    std::vector<uint32_t> members;
    auto consider = [&](uint32_t k) {
      if (member[k]) return;
      bool both = in_a[k] && in_b[k];
      if (both || in.mandatory[k] || (rng() & 1ull)) {
        member[k] = 1;
        members.push_back(k);
      }
    };
    for (uint32_t k : a.tour) consider(k);
    for (uint32_t k : b.tour) consider(k);
    std::vector<uint8_t> done(n, 0);
    auto remaining_degree = [&](uint32_t k) {
      int d = 0;
      for (uint32_t s : {succ_a[k], succ_b[k]})
        if (s != UINT32_MAX && member[s] && !done[s]) ++d;
      return d;
    };
    std::vector<uint32_t> tour{0};
    done[0] = 1;
    size_t left = members.size() - 1;
    uint32_t cur = 0;
    while (left > 0) {
      uint32_t next = UINT32_MAX;
      uint32_t sa = succ_a[cur], sb = succ_b[cur];
      auto ok = [&](uint32_t s) {
        return s != UINT32_MAX && member[s] && !done[s] && std::isfinite(in.StepEnergy(cur, s));
      };
      if (sa == sb && ok(sa)) {
        next = sa;  // a common edge
      } else {
        int best = 1 << 30;
        for (uint32_t s : {sa, sb}) {
          if (!ok(s)) continue;
          int d = remaining_degree(s);
          if (d < best || (d == best && (rng() & 1ull))) best = d, next = s;
        }
      }
      if (next == UINT32_MAX) {
        // Adjacency-aware fallback: the cheapest graph edge to a child viewpoint not yet placed.
        double best = std::numeric_limits<double>::infinity();
        for (uint64_t e = in.out_ptr[cur]; e < in.out_ptr[cur + 1]; ++e) {
          uint32_t s = in.out_dst[e];
          if (member[s] && !done[s] && in.out_energy[e] < best) best = in.out_energy[e], next = s;
        }
      }
      if (next == UINT32_MAX) break;  // the rest are dropped; the repair restores coverage
      done[next] = 1;
      tour.push_back(next);
      cur = next;
      --left;
    }
    while (tour.size() > 1 && !std::isfinite(in.StepEnergy(tour.back(), 0))) tour.pop_back();
    Individual child;
    child.tour = tour;
    child.mask.resize(tour.size());
    for (size_t i = 0; i < tour.size(); ++i) {
      uint32_t k = tour[i];
      uint64_t common = mask_a[k] & mask_b[k], either = mask_a[k] | mask_b[k];
      uint64_t m = common;
      uint64_t other = either & ~common;
      while (other) {
        uint64_t bit = other & (~other + 1);
        other &= other - 1;
        if (rng() & 1ull) m |= bit;
      }
      if (m == 0 && either) m = 1ull << RandomBit(either, rng);
      child.mask[i] = m;
    }
    return child;
  }

  // Node replacement (p_sel of the tour) and orientation mutation (p_sel of the viewpoints).
  void Mutate(Work& w, Rng& rng) {
    const auto& t = w.tour();
    int count = std::max(1, static_cast<int>(std::lround(opt.p_select * static_cast<double>(t.size() - 1))));
    for (int c = 0; c < count && w.tour().size() > 1; ++c) {
      const auto& tour = w.tour();
      size_t p = 1 + rng() % (tour.size() - 1);
      uint32_t k = tour[p];
      if (in.mandatory[k]) continue;
      uint32_t pred = tour[p - 1], succ = tour[(p + 1) % tour.size()];
      std::vector<uint32_t> options;
      for (uint64_t e = in.out_ptr[pred]; e < in.out_ptr[pred + 1]; ++e) {
        uint32_t u = in.out_dst[e];
        if (u == k || w.OnTour(u) || !in.usable[u] || !helpers.seeing_dirs[u]) continue;
        if (std::isfinite(in.StepEnergy(u, succ))) options.push_back(u);
      }
      if (options.empty()) continue;
      uint32_t u = options[rng() % options.size()];
      w.RemoveViewpoint(k);
      w.InsertAt(u, p);
      uint64_t m = RandomDirections(helpers.seeing_dirs[u], rng);
      while (m) {
        w.AddPhoto(u, static_cast<uint32_t>(__builtin_ctzll(m)));
        m &= m - 1;
      }
    }
    for (int c = 0; c < count && w.tour().size() > 1; ++c) {
      const auto& tour = w.tour();
      uint32_t k = tour[1 + rng() % (tour.size() - 1)];
      uint64_t m = w.Mask(k);
      while (m) {
        w.RemovePhoto(k, static_cast<uint32_t>(__builtin_ctzll(m)));
        m &= m - 1;
      }
      m = RandomDirections(helpers.seeing_dirs[k], rng);
      while (m) {
        w.AddPhoto(k, static_cast<uint32_t>(__builtin_ctzll(m)));
        m &= m - 1;
      }
    }
  }

  Individual Offspring(const Individual& a, const Individual& b, Rng& rng) {
    Work& w = works.local();
    if (std::uniform_real_distribution<double>(0, 1)(rng) < opt.p_crossover) {
      w.Load(Crossover(a, b, rng));
      w.TourLocalSearch();  // the LK-style refinement
    } else {
      w.Load(a);
    }
    if (std::uniform_real_distribution<double>(0, 1)(rng) < opt.p_mutation) Mutate(w, rng);
    w.Repair(&rng);
    w.ClearLog();
    w.TourLocalSearch();
    if (additions()) Improve(w, rng);
    return w.Export();
  }

  // Large-neighbourhood step: remove a tour segment or a random set, repair, improve.
  Individual Lns(const Individual& base, Rng& rng) {
    if (OutOfTime()) return base;
    Work& w = works.local();
    w.Load(base);
    const auto& t = w.tour();
    if (t.size() > 2) {
      size_t s = t.size() - 1;
      size_t len = 1 + rng() % std::max<size_t>(1, std::min<size_t>({s, 2 + s / 5, 25}));
      std::vector<uint32_t> victims;
      if (rng() & 1ull) {
        size_t start = 1 + rng() % s;
        for (size_t i = 0; i < len; ++i) victims.push_back(t[1 + (start - 1 + i) % s]);
      } else {
        for (size_t i = 0; i < len; ++i) victims.push_back(t[1 + rng() % s]);
      }
      for (uint32_t k : victims) {
        if (!w.OnTour(k) || in.mandatory[k]) continue;
        if (std::isfinite(w.RemovalDelta(k))) w.RemoveViewpoint(k);
      }
    }
    // Also drop a few photos so the covering is re-chosen.
    for (uint32_t k : std::vector<uint32_t>(w.tour())) {
      uint64_t m = w.Mask(k);
      if (__builtin_popcountll(m) > 1 && (rng() % 4 == 0)) w.RemovePhoto(k, RandomBit(m, rng));
    }
    w.Repair(&rng);
    w.ClearLog();
    w.TourLocalSearch();
    Improve(w, rng);
    return w.Export();
  }

  SolveResult Run() {
    SolveResult result;
    const int N = std::max(2, opt.population);
    std::vector<Individual> pop(N);
    if (opt.seed_greedy) {
      Work& w = works.local();
      GreedyOptions greedy;
      greedy.deadline = &deadline;
      w.Load(FromSolution(RunGreedy(in, greedy).solution));
      Rng rng = MakeRng(opt.seed, 0, UINT64_MAX);
      if (additions()) Improve(w, rng);
      greedy_seed = w.Export();
    }
    tbb::parallel_for(0, N, [&](int i) {
      // Under a time limit, individuals not started in time are copies of the first (only then
      // do results depend on timing).
      if (i > 0 && opt.time_limit_s > 0 && Since(t0) >= 0.5 * opt.time_limit_s) return;
      pop[i] = Initial(static_cast<uint64_t>(i));
    });
    if (opt.seed_greedy) pop[N - 1] = greedy_seed;
    for (int i = 1; i < N; ++i)
      if (pop[i].tour.empty()) pop[i] = pop[0];
    auto better = [](const Individual& x, const Individual& y) { return x.penalized < y.penalized; };
    auto best_of = [&](const std::vector<Individual>& v) {
      size_t b = 0;
      for (size_t i = 1; i < v.size(); ++i)
        if (v[i].penalized < v[b].penalized) b = i;
      return b;
    };
    Individual best = pop[best_of(pop)];
    int stale = 0, generations_done = 0;
    result.status = "generations";
    auto record = [&](int g) {
      double mean = 0;
      for (const auto& ind : pop) mean += ind.penalized;
      mean /= static_cast<double>(pop.size());
      result.history.insert(result.history.end(),
                            {static_cast<double>(g), best.penalized, mean, RecordedSeconds(Since(t0))});
    };
    record(0);
    // A large tour gets the final polish: the generations stop earlier to leave it time.
    const bool polish = opt.tour_kicks > 0 && best.tour.size() >= Work::kLargeTour;
    if (polish && opt.time_limit_s > 0 && !OutOfTime())
      deadline.MoveTo(t0 + std::chrono::duration_cast<Clock::duration>(
                               std::chrono::duration<double>(kPolishShare * opt.time_limit_s)));
    for (int g = 1; g <= opt.generations; ++g) {
      // Rank-based mating pool (linear ranking, sampling with replacement).
      std::vector<int> order(N);
      std::iota(order.begin(), order.end(), 0);
      std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return better(pop[x], pop[y]); });
      std::vector<double> cumulative(N);
      double total = 0;
      for (int r = 0; r < N; ++r) cumulative[r] = (total += static_cast<double>(N - r));
      Rng main = MakeRng(opt.seed, static_cast<uint64_t>(g), UINT64_MAX);
      std::vector<int> pool(N);
      for (int i = 0; i < N; ++i) {
        double u = std::uniform_real_distribution<double>(0, total)(main);
        int r = static_cast<int>(std::lower_bound(cumulative.begin(), cumulative.end(), u) - cumulative.begin());
        pool[i] = order[std::min(r, N - 1)];
      }
      std::vector<Individual> children(N);
      tbb::parallel_for(0, N, [&](int c) {
        Rng rng = MakeRng(opt.seed, static_cast<uint64_t>(g), static_cast<uint64_t>(c));
        if (c > 0 && OutOfTime()) {
          children[c] = pop[pool[c]];  // out of time: no new offspring
          return;
        }
        int x = pool[rng() % N], y = pool[rng() % N];
        for (int tries = 0; tries < 8 && y == x; ++tries) y = pool[rng() % N];
        children[c] = Offspring(pop[x], pop[y], rng);
      });
      // Elitism: the best `elite` parents survive; the rest are the best of the offspring.
      std::vector<Individual> next;
      next.reserve(N);
      for (int r = 0; r < std::min(opt.elite, N); ++r) next.push_back(pop[order[r]]);
      std::vector<int> corder(N);
      std::iota(corder.begin(), corder.end(), 0);
      std::stable_sort(corder.begin(), corder.end(),
                       [&](int x, int y) { return better(children[x], children[y]); });
      for (int r = 0; static_cast<int>(next.size()) < N; ++r) next.push_back(std::move(children[corder[r]]));
      pop = std::move(next);
      if (opt.lns_steps > 0) {
        const Individual base = pop[best_of(pop)];
        std::vector<Individual> tries(opt.lns_steps);
        tbb::parallel_for(0, opt.lns_steps, [&](int s) {
          Rng rng = MakeRng(opt.seed ^ 0x4c4e53ull, static_cast<uint64_t>(g), static_cast<uint64_t>(s));
          tries[s] = Lns(base, rng);
        });
        size_t b = best_of(tries);
        if (tries[b].penalized < base.penalized - 1e-12) {
          // Replace the worst individual.
          size_t worst = 0;
          for (size_t i = 1; i < pop.size(); ++i)
            if (pop[i].penalized > pop[worst].penalized) worst = i;
          pop[worst] = tries[b];
        }
      }
      const Individual& gen_best = pop[best_of(pop)];
      if (gen_best.penalized < best.penalized - 1e-12) {
        best = gen_best;
        stale = 0;
      } else {
        ++stale;
      }
      generations_done = g;
      record(g);
      if (opt.restart_after > 0 && stale > 0 && stale % opt.restart_after == 0) {
        // Restart: keep the best, rebuild the others from fresh random streams.
        tbb::parallel_for(1, N, [&](int i) {
          if (OutOfTime()) return;  // out of time: the individual stays
          pop[i] = Initial(static_cast<uint64_t>(g) * 1000003ull + static_cast<uint64_t>(i));
        });
        pop[0] = best;
      }
      if (opt.stagnation > 0 && stale >= opt.stagnation) {
        result.status = "stagnation";
        break;
      }
      if (OutOfTime()) {
        result.status = "time_limit";
        break;
      }
    }
    Work& w = works.local();
    if (polish) {
      // The final tour polish: the iterated scalable tour search on the best individual's tour
      // (same stops and photos), kept when it ranks better (with a limited battery: by the
      // optimal split's F). Under a time limit it ends by the usual deadline.
      Deadline until = DeadlineOf(opt, t0);
      w.set_deadline(&until);
      w.Load(best);
      Rng rng = MakeRng(opt.seed, 0x706f6c697368ull, 0);
      // Without a limit 20 kicks per stop; under one, kicks until the deadline (at most the cap).
      const int kicks = opt.time_limit_s > 0 ? kPolishKicksMax
                                             : static_cast<int>(std::min<size_t>(
                                                   kPolishKicksMax, static_cast<size_t>(kPolishKicksPerStop) * best.tour.size()));
      w.TourKicks(rng, kicks);
      Individual polished = w.Export();
      w.set_deadline(&deadline);
      if (polished.penalized < best.penalized - 1e-12) {
        best = std::move(polished);
        record(generations_done + 1);  // one more history row: the polish
      }
    }
    w.Load(best);
    result.solution = w.ToSolution();
    result.internal_fitness = best.fitness;
    // The giant tour closed through the start, before any split (the unlimited plan's E).
    result.stats["giant_tour_energy_j"] = w.energy() + in.hover_j_per_photo * static_cast<double>(w.photos());
    result.stats["generations"] = generations_done;
    result.stats["population"] = N;
    double seconds = Since(t0);
    result.stats["generations_per_second"] =
        ReproducibleMode() ? 0 : (seconds > 0 ? generations_done / seconds : 0);
    return result;
  }
};

}  // namespace

GaOptions GaPreset(const std::string& preset) {
  GaOptions o;
  if (preset == "paper") return o;
  if (preset != "default") throw UsageError("--preset: unknown preset '" + preset + "', expected default or paper");
  o.population = 8;
  o.generations = 300;
  o.elite = 2;
  o.p_mutation = 0.2;
  o.ls_photos = o.ls_swaps = o.ls_viewpoints = true;
  o.lns_steps = 4;
  o.stagnation = 40;
  o.restart_after = 15;
  o.seed_greedy = true;
  o.tour_kicks = 200;
  return o;
}

SolveResult RunGa(const Instance& instance, const GaOptions& options) {
  Ga ga(instance, options);
  return ga.Run();
}

SolveResult RunGreedy(const Instance& in, const GreedyOptions& options) {
  auto t0 = Clock::now();
  Helpers helpers(in, 10);
  Work w(helpers);
  w.set_deadline(options.deadline);
  Individual empty;
  empty.tour = {0};
  empty.mask = {0};
  w.Load(empty);
  const uint32_t A = in.num_directions;
  // 1. Greedy set multicover over the poses of usable viewpoints (lazy: scores only fall).
  auto score = [&](uint32_t p) { return 1e3 * w.DeficitHelp(p) + w.CoverageGain(p) / in.C_max; };
  std::priority_queue<std::pair<double, uint32_t>> queue;
  for (uint32_t k : helpers.usable_list) {
    uint64_t m = helpers.seeing_dirs[k];
    while (m) {
      uint32_t a = static_cast<uint32_t>(__builtin_ctzll(m));
      m &= m - 1;
      uint32_t p = k * A + a;
      if (w.DeficitHelp(p) > 0) queue.push({score(p), p});
    }
  }
  size_t polled = 0;
  while (w.deficit() > 0 && !queue.empty()) {
    if ((polled++ & 1023) == 0 && w.OutOfTime()) break;
    auto [s, p] = queue.top();
    queue.pop();
    if (w.Mask(p / A) >> (p % A) & 1ull) continue;
    if (w.DeficitHelp(p) == 0) continue;
    double now = score(p);
    if (!queue.empty() && now < queue.top().first - 1e-12) {
      queue.push({now, p});
      continue;
    }
    w.AddPhoto(p / A, p % A);
  }
  // 2. The tour: mandatory viewpoints, then every viewpoint with photos at its cheapest position.
  std::vector<uint32_t> pending;
  for (uint32_t k = 1; k < in.num_viewpoints; ++k)
    if (w.Mask(k) || in.mandatory[k]) pending.push_back(k);
  std::stable_partition(pending.begin(), pending.end(), [&](uint32_t k) { return in.mandatory[k] != 0; });
  for (int round = 0; round < 50 && !pending.empty(); ++round) {
    std::vector<uint32_t> later;
    for (uint32_t k : pending) {
      size_t at;
      if (w.OnTour(k)) continue;
      if ((polled++ & 255) == 0 && w.OutOfTime()) {
        later.push_back(k);
        continue;
      }
      if (std::isfinite(w.CheapestInsertion(k, &at))) w.InsertAt(k, at);
      else later.push_back(k);
    }
    if (later.size() == pending.size()) {
      // Stuck: join the rest through paths of unvisited viewpoints.
      later.clear();
      for (uint32_t k : pending)
        if (!w.OnTour(k) && (w.OutOfTime() || !w.InsertAnyhow(k))) later.push_back(k);
      pending = later;
      break;
    }
    pending = later;
  }
  for (uint32_t k : pending) {  // never placed: give their photos back, the repair re-covers
    uint64_t m = w.Mask(k);
    while (m) {
      w.RemovePhoto(k, static_cast<uint32_t>(__builtin_ctzll(m)));
      m &= m - 1;
    }
  }
  w.Repair(nullptr);
  w.ClearLog();
  if (options.tour_local_search) w.TourLocalSearch();
  if (options.improve_photos) w.PhotoLocalSearch();
  w.ClearLog();
  SolveResult result;
  result.solution = w.ToSolution();
  result.internal_fitness = w.Fitness();
  result.stats["giant_tour_energy_j"] = w.energy() + in.hover_j_per_photo * static_cast<double>(w.photos());
  result.status = "ok";
  result.stats["seconds"] = RecordedSeconds(Since(t0));
  return result;
}

}  // namespace viewtour
