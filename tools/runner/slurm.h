// The Slurm executor: the same plan as a local run, as sbatch jobs. Each job runs
// `viewtour exec-stage` (the same Engine code as a local run), so cache keys are identical.
#pragma once

#include <string>
#include <vector>

#include "tools/runner/engine.h"

namespace viewtour::runner {

struct SlurmJob {
  std::string dataset;                // the dataset, or "first+N" for an array across datasets
  std::vector<std::string> datasets;  // task i (or tasks i*per_dataset...) runs datasets[i]
  int tasks = 1;                      // >1: an array job
  int per_dataset = 1;                // array tasks per dataset (visibility chunks)
  std::string stage;
  std::string kind;    // "stage", "chunks" (array job) or "merge"
  std::string script;  // file name inside the script folder
  std::string var;     // shell variable holding its job id in submit.sh
  std::vector<std::string> after;  // "afterok:var" / "aftercorr:var" of the jobs it waits for
  std::string reason;  // why it runs
};

struct SlurmPlan {
  std::string dir;  // folder with the job scripts and submit.sh
  std::vector<SlurmJob> jobs;
  std::vector<std::string> skipped_lines;  // "demo surface skipped (up to date)"
};

// Writes the job scripts for every (dataset, stage) that is not up to date and submit.sh, which
// submits them in order and prints "dataset stage kind jobid" lines. Datasets needing the same
// stages share array jobs (task i = dataset i, --dependency=aftercorr between stages); a lone
// dataset gets plain jobs (afterok). With executor.slurm.visibility_chunks > 1, visibility is a
// chunk array job plus a merge job.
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
