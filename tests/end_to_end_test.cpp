// The runner `viewtour` with the real stages: the bundled demo pipeline end to end (cache
// reruns), a real city model end to end (ranges, geo-reference, byte-identical artifacts for
// 1 and all threads), and the example pipeline files validated against the real stages' options.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/test_helpers.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;

const char* kStages[] = {"surface", "viewpoints", "visibility", "graph", "optimize", "export"};

struct Result {
  int rc = -1;
  std::string out;
  std::map<std::string, std::string> word;  // "dataset/stage" -> ran | skipped | FAILED | ...
};

// Runs a command; the runner prints one "dataset stage word" line per stage.
Result Sh(const std::string& cmd) {
  Result r;
  r.rc = test::RunCommand(cmd, &r.out);
  std::istringstream lines(r.out);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream ls(line);
    std::string d, s, w;
    if (ls >> d >> s >> w) r.word[d + "/" + s] = w;
  }
  return r;
}

void ExpectWords(const Result& r, const std::string& dataset, const std::vector<std::string>& words) {
  for (size_t i = 0; i < words.size(); ++i) {
    const std::string key = dataset + "/" + kStages[i];
    EXPECT_EQ(r.word.count(key) ? r.word.at(key) : "", words[i]) << dataset << " " << kStages[i] << "\n" << r.out;
  }
}

const std::vector<std::string> kAllRan(6, "ran"), kAllSkipped(6, "skipped");

// The stages next to viewtour, or where VIEWTOUR_STAGES_DIR says (the runner reads it too).
class DemoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* s : kStages) {
      ASSERT_TRUE(fs::exists(test::BinDir() / (std::string("viewtour-") + s)))
          << "viewtour-" << s << " is not built in " << test::BinDir();
    }
  }
};

// Issue 14 acceptance: a multi-file CityGML street (the three Ingolstadt LoD3 buildings,
// EPSG:32632) plans end to end through the runner with `mesh:` a folder.
TEST_F(DemoTest, CityGmlFolderPlansEndToEnd) {
  fs::path dir = test::FreshTempDir("citygml-street");
  fs::create_directories(dir / "street");
  for (const char* id : {"4018150a", "4018206", "4018215"}) {
    fs::create_symlink(test::Dataset("ingolstadt_lod3_buildings/" + std::string(id) + ".gml"),
                       dir / "street" / (std::string(id) + ".gml"));
  }
  std::ofstream(dir / "pipeline.yaml")
      << "workdir: work\ndatasets:\n  - name: street\n    mesh: street\n"
         "surface: {sample_spacing: 1.0}\nviewpoints: {target_gsd_cm: 0.5, viewpoint_spacing: 8.0}\n"
         "optimize: {solver: ga, time_limit: 3}\nexport: {formats: all}\n";
  Result r = Sh("cd " + dir.string() + " && SOURCE_DATE_EPOCH=1700000000 VIEWTOUR_STAGES_DIR=" +
                test::BinDir().string() + " " + VIEWTOUR_EXE + " run");
  ASSERT_EQ(r.rc, 0) << r.out;
  ExpectWords(r, "street", kAllRan);
  std::ifstream log(dir / "work" / "runs" / "street" / "surface" / "log.txt");
  std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("4018215.gml: citygml"), std::string::npos) << text;
  // The map formats need the CRS, which came from the CityGML srsName.
  fs::path out = dir / "work" / "runs" / "street" / "export" / "export";
  bool kml = false, plan = false;
  for (const auto& e : fs::directory_iterator(out))
    kml = kml || e.path().extension() == ".kml", plan = plan || e.path().extension() == ".plan";
  EXPECT_TRUE(kml);
  EXPECT_TRUE(plan);
  fs::remove_all(dir);
}

