#include "tools/runner/engine.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "common/error.h"
#include "common/hash.h"
#include "common/mesh_files.h"
#include "tools/runner/process.h"

namespace fs = std::filesystem;

namespace viewtour::runner {

namespace {
std::atomic<int> temp_counter{0};

std::string Host() {
  char buf[256] = {0};
  gethostname(buf, sizeof buf - 1);
  return buf;
}

std::string Short(const std::string& key) { return key.substr(0, 12); }
}  // namespace

std::string ErrorLine(const std::string& log_path) {
  std::ifstream in(log_path);
  std::string line, last, last_error;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    last = line;
    std::string lower = line;
    for (auto& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower.find("error") != std::string::npos) last_error = line;
  }
  return last_error.empty() ? last : last_error;
}

Engine::Engine(const Pipeline& pipeline, Catalog& catalog, std::vector<std::string> stages)
    : pipeline_(pipeline),
      catalog_(catalog),
      stages_(std::move(stages)),
      memo_((fs::path(pipeline.workdir) / "cache" / "hash-memo.json").string()) {}

const Dataset& Engine::FindDataset(const std::string& name) const {
  for (const auto& d : pipeline_.datasets) {
    if (d.name == name) return d;
  }
  throw UsageError("no dataset named '" + name + "' in " + pipeline_.file);
}

std::string Engine::StageDir(const std::string& stage) const {
  return (fs::path(pipeline_.workdir) / "cache" / stage).string();
}

std::string Engine::RunsDir(const std::string& dataset) const {
  return (fs::path(pipeline_.workdir) / "runs" / dataset).string();
}

Invocation Engine::InvocationFor(const Dataset& d, const std::string& stage) {
  std::vector<std::string> errors;
  Invocation inv = Resolve(pipeline_, d, catalog_.Get(stage), stages_, &errors);
  if (!errors.empty()) {
    std::string all;
    for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
    throw InputError(all);
  }
  return inv;
}

void Engine::Invalidate(const Dataset& d, const std::string& stage) {
  std::lock_guard<std::mutex> lock(mutex_);
  states_.erase(d.name + "/" + stage);
}

StageState Engine::State(const Dataset& d, const std::string& stage) {
  const std::string id = d.name + "/" + stage;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = states_.find(id);
    if (it != states_.end()) return it->second;
  }
  StageState s;
  const StageDescription& desc = catalog_.Get(stage);
  Invocation inv = InvocationFor(d, stage);
  nlohmann::json inputs = nlohmann::json::object();
  s.key_known = true;
  for (const auto& in : inv.inputs) {
    if (in.producer.empty()) {
      // Every file's bytes, in order (one file: its own hash, as before multi-file meshes).
      std::vector<std::string> files = ExpandMeshSpec(d.mesh);
      std::string all;
      for (const std::string& f : files) all += memo_.Hash(f) + "\n";
      inputs[in.role] = files.size() == 1 ? all.substr(0, all.size() - 1) : Sha256Hex(all);
      continue;
    }
    StageState up = State(d, in.producer);
    if (!up.entry_ok) {
      s.key_known = false;
      s.unknown_reason = "upstream " + in.producer + " is not up to date";
      break;
    }
    inputs[in.role] = up.output_sha256;
  }
  std::error_code ec;
  fs::path link = fs::path(RunsDir(d.name)) / stage;
  if (fs::is_symlink(link, ec)) s.linked_key = fs::read_symlink(link, ec).filename().string();
  if (s.key_known) {
    s.material = {{"stage", stage},
                  {"version", desc.version},
                  {"options", inv.key_options},
                  {"inputs", inputs}};
    s.key = KeyOf(s.material);
    s.entry_dir = (fs::path(StageDir(stage)) / s.key).string();
    s.output_path = (fs::path(s.entry_dir) / OutputName(stage)).string();
    if (fs::is_directory(s.entry_dir, ec)) {
      nlohmann::json status = ReadJson((fs::path(s.entry_dir) / "status.json").string());
      s.damage = VerifyEntry(s.entry_dir, status, memo_);
      s.entry_ok = s.damage.empty();
      if (s.entry_ok) s.output_sha256 = status.value("output_sha256", "");
    }
    nlohmann::json failure = ReadJson(link.string() + ".failed");
    if (failure.is_object() && failure.value("key", "") == s.key) s.failure = failure;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  states_[id] = s;
  return s;
}

