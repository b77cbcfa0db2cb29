#include "tools/runner/plan.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <thread>

#include <sys/stat.h>
#include <unistd.h>

#include "common/error.h"
#include "common/mesh_files.h"
#include "tools/runner/cache.h"
#include "tools/runner/process.h"

namespace fs = std::filesystem;

namespace viewtour::runner {

std::string Catalog::ExePath(const std::string& stage) const {
  return (fs::path(stages_dir_) / ("viewtour-" + stage)).string();
}

bool Catalog::Available(const std::string& stage) const {
  return access(ExePath(stage).c_str(), X_OK) == 0;
}

Catalog::Catalog(std::string stages_dir, std::string memo_path)
    : stages_dir_(std::move(stages_dir)), memo_path_(std::move(memo_path)) {
  if (memo_path_.empty()) return;
  nlohmann::json j = ReadJson(memo_path_);
  if (j.is_object()) memo_ = j;
}

Catalog::~Catalog() {
  if (memo_path_.empty() || !memo_dirty_) return;
  try {
    fs::create_directories(fs::path(memo_path_).parent_path());
    WriteJsonAtomic(memo_path_, memo_);
  } catch (const std::exception&) {
    // only a time saver
  }
}

void Catalog::Preload(const std::vector<std::string>& stages) {
  std::vector<std::thread> threads;
  for (const auto& s : stages) {
    if (!Available(s)) continue;
    threads.emplace_back([this, s]() {
      try {
        Get(s);
      } catch (const std::exception&) {
        // reported again by the caller's own Get()
      }
    });
  }
  for (auto& t : threads) t.join();
}

const StageDescription& Catalog::Get(const std::string& stage) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = stages_.find(stage);
    if (it != stages_.end()) return *it->second;
  }
  auto desc = std::make_unique<StageDescription>();
  desc->stage = stage;
  desc->program = "viewtour-" + stage;
  desc->exe = ExePath(stage);
  if (access(desc->exe.c_str(), X_OK) != 0) {
    throw Error(desc->exe + ": stage executable not found, expected it to be built (tools/build) "
                "or stages_dir to name the folder holding viewtour-" + stage);
  }
  struct stat st {};
  stat(desc->exe.c_str(), &st);
  nlohmann::json stamp = {{"size", static_cast<long long>(st.st_size)},
                          {"mtime_ns", static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL +
                                           st.st_mtim.tv_nsec},
                          {"inode", static_cast<long long>(st.st_ino)}};
  nlohmann::json d;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = memo_.find(desc->exe);
    if (it != memo_.end() && (*it)["stat"] == stamp) d = (*it)["describe"];
  }
  if (d.is_null()) {
    ProcessResult r = RunCapture({desc->exe, "--describe"});
    d = nlohmann::json::parse(r.output, nullptr, false);
    if (r.exit_code != 0 || d.is_discarded() || !d.is_object() || !d.contains("options")) {
      throw Error(desc->exe + " --describe: failed (exit " + std::to_string(r.exit_code) +
                  "), expected the stage's options as JSON");
    }
    std::lock_guard<std::mutex> lock(mutex_);
    memo_[desc->exe] = {{"stat", stamp}, {"describe", d}};
    memo_dirty_ = true;
  }
  desc->describe = d;
  desc->version = d.value("version", "");
  for (const auto& o : d["options"]) {
    std::string name = o.value("name", ""), type = o.value("type", "");
    if (type == "input") {
      InputRole role;
      role.role = name;
      role.producer = name == "mesh" ? "" : StageForRole(name);
      role.required = o.value("required", true);
      if (name != "mesh" && role.producer.empty() && !role.required) continue;  // --evaluate
      if (name != "mesh" && role.producer.empty()) {
        throw Error(desc->exe + " --describe: input role '" + name +
                    "' names no pipeline stage, expected mesh, surface, viewpoints, visibility, "
                    "graph or solution");
      }
      desc->inputs.push_back(role);
    } else if (type != "output") {
      desc->options[name] = o;
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = stages_[stage];
  if (!slot) slot = std::move(desc);  // another thread may have described it meanwhile
  return *slot;
}

std::vector<std::string> PlanStages(Catalog& catalog, const std::string& until) {
  const auto& order = StageOrder();
  if (until.empty()) return order;
  if (std::find(order.begin(), order.end(), until) == order.end()) {
    throw UsageError("--until " + until +
                     ": unknown stage, expected surface, viewpoints, visibility, graph, "
                     "optimize or export");
  }
  std::set<std::string> needed{until};
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    if (!needed.count(*it)) continue;
    for (const auto& in : catalog.Get(*it).inputs) {
      if (!in.producer.empty() && in.required) needed.insert(in.producer);
    }
  }
  std::vector<std::string> out;
  for (const auto& s : order) {
    if (needed.count(s)) out.push_back(s);
  }
  return out;
}

