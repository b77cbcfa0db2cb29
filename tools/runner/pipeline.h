// pipeline.yaml: datasets, per-stage options, the shared camera and drone blocks and the executor
// settings
// (docs/runner.md is the reference). Parsing checks every key: unknown keys fail with the key's
// path and line ("pipeline.yaml:12: optimize.tim_limit: unknown option ...").
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace viewtour::runner {

// The pipeline's stages in execution order (a topological order of their input roles).
const std::vector<std::string>& StageOrder();
// The file (or folder, for export) a stage writes inside its cache entry: "surface.h5",
// "solution.h5", "export". An input role names the stage whose output stem equals it.
std::string OutputName(const std::string& stage);
bool OutputIsFolder(const std::string& stage);
// The stage producing the artifact an input role names ("solution" -> "optimize"); empty for
// "mesh" (the dataset's own file) and unknown roles.
std::string StageForRole(const std::string& role);

// One value from the pipeline file or --set, with where it came from (for error messages).
struct SourcedValue {
  nlohmann::json value;  // YAML converted to JSON without a schema (numbers, bools, strings, ...)
  std::string where;     // "pipeline.yaml:12" or "--set"
  std::string key_path;  // "datasets[1].surface.scale"
};
using OptionBlock = std::map<std::string, SourcedValue>;  // option name -> value

struct Dataset {
  std::string name;
  std::string mesh;  // absolute path(s): a file, folder or glob, or a comma-separated list (common/mesh_files.h)
  std::string where;
  OptionBlock camera;                       // per-dataset camera overrides
  OptionBlock drone;                        // per-dataset drone overrides
  std::map<std::string, OptionBlock> stage; // per-dataset stage overrides
};

struct SlurmStageSettings {
  std::optional<std::string> partition, account, time, mem, qos;
  std::optional<int> cpus;
  std::vector<std::string> extra_args;  // passed to sbatch as they are
};

struct SlurmSettings {
  SlurmStageSettings defaults;
  // Per-stage overrides of the defaults; also "optimize_region", the region tasks of a
  // decomposed optimize (over the optimize settings).
  std::map<std::string, SlurmStageSettings> stage;
  int visibility_chunks = 1;                        // >1: chunk array job + merge job
  int optimize_tasks = 1;  // >1: optimize as an array of region tasks + a merge job (0, 1: one job)
  int optimize_retries = 1;  // a failed region task reruns alone this many times in its job
  int poll_seconds = 5;                             // --wait polling interval
  // The settings of a stage's jobs: defaults, then stage[name]; "optimize_region": defaults,
  // stage["optimize"], stage["optimize_region"].
  SlurmStageSettings For(const std::string& stage_name) const;
};

struct Pipeline {
  std::string file;      // absolute path of pipeline.yaml
  std::string base_dir;  // its folder: relative paths are relative to it
  std::string workdir;   // absolute
  std::string stages_dir;  // where viewtour-<stage> live (empty: next to viewtour)
  std::vector<Dataset> datasets;
  OptionBlock camera;
  OptionBlock drone;                         // SPEC 2.7: shared like camera
  std::map<std::string, OptionBlock> stage;  // stage name -> options
  std::string executor = "local";            // local | slurm
  int jobs = 1;                              // datasets in parallel (local)
  SlurmSettings slurm;
  std::vector<std::string> set_overrides;    // the --set arguments, kept to forward to jobs
};

// Parses `path` and applies `sets` ("stage.option=value", "camera.key=value", "drone.key=value",
// "dataset.stage.option=value", "executor.jobs=2"). Throws InputError with file:line on any
// problem in the file, UsageError on a bad --set. Option names are checked later, against the
// stages' --describe registries (Validate in plan.h).
Pipeline LoadPipeline(const std::string& path, const std::vector<std::string>& sets);

// YAML scalar text -> JSON (null, bool, integer, real, or string), used for --set values too.
nlohmann::json ParseScalarText(const std::string& text);

}  // namespace viewtour::runner
