// viewtour: runs the pipeline described by pipeline.yaml (SPEC §5, docs/runner.md).
//   viewtour run [pipeline.yaml] [--datasets a,b] [--until STAGE] [--force STAGE] [--dry-run]
//                [-j N] [--set stage.option=value]... [--executor local|slurm] [--wait]
//   viewtour validate | status | clean [pipeline.yaml] [...]
//   viewtour slurm-script DIR [pipeline.yaml] [...]
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <sys/file.h>
#include <fcntl.h>

#include "common/error.h"
#include "tools/runner/engine.h"
#include "tools/runner/process.h"
#include "tools/runner/slurm.h"

namespace fs = std::filesystem;
using namespace viewtour;
using namespace viewtour::runner;

namespace {

constexpr const char* kUsage = R"(usage: viewtour COMMAND [pipeline.yaml] [options]
commands:
  run            run every stage of every dataset that is out of date (the default command)
  validate       check pipeline.yaml against the stages' option registries, run nothing
  status         per dataset and stage: up to date, stale (why), failed, missing, submitted
  clean          remove cache entries that no dataset of this pipeline uses
  slurm-script DIR   write the Slurm job scripts and submit.sh to DIR without submitting
options:
  --datasets a,b     only these datasets            --until STAGE   stop after STAGE
  --force STAGE      rerun STAGE (a,b or all)       --dry-run       say what would run
  -j, --jobs N       datasets in parallel (local)   --set K=V       override (stage.option=value)
  --executor local|slurm                            --wait          wait for the Slurm jobs
  --stages_dir DIR   where viewtour-<stage> live (default: next to viewtour)
  --help, --version
)";

struct Args {
  std::string command = "run";
  std::string pipeline = "pipeline.yaml";
  std::string script_dir;
  std::vector<std::string> datasets, force, sets;
  std::string until, executor, stages_dir;
  bool dry_run = false, wait = false;
  int jobs = 0;
  // exec-stage (inside Slurm jobs)
  std::string dataset, stage;
  int threads = 0, chunk = -1, chunks = 0, merge_chunks = 0;
  int region_task = -1, region_tasks = 0, retries = 0, merge_parts = 0;
};

std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

int ToInt(const std::string& flag, const std::string& v) {
  try {
    size_t used = 0;
    int n = std::stoi(v, &used);
    if (used == v.size()) return n;
  } catch (...) {
  }
  throw UsageError(flag + ": '" + v + "' is not an integer");
}

