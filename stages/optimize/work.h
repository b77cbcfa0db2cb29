// The working state the heuristics edit: a tour with positions, a direction mask per viewpoint,
// per-sample view counts and per (sample, hemisphere point) cover counts, so that adding or
// removing a photo costs only the length of its pose's coverage list (delta evaluation). Every
// edit is logged so a tentative move can be rolled back exactly.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <random>
#include <unordered_map>
#include <vector>

#include "common/instance.h"

namespace viewtour {

using Rng = std::mt19937_64;

// A stream seeded from (seed, a, b): per-individual streams that do not depend on scheduling.
Rng MakeRng(uint64_t seed, uint64_t a, uint64_t b);

// A wall-clock deadline that the long loops poll (the GA's time_limit). A default-constructed one
// never expires and never reads the clock, so runs without a limit take exactly the same steps.
// Once it has expired it stays expired (the flag is shared by the threads polling it).
class Deadline {
 public:
  using Clock = std::chrono::steady_clock;
  Deadline() = default;
  explicit Deadline(Clock::time_point at) : set_(true), at_(at) {}
  bool Expired() const {
    if (!set_) return false;
    if (hit_.load(std::memory_order_relaxed)) return true;
    if (Clock::now() < at_) return false;
    hit_.store(true, std::memory_order_relaxed);
    return true;
  }
  bool set() const { return set_; }
  // Moves the deadline (only while no thread polls it).
  void MoveTo(Clock::time_point at) {
    set_ = true;
    at_ = at;
  }

 private:
  bool set_ = false;
  Clock::time_point at_{};
  mutable std::atomic<bool> hit_{false};
};

// Static helpers built once per instance.
struct Helpers {
  const Instance* in = nullptr;
  std::vector<uint64_t> seeing_dirs;   // n: directions whose pose sees at least one sample
  std::vector<std::vector<uint32_t>> out_nbr;  // n: cheapest out-neighbours (usable), by energy
  std::vector<std::vector<uint32_t>> in_nbr;   // n: cheapest in-neighbours (usable)
  std::vector<uint32_t> usable_list;            // usable viewpoints
  // Limited battery: rank individuals by the energy of their optimal sortie split (true, the
  // joint search) or by the closed giant tour, split once at the end (false: post-hoc).
  bool split_in_search = true;
  explicit Helpers(const Instance& instance, int neighbours);
};

// An individual: tour order (tour[0] = 0) and the direction mask at each tour position.
struct Individual {
  std::vector<uint32_t> tour;
  std::vector<uint64_t> mask;
  double fitness = 0;    // F (with a limited battery: of the optimal sortie split)
  double penalized = 0;  // F + a penalty per missing view (infeasible ones rank last)
  long long deficit = 0;
};

// The individual of a solution: its tour, and a direction mask per stop from its photos.
Individual FromSolution(const Solution& solution);

class Work {
 public:
  explicit Work(const Helpers& helpers);

  void Load(const Individual& ind);   // resets everything
  Individual Export() const;
  Solution ToSolution() const;

  // Edits (logged).
  void AddPhoto(uint32_t k, uint32_t a);
  void RemovePhoto(uint32_t k, uint32_t a);
  void InsertAt(uint32_t k, size_t position);  // before tour[position] (position == size: at the end)
  void RemoveViewpoint(uint32_t k);            // with all its photos
  size_t Checkpoint() const { return log_.size(); }
  void Rollback(size_t checkpoint);
  void ClearLog() { log_.clear(); }

  // Figures. Fitness() is the running one the moves compare: the giant tour closed through the
  // start (steps without an edge cost a landing and take-off at the best home) plus hover per
  // photo; with an unlimited battery it is F exactly. SplitFitness() is F of the optimal sortie
  // split (SplitTour), the one individuals are ranked by.
  double Fitness() const;
  double SplitFitness(SortieSplit* split = nullptr) const;
  // The giant tour is a cycle through the start; its split reads it from the stop after the
  // start. Export() of a limited-battery, joint-split individual also tries kRotations other
  // places to open the cycle and keeps the rotation whose split is cheapest.
  static constexpr int kRotations = 16;
  double Penalized() const;
  long long deficit() const { return deficit_; }
  double energy() const { return energy_; }
  double coverage() const { return coverage_; }
  long long photos() const { return photos_; }
  bool OnTour(uint32_t k) const { return pos_[k] >= 0; }
  uint64_t Mask(uint32_t k) const { return mask_[k]; }
  const std::vector<uint32_t>& tour() const { return tour_; }
  int count(uint32_t l) const { return count_[l]; }

