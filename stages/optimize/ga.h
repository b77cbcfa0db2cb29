// The heuristic solvers of SPEC §2.6: the paper's dual-layer GA (`ga`) with switchable
// additions, and the sequential baseline (`greedy`). Both report through Evaluate().
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/instance.h"

namespace viewtour {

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
  double time_limit_s = 0;     // wall-clock limit (0: none); stops after a full generation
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

struct GreedyOptions {
  bool tour_local_search = true;
  bool improve_photos = true;  // add photos with a negative F delta after the multicover
};
SolveResult RunGreedy(const Instance& instance, const GreedyOptions& options = {});

}  // namespace viewtour