Args ParseArgs(int argc, char** argv) {
  Args a;
  std::vector<std::string> args(argv + 1, argv + argc);
  static const std::set<std::string> kCommands = {"run",   "validate",     "status",
                                                  "clean", "slurm-script", "exec-stage"};
  size_t i = 0;
  if (i < args.size() && kCommands.count(args[i])) a.command = args[i++];
  bool have_pipeline = false;
  for (; i < args.size(); ++i) {
    const std::string& arg = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw UsageError(arg + ": missing value");
      return args[++i];
    };
    if (arg == "--datasets") {
      auto v = SplitComma(value());
      a.datasets.insert(a.datasets.end(), v.begin(), v.end());
    } else if (arg == "--until") a.until = value();
    else if (arg == "--force") {
      auto v = SplitComma(value());
      a.force.insert(a.force.end(), v.begin(), v.end());
    } else if (arg == "--dry-run" || arg == "--dry_run") a.dry_run = true;
    else if (arg == "-j" || arg == "--jobs") a.jobs = ToInt(arg, value());
    else if (arg.rfind("-j", 0) == 0 && arg.size() > 2) a.jobs = ToInt("-j", arg.substr(2));
    else if (arg == "--set") a.sets.push_back(value());
    else if (arg.rfind("--set=", 0) == 0) a.sets.push_back(arg.substr(6));
    else if (arg == "--executor") a.executor = value();
    else if (arg == "--wait") a.wait = true;
    else if (arg == "--stages_dir") a.stages_dir = value();
    else if (arg == "--dataset") a.dataset = value();
    else if (arg == "--stage") a.stage = value();
    else if (arg == "--threads") a.threads = ToInt(arg, value());
    else if (arg == "--chunk") a.chunk = ToInt(arg, value());
    else if (arg == "--chunks") a.chunks = ToInt(arg, value());
    else if (arg == "--merge-chunks") a.merge_chunks = ToInt(arg, value());
    else if (arg == "--region-task") a.region_task = ToInt(arg, value());
    else if (arg == "--region-tasks") a.region_tasks = ToInt(arg, value());
    else if (arg == "--retries") a.retries = ToInt(arg, value());
    else if (arg == "--merge-parts") a.merge_parts = ToInt(arg, value());
    else if (arg.rfind("-", 0) == 0) {
      throw UsageError("unknown option '" + arg + "' (viewtour --help lists them)");
    } else if (a.command == "slurm-script" && a.script_dir.empty()) {
      a.script_dir = arg;
    } else if (!have_pipeline) {
      a.pipeline = arg;
      have_pipeline = true;
    } else {
      throw UsageError("unexpected argument '" + arg + "'");
    }
  }
  if (a.command == "slurm-script" && a.script_dir.empty()) {
    throw UsageError("slurm-script: expected the folder to write the job scripts to");
  }
  if (!a.executor.empty() && a.executor != "local" && a.executor != "slurm") {
    throw UsageError("--executor: '" + a.executor + "', expected local or slurm");
  }
  if (a.jobs < 0) throw UsageError("-j: expected a positive number");
  for (const auto& f : a.force) {
    if (f != "all" && std::find(StageOrder().begin(), StageOrder().end(), f) == StageOrder().end()) {
      throw UsageError("--force " + f +
                       ": unknown stage, expected surface, viewpoints, visibility, graph, "
                       "optimize, export or all");
    }
  }
  return a;
}

std::string StagesDir(const Pipeline& p, const Args& a) {
  if (!a.stages_dir.empty()) return fs::absolute(a.stages_dir).lexically_normal().string();
  if (!p.stages_dir.empty()) return p.stages_dir;
  if (const char* env = std::getenv("VIEWTOUR_STAGES_DIR"); env && *env) return env;
  return fs::path(SelfExe()).parent_path().string();
}

std::vector<std::string> SelectedDatasets(const Pipeline& p, const Args& a) {
  std::vector<std::string> out;
  if (a.datasets.empty()) {
    for (const auto& d : p.datasets) out.push_back(d.name);
    return out;
  }
  for (const auto& name : a.datasets) {
    bool found = false;
    for (const auto& d : p.datasets) found = found || d.name == name;
    if (!found) {
      std::string known;
      for (const auto& d : p.datasets) known += (known.empty() ? "" : ", ") + d.name;
      throw UsageError("--datasets: no dataset named '" + name + "' (known: " + known + ")");
    }
    out.push_back(name);
  }
  return out;
}

void CheckValid(const Pipeline& p, Catalog& catalog, const std::vector<std::string>& stages,
                bool check_meshes = true) {
  std::vector<std::string> errors = Validate(p, catalog, stages, check_meshes);
  if (errors.empty()) return;
  std::string all;
  for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
  throw InputError(all);
}

std::mutex print_mutex;

void PrintLine(const std::string& dataset, const std::string& stage, const std::string& word,
               const std::string& detail) {
  std::lock_guard<std::mutex> lock(print_mutex);
  std::printf("%-12s %-11s %-8s %s\n", dataset.c_str(), stage.c_str(), word.c_str(),
              detail.c_str());
  std::fflush(stdout);
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f s", s);
  return buf;
}

bool Forced(const Args& a, const std::string& stage) {
  return std::find(a.force.begin(), a.force.end(), stage) != a.force.end() ||
         std::find(a.force.begin(), a.force.end(), "all") != a.force.end();
}

