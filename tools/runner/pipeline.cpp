#include "tools/runner/pipeline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>
#include <set>

#include <yaml-cpp/yaml.h>

#include "common/error.h"
#include "common/mesh_files.h"

namespace fs = std::filesystem;

namespace viewtour::runner {

const std::vector<std::string>& StageOrder() {
  static const std::vector<std::string> kOrder = {"surface", "viewpoints", "visibility",
                                                  "graph",   "optimize",   "export"};
  return kOrder;
}

std::string OutputName(const std::string& stage) {
  if (stage == "optimize") return "solution.h5";
  if (stage == "export") return "export";
  return stage + ".h5";
}

bool OutputIsFolder(const std::string& stage) { return stage == "export"; }

std::string StageForRole(const std::string& role) {
  for (const auto& s : StageOrder()) {
    std::string out = OutputName(s);
    if (out.substr(0, out.find('.')) == role) return s;
  }
  return "";
}

SlurmStageSettings SlurmSettings::For(const std::string& stage_name) const {
  SlurmStageSettings s = defaults;
  auto overlay = [&](const std::string& name) {
    auto it = stage.find(name);
    if (it == stage.end()) return;
    const auto& o = it->second;
    if (o.partition) s.partition = o.partition;
    if (o.account) s.account = o.account;
    if (o.time) s.time = o.time;
    if (o.mem) s.mem = o.mem;
    if (o.qos) s.qos = o.qos;
    if (o.cpus) s.cpus = o.cpus;
    if (!o.extra_args.empty()) s.extra_args = o.extra_args;
  };
  if (stage_name == "optimize_region") overlay("optimize");
  overlay(stage_name);
  return s;
}

nlohmann::json ParseScalarText(const std::string& text) {
  static const std::regex kInt(R"([-+]?[0-9]+)");
  static const std::regex kReal(
      R"([-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN))");
  if (text.empty() || text == "~" || text == "null" || text == "Null" || text == "NULL") {
    return nullptr;
  }
  if (text == "true" || text == "True" || text == "TRUE") return true;
  if (text == "false" || text == "False" || text == "FALSE") return false;
  if (std::regex_match(text, kInt)) {
    try {
      return std::stoll(text);
    } catch (...) {
      return std::stod(text);
    }
  }
  if (std::regex_match(text, kReal)) return std::stod(text);
  return text;
}

namespace {

struct Parser {
  std::string file;
  std::string display;  // file name as shown in messages

  std::string Where(const YAML::Node& node) const {
    return display + ":" + std::to_string(node.Mark().line + 1);
  }

  [[noreturn]] void Fail(const YAML::Node& node, const std::string& key_path,
                         const std::string& what) const {
    throw InputError(Where(node) + ": " + key_path + ": " + what);
  }

  nlohmann::json ToJson(const YAML::Node& node) const {
    switch (node.Type()) {
      case YAML::NodeType::Null:
      case YAML::NodeType::Undefined:
        return nullptr;
      case YAML::NodeType::Scalar:
        if (node.Tag() == "!") return node.Scalar();  // quoted: always a string
        return ParseScalarText(node.Scalar());
      case YAML::NodeType::Sequence: {
        nlohmann::json a = nlohmann::json::array();
        for (const auto& e : node) a.push_back(ToJson(e));
        return a;
      }
      case YAML::NodeType::Map: {
        nlohmann::json o = nlohmann::json::object();
        for (const auto& kv : node) o[kv.first.Scalar()] = ToJson(kv.second);
        return o;
      }
    }
    return nullptr;
  }

  void RequireMap(const YAML::Node& node, const std::string& key_path) const {
    if (!node.IsMap() && !node.IsNull()) Fail(node, key_path, "expected a mapping of key: value");
  }

  std::string String(const YAML::Node& node, const std::string& key_path) const {
    if (!node.IsScalar()) Fail(node, key_path, "expected a text value");
    return node.Scalar();
  }

  int Int(const YAML::Node& node, const std::string& key_path, int min) const {
    nlohmann::json v = node.IsScalar() ? ToJson(node) : nlohmann::json();
    if (!v.is_number_integer() || v.get<long long>() < min) {
      Fail(node, key_path, "expected an integer >= " + std::to_string(min));
    }
    return static_cast<int>(v.get<long long>());
  }