namespace {

std::string Dump(const nlohmann::json& v) { return v.dump(); }

// Converts a pipeline value to the option's type and checks bounds/choices. Returns an error
// text or "" (and sets *out).
std::string Coerce(const nlohmann::json& spec, const nlohmann::json& in, nlohmann::json* out) {
  const std::string type = spec.value("type", "");
  auto bounds = [&](double v) -> std::string {
    if (!std::isfinite(v)) return Dump(v) + " is not finite";
    if (spec.contains("min") && spec["min"].is_number() && v < spec["min"].get<double>()) {
      return Dump(v) + " is below the minimum " + Dump(spec["min"]);
    }
    if (spec.contains("max") && spec["max"].is_number() && v > spec["max"].get<double>()) {
      return Dump(v) + " is above the maximum " + Dump(spec["max"]);
    }
    return "";
  };
  if (type == "bool") {
    if (!in.is_boolean()) return Dump(in) + " is not a boolean, expected true or false";
    *out = in;
  } else if (type == "int") {
    if (!in.is_number() || in.get<double>() != std::floor(in.get<double>())) {
      return Dump(in) + " is not an integer";
    }
    *out = static_cast<long long>(in.get<double>());
    return bounds(in.get<double>());
  } else if (type == "double") {
    if (!in.is_number()) return Dump(in) + " is not a number";
    *out = in.get<double>();
    return bounds(in.get<double>());
  } else if (type == "double_list") {
    nlohmann::json list = in.is_array() ? in : nlohmann::json::array({in});
    nlohmann::json conv = nlohmann::json::array();
    for (const auto& e : list) {
      if (!e.is_number()) return Dump(in) + " is not a list of numbers";
      std::string b = bounds(e.get<double>());
      if (!b.empty()) return b;
      conv.push_back(e.get<double>());
    }
    *out = conv;
  } else if (type == "string") {
    if (in.is_object() || in.is_array() || in.is_null()) return Dump(in) + " is not a text value";
    std::string s = in.is_string() ? in.get<std::string>() : in.dump();
    if (spec.contains("choices") && spec["choices"].is_array() && !spec["choices"].empty()) {
      bool ok = false;
      std::string list;
      for (const auto& c : spec["choices"]) {
        ok = ok || c == s;
        list += (list.empty() ? "" : ", ") + c.get<std::string>();
      }
      if (!ok) return "'" + s + "' is not one of " + list;
    }
    *out = s;
  } else {  // json: any value
    *out = in;
  }
  return "";
}

}  // namespace

std::string OptionText(const nlohmann::json& spec, const nlohmann::json& value) {
  const std::string type = spec.value("type", "");
  if (value.is_string()) return value.get<std::string>();
  if (type == "double_list" && value.is_array()) {
    std::string s;
    for (const auto& e : value) s += (s.empty() ? "" : ",") + e.dump();
    return s;
  }
  return value.dump();
}

