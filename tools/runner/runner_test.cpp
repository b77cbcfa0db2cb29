// Tests of the runner `viewtour` as a process, against fake stages (testdata/fake_stage.sh:
// same --describe contract, outputs that depend only on options and input bytes) for the cache
// logic. The runner against the real stages: tests/end_to_end_test.cpp.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <utime.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>

namespace fs = std::filesystem;

namespace {

struct Result {
  int rc = -1;
  std::string out;
  std::map<std::string, std::string> word;  // "dataset/stage" -> ran | skipped | FAILED | ...
};

Result Sh(const std::string& cmd) {
  Result r;
  FILE* f = popen((cmd + " 2>&1").c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) r.out.append(buf, n);
  int status = pclose(f);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::istringstream lines(r.out);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream ls(line);
    std::string d, s, w;
    if (ls >> d >> s >> w) r.word[d + "/" + s] = w;
  }
  return r;
}

std::string Read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void Write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

const char* kStages[] = {"surface", "viewpoints", "visibility", "graph", "optimize", "export"};

class RunnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("viewtour-runner-test-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bin");
    for (const char* s : kStages) {
      fs::create_symlink(FAKE_STAGE_SCRIPT, dir_ / "bin" / (std::string("viewtour-") + s));
    }
    Write(dir_ / "meshes" / "a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    Write(dir_ / "meshes" / "b.obj", "v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n");
    Write(dir_ / "meshes" / "bad.obj", "BAD vertex\n");
    WritePipeline("  - {name: a, mesh: meshes/a.obj}\n");
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  void WritePipeline(const std::string& datasets, const std::string& extra = "") {
    Write(dir_ / "pipeline.yaml", "workdir: work\nstages_dir: bin\ncamera:\n  focal_mm: 10\n"
                                  "datasets:\n" + datasets + "optimize:\n  time_limit: 5\n" + extra);
  }
  Result Viewtour(const std::string& args, const std::string& env = "") {
    return Sh("cd " + dir_.string() + " && " + env + " " + VIEWTOUR_EXE + " " + args);
  }
  std::vector<fs::path> Entries(const std::string& stage) {
    std::vector<fs::path> out;
    fs::path d = dir_ / "work" / "cache" / stage;
    if (!fs::exists(d)) return out;
    for (const auto& e : fs::directory_iterator(d)) {
      if (e.is_directory() && e.path().filename().string()[0] != '.') out.push_back(e.path());
    }
    return out;
  }
  fs::path dir_;
};

void ExpectWords(const Result& r, const std::string& dataset,
                 const std::vector<std::string>& words) {
  for (size_t i = 0; i < words.size(); ++i) {
    EXPECT_EQ(r.word.count(dataset + "/" + kStages[i]) ? r.word.at(dataset + "/" + kStages[i]) : "",
              words[i])
        << dataset << " " << kStages[i] << "\n" << r.out;
  }
}

const std::vector<std::string> kAllRan(6, "ran"), kAllSkipped(6, "skipped");

TEST_F(RunnerTest, FirstRunRunsEverythingAndANoChangeRerunSkipsEverything) {
  Result first = Viewtour("run");
  ASSERT_EQ(first.rc, 0) << first.out;
  ExpectWords(first, "a", kAllRan);
  EXPECT_TRUE(fs::exists(dir_ / "work" / "runs" / "a" / "optimize" / "solution.h5"));
  EXPECT_TRUE(fs::exists(dir_ / "work" / "runs" / "a" / "export" / "export" / "plan.csv"));
  Result second = Viewtour("run");
  ASSERT_EQ(second.rc, 0) << second.out;
  ExpectWords(second, "a", kAllSkipped);
  EXPECT_NE(second.out.find("(up to date)"), std::string::npos);
}

TEST_F(RunnerTest, OptimizeOptionChangeRerunsOptimizeAndExportOnly) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  Result r = Viewtour("run --set optimize.time_limit=7");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", {"skipped", "skipped", "skipped", "skipped", "ran", "ran"});
  EXPECT_NE(r.out.find("option time_limit changed (5.0 -> 7.0)"), std::string::npos) << r.out;
  // Going back to the old value finds the old entries again.
  ExpectWords(Viewtour("run"), "a", kAllSkipped);
}

TEST_F(RunnerTest, SampleSpacingChangeRerunsEverythingDownstreamOfSurface) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  Result r = Viewtour("run --set surface.sample_spacing=0.25");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", kAllRan);
  EXPECT_NE(r.out.find("option sample_spacing changed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("input surface changed"), std::string::npos) << r.out;
}

TEST_F(RunnerTest, TouchingTheMeshRerunsNothingButNewBytesDo) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  fs::path mesh = dir_ / "meshes" / "a.obj";
  struct utimbuf times {1000000000, 1000000000};
  ASSERT_EQ(utime(mesh.c_str(), &times), 0);
  ExpectWords(Viewtour("run"), "a", kAllSkipped);
  Write(mesh, "v 0 0 0\nv 3 0 0\nv 0 3 0\nf 1 2 3\n");
  Result r = Viewtour("run");
  ExpectWords(r, "a", kAllRan);
  EXPECT_NE(r.out.find("mesh content changed"), std::string::npos) << r.out;
}

