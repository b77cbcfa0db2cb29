// The runner's core: cache keys per (dataset, stage), cache-entry checks, running one stage as
// a process into a temporary folder and promoting it atomically. Used by the local executor and
// by the Slurm jobs (`viewtour exec-stage`), so both compute the same keys.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tools/runner/cache.h"
#include "tools/runner/pipeline.h"
#include "tools/runner/plan.h"

namespace viewtour::runner {

struct StageState {
  bool key_known = false;     // all inputs are built, so the key can be computed
  std::string key;            // hex SHA-256
  nlohmann::json material;    // what the key hashes
  std::string unknown_reason; // when !key_known: "upstream surface is not built"
  bool entry_ok = false;      // cache entry for `key` present and intact
  std::string damage;         // entry present but damaged: why
  std::string entry_dir;
  std::string output_path;    // entry_dir/<output name>
  std::string output_sha256;
  std::string linked_key;     // the entry runs/<dataset>/<stage> points at ("" if none)
  nlohmann::json failure;     // runs/<dataset>/<stage>.failed when it is for this key
};

enum class Outcome { kSkipped, kRan, kFailed, kBlocked };

struct StageResult {
  Outcome outcome = Outcome::kBlocked;
  std::string reason;  // why it ran / was skipped / failed
  std::string log;     // the stage log (cache entry, or logs/<dataset>/<stage>.log on failure)
  double seconds = 0;
};

struct ExecOptions {
  bool force = false;
  int threads = 0;                 // >0: --threads when the pipeline does not set it
  std::vector<std::string> extra;  // extra stage arguments (chunk ranges)
};

class Engine {
 public:
  Engine(const Pipeline& pipeline, Catalog& catalog, std::vector<std::string> stages);

  const Pipeline& pipeline() const { return pipeline_; }
  const std::vector<std::string>& stages() const { return stages_; }
  Catalog& catalog() { return catalog_; }
  HashMemo& memo() { return memo_; }
  const Dataset& FindDataset(const std::string& name) const;  // throws UsageError

  // The state of one stage of one dataset, from the inputs' content hashes and the cache.
  // Memoized; Execute() refreshes it. Throws InputError when the mesh is unreadable.
  StageState State(const Dataset& d, const std::string& stage);
  // Why a stage with this state must run ("option time_limit changed (10 -> 20)").
  std::string WhyRun(const Dataset& d, const std::string& stage, const StageState& s);

  // Skips the stage when its entry is intact (unless forced), else runs it and promotes the
  // output. Never throws for a stage failure (returns kFailed with the log).
  StageResult Execute(const Dataset& d, const std::string& stage, const ExecOptions& opt);

  // The stage command line writing to `output` (inputs from the upstream entries).
  std::vector<std::string> StageArgv(const Dataset& d, const std::string& stage,
                                     const std::string& output, const ExecOptions& opt);
  // Promotes a finished temporary folder (holding the output and log.txt) as the entry for
  // `key`, writes status.json and points runs/<dataset>/<stage> at it.
  void Promote(const Dataset& d, const std::string& stage, const StageState& s,
               const std::string& tmp_dir, double seconds, const std::vector<std::string>& argv);
  // Records a failure (log copied to logs/<dataset>/<stage>.log); returns the log path.
  std::string RecordFailure(const Dataset& d, const std::string& stage, const StageState& s,
                            const std::string& tmp_log, int exit_code, const std::string& msg);
  std::string NewTempDir(const std::string& stage, const std::string& key);
  std::string StageDir(const std::string& stage) const;
  std::string RunsDir(const std::string& dataset) const;
  void Invalidate(const Dataset& d, const std::string& stage);

 private:
  Invocation InvocationFor(const Dataset& d, const std::string& stage);
  void Link(const Dataset& d, const std::string& stage, const std::string& key);

  const Pipeline& pipeline_;
  Catalog& catalog_;
  std::vector<std::string> stages_;
  HashMemo memo_;
  std::mutex mutex_;
  std::map<std::string, StageState> states_;  // "dataset/stage"
};

// The last line of a log that mentions an error (or its last line).
std::string ErrorLine(const std::string& log_path);

}  // namespace viewtour::runner