  OptionBlock Block(const YAML::Node& node, const std::string& key_path) const {
    RequireMap(node, key_path);
    OptionBlock block;
    if (node.IsNull()) return block;
    for (const auto& kv : node) {
      std::string name = kv.first.Scalar();
      block[name] = SourcedValue{ToJson(kv.second), Where(kv.first), key_path + "." + name};
    }
    return block;
  }

  SlurmStageSettings SlurmStage(const YAML::Node& node, const std::string& key_path,
                                bool allow_nested, SlurmSettings* all) const {
    RequireMap(node, key_path);
    SlurmStageSettings s;
    if (node.IsNull()) return s;
    for (const auto& kv : node) {
      std::string k = kv.first.Scalar(), p = key_path + "." + k;
      if (k == "partition") s.partition = String(kv.second, p);
      else if (k == "account") s.account = String(kv.second, p);
      else if (k == "time") s.time = String(kv.second, p);
      else if (k == "mem") s.mem = String(kv.second, p);
      else if (k == "qos") s.qos = String(kv.second, p);
      else if (k == "cpus") s.cpus = Int(kv.second, p, 1);
      else if (k == "extra_args") {
        if (!kv.second.IsSequence()) Fail(kv.second, p, "expected a list of sbatch arguments");
        for (const auto& a : kv.second) s.extra_args.push_back(String(a, p));
      } else if (allow_nested && k == "visibility_chunks") {
        all->visibility_chunks = Int(kv.second, p, 1);
      } else if (allow_nested && k == "optimize_tasks") {
        all->optimize_tasks = Int(kv.second, p, 0);
      } else if (allow_nested && k == "optimize_retries") {
        all->optimize_retries = Int(kv.second, p, 0);
      } else if (allow_nested && k == "poll_seconds") {
        all->poll_seconds = Int(kv.second, p, 1);
      } else if (allow_nested && k == "stages") {
        RequireMap(kv.second, p);
        for (const auto& st : kv.second) {
          std::string name = st.first.Scalar();
          if (std::find(StageOrder().begin(), StageOrder().end(), name) == StageOrder().end() &&
              name != "optimize_region") {
            Fail(st.first, p + "." + name, "unknown stage, expected one of surface, viewpoints, "
                                           "visibility, graph, optimize, optimize_region, export");
          }
          all->stage[name] = SlurmStage(st.second, p + "." + name, false, nullptr);
        }
      } else {
        Fail(kv.first, p,
             std::string("unknown key, expected partition, account, time, cpus, mem, qos, "
                         "extra_args") +
                 (allow_nested ? ", visibility_chunks, optimize_tasks, optimize_retries, "
                                 "poll_seconds or stages"
                               : ""));
      }
    }
    return s;
  }
};

bool IsStage(const std::string& name) {
  return std::find(StageOrder().begin(), StageOrder().end(), name) != StageOrder().end();
}

std::string Absolute(const std::string& base, const std::string& p) {
  fs::path path(p);
  if (!p.empty() && p[0] == '~' && std::getenv("HOME")) {
    path = fs::path(std::getenv("HOME")) / p.substr(p.size() > 1 && p[1] == '/' ? 2 : 1);
  }
  if (path.is_relative()) path = fs::path(base) / path;
  return path.lexically_normal().string();
}

// `mesh:` is a file, a folder, a glob, a comma-separated list of those, or a YAML list of
// them (common/mesh_files.h); each item is made absolute against the pipeline's folder.
template <class Parser>
std::string MeshSpec(const Parser& parser, const std::string& base, const YAML::Node& node,
                     const std::string& key_path) {
  std::vector<std::string> items;
  if (node.IsSequence()) {
    for (size_t i = 0; i < node.size(); ++i)
      items.push_back(parser.String(node[i], key_path + "[" + std::to_string(i) + "]"));
    if (items.empty()) parser.Fail(node, key_path, "an empty list, expected mesh files");
  } else {
    std::string s = parser.String(node, key_path);
    std::error_code ec;
    if (s.find(',') == std::string::npos || fs::exists(Absolute(base, s), ec)) {
      items.push_back(s);
    } else {
      size_t start = 0;
      while (start <= s.size()) {
        size_t comma = std::min(s.find(',', start), s.size());
        std::string item = s.substr(start, comma - start);
        item.erase(0, item.find_first_not_of(" \t"));
        item.erase(item.find_last_not_of(" \t") + 1);
        if (!item.empty()) items.push_back(item);
        start = comma + 1;
      }
    }
  }
  for (std::string& i : items) {
    if (i.empty()) parser.Fail(node, key_path, "an empty file name, expected a mesh file");
    i = Absolute(base, i);
  }
  return JoinMeshSpec(items);
}

void ApplySet(Pipeline& p, const std::string& set) {
  auto eq = set.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw UsageError("--set " + set + ": expected stage.option=value");
  }
  std::string key = set.substr(0, eq);
  YAML::Node value_node;
  try {
    value_node = YAML::Load(set.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw UsageError("--set " + set + ": the value is not valid YAML (" + e.msg + ")");
  }
  Parser parser{"", "--set"};
  nlohmann::json value = parser.ToJson(value_node);
  if (set.substr(eq + 1).empty()) value = "";
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    size_t dot = key.find('.', start);
    parts.push_back(key.substr(start, dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  SourcedValue sv{value, "--set " + set, key};
  auto bad = [&](const std::string& why) { throw UsageError("--set " + set + ": " + why); };
  if (parts.size() == 1 && parts[0] == "workdir") {
    if (!value.is_string()) bad("expected a folder");
    p.workdir = Absolute(fs::current_path().string(), value.get<std::string>());
    return;
  }
  if (parts.size() == 2 && parts[0] == "executor") {
    if (parts[1] == "type") {
      if (value != "local" && value != "slurm") bad("expected local or slurm");
      p.executor = value.get<std::string>();
    } else if (parts[1] == "jobs") {
      if (!value.is_number_integer() || value.get<int>() < 1) bad("expected an integer >= 1");
      p.jobs = value.get<int>();
    } else {
      bad("expected executor.type, executor.jobs or executor.slurm.KEY");
    }
    return;
  }
  if (parts.size() == 3 && parts[0] == "executor" && parts[1] == "slurm") {
    int min = parts[2] == "poll_seconds" || parts[2] == "visibility_chunks" ? 1 : 0;
    int* target = parts[2] == "optimize_tasks"     ? &p.slurm.optimize_tasks
                  : parts[2] == "optimize_retries" ? &p.slurm.optimize_retries
                  : parts[2] == "visibility_chunks" ? &p.slurm.visibility_chunks
                  : parts[2] == "poll_seconds"      ? &p.slurm.poll_seconds
                                                    : nullptr;
    if (!target) {
      bad("expected executor.slurm.optimize_tasks, optimize_retries, visibility_chunks or "
          "poll_seconds");
    }
    if (!value.is_number_integer() || value.get<long long>() < min) {
      bad("expected an integer >= " + std::to_string(min));
    }
    *target = value.get<int>();
    return;
  }
  if (parts.size() == 2 && (parts[0] == "camera" || parts[0] == "drone" || IsStage(parts[0]))) {
    (parts[0] == "camera" ? p.camera : parts[0] == "drone" ? p.drone : p.stage[parts[0]])[parts[1]] = sv;
    return;
  }
  if (parts.size() == 3) {
    for (auto& d : p.datasets) {
      if (d.name != parts[0]) continue;
      if (parts[1] == "camera") d.camera[parts[2]] = sv;
      else if (parts[1] == "drone") d.drone[parts[2]] = sv;
      else if (IsStage(parts[1])) d.stage[parts[1]][parts[2]] = sv;
      else bad("'" + parts[1] + "' is not camera, drone or a stage");
      return;
    }
    bad("no dataset named '" + parts[0] + "'");
  }
  bad("expected stage.option=value, camera.key=value, drone.key=value or dataset.stage.option=value");
}

}  // namespace

Pipeline LoadPipeline(const std::string& path, const std::vector<std::string>& sets) {
  Pipeline p;
  std::error_code ec;
  fs::path abs = fs::absolute(path, ec);
  if (!fs::is_regular_file(abs, ec)) {
    throw InputError(path + ": cannot read the pipeline file, expected a YAML file");
  }
  p.file = abs.lexically_normal().string();
  p.base_dir = abs.parent_path().lexically_normal().string();
  Parser parser{p.file, path};
  YAML::Node root;
  try {
    root = YAML::LoadFile(p.file);
  } catch (const YAML::ParserException& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ": cannot read the pipeline file: " + e.msg);
  }
  if (!root.IsMap()) throw InputError(path + ": expected a mapping at the top level");
  p.workdir = Absolute(p.base_dir, "work");
  for (const auto& kv : root) {
    const std::string k = kv.first.Scalar();
    const YAML::Node& v = kv.second;
    if (k == "workdir") {
      p.workdir = Absolute(p.base_dir, parser.String(v, k));
    } else if (k == "stages_dir") {
      p.stages_dir = Absolute(p.base_dir, parser.String(v, k));
    } else if (k == "camera") {
      p.camera = parser.Block(v, k);
    } else if (k == "drone") {
      p.drone = parser.Block(v, k);
    } else if (IsStage(k)) {
      p.stage[k] = parser.Block(v, k);
    } else if (k == "executor") {
      if (v.IsScalar()) {
        p.executor = v.Scalar();
        if (p.executor != "local" && p.executor != "slurm") {
          parser.Fail(v, k, "expected local or slurm");
        }
        continue;
      }
      parser.RequireMap(v, k);
      for (const auto& e : v) {
        std::string ek = e.first.Scalar(), ep = k + "." + ek;
        if (ek == "type") {
          p.executor = parser.String(e.second, ep);
          if (p.executor != "local" && p.executor != "slurm") {
            parser.Fail(e.second, ep, "expected local or slurm");
          }
        } else if (ek == "jobs") {
          p.jobs = parser.Int(e.second, ep, 1);
        } else if (ek == "slurm") {
          p.slurm.defaults = parser.SlurmStage(e.second, ep, true, &p.slurm);
        } else {
          parser.Fail(e.first, ep, "unknown key, expected type, jobs or slurm");
        }
      }
    } else if (k == "datasets") {
      if (!v.IsSequence()) parser.Fail(v, k, "expected a list of {name, mesh} entries");
      std::set<std::string> names;
      for (size_t i = 0; i < v.size(); ++i) {
        const YAML::Node& dn = v[i];
        std::string dp = k + "[" + std::to_string(i) + "]";
        if (!dn.IsMap()) parser.Fail(dn, dp, "expected a mapping with name and mesh");
        Dataset d;
        d.where = parser.Where(dn);
        for (const auto& e : dn) {
          std::string ek = e.first.Scalar(), ep = dp + "." + ek;
          if (ek == "name") d.name = parser.String(e.second, ep);
          else if (ek == "mesh") d.mesh = MeshSpec(parser, p.base_dir, e.second, ep);
          else if (ek == "camera") d.camera = parser.Block(e.second, ep);
          else if (ek == "drone") d.drone = parser.Block(e.second, ep);
          else if (IsStage(ek)) d.stage[ek] = parser.Block(e.second, ep);
          else {
            parser.Fail(e.first, ep,
                        "unknown key, expected name, mesh, camera, drone or a stage name (surface, "
                        "viewpoints, visibility, graph, optimize, export)");
          }
        }
        static const std::regex kName(R"([A-Za-z0-9][A-Za-z0-9_.-]*)");
        if (!std::regex_match(d.name, kName)) {
          parser.Fail(dn, dp + ".name",
                      "'" + d.name + "' is not a valid dataset name, expected letters, digits, "
                      "'_', '-' or '.'");
        }
        if (d.mesh.empty()) parser.Fail(dn, dp + ".mesh", "missing, expected the mesh file");
        if (!names.insert(d.name).second) {
          parser.Fail(dn, dp + ".name", "dataset '" + d.name + "' is named twice");
        }
        p.datasets.push_back(std::move(d));
      }
    } else {
      parser.Fail(kv.first, k,
                  "unknown key, expected workdir, stages_dir, datasets, camera, drone, executor or a "
                  "stage name (surface, viewpoints, visibility, graph, optimize, export)");
    }
  }
  if (p.datasets.empty()) throw InputError(path + ": datasets: missing, expected at least one");
  for (const auto& s : sets) ApplySet(p, s);
  p.set_overrides = sets;
  return p;
}

}  // namespace viewtour::runner