  // Deltas without editing.
  double CoverageGain(uint32_t pose) const;      // weighted coverage a new photo adds
  double CoverageLoss(uint32_t pose) const;      // weighted coverage lost by removing a photo
  double CoverageAtCount(uint32_t pose, uint16_t count) const;
  int DeficitHelp(uint32_t pose) const;          // missing views a new photo supplies
  bool RemovalKeepsFeasible(uint32_t pose) const;  // no constrained sample drops below kappa
  // Cheapest insertion of k: energy delta and position (SIZE_MAX when no position has both edges).
  double CheapestInsertion(uint32_t k, size_t* position) const;
  // When no cheap insertion exists: replace a tour step u -> w by u ~> k ~> w through unvisited
  // viewpoints (cheapest paths, Dijkstra both ways; a direct edge counts as a path). Returns the
  // energy delta; *path = the new stops in flight order (k among them), inserted at *position.
  // Inf when there is none.
  double PathInsertion(uint32_t k, std::vector<uint32_t>* path, size_t* position) const;
  // Dijkstra from k over unvisited usable viewpoints (backward: along in-edges, so distances are
  // to k); tour stops are reached but not passed, nor are the viewpoints in `avoid`.
  // Node -> (distance, next node towards k).
  using Reached = std::unordered_map<uint32_t, std::pair<double, uint32_t>>;
  Reached Reach(uint32_t k, bool backward, const std::vector<uint32_t>* avoid = nullptr) const;
  // Inserts k (cheapest position, else through a path whose new stops get their best photo).
  // Returns false when k cannot join the tour.
  bool InsertAnyhow(uint32_t k);
  // Energy delta of removing k (inf when pred -> succ is not an edge).
  double RemovalDelta(uint32_t k) const;

  // Operators.
  // Coverage repair (the paper's): mandatory viewpoints and photo-less viewpoints first, then for
  // each under-covered sample add a direction at a visited viewpoint, else insert the
  // cheapest-energy viewpoint that can see it. `rng` randomizes the sample order (may be null).
  void Repair(Rng* rng, bool allow_insert = true);
  // Tour local search: or-opt (segments 1-3), or-3opt segment swap without reversal, 2-opt with
  // the reversed segment's cost from prefix sums. Returns true if the tour changed. Tours of
  // kLargeTour stops or more take the scalable search, shorter ones the classic one.
  bool TourLocalSearch();
  // Iterated tour local search: `kicks` random double bridges (segment swaps without reversal),
  // each followed by the local search, kept when the energy falls. Clears the log. Tours of
  // kLargeTour stops or more take the scalable kicks.
  bool TourKicks(Rng& rng, int kicks);
  static constexpr size_t kLargeTour = 200;
  // The classic search: first improvement scanning the tour from the start, the tour rebuilt
  // after each move, at most 100 moves (O(s) per move, O(s * neighbours^2) per scan).
  bool TourLocalSearchClassic();
  // The scalable search (docs/optimize.md "Tours with thousands of stops"): a queue of stops
  // with don't-look bits (a stop is looked at again only when an edge at it or at a neighbour of
  // its moves changed); per stop or-opt of segments of 1-3 stops (either orientation, before a
  // cheap in-neighbour or after a cheap out-neighbour), 2-opt with the reversed segment's cost
  // from lazily extended prefix sums, and or-3opt segment swaps under the positive-gain rule;
  // moves are applied in place (rotate / reverse of the affected range). Runs to a local optimum.
  bool TourLocalSearchScalable();
  // Iterated scalable search: each kick (`kicks` = kicks tried) is a double bridge of two short
  // adjacent segments (1-50 stops) at a random place whose new steps are finite, followed by the queue-driven search from the kick's stops only,
  // undone exactly unless the energy fell. A kick costs about its neighbourhood, not the tour.
  bool TourKicksScalable(Rng& rng, int kicks);
  long long tour_moves() const { return ts_.moves; }  // moves applied by the scalable search
  long long tour_kicks() const { return ts_.kicks; }  // kicks tried by the scalable kicks
  // Photo moves: drop redundant photos and add improving ones until no change.
  bool PhotoLocalSearch();
  // Add-then-drop swaps over the poses at visited viewpoints.
  bool SwapLocalSearch(Rng& rng, int max_tries);
  // Viewpoint removal / insertion with exact deltas; candidates from neighbour lists.
  bool ViewpointLocalSearch(Rng& rng, int max_tries);
  // Drops redundant photos among `poses` when that lowers F (viewpoints left empty are removed).
  void DropRedundant(const std::vector<uint32_t>& poses);