Invocation Resolve(const Pipeline& p, const Dataset& d, const StageDescription& desc,
                   const std::vector<std::string>& stages_in_plan,
                   std::vector<std::string>* errors) {
  Invocation inv;
  inv.dataset = d.name;
  inv.stage = desc.stage;
  nlohmann::json values = nlohmann::json::object();
  for (const auto& [name, spec] : desc.options) values[name] = spec.value("default", nlohmann::json());
  std::map<std::string, nlohmann::json> explicit_values;
  auto apply = [&](const OptionBlock& block, bool shared) {
    for (const auto& [name, sv] : block) {
      auto it = desc.options.find(name);
      if (!shared && it != desc.options.end() && (name == "region_task" || name == "merge_parts")) {
        // The Slurm executor's region tasks and merge (executor.slurm.optimize_tasks).
        errors->push_back(sv.where + ": " + sv.key_path +
                          ": is set by the runner (executor.slurm.optimize_tasks), remove it");
        continue;
      }
      if (it == desc.options.end()) {
        if (shared) continue;  // camera and drone keys go only to the stages declaring them
        bool is_path = std::any_of(desc.inputs.begin(), desc.inputs.end(),
                                   [&](const InputRole& r) { return r.role == name; }) ||
                       name == "output";
        std::string known;
        for (const auto& [n, s] : desc.options) known += (known.empty() ? "" : ", ") + n;
        errors->push_back(sv.where + ": " + sv.key_path + ": " +
                          (is_path ? "is set by the runner, remove it"
                                   : "unknown option of " + desc.program + " (known: " + known +
                                         ")"));
        continue;
      }
      nlohmann::json v;
      std::string err = Coerce(it->second, sv.value, &v);
      if (!err.empty()) {
        errors->push_back(sv.where + ": " + sv.key_path + ": " + err);
        continue;
      }
      values[name] = v;
      explicit_values[name] = v;
    }
  };
  auto stage_block = [&](const std::map<std::string, OptionBlock>& m) {
    auto it = m.find(desc.stage);
    if (it != m.end()) apply(it->second, false);
  };
  apply(p.camera, true);
  apply(p.drone, true);
  stage_block(p.stage);
  apply(d.camera, true);
  apply(d.drone, true);
  stage_block(d.stage);
  for (const auto& [name, spec] : desc.options) {
    if (spec.value("affects_output", true)) inv.key_options[name] = values[name];
  }
  for (const auto& [name, v] : explicit_values) {
    inv.args.emplace_back(name, OptionText(desc.options.at(name), v));
  }
  for (const auto& in : desc.inputs) {
    bool have = in.producer.empty() || std::find(stages_in_plan.begin(), stages_in_plan.end(),
                                                 in.producer) != stages_in_plan.end();
    if (have) {
      inv.inputs.push_back(in);
    } else if (in.required) {
      errors->push_back(desc.program + ": needs --" + in.role + ", written by stage " +
                        in.producer + ", which is not in the plan");
    }
  }
  return inv;
}

std::vector<std::string> Validate(const Pipeline& p, Catalog& catalog,
                                  const std::vector<std::string>& stages, bool check_meshes) {
  std::vector<std::string> errors;
  std::vector<const StageDescription*> descs;
  for (const auto& s : stages) {
    try {
      descs.push_back(&catalog.Get(s));
    } catch (const Error& e) {
      errors.push_back(e.what());
    }
  }
  if (!errors.empty()) return errors;
  std::vector<const StageDescription*> all_descs = descs;
  for (const auto& s : StageOrder()) {
    if (std::find(stages.begin(), stages.end(), s) != stages.end() || !catalog.Available(s)) {
      continue;
    }
    try {
      all_descs.push_back(&catalog.Get(s));
    } catch (const Error&) {
    }
  }
  // Camera and drone keys must be known to at least one stage of the whole pipeline.
  auto check_shared = [&](const OptionBlock& block, const std::string& what) {
    for (const auto& [name, sv] : block) {
      bool known = false;
      for (const auto* d : all_descs) known = known || d->options.count(name);
      if (!known) {
        errors.push_back(sv.where + ": " + sv.key_path + ": no stage declares this " + what +
                         " option");
      }
    }
  };
  check_shared(p.camera, "camera");
  check_shared(p.drone, "drone");
  // Stage blocks for stages outside the plan are still checked when the stage exists.
  for (const auto& d : p.datasets) {
    check_shared(d.camera, "camera");
    check_shared(d.drone, "drone");
    std::error_code ec;
    if (check_meshes) {
      try {
        for (const std::string& f : ExpandMeshSpec(d.mesh)) {
          if (!fs::is_regular_file(f, ec)) {
            errors.push_back(d.where + ": datasets: " + d.name + ": mesh " + f +
                             " does not exist, expected a mesh file");
          }
        }
      } catch (const InputError& e) {
        errors.push_back(d.where + ": datasets: " + d.name + ": mesh " + e.what());
      }
    }
    for (const auto* desc : descs) Resolve(p, d, *desc, stages, &errors);
  }
  std::vector<std::string> unique;
  std::set<std::string> seen;
  for (auto& e : errors) {
    if (seen.insert(e).second) unique.push_back(e);
  }
  return unique;
}

}  // namespace viewtour::runner