TEST_F(RunnerTest, SameMeshBytesAtAnotherPathHitTheCache) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  fs::create_directories(dir_ / "elsewhere");
  fs::copy_file(dir_ / "meshes" / "a.obj", dir_ / "elsewhere" / "renamed.obj");
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n  - {name: copy, mesh: elsewhere/renamed.obj}\n");
  Result r = Viewtour("run");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "copy", kAllSkipped);
  EXPECT_NE(r.out.find("cached result reused"), std::string::npos) << r.out;
  EXPECT_EQ(Entries("surface").size(), 1u);
  EXPECT_EQ(fs::read_symlink(dir_ / "work" / "runs" / "copy" / "export"),
            fs::read_symlink(dir_ / "work" / "runs" / "a" / "export"));
}

TEST_F(RunnerTest, ThreadsAndLogLevelChangeNothing) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  Result r = Viewtour("run --set surface.threads=1 --set optimize.log_level=debug "
                      "--set visibility.threads=2");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", kAllSkipped);
}

TEST_F(RunnerTest, StageVersionIsPartOfTheKey) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  // A rebuilt stage with a new version (a new file, so the --describe memo asks again).
  std::string script = Read(FAKE_STAGE_SCRIPT);
  for (size_t at; (at = script.find("${FAKE_STAGE_VERSION:-0.1.0}")) != std::string::npos;) {
    script.replace(at, std::string("${FAKE_STAGE_VERSION:-0.1.0}").size(), "0.2.0");
  }
  Write(dir_ / "fake2.sh", script);
  fs::permissions(dir_ / "fake2.sh", fs::perms::owner_all);
  for (const char* s : kStages) {
    fs::path link = dir_ / "bin" / (std::string("viewtour-") + s);
    fs::remove(link);
    fs::create_symlink(dir_ / "fake2.sh", link);
  }
  Result r = Viewtour("run");
  ExpectWords(r, "a", kAllRan);
  EXPECT_NE(r.out.find("version 0.1.0 -> 0.2.0"), std::string::npos) << r.out;
}

TEST_F(RunnerTest, CameraBlockReachesEveryStageDeclaringTheOption) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  std::string vp = Read(dir_ / "work" / "runs" / "a" / "viewpoints" / "viewpoints.h5");
  std::string ex = Read(dir_ / "work" / "runs" / "a" / "export" / "export" / "plan.csv");
  EXPECT_NE(vp.find("option focal_mm 10.0"), std::string::npos) << vp;
  EXPECT_NE(ex.find("option focal_mm 10.0"), std::string::npos) << ex;
  // A per-dataset camera override wins over the shared block, only for that dataset.
  WritePipeline("  - name: a\n    mesh: meshes/a.obj\n    camera: {focal_mm: 24}\n");
  Result r = Viewtour("run");
  ExpectWords(r, "a", {"skipped", "ran", "ran", "ran", "ran", "ran"});
}

TEST_F(RunnerTest, DroneBlockReachesOnlyTheStagesDeclaringEachKey) {
  // SPEC 2.7: drone: works like camera: each key goes to the stages that declare it.
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n",
                "drone:\n  profile: m350\n  battery_wh: 100\n");
  ASSERT_EQ(Viewtour("run").rc, 0);
  fs::path runs = dir_ / "work" / "runs" / "a";
  std::string vp = Read(runs / "viewpoints" / "viewpoints.h5");
  std::string opt = Read(runs / "optimize" / "solution.h5");
  std::string ex = Read(runs / "export" / "export" / "plan.csv");
  EXPECT_NE(vp.find("option profile m350"), std::string::npos) << vp;
  EXPECT_EQ(vp.find("battery_wh"), std::string::npos) << vp;  // viewpoints does not declare it
  EXPECT_NE(opt.find("option profile m350"), std::string::npos) << opt;
  EXPECT_NE(opt.find("option battery_wh 100.0"), std::string::npos) << opt;
  EXPECT_NE(ex.find("option battery_wh 100.0"), std::string::npos) << ex;
  EXPECT_EQ(Read(runs / "graph" / "graph.h5").find("profile"), std::string::npos);
  // A battery change reruns only the stages that take the battery; the cache key follows it.
  Result r = Viewtour("run --set drone.battery_wh=50");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", {"skipped", "skipped", "skipped", "skipped", "ran", "ran"});
  EXPECT_NE(r.out.find("option battery_wh changed (100.0 -> 50.0)"), std::string::npos) << r.out;
  // The dataset's drone block wins over the shared one, and DATASET.drone.key=value over both.
  WritePipeline("  - name: a\n    mesh: meshes/a.obj\n    drone: {gimbal_pitch_deg: [-90, 0]}\n",
                "drone:\n  profile: m350\n  battery_wh: 100\n");
  r = Viewtour("run");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", {"skipped", "ran", "ran", "ran", "ran", "ran"});
  EXPECT_NE(Read(runs / "viewpoints" / "viewpoints.h5").find("option gimbal_pitch_deg -90.0,0.0"),
            std::string::npos);
  r = Viewtour("run --set a.drone.profile=px4_x500");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(Read(runs / "viewpoints" / "viewpoints.h5").find("option profile px4_x500"),
            std::string::npos);
  EXPECT_NE(Read(runs / "optimize" / "solution.h5").find("option profile px4_x500"),
            std::string::npos);
  // A stage block still wins over the shared drone block for its own stage.
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n",
                "drone:\n  battery_wh: 100\nexport:\n  battery_wh: 200\n");
  ASSERT_EQ(Viewtour("run").rc, 0);
  EXPECT_NE(Read(runs / "optimize" / "solution.h5").find("option battery_wh 100.0"), std::string::npos);
  EXPECT_NE(Read(runs / "export" / "export" / "plan.csv").find("option battery_wh 200.0"),
            std::string::npos);
}