  const Helpers& helpers() const { return h_; }
  // The deadline the operators poll (null: none). An operator that meets an expired deadline
  // stops early and leaves a consistent state (figures exact for what it has done so far).
  void set_deadline(const Deadline* deadline) { deadline_ = deadline; }
  bool OutOfTime() const { return deadline_ != nullptr && deadline_->Expired(); }
  // Faster swap search (stamped overlap lists, unremovable photos skipped before scoring).
  // Same moves, same results; off only for the benchmark's ablation.
  void set_fast_swaps(bool on) { fast_swaps_ = on; }

 private:
  enum Op : uint8_t { kAdd, kRemove, kInsert, kErase };
  struct Entry {
    Op op;
    uint32_t a, b;  // pose, or viewpoint and position
  };
  void AddPose(uint32_t pose, bool log);
  void RemovePose(uint32_t pose, bool log);
  void InsertRaw(uint32_t k, size_t position, bool log);
  void EraseRaw(uint32_t k, bool log);
  void RebuildPositions();
  double Edge(uint32_t i, uint32_t j) const { return in_.StepEnergy(i, j); }
  double CutEnergy(uint32_t i, uint32_t j) const;
  double BestAddScore(uint32_t pose) const;
  uint32_t BestDirection(uint32_t k) const;
  double RecomputeEnergy() const;
  // Selected poses other than q (and not at skip_viewpoint) sharing a sample with pose q,
  // ascending.
  void CollectOverlap(uint32_t q, uint32_t skip_viewpoint, std::vector<uint32_t>* out);

  const Helpers& h_;
  const Instance& in_;
  std::vector<uint32_t> tour_;
  std::vector<int32_t> pos_;
  std::vector<uint64_t> mask_;
  std::vector<uint16_t> count_;    // views per sample
  std::vector<uint16_t> hcount_;   // m * K cover counts
  double energy_ = 0, coverage_ = 0;
  long long photos_ = 0, deficit_ = 0;
  std::vector<Entry> log_;
  std::vector<uint32_t> touched_;
  bool fast_swaps_ = true;
  const Deadline* deadline_ = nullptr;
  // Scratch of the scalable tour search.
  struct TourScratch {
    std::vector<uint32_t> queue;
    size_t head = 0;
    std::vector<uint8_t> queued;         // n
    // Prefix sums over positions of the steps forward (0), reversed (1) and of reversed steps
    // without an edge (2): value(r) = base[c][r] + the Fenwick tree's prefix at r, so that a move
    // over positions lo..hi costs O((hi - lo) log s) (the steps after hi only shift).
    std::vector<double> base[3], fen[3], add[3];  // add: the Fenwick trees' point values
    double pending[3] = {0, 0, 0};       // values at hi + 1 before the move in progress
    long long refreshes = 0;
    // Direct-mapped cache of step energies (exact values; the CSR lookup is a binary search).
    std::vector<std::pair<uint64_t, double>> cache;
    bool logging = false;                // record ranges for an exact undo (kicks)
    std::vector<std::pair<size_t, size_t>> undo;  // (first position, offset into undo_values)
    std::vector<uint32_t> undo_values;
    std::vector<size_t> undo_len;
    long long moves = 0;
    long long kicks = 0;  // kicks tried (their new steps finite)
  } ts_;
  void TsBegin();
  void TsPush(uint32_t k);
  void TsRebuild();
  double TsEdge(uint32_t i, uint32_t j);
  double TsValue(int c, size_t r) const;
  void TsNext(size_t hi, double out[3]) const;
  void TsRefresh(size_t lo, size_t hi, const double old_next[3]);
  void TsSave(size_t lo, size_t hi);
  void TsPositions(size_t lo, size_t hi);
  void TsUndo();
  bool TsImprove(uint32_t a);
  void TsRun();
  std::vector<uint32_t> pose_stamp_;
  uint32_t stamp_ = 0;  // viewpoints with a nonzero mask (for Load resets)
};

}  // namespace viewtour
