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
  int per_dataset = 1;                // array tasks per dataset (visibility chunks, optimize regions)
  std::string stage;
  std::string kind;    // "stage", "chunks" or "regions" (array jobs) or "merge"
  std::string script;  // file name inside the script folder
  std::string var;     // shell variable holding its job id in submit.sh
  std::vector<std::string> after;  // "afterok:var" / "aftercorr:var" of the jobs it waits for
  std::string reason;  // why it runs
  std::string resources;  // "cpus 2, mem 8G, time 00:30:00" (the #SBATCH requests), or ""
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
// chunk array job plus a merge job; with executor.slurm.optimize_tasks > 1 (and an optimize
// stage declaring region_task and merge_parts), optimize is an array job of region tasks (per
// dataset T tasks, resources from stages.optimize_region) plus a merge job (afterok).
SlurmPlan WriteSlurmScripts(Engine& engine, const std::vector<std::string>& datasets,
                            const std::vector<std::string>& force, const std::string& dir,
                            const std::string& stages_dir_arg);

// Runs submit.sh; with `wait`, polls squeue until the jobs are gone, then reports each stage
// from the cache like a local run. Returns the exit status (0 ok, 1 any failure).
int SubmitAndMaybeWait(Engine& engine, const SlurmPlan& plan, bool wait);

// What one `viewtour exec-stage` call does inside a job.
struct ExecStageRequest {
  std::string dataset, stage;
  bool force = false;
  int threads = 0;
  int chunk = -1, chunks = 0;  // chunk >= 0: visibility chunk `chunk` of `chunks`
  int merge_chunks = 0;        // > 0: merge the visibility chunks, promote the entry
  int region_task = -1, region_tasks = 0;  // >= 0: optimize regions r % region_tasks == region_task
  int retries = 0;             // a failed region task is rerun (alone) this many times
  int merge_parts = 0;         // > 0: merge the optimize parts of that many tasks, promote
};

// `viewtour exec-stage`: one stage of one dataset inside a job (the whole stage, a chunk or
// region task writing into cache/<stage>/.chunks-<key>/, or the merge that promotes the
// entry). Returns the exit status (0 ok, 1 the stage failed, 3 the merge lacks a part).
int ExecStage(Engine& engine, const ExecStageRequest& request);

// Number of rows of an HDF5 dataset (the first dimension); throws InputError.
unsigned long long Hdf5Rows(const std::string& file, const std::string& dataset);

}  // namespace viewtour::runner
