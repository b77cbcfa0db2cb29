#include "tools/runner/slurm.h"

#include <hdf5.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "common/error.h"
#include "tools/runner/process.h"

namespace fs = std::filesystem;

namespace viewtour::runner {

unsigned long long Hdf5Rows(const std::string& file, const std::string& dataset) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw InputError(file + ": cannot open as HDF5, expected a viewtour artifact");
  hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  if (d < 0) {
    H5Fclose(f);
    throw InputError(file + ": no dataset " + dataset);
  }
  hid_t space = H5Dget_space(d);
  hsize_t dims[8] = {0};
  int rank = H5Sget_simple_extent_dims(space, dims, nullptr);
  H5Sclose(space);
  H5Dclose(d);
  H5Fclose(f);
  if (rank < 1) throw InputError(file + ": " + dataset + " has no rows");
  return dims[0];
}

namespace {

std::string VarName(const std::string& dataset, const std::string& stage, const std::string& kind) {
  std::string v = "j_" + dataset + "_" + stage + (kind == "stage" ? "" : "_" + kind);
  for (auto& c : v) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return v;
}

bool UsesChunks(Engine& engine, const std::string& stage) {
  if (stage != "visibility" || engine.pipeline().slurm.visibility_chunks <= 1) return false;
  const auto& opts = engine.catalog().Get(stage).options;
  return opts.count("range_start") && opts.count("range_size") && opts.count("merge");
}

// Region tasks of a decomposed optimize for one dataset, 1 for one plain job:
// executor.slurm.optimize_tasks when the stage declares region_task and merge_parts and the
// dataset's optimize decomposes: solver ga (the only one that does; the others refuse
// --region_task), not `regions: 1`, not `regions: 0` (auto) with `preset: paper` (auto is for
// the default preset only); capped by `regions: N`.
int RegionTasks(Engine& engine, const Dataset& d) {
  const Pipeline& p = engine.pipeline();
  if (p.slurm.optimize_tasks <= 1) return 1;
  const StageDescription& desc = engine.catalog().Get("optimize");
  if (!desc.options.count("region_task") || !desc.options.count("merge_parts")) return 1;
  std::vector<std::string> errors;
  Invocation inv = Resolve(p, d, desc, engine.stages(), &errors);
  auto option = [&](const std::string& name, const nlohmann::json& fallback) {
    return inv.key_options.contains(name) ? inv.key_options[name] : fallback;
  };
  nlohmann::json regions = option("regions", 0);
  long long n = regions.is_number_integer() ? regions.get<long long>() : 0;
  if (option("solver", "ga") != "ga" || n == 1 || (n <= 0 && option("preset", "default") == "paper")) {
    return 1;
  }
  if (n <= 0) return p.slurm.optimize_tasks;
  return static_cast<int>(std::min<long long>(p.slurm.optimize_tasks, n));
}

std::string Resources(const SlurmStageSettings& st) {
  std::string r;
  auto add = [&](const std::string& what, const std::string& v) {
    r += (r.empty() ? "" : ", ") + what + " " + v;
  };
  if (st.partition) add("partition", *st.partition);
  if (st.cpus) add("cpus", std::to_string(*st.cpus));
  if (st.mem) add("mem", *st.mem);
  if (st.time) add("time", *st.time);
  return r;
}

}  // namespace