TEST_F(RunnerTest, DroneKeysNoStageDeclaresAndBadValuesAreValidationErrors) {
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", "drone:\n  batery_wh: 3\n");
  Result r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("drone.batery_wh: no stage declares this drone option"), std::string::npos)
      << r.out;
  WritePipeline("  - name: a\n    mesh: meshes/a.obj\n    drone: {profile: phantom}\n");
  r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("datasets[0].drone.profile: 'phantom' is not one of mavic3e, m350, px4_x500"),
            std::string::npos)
      << r.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", "drone: [1, 2]\n");
  r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("drone: expected a mapping of key: value"), std::string::npos) << r.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n");
  r = Viewtour("validate --set drone.battery_wh=-1");
  EXPECT_NE(r.out.find("--set drone.battery_wh=-1: drone.battery_wh: -1.0 is below the minimum 0"),
            std::string::npos)
      << r.out;
  r = Viewtour("validate --set nosuch.drone.profile=m350");
  EXPECT_NE(r.out.find("no dataset named 'nosuch'"), std::string::npos) << r.out;
}

TEST_F(RunnerTest, KilledStageLeavesNoPromotedOutputAndTheNextRunRedoesIt) {
  fs::path pidfile = dir_ / "stage.pid";
  pid_t runner = fork();
  if (runner == 0) {
    std::string cmd = "cd " + dir_.string() + " && FAKE_STAGE_SLEEP_graph=30 FAKE_STAGE_PIDFILE=" +
                      pidfile.string() + " exec " + VIEWTOUR_EXE + " run > run.log 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), nullptr);
    _exit(127);
  }
  for (int i = 0; i < 300 && !fs::exists(pidfile); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(fs::exists(pidfile)) << Read(dir_ / "run.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  pid_t stage = std::stoi(Read(pidfile));
  // The partial output exists only in a temporary folder.
  bool partial_in_tmp = false;
  for (const auto& e : fs::directory_iterator(dir_ / "work" / "cache" / "graph")) {
    std::string name = e.path().filename().string();
    if (name.rfind(".tmp-", 0) == 0 && fs::exists(e.path() / "graph.h5")) partial_in_tmp = true;
  }
  EXPECT_TRUE(partial_in_tmp);
  ASSERT_EQ(kill(stage, SIGKILL), 0);
  int status = 0;
  waitpid(runner, &status, 0);
  std::string log = Read(dir_ / "run.log");
  EXPECT_EQ(WEXITSTATUS(status), 1) << log;
  EXPECT_NE(log.find("graph       FAILED   (killed by signal 9"), std::string::npos) << log;
  EXPECT_TRUE(Entries("graph").empty());
  EXPECT_FALSE(fs::exists(dir_ / "work" / "runs" / "a" / "graph"));
  Result status_out = Viewtour("status");
  EXPECT_EQ(status_out.word["a/graph"], "failed") << status_out.out;
  Result again = Viewtour("run");
  ASSERT_EQ(again.rc, 0) << again.out;
  ExpectWords(again, "a", {"skipped", "skipped", "skipped", "ran", "ran", "ran"});
  EXPECT_EQ(Read(dir_ / "work" / "runs" / "a" / "graph" / "graph.h5").find("partial"),
            std::string::npos);
}

TEST_F(RunnerTest, KilledRunnerLeavesNoPromotedOutput) {
  fs::path pidfile = dir_ / "stage.pid";
  pid_t runner = fork();
  if (runner == 0) {
    setpgid(0, 0);
    std::string cmd = "cd " + dir_.string() + " && FAKE_STAGE_SLEEP_surface=30 FAKE_STAGE_PIDFILE=" +
                      pidfile.string() + " exec " + VIEWTOUR_EXE + " run > run.log 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), nullptr);
    _exit(127);
  }
  for (int i = 0; i < 300 && !fs::exists(pidfile); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(fs::exists(pidfile));
  kill(-runner, SIGKILL);  // the runner and the stage, as a crash or scancel would
  waitpid(runner, nullptr, 0);
  EXPECT_TRUE(Entries("surface").empty());
  Result again = Viewtour("run");
  ASSERT_EQ(again.rc, 0) << again.out;
  ExpectWords(again, "a", kAllRan);
  for (const auto& e : fs::directory_iterator(dir_ / "work" / "cache" / "surface")) {
    EXPECT_NE(e.path().filename().string().rfind(".tmp-", 0), 0u) << "leftover " << e.path();
  }
}

TEST_F(RunnerTest, TruncatedCachedArtifactIsDetectedAndRebuilt) {
  ASSERT_EQ(Viewtour("run").rc, 0);
  fs::path vis = dir_ / "work" / "runs" / "a" / "visibility" / "visibility.h5";
  fs::resize_file(vis, 5);
  Result st = Viewtour("status");
  EXPECT_EQ(st.word["a/visibility"], "stale") << st.out;
  EXPECT_NE(st.out.find("cached output damaged: visibility.h5: 5 bytes"), std::string::npos)
      << st.out;
  Result r = Viewtour("run");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "a", {"skipped", "skipped", "ran", "skipped", "skipped", "skipped"});
  EXPECT_GT(fs::file_size(vis), 5u);
}

TEST_F(RunnerTest, BatchWithOneBadDatasetCompletesTheOthersAndNamesTheFailure) {
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n  - {name: bad, mesh: meshes/bad.obj}\n"
                "  - {name: b, mesh: meshes/b.obj}\n  - {name: gone, mesh: meshes/gone.obj}\n");
  Result r = Viewtour("run -j 2");
  EXPECT_EQ(r.rc, 1) << r.out;
  ExpectWords(r, "a", kAllRan);
  ExpectWords(r, "b", kAllRan);
  ExpectWords(r, "bad", {"FAILED", "not", "not", "not", "not", "not"});
  EXPECT_NE(r.out.find("2 failed (bad (surface), gone (surface))"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("meshes/gone.obj: cannot read"), std::string::npos) << r.out;
  EXPECT_EQ(Viewtour("validate").rc, 3);  // validate does name the missing mesh
  fs::path log = dir_ / "work" / "logs" / "bad" / "surface.log";
  EXPECT_NE(r.out.find("log: " + log.string()), std::string::npos) << r.out;
  EXPECT_NE(Read(log).find("bad vertex"), std::string::npos);
  EXPECT_NE(r.out.find("bad.obj: line 1: bad vertex"), std::string::npos) << r.out;
}

TEST_F(RunnerTest, DatasetsUntilAndForceSelectWhatRuns) {
  Result r = Viewtour("run --until graph");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(r.word["a/graph"], "ran");
  EXPECT_EQ(r.word.count("a/visibility"), 0u) << r.out;
  EXPECT_EQ(r.word.count("a/optimize"), 0u) << r.out;
  Result dry = Viewtour("run --dry-run");
  EXPECT_EQ(dry.word["a/graph"], "skip") << dry.out;
  EXPECT_EQ(dry.word["a/visibility"], "would") << dry.out;
  EXPECT_TRUE(Entries("visibility").empty());
  Result forced = Viewtour("run --force graph");
  EXPECT_EQ(forced.word["a/graph"], "ran") << forced.out;
  EXPECT_NE(forced.out.find("(--force)"), std::string::npos);
  // Same bytes again: the forced graph has the same content hash, so optimize is not stale.
  ExpectWords(Viewtour("run"), "a", kAllSkipped);
}

TEST_F(RunnerTest, UnknownKeysAndBadValuesFailWithTheirPathAndLine) {
  Write(dir_ / "pipeline.yaml",
        "workdir: work\nstages_dir: bin\ndatasets:\n  - {name: a, mesh: meshes/a.obj}\n"
        "optimize:\n  time_limt: 5\n");
  Result r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("pipeline.yaml:6: optimize.time_limt: unknown option of viewtour-optimize"),
            std::string::npos)
      << r.out;
  Write(dir_ / "pipeline.yaml",
        "workdir: work\nstages_dir: bin\ndatasets:\n  - name: a\n    mesh: meshes/a.obj\n"
        "    surfce: {scale: 2}\n");
  r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3);
  EXPECT_NE(r.out.find("pipeline.yaml:6: datasets[0].surfce: unknown key"), std::string::npos)
      << r.out;
  Write(dir_ / "pipeline.yaml",
        "workdir: work\nstages_dir: bin\nexecuter: local\ndatasets:\n  - {name: a, mesh: meshes/a.obj}\n");
  r = Viewtour("run");
  EXPECT_EQ(r.rc, 3);
  EXPECT_NE(r.out.find("pipeline.yaml:3: executer: unknown key"), std::string::npos) << r.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", "surface:\n  sample_spacing: -1\n  up_axis: x\n");
  r = Viewtour("validate");
  EXPECT_EQ(r.rc, 3);
  EXPECT_NE(r.out.find(":10: surface.sample_spacing: -1.0 is below the minimum 0.001"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find(":11: surface.up_axis: 'x' is not one of auto, z, y"), std::string::npos)
      << r.out;
  r = Viewtour("validate --set optimize.seed=1.5");
  EXPECT_NE(r.out.find("--set optimize.seed=1.5: optimize.seed: 1.5 is not an integer"),
            std::string::npos)
      << r.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", "camera:\n  focal_mmm: 3\n");
  r = Viewtour("validate");
  EXPECT_NE(r.out.find("camera.focal_mmm: no stage declares this camera option"),
            std::string::npos)
      << r.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n");
  r = Viewtour("validate");
  EXPECT_EQ(r.rc, 0) << r.out;
  EXPECT_TRUE(!fs::exists(dir_ / "work" / "cache" / "surface") || Entries("surface").empty());
}

TEST_F(RunnerTest, StatusAndCleanFollowTheEntriesInUse) {
  Result st = Viewtour("status");
  EXPECT_EQ(st.word["a/surface"], "missing") << st.out;
  ASSERT_EQ(Viewtour("run").rc, 0);
  st = Viewtour("status");
  for (const char* s : kStages) EXPECT_EQ(st.word[std::string("a/") + s], "up") << st.out;
  st = Viewtour("status --set optimize.seed=9");
  EXPECT_EQ(st.word["a/optimize"], "stale") << st.out;
  EXPECT_NE(st.out.find("option seed changed (1 -> 9)"), std::string::npos) << st.out;
  EXPECT_EQ(st.word["a/export"], "stale") << st.out;
  ASSERT_EQ(Viewtour("run --set optimize.seed=9").rc, 0);
  EXPECT_EQ(Entries("optimize").size(), 2u);
  // The plain pipeline (seed 1) still uses the first entries: clean keeps them.
  Result keep = Viewtour("clean");
  EXPECT_EQ(Entries("optimize").size(), 2u) << keep.out;
  Result clean = Viewtour("clean --set optimize.seed=9");
  EXPECT_EQ(clean.rc, 0) << clean.out;
  EXPECT_EQ(Entries("optimize").size(), 1u) << clean.out;
  EXPECT_EQ(Entries("export").size(), 1u) << clean.out;
  EXPECT_EQ(Entries("surface").size(), 1u) << clean.out;
  // What is left is what the runs links use: a run with seed 9 is up to date.
  ExpectWords(Viewtour("run --set optimize.seed=9"), "a", kAllSkipped);
}

TEST_F(RunnerTest, SlurmScriptWritesOneJobPerStaleStageWithAfterokDependencies) {
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n  - {name: b, mesh: meshes/b.obj}\n",
                "executor:\n  type: local\n  slurm:\n    partition: cpu\n    time: \"01:00:00\"\n"
                "    cpus: 2\n    stages:\n      optimize: {cpus: 8, mem: 16G}\n");
  ASSERT_EQ(Viewtour("run --datasets a --until viewpoints").rc, 0);
  Result r = Viewtour("slurm-script jobs");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_FALSE(fs::exists(dir_ / "jobs" / "a.surface.sbatch"));  // cached: not submitted
  EXPECT_TRUE(fs::exists(dir_ / "jobs" / "a.visibility.sbatch"));
  EXPECT_TRUE(fs::exists(dir_ / "jobs" / "b.surface.sbatch"));
  std::string opt = Read(dir_ / "jobs" / "a.optimize.sbatch");
  EXPECT_NE(opt.find("#SBATCH --cpus-per-task=8"), std::string::npos) << opt;
  EXPECT_NE(opt.find("#SBATCH --mem=16G"), std::string::npos) << opt;
  EXPECT_NE(opt.find("#SBATCH --partition=cpu"), std::string::npos) << opt;
  EXPECT_NE(opt.find("exec-stage"), std::string::npos) << opt;
  std::string submit = Read(dir_ / "jobs" / "submit.sh");
  EXPECT_NE(submit.find("--dependency=afterok:${j_a_visibility%%;*}:${j_a_graph%%;*}"),
            std::string::npos)
      << submit;
  EXPECT_EQ(submit.find("j_a_surface="), std::string::npos) << submit;
  Result forced = Viewtour("slurm-script jobs2 --datasets a --force surface");
  ASSERT_EQ(forced.rc, 0) << forced.out;
  std::string surface = Read(dir_ / "jobs2" / "a.surface.sbatch");
  EXPECT_NE(surface.find("--stage surface --force surface --threads"), std::string::npos) << surface;
}