int RunLocal(Engine& engine, const Args& a, const std::vector<std::string>& datasets) {
  auto start = std::chrono::steady_clock::now();
  std::atomic<size_t> next{0};
  std::atomic<int> ran{0}, skipped{0}, failed{0};
  std::mutex failed_mutex;
  std::vector<std::string> failed_names;
  int jobs = a.jobs > 0 ? a.jobs : engine.pipeline().jobs;
  jobs = std::max(1, std::min<int>(jobs, static_cast<int>(datasets.size())));
  auto worker = [&]() {
    for (size_t i; (i = next++) < datasets.size();) {
      const Dataset& d = engine.FindDataset(datasets[i]);
      std::string failed_stage;
      std::set<std::string> forced_run;  // stages rerun here, so downstream must be re-checked
      for (const auto& stage : engine.stages()) {
        if (!failed_stage.empty()) {
          PrintLine(d.name, stage, "not run", "(upstream " + failed_stage + " failed)");
          continue;
        }
        ExecOptions opt;
        opt.force = Forced(a, stage);
        StageResult r;
        try {
          if (a.dry_run) {
            StageState s = engine.State(d, stage);
            if (s.entry_ok && !opt.force) {
              PrintLine(d.name, stage, "skip", s.linked_key == s.key ? "(up to date)"
                                                                     : "(cached result reused)");
            } else if (!s.key_known) {
              PrintLine(d.name, stage, "would run", "(" + s.unknown_reason + ")");
            } else {
              PrintLine(d.name, stage, "would run",
                        "(" + (opt.force ? std::string("--force") : engine.WhyRun(d, stage, s)) +
                            ")");
            }
            continue;
          }
          r = engine.Execute(d, stage, opt);
        } catch (const Error& e) {
          r.outcome = Outcome::kFailed;
          r.reason = e.what();
        }
        switch (r.outcome) {
          case Outcome::kSkipped:
            ++skipped;
            PrintLine(d.name, stage, "skipped", "(" + r.reason + ")");
            break;
          case Outcome::kRan:
            ++ran;
            PrintLine(d.name, stage, "ran", Seconds(r.seconds) + " (" + r.reason + ")");
            break;
          case Outcome::kFailed:
          case Outcome::kBlocked:
            ++failed;
            failed_stage = stage;
            PrintLine(d.name, stage, "FAILED",
                      "(" + r.reason + ")" + (r.log.empty() ? "" : " log: " + r.log));
            {
              std::lock_guard<std::mutex> lock(failed_mutex);
              failed_names.push_back(d.name + " (" + stage + ")");
            }
            break;
        }
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < jobs; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  engine.memo().Save();
  if (a.dry_run) return 0;
  double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string failures;
  std::sort(failed_names.begin(), failed_names.end());
  for (const auto& f : failed_names) failures += (failures.empty() ? "" : ", ") + f;
  std::printf("viewtour: %d ran, %d skipped, %d failed%s in %.2f s; outputs in %s/runs\n",
              ran.load(), skipped.load(), failed.load(),
              failures.empty() ? "" : (" (" + failures + ")").c_str(), seconds,
              engine.pipeline().workdir.c_str());
  return failed > 0 ? 1 : 0;
}

std::string SqueueState(const std::string& job_id) {
  try {
    ProcessResult q = RunCapture(
        {"squeue", "-h", "-o", "%T", "-t", "PD,R,CG,CF,S", "-j", job_id}, "/dev/null");
    std::string s = q.output.substr(0, q.output.find('\n'));
    return s;
  } catch (const std::exception&) {
    return "";
  }
}

int Status(Engine& engine, const std::vector<std::string>& datasets) {
  int not_ok = 0;
  for (const auto& name : datasets) {
    const Dataset& d = engine.FindDataset(name);
    for (const auto& stage : engine.stages()) {
      StageState s = engine.State(d, stage);
      fs::path runs = engine.RunsDir(d.name);
      nlohmann::json job = ReadJson((runs / (stage + ".job")).string());
      nlohmann::json failure = ReadJson((runs / (stage + ".failed")).string());
      std::string word, detail;
      if (s.entry_ok) {
        word = "up to date";
        detail = "key " + s.key.substr(0, 12) + (s.linked_key == s.key ? "" : ", not linked yet");
      } else if (std::string state; job.is_object() &&
                 !(state = SqueueState(job.value("job_id", ""))).empty()) {
        word = "submitted";
        detail = "Slurm job " + job.value("job_id", "") + " " + state;
      } else if (s.key_known && s.failure.is_object()) {
        word = "failed";
        detail = "exit " + std::to_string(s.failure.value("exit_code", -1)) + ": " +
                 s.failure.value("message", "") + "; log " + s.failure.value("log", "");
      } else if (!s.key_known && failure.is_object()) {
        word = "failed";
        detail = "earlier run: " + failure.value("message", "") + "; log " +
                 failure.value("log", "");
      } else if (s.key_known && !s.damage.empty()) {
        word = "stale";
        detail = "cached output damaged: " + s.damage;
      } else if (s.key_known && !s.linked_key.empty()) {
        word = "stale";
        detail = engine.WhyRun(d, stage, s);
      } else if (!s.key_known && !s.linked_key.empty()) {
        word = "stale";
        detail = s.unknown_reason;
      } else {
        word = "missing";
        detail = s.key_known ? "never built" : s.unknown_reason;
      }
      if (word != "up to date") ++not_ok;
      std::printf("%-12s %-11s %-10s %s\n", d.name.c_str(), stage.c_str(), word.c_str(),
                  detail.c_str());
    }
  }
  engine.memo().Save();
  std::printf("viewtour: %s\n", not_ok ? (std::to_string(not_ok) + " stages not up to date").c_str()
                                       : "everything up to date");
  return 0;
}

bool InUse(const fs::path& lock_file) {
  int fd = open(lock_file.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return false;
  bool busy = flock(fd, LOCK_EX | LOCK_NB) != 0;
  close(fd);
  return busy;
}

int Clean(Engine& engine, bool dry_run) {
  const Pipeline& p = engine.pipeline();
  std::set<std::string> used;  // "stage/key"
  for (const auto& d : p.datasets) {
    for (const auto& stage : StageOrder()) {
      std::error_code ec;
      fs::path link = fs::path(engine.RunsDir(d.name)) / stage;
      if (fs::is_symlink(link, ec)) {
        used.insert(stage + "/" + fs::read_symlink(link, ec).filename().string());
      }
      if (engine.catalog().Available(stage)) {
        try {
          StageState s = engine.State(d, stage);
          if (s.entry_ok) used.insert(stage + "/" + s.key);
        } catch (const Error&) {
        }
      }
    }
  }
  size_t removed = 0;
  uintmax_t bytes = 0;
  for (const auto& stage : StageOrder()) {
    fs::path dir = engine.StageDir(stage);
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    for (const auto& e : fs::directory_iterator(dir)) {
      std::string name = e.path().filename().string();
      if (name.rfind(".lock-", 0) == 0) continue;
      std::string key = name;
      bool leftover = false;
      for (const char* prefix : {".tmp-", ".old-", ".chunks-"}) {
        if (name.rfind(prefix, 0) == 0) {
          key = name.substr(std::string(prefix).size(), 64);
          leftover = true;
        }
      }
      if (!leftover && used.count(stage + "/" + name)) continue;
      if (!e.is_directory()) continue;
      if (InUse(dir / (".lock-" + key))) continue;  // a run is writing it right now
      uintmax_t size = 0;
      for (const auto& f : fs::recursive_directory_iterator(e.path(), ec)) {
        if (f.is_regular_file()) size += f.file_size();
      }
      std::printf("%s %s/%s (%.1f MB)\n", dry_run ? "would remove" : "removed", stage.c_str(),
                  name.c_str(), size / 1e6);
      if (!dry_run) {
        fs::remove_all(e.path(), ec);
        if (!leftover) fs::remove(dir / (".lock-" + key), ec);
      }
      ++removed;
      bytes += size;
    }
  }
  std::printf("viewtour: %s %zu cache entries (%.1f MB)\n", dry_run ? "would remove" : "removed",
              removed, bytes / 1e6);
  return 0;
}

int Main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return kExitOk;
    }
    if (a == "--version") {
      std::cout << "viewtour " << VIEWTOUR_VERSION << "\n";
      return kExitOk;
    }
  }
  Args a = ParseArgs(argc, argv);
  Pipeline p = LoadPipeline(a.pipeline, a.sets);
  if (!a.executor.empty()) p.executor = a.executor;
  // validate leaves the workdir alone; the other commands remember --describe answers.
  Catalog catalog(StagesDir(p, a), a.command == "validate" ? std::string()
                                   : (fs::path(p.workdir) / "cache" / "describe-memo.json").string());
  catalog.Preload(StageOrder());
  std::vector<std::string> stages = PlanStages(catalog, a.until);
  if (a.command == "exec-stage") {
    Engine engine(p, catalog, stages);
    ExecStageRequest req;
    req.dataset = a.dataset, req.stage = a.stage, req.force = Forced(a, a.stage);
    req.threads = a.threads, req.chunk = a.chunk, req.chunks = a.chunks;
    req.merge_chunks = a.merge_chunks, req.region_task = a.region_task;
    req.region_tasks = a.region_tasks, req.retries = a.retries, req.merge_parts = a.merge_parts;
    return ExecStage(engine, req);
  }
  std::vector<std::string> datasets = SelectedDatasets(p, a);
  if (a.command == "validate") {
    CheckValid(p, catalog, stages);
    std::printf("%s: valid (%zu datasets, stages %s..%s in %s)\n", a.pipeline.c_str(),
                p.datasets.size(), stages.front().c_str(), stages.back().c_str(),
                catalog.stages_dir().c_str());
    return kExitOk;
  }
  CheckValid(p, catalog, stages, /*check_meshes=*/false);
  Engine engine(p, catalog, stages);
  if (a.command == "status") return Status(engine, datasets);
  if (a.command == "clean") return Clean(engine, a.dry_run);
  if (a.command == "slurm-script") {
    SlurmPlan plan = WriteSlurmScripts(engine, datasets, a.force, a.script_dir, a.stages_dir);
    for (const auto& l : plan.skipped_lines) std::printf("%s\n", l.c_str());
    for (const auto& j : plan.jobs) {
      // "demo optimize regions [3 tasks; after demo.graph; cpus 1, mem 2G]: DIR/... (why)"
      std::string detail;
      if (j.tasks > 1) detail += std::to_string(j.tasks) + " tasks";
      if (!j.after.empty()) {
        std::string after;
        for (const auto& dep : j.after) {
          after += (after.empty() ? "" : ", ") + dep;
        }
        detail += (detail.empty() ? "" : "; ") + after;
      }
      if (!j.resources.empty()) detail += (detail.empty() ? "" : "; ") + j.resources;
      std::printf("%s %s%s%s: %s/%s (%s)\n", j.dataset.c_str(), j.stage.c_str(),
                  j.kind == "stage" ? "" : (" " + j.kind).c_str(),
                  detail.empty() ? "" : (" [" + detail + "]").c_str(), plan.dir.c_str(),
                  j.script.c_str(), j.reason.c_str());
    }
    std::printf("viewtour: %zu job scripts; submit them with %s/submit.sh\n", plan.jobs.size(),
                plan.dir.c_str());
    engine.memo().Save();
    return kExitOk;
  }
  if (p.executor == "slurm" && !a.dry_run) {
    char stamp[32];
    std::time_t now = std::time(nullptr);
    std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%S", std::gmtime(&now));
    std::string dir = (fs::path(p.workdir) / "slurm" / (std::string(stamp) + "-" +
                                                         std::to_string(getpid()))).string();
    SlurmPlan plan = WriteSlurmScripts(engine, datasets, a.force, dir, a.stages_dir);
    engine.memo().Save();
    return SubmitAndMaybeWait(engine, plan, a.wait);
  }
  return RunLocal(engine, a, datasets);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Main(argc, argv);
  } catch (const Error& e) {
    std::fprintf(stderr, "viewtour: error: %s\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "viewtour: error: %s\n", e.what());
    return kExitOther;
  }
}