std::string Engine::WhyRun(const Dataset& d, const std::string& stage, const StageState& s) {
  if (!s.damage.empty()) return "cached output damaged: " + s.damage;
  if (s.linked_key.empty()) return "not built before for " + d.name;
  if (s.linked_key == s.key) return "cache entry removed";
  nlohmann::json old = ReadJson((fs::path(StageDir(stage)) / s.linked_key / "status.json").string());
  if (!old.is_object() || !old.contains("material")) {
    return "inputs or options changed (previous entry " + Short(s.linked_key) + " is gone)";
  }
  const nlohmann::json& before = old["material"];
  std::vector<std::string> why;
  if (before.value("version", "") != s.material.value("version", "")) {
    why.push_back("version " + before.value("version", "?") + " -> " +
                  s.material.value("version", "?"));
  }
  const auto& bo = before["options"];
  const auto& no = s.material["options"];
  for (auto it = no.begin(); it != no.end(); ++it) {
    if (!bo.contains(it.key())) {
      why.push_back("new option " + it.key());
    } else if (bo[it.key()] != it.value()) {
      why.push_back("option " + it.key() + " changed (" + bo[it.key()].dump() + " -> " +
                    it.value().dump() + ")");
    }
  }
  for (auto it = bo.begin(); it != bo.end(); ++it) {
    if (!no.contains(it.key())) why.push_back("option " + it.key() + " removed");
  }
  const auto& bi = before["inputs"];
  const auto& ni = s.material["inputs"];
  for (auto it = ni.begin(); it != ni.end(); ++it) {
    if (!bi.contains(it.key()) || bi[it.key()] != it.value()) {
      why.push_back(it.key() == "mesh" ? "mesh content changed" : "input " + it.key() + " changed");
    }
  }
  if (why.empty()) return "key changed";
  std::string out;
  for (const auto& w : why) out += (out.empty() ? "" : "; ") + w;
  return out;
}

std::vector<std::string> Engine::StageArgv(const Dataset& d, const std::string& stage,
                                           const std::string& output, const ExecOptions& opt) {
  const StageDescription& desc = catalog_.Get(stage);
  Invocation inv = InvocationFor(d, stage);
  std::vector<std::string> argv = {desc.exe};
  for (const auto& in : inv.inputs) {
    argv.push_back("--" + in.role);
    if (in.producer.empty()) {
      argv.push_back(d.mesh);
    } else {
      StageState up = State(d, in.producer);
      argv.push_back(up.output_path);
    }
  }
  argv.push_back("--output");
  argv.push_back(output);
  bool threads_set = false;
  for (const auto& [name, text] : inv.args) {
    argv.push_back("--" + name);
    argv.push_back(text);
    threads_set = threads_set || name == "threads";
  }
  if (opt.threads > 0 && !threads_set && desc.options.count("threads")) {
    argv.push_back("--threads");
    argv.push_back(std::to_string(opt.threads));
  }
  for (const auto& e : opt.extra) argv.push_back(e);
  return argv;
}

std::string Engine::NewTempDir(const std::string& stage, const std::string& key) {
  fs::path dir = fs::path(StageDir(stage)) /
                 (".tmp-" + key + "-" + Host() + "-" + std::to_string(getpid()) + "-" +
                  std::to_string(temp_counter++));
  fs::create_directories(dir);
  return dir.string();
}

void Engine::Link(const Dataset& d, const std::string& stage, const std::string& key) {
  fs::path runs = RunsDir(d.name);
  fs::create_directories(runs);
  fs::path link = runs / stage;
  fs::path tmp = runs / ("." + stage + ".link-" + std::to_string(getpid()));
  std::error_code ec;
  fs::remove(tmp, ec);
  fs::create_directory_symlink(fs::path("..") / ".." / "cache" / stage / key, tmp);
  fs::rename(tmp, link);  // atomic replace
}

void Engine::Promote(const Dataset& d, const std::string& stage, const StageState& s,
                     const std::string& tmp_dir, double seconds,
                     const std::vector<std::string>& argv) {
  OutputManifest m = MakeManifest(tmp_dir, OutputName(stage), memo_);
  nlohmann::json status = {{"state", "ok"},
                           {"stage", stage},
                           {"key", s.key},
                           {"material", s.material},
                           {"outputs", m.files},
                           {"output_sha256", m.output_sha256},
                           {"output", OutputName(stage)},
                           {"dataset", d.name},
                           {"seconds", seconds},
                           {"command", argv},
                           {"log", "log.txt"}};
  WriteJsonAtomic((fs::path(tmp_dir) / "status.json").string(), status);
  std::error_code ec;
  if (fs::exists(s.entry_dir, ec)) {
    // A forced or damaged entry: move it aside, then swap in the new one.
    fs::path old = fs::path(StageDir(stage)) /
                   (".old-" + s.key + "-" + std::to_string(getpid()) + "-" +
                    std::to_string(temp_counter++));
    fs::rename(s.entry_dir, old);
    fs::rename(tmp_dir, s.entry_dir);
    fs::remove_all(old, ec);
  } else {
    fs::rename(tmp_dir, s.entry_dir);
  }
  memo_.MoveFolder(tmp_dir, s.entry_dir);
  Link(d, stage, s.key);
  fs::remove(fs::path(RunsDir(d.name)) / (stage + ".failed"), ec);
  fs::remove(fs::path(RunsDir(d.name)) / (stage + ".job"), ec);
  Invalidate(d, stage);
}