TEST_F(DemoTest, RealStagesRerunOnlyWhatChanged) {
  fs::path pipeline = fs::path(VIEWTOUR_SOURCE_DIR) / "pipeline.yaml";
  fs::path work = test::FreshTempDir("demo-test");
  // The greedy solver keeps this fast; the GA's own tests cover it.
  std::string base = std::string("SOURCE_DATE_EPOCH=1700000000 ") + VIEWTOUR_EXE + " run " +
                     pipeline.string() + " --set workdir=" + work.string() +
                     " --set optimize.solver=greedy";
  Result first = Sh(base);
  ASSERT_EQ(first.rc, 0) << first.out;
  ExpectWords(first, "demo", kAllRan);
  auto t0 = std::chrono::steady_clock::now();
  Result second = Sh(base);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("no-change rerun of the demo: %.2f s\n", seconds);
  ExpectWords(second, "demo", kAllSkipped);
  Result opt = Sh(base + " --set optimize.seed=7");
  ASSERT_EQ(opt.rc, 0) << opt.out;
  ExpectWords(opt, "demo", {"skipped", "skipped", "skipped", "skipped", "ran", "ran"});
  Result threads = Sh(base + " --set visibility.threads=1 --set surface.log_level=warn");
  ExpectWords(threads, "demo", kAllSkipped);
  EXPECT_TRUE(fs::exists(work / "runs" / "demo" / "export" / "export" / "mission_01.plan"));
  fs::remove_all(work);
}

// Ten Dutch houses (3DBAG CityJSON, RD New coordinates) through all six stages with the runner:
// the plan covers every constrained sample min_views times, lands where the houses are, and the
// artifacts of every stage are the same bytes with one thread as with all cores.
TEST_F(DemoTest, RealCityModelEndToEndIsDeterministicAndGeoreferenced) {
  const fs::path root = test::FreshTempDir("real-e2e");
  const std::string mesh = test::Dataset("bag3d_multi_lod_10bldg/multi_lod.city.json");
  const fs::path pipeline = root / "pipeline.yaml";
  {
    std::ofstream out(pipeline);
    out << "workdir: work\n"
           "datasets:\n"
           "  - name: bag3d\n"
           "    mesh: " << mesh << "\n"
           "    surface: {crs: \"EPSG:28992\"}\n"   // the file has RD coordinates, no CRS
           "surface: {sample_spacing: 1.0}\n"
           "viewpoints: {viewpoint_spacing: 8.0}\n"
           "visibility: {min_views: 3}\n"
           "optimize: {solver: greedy, seed: 1}\n"
           "export: {formats: all}\n";
  }
  const std::string run = std::string("SOURCE_DATE_EPOCH=1700000000 ") + VIEWTOUR_EXE + " run " +
                          pipeline.string();
  Result all = Sh(run + " --set workdir=" + (root / "all").string());
  ASSERT_EQ(all.rc, 0) << all.out;
  ExpectWords(all, "bag3d", kAllRan);
  std::string one_thread = " --set workdir=" + (root / "one").string();
  for (const char* s : kStages) one_thread += std::string(" --set ") + s + ".threads=1";
  Result one = Sh(run + one_thread);
  ASSERT_EQ(one.rc, 0) << one.out;
  ExpectWords(one, "bag3d", kAllRan);
  ExpectWords(Sh(run + " --set workdir=" + (root / "all").string()), "bag3d", kAllSkipped);

  // Every file every stage wrote (logs and status aside: they hold timings) is the same bytes.
  size_t compared = 0;
  for (const char* s : kStages) {
    const fs::path a = root / "all" / "runs" / "bag3d" / s, b = root / "one" / "runs" / "bag3d" / s;
    for (const auto& e : fs::recursive_directory_iterator(a)) {
      if (!e.is_regular_file()) continue;
      const std::string name = e.path().filename().string();
      if (name == "log.txt" || name == "status.json") continue;
      const fs::path other = b / fs::relative(e.path(), a);
      ASSERT_TRUE(fs::exists(other)) << other;
      EXPECT_TRUE(test::ReadFile(e.path()) == test::ReadFile(other)) << s << ": " << name << " differs";
      ++compared;
    }
  }
  std::printf("%zu files compared between 1 and all threads\n", compared);
  EXPECT_GE(compared, 10u);

  // Ranges: 348 LoD2.2 triangles of ten houses at 1-m spacing; the greedy plan is feasible.
  const fs::path out = root / "all" / "runs" / "bag3d" / "export" / "export";
  const nlohmann::json summary = nlohmann::json::parse(test::ReadFile(out / "summary.json"));
  const auto& counts = summary["counts"];
  EXPECT_EQ(counts["mesh_faces"].get<int>(), 348);
  EXPECT_GT(counts["samples"].get<int>(), 800);
  EXPECT_LT(counts["samples"].get<int>(), 3000);
  EXPECT_GT(counts["viewpoints"].get<int>(), 20);
  EXPECT_GE(counts["photos"].get<int>(), 10);
  const auto& coverage = summary["coverage"];
  EXPECT_GT(coverage["constrained_samples"].get<int>(), 0);
  EXPECT_EQ(coverage["constrained_with_min_views"], coverage["constrained_samples"]);
  EXPECT_GE(coverage["mean_views_per_sample"].get<double>(), 3.0);
  EXPECT_GT(summary["flight"]["length_m"].get<double>(), 100.0);
  EXPECT_LT(summary["flight"]["length_m"].get<double>(), 20000.0);
  // RD New (153.3 km, 414.1 km) is near 's-Hertogenbosch: every waypoint of the QGC plan too.
  EXPECT_EQ(summary["georef"]["crs"], "EPSG:28992");
  const nlohmann::json plan = nlohmann::json::parse(test::ReadFile(out / "mission_01.plan"));
  size_t waypoints = 0;
  for (const auto& it : plan["mission"]["items"]) {
    if (it["command"] != 16) continue;  // MAV_CMD_NAV_WAYPOINT
    const double lat = it["params"][4].get<double>(), lon = it["params"][5].get<double>();
    EXPECT_NEAR(lat, 51.716, 0.01);
    EXPECT_NEAR(lon, 5.363, 0.015);
    ++waypoints;
  }
  EXPECT_GT(waypoints, 10u);
  fs::remove_all(root);
}