// Issue 14: `mesh:` as a folder, a glob or a list; the cache key covers every file's bytes.
TEST_F(RunnerTest, MeshFoldersGlobsAndListsAreOneDatasetKeyedByEveryFile) {
  Write(dir_ / "tiles" / "t1.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  Write(dir_ / "tiles" / "t2.obj", "v 5 0 0\nv 6 0 0\nv 5 1 0\nf 1 2 3\n");
  Write(dir_ / "tiles" / "SOURCE.txt", "not a mesh\n");
  WritePipeline("  - {name: folder, mesh: tiles}\n  - {name: glob, mesh: \"tiles/t*.obj\"}\n"
                "  - {name: list, mesh: [tiles/t1.obj, tiles/t2.obj]}\n"
                "  - {name: one, mesh: tiles/t1.obj}\n");
  Result r = Viewtour("run");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(r.word["folder/surface"], "ran") << r.out;
  // The same two files in the same order are one cache entry, whichever way they are named.
  EXPECT_EQ(r.word["glob/surface"], "skipped") << r.out;
  EXPECT_EQ(r.word["list/surface"], "skipped") << r.out;
  EXPECT_NE(r.out.find("cached result reused"), std::string::npos) << r.out;
  EXPECT_EQ(Entries("surface").size(), 2u);  // the pair, and t1 alone
  // New bytes in the second file rerun every dataset that reads it, and only those.
  Write(dir_ / "tiles" / "t2.obj", "v 5 0 0\nv 7 0 0\nv 5 1 0\nf 1 2 3\n");
  Result again = Viewtour("run");
  ASSERT_EQ(again.rc, 0) << again.out;
  EXPECT_EQ(again.word["folder/surface"], "ran") << again.out;
  EXPECT_NE(again.out.find("mesh content changed"), std::string::npos) << again.out;
  EXPECT_EQ(again.word["one/surface"], "skipped") << again.out;
  // A pattern that matches nothing is named by validate.
  WritePipeline("  - {name: none, mesh: \"tiles/*.gml\"}\n");
  Result v = Viewtour("validate");
  EXPECT_NE(v.rc, 0);
  EXPECT_NE(v.out.find("matches no file"), std::string::npos) << v.out;
}

// Issue 15: optimize decomposed into regions runs as an array job of region tasks + a merge job.
TEST_F(RunnerTest, SlurmScriptFansOptimizeOutIntoRegionTasksAndAMergeJob) {
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n  - {name: b, mesh: meshes/b.obj}\n",
                "executor:\n  slurm:\n    cpus: 2\n    optimize_tasks: 3\n    stages:\n"
                "      optimize: {mem: 8G, time: \"00:30:00\"}\n"
                "      optimize_region: {mem: 2G, cpus: 1}\n");
  Result r = Viewtour("slurm-script jobs");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_FALSE(fs::exists(dir_ / "jobs" / "a+1.optimize.sbatch"));
  std::string regions = Read(dir_ / "jobs" / "a+1.optimize.regions.sbatch");
  EXPECT_NE(regions.find("#SBATCH --array=0-5\n"), std::string::npos) << regions;  // 2 x 3
  EXPECT_NE(regions.find("#SBATCH --cpus-per-task=1\n"), std::string::npos) << regions;
  EXPECT_NE(regions.find("#SBATCH --mem=2G\n"), std::string::npos) << regions;
  EXPECT_NE(regions.find("#SBATCH --time=00:30:00\n"), std::string::npos) << regions;  // optimize's
  EXPECT_NE(regions.find("dataset=${datasets[$((task / 3))]}"), std::string::npos) << regions;
  EXPECT_NE(regions.find("--stage optimize --threads \"${SLURM_CPUS_PER_TASK:-0}\" --region-task "
                         "$((task % 3)) --region-tasks 3 --retries 1"),
            std::string::npos)
      << regions;
  std::string merge = Read(dir_ / "jobs" / "a+1.optimize.merge.sbatch");
  EXPECT_NE(merge.find("#SBATCH --array=0-1\n"), std::string::npos) << merge;  // one per dataset
  EXPECT_NE(merge.find("#SBATCH --cpus-per-task=2\n"), std::string::npos) << merge;
  EXPECT_NE(merge.find("#SBATCH --mem=8G\n"), std::string::npos) << merge;
  EXPECT_NE(merge.find("dataset=${datasets[$((task / 1))]}"), std::string::npos) << merge;
  EXPECT_NE(merge.find("--merge-parts 3\n"), std::string::npos) << merge;
  EXPECT_EQ(merge.find("--region-task"), std::string::npos) << merge;
  std::string submit = Read(dir_ / "jobs" / "submit.sh");
  // The region tasks wait for every upstream task (they do not line up with the datasets).
  EXPECT_NE(submit.find("j_a_1_optimize_regions=$(sbatch --parsable --kill-on-invalid-dep=yes "
                        "--dependency=afterok:${j_a_1_viewpoints%%;*}:${j_a_1_visibility%%;*}:"
                        "${j_a_1_graph%%;*} a+1.optimize.regions.sbatch)"),
            std::string::npos)
      << submit;
  EXPECT_NE(submit.find("j_a_1_optimize_merge=$(sbatch --parsable --kill-on-invalid-dep=yes "
                        "--dependency=afterok:${j_a_1_optimize_regions%%;*} a+1.optimize.merge.sbatch)"),
            std::string::npos)
      << submit;
  EXPECT_NE(submit.find("aftercorr:${j_a_1_surface%%;*}:${j_a_1_viewpoints%%;*}:${j_a_1_graph%%;*}:"
                        "${j_a_1_optimize_merge%%;*}:"),
            std::string::npos)
      << submit;  // export: dataset i's merge task
  EXPECT_NE(submit.find("echo b optimize regions \"${j_a_1_optimize_regions%%;*}\""),
            std::string::npos)
      << submit;
  EXPECT_NE(submit.find("echo b optimize merge \"${j_a_1_optimize_merge%%;*}_1\""),
            std::string::npos)
      << submit;
  EXPECT_NE(r.out.find("a+1 optimize regions [6 tasks; afterok:j_a_1_viewpoints, "
                       "afterok:j_a_1_visibility, afterok:j_a_1_graph; cpus 1, mem 2G, "
                       "time 00:30:00]: "),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("a+1 optimize merge [2 tasks; afterok:j_a_1_optimize_regions; cpus 2, "
                       "mem 8G, time 00:30:00]: "),
            std::string::npos)
      << r.out;
  // A lone dataset: an array of 3 region tasks and a plain merge job.
  Result one = Viewtour("slurm-script jobs1 --datasets a");
  ASSERT_EQ(one.rc, 0) << one.out;
  EXPECT_NE(Read(dir_ / "jobs1" / "a.optimize.regions.sbatch").find("#SBATCH --array=0-2\n"),
            std::string::npos);
  EXPECT_EQ(Read(dir_ / "jobs1" / "a.optimize.merge.sbatch").find("--array"), std::string::npos);
  // regions: 2 needs only 2 tasks; regions: 1 (monolithic) keeps one optimize job.
  ASSERT_EQ(Viewtour("slurm-script jobs2 --set optimize.regions=2").rc, 0);
  EXPECT_NE(Read(dir_ / "jobs2" / "a+1.optimize.regions.sbatch").find("--region-tasks 2 "),
            std::string::npos);
  ASSERT_EQ(Viewtour("slurm-script jobs3 --set optimize.regions=1").rc, 0);
  EXPECT_TRUE(fs::exists(dir_ / "jobs3" / "a+1.optimize.sbatch"));
  EXPECT_FALSE(fs::exists(dir_ / "jobs3" / "a+1.optimize.regions.sbatch"));
  // Only the GA decomposes: a greedy dataset keeps one optimize job (and, as a dataset needing
  // other jobs, its own jobs for every stage).
  ASSERT_EQ(Viewtour("slurm-script jobs5 --set b.optimize.solver=greedy").rc, 0);
  EXPECT_TRUE(fs::exists(dir_ / "jobs5" / "b.surface.sbatch"));
  EXPECT_NE(Read(dir_ / "jobs5" / "a.optimize.regions.sbatch").find("#SBATCH --array=0-2\n"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(dir_ / "jobs5" / "b.optimize.sbatch"));
  EXPECT_FALSE(fs::exists(dir_ / "jobs5" / "b.optimize.regions.sbatch"));
  // optimize_tasks 1 (--set) is one job as before; the cache keys never see the executor.
  ASSERT_EQ(Viewtour("slurm-script jobs4 --set executor.slurm.optimize_tasks=1").rc, 0);
  EXPECT_TRUE(fs::exists(dir_ / "jobs4" / "a+1.optimize.sbatch"));
  std::string plain = Read(dir_ / "jobs4" / "a+1.optimize.sbatch");
  EXPECT_NE(plain.find("#SBATCH --mem=8G\n"), std::string::npos) << plain;
}

TEST_F(RunnerTest, RegionTaskSettingsAreCheckedWithFileAndLine) {
  auto expect_error = [&](const std::string& extra, const std::string& text) {
    WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", extra);
    Result v = Viewtour("validate");
    EXPECT_EQ(v.rc, 3) << v.out;
    EXPECT_NE(v.out.find(text), std::string::npos) << v.out;
  };
  expect_error("executor:\n  slurm:\n    optimize_tasks: -1\n",
               "pipeline.yaml:11: executor.slurm.optimize_tasks: expected an integer >= 0");
  expect_error("executor:\n  slurm:\n    optimize_retries: two\n",
               "pipeline.yaml:11: executor.slurm.optimize_retries: expected an integer >= 0");
  expect_error("executor:\n  slurm:\n    stages:\n      optimize_regoin: {mem: 2G}\n",
               "pipeline.yaml:12: executor.slurm.stages.optimize_regoin: unknown stage, expected "
               "one of surface, viewpoints, visibility, graph, optimize, optimize_region, export");
  expect_error("executor:\n  slurm:\n    stages:\n      optimize_region: {memory: 2G}\n",
               "pipeline.yaml:12: executor.slurm.stages.optimize_region.memory: unknown key");
  expect_error("executor:\n  slurm:\n    stages:\n      optimize_region: {cpus: 0}\n",
               "pipeline.yaml:12: executor.slurm.stages.optimize_region.cpus: expected an integer >= 1");
  WritePipeline("  - {name: a, mesh: meshes/a.obj, optimize: {region_task: 0/2}}\n");
  Result v = Viewtour("validate");
  EXPECT_EQ(v.rc, 3) << v.out;
  EXPECT_NE(v.out.find("pipeline.yaml:6: datasets[0].optimize.region_task: is set by the runner"),
            std::string::npos)
      << v.out;
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n");
  Result bad_set = Viewtour("validate --set executor.slurm.optimize_tasks=many");
  EXPECT_EQ(bad_set.rc, 2) << bad_set.out;
  EXPECT_NE(bad_set.out.find("expected an integer >= 0"), std::string::npos) << bad_set.out;
  EXPECT_EQ(Viewtour("validate --set executor.slurm.optimize_tasks=4").rc, 0);
}

// What the Slurm jobs run, without Slurm: the region tasks, then the merge, give the local
// run's cache key and bytes; a failed task is rerun alone; a merge lacking a part refuses.
TEST_F(RunnerTest, RegionTasksAndMergeEqualTheLocalRunAndAFailedTaskIsRetriedAlone) {
  WritePipeline("  - {name: a, mesh: meshes/a.obj}\n", "executor:\n  slurm:\n    optimize_tasks: 3\n");
  ASSERT_EQ(Viewtour("run --set workdir=local").rc, 0);
  ASSERT_EQ(Viewtour("run --until visibility").rc, 0);
  ASSERT_EQ(Viewtour("run --until graph").rc, 0);
  const std::string exec = "exec-stage pipeline.yaml --dataset a --stage optimize ";
  const std::string fault = "FAKE_STAGE_FAIL_ONCE=" + (dir_ / "fault1").string() +
                            " FAKE_STAGE_FAIL_TASK=1/3";
  for (int i = 0; i < 3; ++i) {
    Result t = Viewtour(exec + "--region-task " + std::to_string(i) + " --region-tasks 3 --retries 1",
                        fault);
    ASSERT_EQ(t.rc, 0) << t.out;
    if (i == 1) {
      EXPECT_NE(t.out.find("a optimize region task 1/3 attempt 1 of 2 failed (exit 1: "
                           "viewtour-optimize: error: injected fault in region task 1/3); "
                           "rerunning this task alone"),
                std::string::npos)
          << t.out;
      EXPECT_NE(t.out.find("a optimize region task 1/3 done in"), std::string::npos) << t.out;
    }
  }
  EXPECT_TRUE(fs::exists(dir_ / "fault1"));  // the fault did fire
  EXPECT_FALSE(fs::exists(dir_ / "work" / "runs" / "a" / "optimize.failed"));
  EXPECT_TRUE(Entries("optimize").empty());  // parts only, nothing promoted yet
  Result m = Viewtour(exec + "--merge-parts 3");
  ASSERT_EQ(m.rc, 0) << m.out;
  EXPECT_NE(m.out.find("a optimize ran (merged 3 region tasks)"), std::string::npos) << m.out;
  fs::path local = dir_ / "local" / "runs" / "a" / "optimize", slurm = dir_ / "work" / "runs" / "a" / "optimize";
  EXPECT_EQ(fs::read_symlink(local).filename(), fs::read_symlink(slurm).filename());
  EXPECT_EQ(Read(local / "solution.h5"), Read(slurm / "solution.h5"));
  std::string log = Read(slurm / "log.txt");
  EXPECT_NE(log.find("# region task 1/3"), std::string::npos) << log;
  EXPECT_NE(log.find("injected fault in region task 1/3"), std::string::npos) << log;
  EXPECT_NE(log.find("attempt 2 of 2"), std::string::npos) << log;
  for (const auto& e : fs::directory_iterator(dir_ / "work" / "cache" / "optimize")) {
    EXPECT_NE(e.path().filename().string().rfind(".chunks-", 0), 0u) << e.path();  // removed
  }
  Result after = Viewtour("run");
  EXPECT_EQ(after.word["a/optimize"], "skipped") << after.out;
  EXPECT_NE(after.out.find("a            optimize    skipped  (up to date)"), std::string::npos)
      << after.out;

  // Without retries the failure is recorded; the merge then refuses, naming the missing part.
  ASSERT_EQ(Viewtour("run --until graph --set optimize.seed=5").rc, 0);  // all upstream built
  const std::string exec5 = "exec-stage pipeline.yaml --set optimize.seed=5 --dataset a --stage optimize ";
  const std::string fault2 = "FAKE_STAGE_FAIL_ONCE=" + (dir_ / "fault2").string() +
                             " FAKE_STAGE_FAIL_TASK=1/3";
  ASSERT_EQ(Viewtour(exec5 + "--region-task 0 --region-tasks 3", fault2).rc, 0);
  Result failed = Viewtour(exec5 + "--region-task 1 --region-tasks 3 --retries 0", fault2);
  EXPECT_EQ(failed.rc, 1) << failed.out;
  EXPECT_NE(failed.out.find("a optimize region task 1/3 FAILED after 1 attempt (exit 1: "),
            std::string::npos)
      << failed.out;
  EXPECT_TRUE(fs::exists(dir_ / "work" / "runs" / "a" / "optimize.failed"));
  ASSERT_EQ(Viewtour(exec5 + "--region-task 2 --region-tasks 3", fault2).rc, 0);
  Result partial = Viewtour(exec5 + "--merge-parts 3");
  EXPECT_EQ(partial.rc, 3) << partial.out;
  EXPECT_NE(partial.out.find("a optimize merge FAILED (optimize merge: part 1 of 3 is missing ("),
            std::string::npos)
      << partial.out;
  EXPECT_NE(partial.out.find("part-1-of-3.h5): region task 1/3 did not finish"), std::string::npos)
      << partial.out;
  EXPECT_EQ(Entries("optimize").size(), 1u);  // only seed 1's
  Result st = Viewtour("status --set optimize.seed=5");
  EXPECT_NE(st.out.find("optimize    failed     exit 3: optimize merge: part 1 of 3 is missing"),
            std::string::npos)
      << st.out;
  // A part the stage refuses (region 0 twice): its exit 3 and error line are passed on.
  fs::path chunks;
  for (const auto& e : fs::directory_iterator(dir_ / "work" / "cache" / "optimize")) {
    if (e.path().filename().string().rfind(".chunks-", 0) == 0) chunks = e.path();
  }
  ASSERT_FALSE(chunks.empty());
  fs::copy_file(chunks / "part-0-of-3.h5", chunks / "part-1-of-3.h5");
  Result twice = Viewtour(exec5 + "--merge-parts 3");
  EXPECT_EQ(twice.rc, 3) << twice.out;
  EXPECT_NE(twice.out.find("part-1-of-3.h5: region 0 twice"), std::string::npos) << twice.out;
  EXPECT_EQ(Entries("optimize").size(), 1u);
  // The rerun of the missing task alone completes it.
  ASSERT_EQ(Viewtour(exec5 + "--region-task 1 --region-tasks 3").rc, 0);
  ASSERT_EQ(Viewtour(exec5 + "--merge-parts 3").rc, 0);
  EXPECT_EQ(Entries("optimize").size(), 2u);
  EXPECT_FALSE(fs::exists(dir_ / "work" / "runs" / "a" / "optimize.failed"));
  // Bad requests are usage errors.
  EXPECT_EQ(Viewtour(exec + "--region-task 3 --region-tasks 3").rc, 2);
  EXPECT_EQ(Viewtour("exec-stage pipeline.yaml --dataset a --stage graph --merge-parts 2").rc, 2);
}

}  // namespace
