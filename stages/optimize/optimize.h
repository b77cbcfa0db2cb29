// Stage optimize as a function: the options registry, the run, and --evaluate.
#pragma once

#include <string>

#include "common/artifacts.h"
#include "common/instance.h"
#include "common/options.h"

namespace viewtour {

constexpr const char* kOptimizeVersion = "0.2.0";

// Declares every option of viewtour-optimize (solver, preset, seed, GA parameters, switches).
void AddOptimizeOptions(Options& options);

// Runs the chosen solver on `instance` and returns the solution artifact's content (every field
// of SPEC §3 filled from Evaluate()). `options` as declared by AddOptimizeOptions.
SolutionData SolveInstance(const Instance& instance, const Options& options);

// The sortie budget and hover cost in force (SPEC §2.7): the drone options, except for the
// single-tour solvers (--preset paper, mip, bound), which plan §2.5's tour and refuse (exit 2) an
// explicit battery or hover power.
SortieParams ResolveSorties(const Options& options);

// The whole stage: load and check the instance, solve, write --output (or re-check --evaluate).
void RunOptimize(const Options& options);

// Re-checks a solution file against an instance; prints figures and violations to stdout.
// Returns the evaluation.
Evaluation EvaluateSolutionFile(const Instance& instance, const std::string& solution_path);

}  // namespace viewtour