TEST_F(DemoTest, ExamplePipelinesMatchTheRealStages) {
  fs::path examples = fs::path(VIEWTOUR_SOURCE_DIR) / "datasets" / "examples";
  // The Den Haag tile is in datasets/: the example must validate as it is.
  Result tile = Sh(std::string(VIEWTOUR_EXE) + " validate " + (examples / "denhaag_tile.yaml").string());
  EXPECT_EQ(tile.rc, 0) << tile.out;
  // UrbanScene3D is not shipped: every option must be valid, only the meshes are missing.
  Result r = Sh(std::string(VIEWTOUR_EXE) + " validate " + (examples / "urbanscene3d.yaml").string());
  std::istringstream lines(r.out);
  std::string line;
  int missing = 0;
  while (std::getline(lines, line)) {
    if (line.empty()) continue;
    if (line.find("does not exist, expected a mesh file") != std::string::npos) {
      ++missing;
    } else if (line.rfind("viewtour: error:", 0) != 0 || line.find("does not exist") == std::string::npos) {
      ADD_FAILURE() << "unexpected: " << line;
    }
  }
  if (!fs::exists(fs::path(std::getenv("HOME") ? std::getenv("HOME") : "/") / "data" / "UrbanScene3D")) {
    EXPECT_EQ(missing, 3) << r.out;
  }
  Result top = Sh(std::string(VIEWTOUR_EXE) + " validate " +
                  (fs::path(VIEWTOUR_SOURCE_DIR) / "pipeline.yaml").string());
  EXPECT_EQ(top.rc, 0) << top.out;
}

}  // namespace
}  // namespace viewtour
