// The heuristic solvers of SPEC §2.6: the paper's dual-layer GA (`ga`) with switchable
// additions, and the sequential baseline (`greedy`). Both report through Evaluate().
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/instance.h"

namespace viewtour {

class Deadline;  // stages/optimize/work.h

struct GaOptions {
  // The paper's parameters (Table II).
  int population = 100;       // N
  int generations = 300;      // G
  double p_crossover = 0.6;   // p_c
  double p_mutation = 0.05;   // p_m (per offspring)
  double p_select = 0.02;     // p_sel: share of tour viewpoints replaced / re-oriented
  int elite = 2;              // individuals copied unchanged into the next generation
  // Additions of the default preset (all off = the paper's algorithm).
  bool ls_photos = false;      // drop redundant photos, add improving photos
  bool ls_swaps = false;       // add-one-then-drop swaps (1-for-1, 2-for-1)
  bool ls_viewpoints = false;  // remove / insert viewpoints with exact deltas
  int lns_steps = 0;           // large-neighbourhood steps on the best individual per generation
  int stagnation = 0;          // stop after this many generations without improvement (0: never)
  int restart_after = 0;       // re-seed all but the best after this many stale generations (0: never)
  // Wall-clock limit (0: none). A deadline at kTimeLimitShare of it that every long loop polls
  // (repair, local searches, LNS, kicks, the greedy seed, restarts), so the GA returns its best
  // within the limit at any instance size; the limit's clock starts at clock_start (default:
  // when RunGa is called; a stage may pass its own start so that loading counts too).
  double time_limit_s = 0;
  std::chrono::steady_clock::time_point clock_start{};
  bool seed_greedy = false;    // put the greedy baseline's solution into the initial population
  int tour_kicks = 0;          // double-bridge kicks of the iterated tour search per improved individual
  bool fast_swaps = true;      // faster overlap lists in the swap search (same results; speed only)
  int neighbours = 10;         // neighbour-list length for tour moves
  // Limited battery: rank by the optimal sortie split (joint) or split the best once (post-hoc).
  bool split_in_search = true;
  uint64_t seed = 1;
};

// Sets the preset's fields: "paper" = Table II and nothing added; "default" = every addition on
// with a smaller population.
GaOptions GaPreset(const std::string& preset);

struct SolveResult {
  Solution solution;
  std::vector<double> history;  // G by 4: generation, best F, mean F, seconds
  std::map<std::string, double> stats;
  std::string status;           // "ok", "time_limit", "stagnation", "generations"
  double internal_fitness = 0;  // F as the solver's running figures computed it (checked in tests)
};

SolveResult RunGa(const Instance& instance, const GaOptions& options);

// The share of time_limit_s at which the GA's deadline falls (the rest: building the solution).
constexpr double kTimeLimitShare = 0.98;
// Tours of Work::kLargeTour stops or more (with tour_kicks > 0): the generations end at this
// share of the limit and the rest goes to the final tour polish of the best individual
// (without a limit kPolishKicksPerStop kicks per stop, at most kPolishKicksMax; under one
// kPolishKicksMax kicks or until the deadline).
constexpr double kPolishShare = 0.85;
constexpr int kPolishKicksPerStop = 20;
constexpr int kPolishKicksMax = 100000;

struct GreedyOptions {
  const Deadline* deadline = nullptr;  // polled by the loops (null: none)
  bool tour_local_search = true;
  bool improve_photos = true;  // add photos with a negative F delta after the multicover
};
SolveResult RunGreedy(const Instance& instance, const GreedyOptions& options = {});

}  // namespace viewtour