std::string Engine::RecordFailure(const Dataset& d, const std::string& stage,
                                  const StageState& s, const std::string& tmp_log,
                                  int exit_code, const std::string& msg) {
  fs::path logs = fs::path(pipeline_.workdir) / "logs" / d.name;
  fs::create_directories(logs);
  fs::path log = logs / (stage + ".log");
  std::error_code ec;
  fs::copy_file(tmp_log, log, fs::copy_options::overwrite_existing, ec);
  fs::create_directories(RunsDir(d.name));
  nlohmann::json failure = {{"key", s.key},     {"exit_code", exit_code}, {"log", log.string()},
                            {"message", msg},   {"dataset", d.name},      {"stage", stage}};
  WriteJsonAtomic((fs::path(RunsDir(d.name)) / (stage + ".failed")).string(), failure);
  fs::remove(fs::path(RunsDir(d.name)) / (stage + ".job"), ec);
  Invalidate(d, stage);
  return log.string();
}

StageResult Engine::Execute(const Dataset& d, const std::string& stage, const ExecOptions& opt) {
  StageResult r;
  StageState s = State(d, stage);
  if (!s.key_known) {
    r.outcome = Outcome::kBlocked;
    r.reason = s.unknown_reason;
    return r;
  }
  auto skip_reason = [&](const StageState& st) {
    if (st.linked_key == st.key) return std::string("up to date");
    return std::string("cached result reused (same inputs and options, key ") + Short(st.key) + ")";
  };
  if (s.entry_ok && !opt.force) {
    if (s.linked_key != s.key) Link(d, stage, s.key);
    r.outcome = Outcome::kSkipped;
    r.reason = skip_reason(s);
    r.log = (fs::path(s.entry_dir) / "log.txt").string();
    return r;
  }
  fs::create_directories(StageDir(stage));
  FileLock lock((fs::path(StageDir(stage)) / (".lock-" + s.key)).string());
  // Another process (a parallel dataset with the same inputs, a Slurm job) may have built it.
  Invalidate(d, stage);
  StageState now = State(d, stage);
  if (now.entry_ok && !opt.force) {
    if (now.linked_key != now.key) Link(d, stage, now.key);
    r.outcome = Outcome::kSkipped;
    r.reason = skip_reason(now);
    r.log = (fs::path(now.entry_dir) / "log.txt").string();
    return r;
  }
  std::string why = opt.force ? "--force" : WhyRun(d, stage, now);
  // Under the lock, temporary folders for this key are leftovers of killed runs.
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(StageDir(stage), ec)) {
    std::string name = e.path().filename().string();
    if (name.rfind(".tmp-" + now.key + "-", 0) == 0) fs::remove_all(e.path(), ec);
  }
  std::string tmp = NewTempDir(stage, now.key);
  std::string tmp_log = (fs::path(tmp) / "log.txt").string();
  std::vector<std::string> argv =
      StageArgv(d, stage, (fs::path(tmp) / OutputName(stage)).string(), opt);
  {
    std::ofstream log(tmp_log);
    log << "# viewtour: dataset " << d.name << ", stage " << stage << ", key " << now.key << "\n#";
    for (const auto& a : argv) log << " " << ShellQuote(a);
    log << "\n";
  }
  auto start = std::chrono::steady_clock::now();
  ProcessResult pr = RunToLog(argv, tmp_log, tmp);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string problem;
  if (pr.exit_code != 0) {
    problem = pr.signal ? "killed by signal " + std::to_string(pr.signal)
                        : "exit " + std::to_string(pr.exit_code);
  } else if (!fs::exists(fs::path(tmp) / OutputName(stage), ec)) {
    problem = "exit 0 but no " + OutputName(stage) + " written";
  }
  if (problem.empty()) {
    try {
      Promote(d, stage, now, tmp, r.seconds, argv);
    } catch (const std::exception& e) {
      problem = std::string("cannot promote the output: ") + e.what();
    }
  }
  if (!problem.empty()) {
    std::string line = ErrorLine(tmp_log);
    r.log = RecordFailure(d, stage, now, tmp_log, pr.exit_code, line);
    fs::remove_all(tmp, ec);
    r.outcome = Outcome::kFailed;
    r.reason = problem + (line.empty() ? "" : ": " + line);
    return r;
  }
  r.outcome = Outcome::kRan;
  r.reason = why;
  r.log = (fs::path(now.entry_dir) / "log.txt").string();
  return r;
}

}  // namespace viewtour::runner