SlurmPlan WriteSlurmScripts(Engine& engine, const std::vector<std::string>& datasets,
                            const std::vector<std::string>& force, const std::string& dir,
                            const std::string& stages_dir_arg) {
  const Pipeline& p = engine.pipeline();
  SlurmPlan plan;
  plan.dir = fs::absolute(dir).lexically_normal().string();
  fs::create_directories(fs::path(plan.dir) / "logs");
  const std::string self = SelfExe();
  auto forced = [&](const std::string& s) {
    for (const auto& f : force) {
      if (f == s || f == "all") return true;
    }
    return false;
  };
  // 1. Per dataset: the stages to submit (not up to date, forced, or downstream of one that is).
  std::vector<std::string> group_order;
  std::map<std::string, std::vector<std::string>> groups;  // stage list -> datasets
  std::map<std::string, std::vector<std::string>> stages_of;
  std::map<std::string, std::string> reason_of;  // "dataset/stage"
  std::map<std::string, int> region_tasks_of;    // dataset -> optimize region tasks
  for (const auto& name : datasets) {
    const Dataset& d = engine.FindDataset(name);
    std::set<std::string> submitted;
    std::string signature;
    for (const auto& stage : engine.stages()) {
      StageState s = engine.State(d, stage);
      bool upstream_submitted = false;
      for (const auto& in : engine.catalog().Get(stage).inputs) {
        upstream_submitted = upstream_submitted || (!in.producer.empty() && submitted.count(in.producer));
      }
      if (s.entry_ok && !forced(stage) && !upstream_submitted) {
        char line[256];
        std::snprintf(line, sizeof line, "%-12s %-11s %-8s %s", d.name.c_str(), stage.c_str(),
                      "skipped", s.linked_key == s.key ? "(up to date)" : "(cached result reused)");
        plan.skipped_lines.push_back(line);
        continue;
      }
      reason_of[d.name + "/" + stage] = forced(stage)        ? "--force"
                                        : upstream_submitted ? "upstream runs in this submission"
                                                             : engine.WhyRun(d, stage, s);
      submitted.insert(stage);
      stages_of[d.name].push_back(stage);
      signature += stage + ",";
      if (stage == "optimize") {
        // Datasets share the optimize jobs only with the same number of region tasks.
        region_tasks_of[d.name] = RegionTasks(engine, d);
        if (region_tasks_of[d.name] > 1) signature += "*" + std::to_string(region_tasks_of[d.name]) + ",";
      }
    }
    if (signature.empty()) continue;
    if (!groups.count(signature)) group_order.push_back(signature);
    groups[signature].push_back(d.name);
  }
  // 2. Per group of datasets needing the same stages: one job per stage, an array job across
  //    the datasets when there are several (task i = dataset i, aftercorr between stages).
  for (const auto& signature : group_order) {
    const std::vector<std::string>& members = groups[signature];
    const std::vector<std::string>& stages = stages_of[members.front()];
    const bool array = members.size() > 1;
    const std::string tag = array ? members.front() + "+" + std::to_string(members.size() - 1) : members.front();
    std::set<std::string> in_group(stages.begin(), stages.end());
    const int region_tasks = in_group.count("optimize") ? region_tasks_of[members.front()] : 1;
    auto fans_out = [&](const std::string& s) {  // an array of parts + a merge job
      return UsesChunks(engine, s) || (s == "optimize" && region_tasks > 1);
    };
    for (const auto& stage : stages) {
      std::vector<std::string> after;  // "afterok:var" or "aftercorr:var"
      for (const auto& in : engine.catalog().Get(stage).inputs) {
        if (in.producer.empty() || !in_group.count(in.producer)) continue;
        bool chunked_up = fans_out(in.producer);
        after.push_back(std::string(array ? "aftercorr:" : "afterok:") +
                        VarName(tag, in.producer, chunked_up ? "merge" : "stage"));
      }
      std::string common = ShellQuote(self) + " exec-stage " + ShellQuote(p.file) +
                           " --dataset \"$dataset\" --stage " + stage;
      if (!stages_dir_arg.empty()) {  // absolute: the jobs run in the pipeline's folder
        common += " --stages_dir " + ShellQuote(fs::absolute(stages_dir_arg).lexically_normal().string());
      }
      for (const auto& set : p.set_overrides) common += " --set " + ShellQuote(set);
      if (forced(stage)) common += " --force " + stage;
      common += " --threads \"${SLURM_CPUS_PER_TASK:-0}\"";
      auto write_job = [&](const std::string& kind, const std::string& command,
                           const std::vector<std::string>& deps, int tasks, int per_dataset,
                           const SlurmStageSettings& st) {
        SlurmJob job;
        job.dataset = tag, job.datasets = members, job.stage = stage, job.kind = kind;
        job.after = deps, job.tasks = tasks, job.per_dataset = per_dataset;
        job.resources = Resources(st);
        job.var = VarName(tag, stage, kind);
        job.script = tag + "." + stage + (kind == "stage" ? "" : "." + kind) + ".sbatch";
        job.reason = reason_of[members.front() + "/" + stage];
        std::ofstream out(fs::path(plan.dir) / job.script);
        out << "#!/bin/bash\n";
        out << "#SBATCH --job-name=vt." << tag << "." << stage
            << (kind == "stage" ? "" : "." + kind) << "\n";
        out << "#SBATCH --output=" << plan.dir << "/logs/" << tag << "." << stage
            << (kind == "stage" ? "" : "." + kind) << (tasks > 1 ? ".%A_%a" : ".%j") << ".out\n";
        out << "#SBATCH --chdir=" << p.base_dir << "\n";
        if (tasks > 1) out << "#SBATCH --array=0-" << tasks - 1 << "\n";
        if (st.partition) out << "#SBATCH --partition=" << *st.partition << "\n";
        if (st.account) out << "#SBATCH --account=" << *st.account << "\n";
        if (st.qos) out << "#SBATCH --qos=" << *st.qos << "\n";
        if (st.time) out << "#SBATCH --time=" << *st.time << "\n";
        if (st.cpus) out << "#SBATCH --cpus-per-task=" << *st.cpus << "\n";
        if (st.mem) out << "#SBATCH --mem=" << *st.mem << "\n";
        for (const auto& a : st.extra_args) out << "#SBATCH " << a << "\n";
        for (const auto& m : members) out << "# " << m << ": " << reason_of[m + "/" + stage] << "\n";
        out << "set -euo pipefail\n";
        out << "datasets=(";
        for (const auto& m : members) out << " " << ShellQuote(m);
        out << " )\n";
        out << "task=${SLURM_ARRAY_TASK_ID:-0}\n";
        out << "dataset=${datasets[$((task / " << per_dataset << "))]}\n";
        out << "exec " << command << "\n";
        out.close();
        fs::permissions(fs::path(plan.dir) / job.script, fs::perms::owner_all | fs::perms::group_read |
                        fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
        plan.jobs.push_back(job);
      };
      const int k = static_cast<int>(members.size());
      const SlurmStageSettings st = p.slurm.For(stage);
      // Chunk and region tasks cannot line up with the per-dataset upstream tasks: they wait
      // for all of them.
      std::vector<std::string> all_after;
      for (auto a : after) all_after.push_back("afterok:" + a.substr(a.find(':') + 1));
      if (UsesChunks(engine, stage)) {
        int c = p.slurm.visibility_chunks;
        write_job("chunks", common + " --chunk $((task % " + std::to_string(c) + ")) --chunks " +
                                std::to_string(c), all_after, k * c, c, st);
        write_job("merge", common + " --merge-chunks " + std::to_string(c),
                  {"afterok:" + VarName(tag, stage, "chunks")}, array ? k : 1, 1, st);
      } else if (stage == "optimize" && region_tasks > 1) {
        // Task d*T + i solves the regions r % T == i of dataset d into a part file; the merge
        // (afterok on the whole array) stitches them and promotes the entry.
        const std::string t = std::to_string(region_tasks);
        write_job("regions", common + " --region-task $((task % " + t + ")) --region-tasks " + t +
                                 " --retries " + std::to_string(p.slurm.optimize_retries),
                  all_after, k * region_tasks, region_tasks, p.slurm.For("optimize_region"));
        write_job("merge", common + " --merge-parts " + t,
                  {"afterok:" + VarName(tag, stage, "regions")}, array ? k : 1, 1, st);
      } else {
        write_job("stage", common, after, array ? k : 1, 1, st);
      }
    }
  }
  std::ofstream sh(fs::path(plan.dir) / "submit.sh");
  sh << "#!/bin/bash\n# Submits the viewtour jobs in this folder; prints 'dataset stage kind jobid'.\n";
  sh << "set -euo pipefail\ncd \"$(dirname \"$0\")\"\n";
  for (const auto& job : plan.jobs) {
    sh << job.var << "=$(sbatch --parsable";
    if (!job.after.empty()) {
      // Group the dependencies by type: afterok:a:b,aftercorr:c
      std::map<std::string, std::string> by_type;
      for (const auto& a : job.after) {
        std::string type = a.substr(0, a.find(':')), var = a.substr(a.find(':') + 1);
        by_type[type] += ":${" + var + "%%;*}";
      }
      std::string spec;
      for (const auto& [type, vars] : by_type) spec += (spec.empty() ? "" : ",") + type + vars;
      sh << " --kill-on-invalid-dep=yes --dependency=" << spec;
    }
    sh << " " << job.script << ")\n";
    for (size_t i = 0; i < job.datasets.size(); ++i) {
      std::string id = "${" + job.var + "%%;*}";
      if (job.tasks > 1) {
        // The dataset's task (for chunks and regions: the array id, covering all its tasks).
        id += job.kind == "chunks" || job.kind == "regions" ? "" : "_" + std::to_string(i);
      }
      sh << "echo " << job.datasets[i] << " " << job.stage << " " << job.kind << " \"" << id
         << "\"\n";
    }
  }
  sh.close();
  fs::permissions(fs::path(plan.dir) / "submit.sh", fs::perms::owner_all | fs::perms::group_read |
                  fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  return plan;
}

int SubmitAndMaybeWait(Engine& engine, const SlurmPlan& plan, bool wait) {
  for (const auto& l : plan.skipped_lines) std::printf("%s\n", l.c_str());
  if (plan.jobs.empty()) {
    std::printf("nothing to submit: every stage is up to date\n");
    return 0;
  }
  ProcessResult r = RunCapture({"bash", (fs::path(plan.dir) / "submit.sh").string()});
  std::map<std::string, std::string> job_of;  // "dataset/stage" -> last job id (the merge)
  std::vector<std::string> ids;
  std::istringstream lines(r.output);
  std::string dataset, stage, kind, id;
  while (lines >> dataset >> stage >> kind >> id) {
    std::printf("%-12s %-11s %-8s (Slurm %s job %s)\n", dataset.c_str(), stage.c_str(),
                "submitted", kind.c_str(), id.c_str());
    job_of[dataset + "/" + stage] = id;
    ids.push_back(id);
    fs::create_directories(engine.RunsDir(dataset));
    WriteJsonAtomic((fs::path(engine.RunsDir(dataset)) / (stage + ".job")).string(),
                    {{"job_id", id}, {"kind", kind}, {"scripts", plan.dir}});
  }
  std::fflush(stdout);
  if (r.exit_code != 0) {
    std::fprintf(stderr, "viewtour: sbatch failed (%s/submit.sh exit %d); submitted %zu of %zu jobs\n",
                 plan.dir.c_str(), r.exit_code, ids.size(), plan.jobs.size());
    return 1;
  }
  if (!wait) return 0;
  // Poll every queued job and filter here: `squeue -j LIST` fails as a whole once one of the
  // ids has been purged (MinJobAge), and pending arrays show as 12_[0-3].
  std::set<std::string> base_ids;
  for (const auto& i : ids) base_ids.insert(i.substr(0, i.find('_')));
  int failures = 0;
  while (true) {
    ProcessResult q = RunCapture({"squeue", "-h", "-o", "%i", "-t", "PD,R,CG,CF,S"}, "/dev/null");
    if (q.exit_code != 0) {
      if (++failures >= 10) {
        std::fprintf(stderr, "viewtour: squeue keeps failing; stopped waiting\n");
        break;
      }
    } else {
      failures = 0;
      bool ours = false;
      std::istringstream queued(q.output);
      std::string id;
      while (queued >> id) ours = ours || base_ids.count(id.substr(0, id.find('_')));
      if (!ours) break;
    }
    std::this_thread::sleep_for(std::chrono::seconds(engine.pipeline().slurm.poll_seconds));
  }
  int status = 0;
  std::set<std::string> done;
  for (const auto& job : plan.jobs) {
   for (const auto& dataset_name : job.datasets) {
    std::string k = dataset_name + "/" + job.stage;
    if (!done.insert(k).second) continue;
    const Dataset& d = engine.FindDataset(dataset_name);
    for (const auto& s : engine.stages()) engine.Invalidate(d, s);
    StageState st = engine.State(d, job.stage);
    if (st.entry_ok) {
      std::printf("%-12s %-11s ran      (Slurm job %s)\n", d.name.c_str(), job.stage.c_str(),
                  job_of[k].c_str());
    } else if (st.failure.is_object()) {
      std::printf("%-12s %-11s FAILED   (Slurm job %s; %s; log %s)\n", d.name.c_str(),
                  job.stage.c_str(), job_of[k].c_str(), st.failure.value("message", "").c_str(),
                  st.failure.value("log", "").c_str());
      status = 1;
    } else {
      std::printf("%-12s %-11s not run  (Slurm job %s did not run it: an upstream job failed "
                  "or it was cancelled; %s/logs)\n",
                  d.name.c_str(), job.stage.c_str(), job_of[k].c_str(), plan.dir.c_str());
      status = 1;
    }
   }
  }
  return status;
}

namespace {

std::string PartName(int task, int tasks) {
  return "part-" + std::to_string(task) + "-of-" + std::to_string(tasks);
}

void AppendText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::app) << text;
}

std::string CommandLine(const std::vector<std::string>& argv) {
  std::string line;
  for (const auto& a : argv) line += (line.empty() ? "" : " ") + ShellQuote(a);
  return line;
}

// One region task of a decomposed optimize: solves the regions r % tasks == task into
// .chunks-<key>/part-<task>-of-<tasks>.h5. A failed attempt (exit status, signal, or no part
// written) is rerun alone, `retries` times, in the same job; only the last failure is recorded.
int ExecRegionTask(Engine& engine, const Dataset& d, const StageState& s,
                   const ExecStageRequest& req, const fs::path& chunk_dir) {
  const int task = req.region_task, tasks = req.region_tasks;
  const std::string what = "region task " + std::to_string(task) + "/" + std::to_string(tasks);
  const fs::path out = chunk_dir / (PartName(task, tasks) + ".h5");
  const std::string log = (chunk_dir / (PartName(task, tasks) + ".log")).string();
  std::error_code ec;
  fs::remove(log, ec);
  ExecOptions opt;
  opt.threads = req.threads;
  opt.extra = {"--region_task", std::to_string(task) + "/" + std::to_string(tasks)};
  const std::vector<std::string> argv = engine.StageArgv(d, req.stage, out.string(), opt);
  const int attempts = 1 + std::max(0, req.retries);
  auto t0 = std::chrono::steady_clock::now();
  for (int attempt = 1;; ++attempt) {
    AppendText(log, "# viewtour: dataset " + d.name + ", stage " + req.stage + ", key " + s.key +
                        ", " + what + ", attempt " + std::to_string(attempt) + " of " +
                        std::to_string(attempts) + "\n# " + CommandLine(argv) + "\n");
    ProcessResult r = RunToLog(argv, log, chunk_dir.string());
    if (r.exit_code == 0 && fs::exists(out, ec)) {
      double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("%s %s %s done in %.1f s%s\n", d.name.c_str(), req.stage.c_str(), what.c_str(),
                  seconds,
                  attempt > 1 ? (", attempt " + std::to_string(attempt)).c_str() : "");
      return 0;
    }
    std::string problem = r.signal ? "killed by signal " + std::to_string(r.signal)
                          : r.exit_code != 0 ? "exit " + std::to_string(r.exit_code)
                                             : "exit 0 but no part written";
    std::string line = ErrorLine(log);
    fs::remove(out, ec);
    if (attempt >= attempts) {
      std::string kept = engine.RecordFailure(d, req.stage, s, log, r.exit_code ? r.exit_code : 1,
                                              what + ": " + line);
      std::fprintf(stderr, "%s %s %s FAILED after %d attempt%s (%s: %s) log %s\n", d.name.c_str(),
                   req.stage.c_str(), what.c_str(), attempts, attempts > 1 ? "s" : "",
                   problem.c_str(), line.c_str(), kept.c_str());
      return 1;
    }
    std::string note = d.name + " " + req.stage + " " + what + " attempt " +
                       std::to_string(attempt) + " of " + std::to_string(attempts) + " failed (" +
                       problem + ": " + line + "); rerunning this task alone";
    AppendText(log, "# viewtour: " + note + "\n");
    std::printf("%s\n", note.c_str());
    std::fflush(stdout);
  }
}

// The merge job of a decomposed optimize: every part of the `tasks` region tasks must be there
// (else exit 3 naming the missing one, nothing promoted); the stage stitches them
// (--merge_parts, refusing parts of other inputs or regions missing or twice) and the entry is
// promoted like any stage's. Its log.txt holds every task's log, then the merge's.
int ExecMergeParts(Engine& engine, const Dataset& d, const ExecStageRequest& req,
                   const fs::path& chunk_dir) {
  const int tasks = req.merge_parts;
  FileLock lock((fs::path(engine.StageDir(req.stage)) / (".lock-" + engine.State(d, req.stage).key)).string());
  engine.Invalidate(d, req.stage);
  StageState s = engine.State(d, req.stage);  // another merge may have promoted it meanwhile
  if (s.entry_ok && !req.force) {
    std::printf("%s %s skipped (up to date)\n", d.name.c_str(), req.stage.c_str());
    return 0;
  }
  std::string tmp = engine.NewTempDir(req.stage, s.key);
  std::string log = (fs::path(tmp) / "log.txt").string();
  AppendText(log, "# viewtour: dataset " + d.name + ", stage " + req.stage + ", key " + s.key +
                      ", merge of " + std::to_string(tasks) + " region tasks\n");
  std::string list, missing;
  for (int i = 0; i < tasks; ++i) {
    fs::path part = chunk_dir / (PartName(i, tasks) + ".h5");
    std::ifstream task_log(chunk_dir / (PartName(i, tasks) + ".log"));
    if (task_log) {
      std::ostringstream text;
      text << task_log.rdbuf();
      AppendText(log, "# region task " + std::to_string(i) + "/" + std::to_string(tasks) +
                          "\n" + text.str() + "\n");
    }
    std::error_code ec;
    if (!fs::exists(part, ec) && missing.empty()) {
      missing = "optimize merge: part " + std::to_string(i) + " of " + std::to_string(tasks) +
                " is missing (" + part.string() + "): region task " + std::to_string(i) + "/" +
                std::to_string(tasks) + " did not finish; expected every region task's part";
    }
    list += (list.empty() ? "" : ",") + part.string();
  }
  std::error_code ec;
  if (!missing.empty()) {
    AppendText(log, "viewtour: error: " + missing + "\n");
    std::string kept = engine.RecordFailure(d, req.stage, s, log, kExitBadInput, missing);
    fs::remove_all(tmp, ec);
    std::fprintf(stderr, "%s %s merge FAILED (%s) log %s\n", d.name.c_str(), req.stage.c_str(),
                 missing.c_str(), kept.c_str());
    return kExitBadInput;
  }
  ExecOptions opt;
  opt.threads = req.threads;
  opt.extra = {"--merge_parts", list};
  std::vector<std::string> argv =
      engine.StageArgv(d, req.stage, (fs::path(tmp) / OutputName(req.stage)).string(), opt);
  AppendText(log, "# merge\n# " + CommandLine(argv) + "\n");
  auto t0 = std::chrono::steady_clock::now();
  ProcessResult r = RunToLog(argv, log, tmp);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (r.exit_code != 0 || !fs::exists(fs::path(tmp) / OutputName(req.stage), ec)) {
    std::string line = ErrorLine(log);
    std::string kept = engine.RecordFailure(d, req.stage, s, log, r.exit_code ? r.exit_code : 1, line);
    fs::remove_all(tmp, ec);
    std::fprintf(stderr, "%s %s merge FAILED (exit %d: %s) log %s\n", d.name.c_str(),
                 req.stage.c_str(), r.exit_code, line.c_str(), kept.c_str());
    return r.exit_code == kExitBadInput ? kExitBadInput : 1;
  }
  engine.Promote(d, req.stage, s, tmp, seconds, argv);
  engine.memo().Save();
  fs::remove_all(chunk_dir, ec);
  std::printf("%s %s ran (merged %d region tasks)\n", d.name.c_str(), req.stage.c_str(), tasks);
  return 0;
}

}  // namespace

