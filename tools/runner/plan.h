// What the runner knows about each stage (from `viewtour-<stage> --describe`, so it links no
// stage code) and the resolved invocation of one stage on one dataset.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tools/runner/pipeline.h"

namespace viewtour::runner {

struct InputRole {
  std::string role;      // "mesh", "surface", ... (the flag name)
  std::string producer;  // the stage writing it; empty for the dataset's mesh
  bool required = true;
};

struct StageDescription {
  std::string stage;    // "surface"
  std::string program;  // "viewtour-surface"
  std::string version;  // "0.1.0" (part of the cache key)
  std::string exe;      // absolute path
  std::vector<InputRole> inputs;
  std::map<std::string, nlohmann::json> options;  // name -> --describe entry (no paths)
  nlohmann::json describe;                        // the raw --describe JSON
};

// Describes stages on demand; thread-safe.
class Catalog {
 public:
  // `memo_path`: where --describe answers are remembered by the executable's size, mtime and
  // inode (a rebuilt stage is described again); empty: always ask.
  explicit Catalog(std::string stages_dir, std::string memo_path = "");
  ~Catalog();
  // Throws Error naming the executable when it is missing or --describe fails.
  const StageDescription& Get(const std::string& stage);
  // Describes these stages in parallel (one process each), so later Get() calls are free.
  void Preload(const std::vector<std::string>& stages);
  bool Available(const std::string& stage) const;
  std::string ExePath(const std::string& stage) const;
  const std::string& stages_dir() const { return stages_dir_; }

 private:
  std::string stages_dir_;
  std::string memo_path_;
  nlohmann::json memo_ = nlohmann::json::object();
  bool memo_dirty_ = false;
  std::mutex mutex_;
  std::map<std::string, std::unique_ptr<StageDescription>> stages_;
};

// The options and inputs of one stage for one dataset.
struct Invocation {
  std::string dataset;
  std::string stage;
  nlohmann::json key_options = nlohmann::json::object();  // every output-affecting option, resolved
  std::vector<std::pair<std::string, std::string>> args;  // explicitly set options as --name text
  std::vector<InputRole> inputs;                          // roles the runner will pass
};

// Resolves the options of `stage` for dataset `d`: --describe defaults, then the camera and
// drone blocks (names the stage declares), the stage block, the dataset's camera, drone and stage
// blocks, then --set. Problems (unknown option, wrong type, out of bounds) are appended to `errors` as
// "pipeline.yaml:12: optimize.time_limit: ..." lines.
Invocation Resolve(const Pipeline& p, const Dataset& d, const StageDescription& desc,
                   const std::vector<std::string>& stages_in_plan,
                   std::vector<std::string>* errors);

// The stages needed for `until` (it and its upstream), or all stages when empty, in order.
// Uses the catalog to follow input roles. Throws UsageError on an unknown stage.
std::vector<std::string> PlanStages(Catalog& catalog, const std::string& until);

// Checks the pipeline against the stages' registries; returns the error lines (empty = valid).
// Also checks that camera and drone keys are declared by some stage and, with check_meshes, that the
// meshes exist (a run leaves that to each dataset, so one missing mesh fails only its dataset).
std::vector<std::string> Validate(const Pipeline& p, Catalog& catalog,
                                  const std::vector<std::string>& stages, bool check_meshes = true);

// Command-line text of an option value for the stage (bool true/false, lists a,b,c, ...).
std::string OptionText(const nlohmann::json& spec, const nlohmann::json& value);

}  // namespace viewtour::runner
