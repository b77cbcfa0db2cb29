// The Slurm executor: the same plan as a local run, as sbatch jobs. Each job runs
// `viewtour exec-stage` (the same Engine code as a local run), so cache keys are identical.
#pragma once

#include <string>
#include <vector>

#include "tools/runner/engine.h"

namespace viewtour::runner {

struct SlurmJob {
  std::string dataset, stage;
  std::string kind;    // "stage", "chunks" (array job) or "merge"
  std::string script;  // file name inside the script folder
  std::string var;     // shell variable holding its job id in submit.sh
  std::vector<std::string> after;  // vars of the jobs it waits for (afterok)
  std::string reason;  // why it runs
};

struct SlurmPlan {
  std::string dir;  // folder with the job scripts and submit.sh
  std::vector<SlurmJob> jobs;
  std::vector<std::string> skipped_lines;  // "demo surface skipped (up to date)"
};

// Writes one job script per (dataset, stage) that is not up to date (plus chunk array + merge
// jobs for visibility when executor.slurm.visibility_chunks > 1) and submit.sh, which submits
// them in order with --dependency=afterok and prints "dataset stage jobid" lines.
SlurmPlan WriteSlurmScripts(Engine& engine, const std::vector<std::string>& datasets,
                            const std::vector<std::string>& force, const std::string& dir,
                            const std::string& stages_dir_arg);

// Runs submit.sh; with `wait`, polls squeue until the jobs are gone, then reports each stage
// from the cache like a local run. Returns the exit status (0 ok, 1 any failure).
int SubmitAndMaybeWait(Engine& engine, const SlurmPlan& plan, bool wait);

// `viewtour exec-stage`: one stage of one dataset inside a job. chunk >= 0 computes chunk
// `chunk` of `chunks` (visibility), merge_chunks > 0 merges them and promotes the entry.
int ExecStage(Engine& engine, const std::string& dataset, const std::string& stage, bool force,
              int threads, int chunk, int chunks, int merge_chunks);

// Number of rows of an HDF5 dataset (the first dimension); throws InputError.
unsigned long long Hdf5Rows(const std::string& file, const std::string& dataset);

}  // namespace viewtour::runner