int ExecStage(Engine& engine, const ExecStageRequest& req) {
  const std::string& dataset = req.dataset;
  const std::string& stage = req.stage;
  const bool force = req.force;
  const int chunk = req.chunk, chunks = req.chunks, merge_chunks = req.merge_chunks;
  const Dataset& d = engine.FindDataset(dataset);
  if ((req.region_task >= 0 || req.merge_parts > 0) && stage != "optimize") {
    throw UsageError("--region-task and --merge-parts are for the optimize stage, not " + stage);
  }
  if (req.region_task >= 0 && (req.region_tasks < 1 || req.region_task >= req.region_tasks)) {
    throw UsageError("--region-task " + std::to_string(req.region_task) +
                     ": expected 0 <= task < --region-tasks (" +
                     std::to_string(req.region_tasks) + ")");
  }
  ExecOptions opt;
  opt.force = force;
  opt.threads = req.threads;
  if (chunk < 0 && merge_chunks <= 0 && req.region_task < 0 && req.merge_parts <= 0) {
    StageResult r = engine.Execute(d, stage, opt);
    engine.memo().Save();
    const char* word = r.outcome == Outcome::kRan       ? "ran"
                       : r.outcome == Outcome::kSkipped ? "skipped"
                       : r.outcome == Outcome::kFailed  ? "FAILED"
                                                        : "not run";
    std::printf("%s %s %s (%s) log %s\n", dataset.c_str(), stage.c_str(), word, r.reason.c_str(),
                r.log.c_str());
    return r.outcome == Outcome::kRan || r.outcome == Outcome::kSkipped ? 0 : 1;
  }
  StageState s = engine.State(d, stage);
  if (!s.key_known) {
    std::fprintf(stderr, "%s %s: %s\n", dataset.c_str(), stage.c_str(), s.unknown_reason.c_str());
    return 1;
  }
  if (s.entry_ok && !force) {
    std::printf("%s %s skipped (up to date)\n", dataset.c_str(), stage.c_str());
    return 0;
  }
  fs::path chunk_dir = fs::path(engine.StageDir(stage)) / (".chunks-" + s.key);
  fs::create_directories(chunk_dir);
  if (req.region_task >= 0) return ExecRegionTask(engine, d, s, req, chunk_dir);
  if (req.merge_parts > 0) return ExecMergeParts(engine, d, req, chunk_dir);
  if (chunk >= 0) {
    StageState vp = engine.State(d, "viewpoints");
    unsigned long long n = Hdf5Rows(vp.output_path, "/viewpoints/positions");
    unsigned long long size = (n + chunks - 1) / chunks, start = chunk * size;
    if (start >= n) {
      std::printf("%s %s chunk %d/%d empty (%llu viewpoints)\n", dataset.c_str(), stage.c_str(),
                  chunk, chunks, n);
      return 0;
    }
    opt.extra = {"--range_start", std::to_string(start), "--range_size", std::to_string(size)};
    std::string out = (chunk_dir / ("chunk-" + std::to_string(chunk) + ".h5")).string();
    std::string log = (chunk_dir / ("chunk-" + std::to_string(chunk) + ".log")).string();
    std::vector<std::string> argv = engine.StageArgv(d, stage, out, opt);
    ProcessResult r = RunToLog(argv, log, chunk_dir.string());
    if (r.exit_code != 0) {
      std::string line = ErrorLine(log);
      std::string kept = engine.RecordFailure(d, stage, s, log, r.exit_code, line);
      std::fprintf(stderr, "%s %s chunk %d FAILED (exit %d: %s) log %s\n", dataset.c_str(),
                   stage.c_str(), chunk, r.exit_code, line.c_str(), kept.c_str());
      return 1;
    }
    std::printf("%s %s chunk %d/%d done: viewpoints [%llu, %llu)\n", dataset.c_str(), stage.c_str(),
                chunk, chunks, start, std::min(n, start + size));
    return 0;
  }
  FileLock lock((fs::path(engine.StageDir(stage)) / (".lock-" + s.key)).string());
  std::string list;
  for (int i = 0; i < merge_chunks; ++i) {
    fs::path f = chunk_dir / ("chunk-" + std::to_string(i) + ".h5");
    if (fs::exists(f)) list += (list.empty() ? "" : ",") + f.string();
  }
  std::string tmp = engine.NewTempDir(stage, s.key);
  std::string log = (fs::path(tmp) / "log.txt").string();
  {
    std::ofstream l(log);
    for (int i = 0; i < merge_chunks; ++i) {
      std::ifstream c(chunk_dir / ("chunk-" + std::to_string(i) + ".log"));
      if (c) l << "# chunk " << i << "\n" << c.rdbuf() << "\n";
    }
  }
  opt.extra = {"--merge", list};
  std::vector<std::string> argv =
      engine.StageArgv(d, stage, (fs::path(tmp) / OutputName(stage)).string(), opt);
  auto t0 = std::chrono::steady_clock::now();
  ProcessResult r = RunToLog(argv, log, tmp);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::error_code ec;
  if (r.exit_code != 0 || !fs::exists(fs::path(tmp) / OutputName(stage))) {
    std::string line = ErrorLine(log);
    std::string kept = engine.RecordFailure(d, stage, s, log, r.exit_code, line);
    fs::remove_all(tmp, ec);
    std::fprintf(stderr, "%s %s merge FAILED (exit %d: %s) log %s\n", dataset.c_str(),
                 stage.c_str(), r.exit_code, line.c_str(), kept.c_str());
    return 1;
  }
  engine.Promote(d, stage, s, tmp, seconds, argv);
  engine.memo().Save();
  fs::remove_all(chunk_dir, ec);
  std::printf("%s %s ran (merged %d chunks)\n", dataset.c_str(), stage.c_str(), merge_chunks);
  return 0;
}

}  // namespace viewtour::runner
