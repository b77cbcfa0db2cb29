// Runs the viewtour-surface executable: bad input (exit code, one-line message, no output) and
// an end-to-end run on the demo scene.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/artifacts.h"
#include "common/error.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

struct RunResult {
  int code;
  std::string output;  // stdout + stderr
};

class SurfaceCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("surface_cli_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::permissions(dir_ / "locked", fs::perms::owner_all, ec);
    fs::remove_all(dir_, ec);
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  void Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name), std::ios::binary) << text;
  }
  RunResult Run(const std::string& args, const std::string& env = "") const {
    std::string log = Path("log.txt");
    std::string cmd = env + " " + SURFACE_EXE + " " + args + " > " + log + " 2>&1";
    int status = std::system(cmd.c_str());
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
  }
  // A bad input must fail with `code`, one error line mentioning `needle`, and no output file.
  void ExpectRejected(const std::string& args, int code, const std::string& needle) {
    std::string out = Path("out.h5");
    RunResult r = Run(args + " --output " + out);
    EXPECT_EQ(r.code, code) << r.output;
    size_t errors = 0;
    std::istringstream lines(r.output);
    for (std::string line; std::getline(lines, line);) errors += line.find("error:") != std::string::npos;
    EXPECT_EQ(errors, 1u) << r.output;
    EXPECT_NE(r.output.find(needle), std::string::npos) << "expected '" << needle << "' in\n"
                                                        << r.output;
    EXPECT_FALSE(fs::exists(out));
    for (const auto& e : fs::directory_iterator(dir_))
      EXPECT_EQ(e.path().filename().string().find("out.h5"), std::string::npos) << e.path();
  }
  fs::path dir_;
};

const char* kCube =
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
    "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\n"
    "f 4 1 5\nf 4 5 8\n";

TEST_F(SurfaceCli, MissingFile) {
  ExpectRejected("--mesh " + Path("nope.obj"), kExitBadInput, "no such file");
}

TEST_F(SurfaceCli, EmptyFile) {
  Write("empty.obj", "");
  ExpectRejected("--mesh " + Path("empty.obj"), kExitBadInput, "empty");
}

TEST_F(SurfaceCli, RandomBytesNamedObj) {
  std::string bytes;
  uint32_t x = 12345;
  for (int i = 0; i < 4096; ++i) {
    x = x * 1664525u + 1013904223u;
    bytes.push_back(static_cast<char>(x >> 24));
  }
  Write("noise.obj", bytes);
  ExpectRejected("--mesh " + Path("noise.obj"), kExitBadInput, "noise.obj");
}

TEST_F(SurfaceCli, NanCoordinates) {
  Write("nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  ExpectRejected("--mesh " + Path("nan.obj"), kExitBadInput, "non-finite");
}

TEST_F(SurfaceCli, NoFaces) {
  Write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  ExpectRejected("--mesh " + Path("points.obj"), kExitBadInput, "points.obj");
}

TEST_F(SurfaceCli, CityJsonWithABrokenVertexIndex) {
  Write("broken.city.json", R"({"type":"CityJSON","version":"2.0",
    "transform":{"scale":[1,1,1],"translate":[0,0,0]},
    "vertices":[[0,0,0],[1,0,0],[1,1,0]],
    "CityObjects":{"b1":{"type":"Building","geometry":[{"type":"MultiSurface","lod":"1",
      "boundaries":[[[0,1,99]]]}]}}})");
  ExpectRejected("--mesh " + Path("broken.city.json"), kExitBadInput, "vertex index 99");
}

TEST_F(SurfaceCli, UnknownOption) {
  Write("cube.obj", kCube);
  ExpectRejected("--mesh " + Path("cube.obj") + " --sample_spacingg 1", kExitUsage,
                 "sample_spacingg");
}

TEST_F(SurfaceCli, NegativeSpacing) {
  Write("cube.obj", kCube);
  ExpectRejected("--mesh " + Path("cube.obj") + " --sample_spacing -1", kExitUsage,
                 "sample_spacing");
}

TEST_F(SurfaceCli, OutputFolderThatCannotBeWritten) {
  Write("cube.obj", kCube);
  RunResult missing = Run("--mesh " + Path("cube.obj") + " --output " + Path("no/dir/s.h5"));
  EXPECT_EQ(missing.code, kExitBadInput) << missing.output;
  EXPECT_NE(missing.output.find("does not exist"), std::string::npos) << missing.output;
  EXPECT_FALSE(fs::exists(Path("no")));
  // A path through a regular file.
  RunResult through = Run("--mesh " + Path("cube.obj") + " --output " + Path("cube.obj/s.h5"));
  EXPECT_EQ(through.code, kExitBadInput) << through.output;
  EXPECT_NE(through.output.find("is not a folder"), std::string::npos) << through.output;
}

TEST_F(SurfaceCli, ReadOnlyOutputFolder) {
  Write("cube.obj", kCube);
  if (geteuid() == 0) GTEST_SKIP() << "root can write into a read-only folder";
  fs::create_directories(dir_ / "locked");
  fs::permissions(dir_ / "locked", fs::perms::owner_read | fs::perms::owner_exec);
  RunResult locked = Run("--mesh " + Path("cube.obj") + " --output " + Path("locked/s.h5"));
  EXPECT_EQ(locked.code, kExitBadInput) << locked.output;
  EXPECT_NE(locked.output.find("not writable"), std::string::npos) << locked.output;
  EXPECT_TRUE(fs::is_empty(dir_ / "locked"));
}

TEST_F(SurfaceCli, DemoSceneEndToEnd) {
  const std::string demo = std::string(VIEWTOUR_DEMO_DIR) + "/demo_scene.obj";
  RunResult r = Run("--mesh " + demo + " --output " + Path("a.h5") + " --threads 1",
                    "SOURCE_DATE_EPOCH=1700000000");
  ASSERT_EQ(r.code, 0) << r.output;
  ArtifactHeader header;
  SurfaceData d = ReadSurface(Path("a.h5"), &header);
  EXPECT_GE(d.num_samples(), 1000u);
  EXPECT_LE(d.num_samples(), 3000u);
  EXPECT_EQ(d.sample_spacing, 1.0);
  EXPECT_EQ(d.crs, "");
  EXPECT_EQ(header.producer.rfind("viewtour-surface ", 0), 0u);
  EXPECT_EQ(header.params.at("sample_spacing"), 1.0);
  EXPECT_EQ(header.params.at("ground"), "include");
  EXPECT_FALSE(header.params.contains("threads"));
  ASSERT_EQ(header.inputs.size(), 1u);
  EXPECT_EQ(header.inputs[0].at("role"), "mesh");
  EXPECT_EQ(header.inputs[0].at("sha256").get<std::string>().size(), 64u);
  size_t ground = 0;
  for (uint8_t g : d.face_ground) ground += g;
  EXPECT_EQ(ground, 192u);  // the 60 x 40 m plate: 12 x 8 quads of 5 m
  // Every building face that is not a floor carries samples; floors face down and carry none.
  for (size_t s = 0; s < d.num_samples(); ++s) EXPECT_GT(d.normals[3 * s + 2], -0.985f);

  // Same inputs, options and seed: byte-identical for another thread count.
  RunResult r2 = Run("--mesh " + demo + " --output " + Path("b.h5") + " --threads 2",
                     "SOURCE_DATE_EPOCH=1700000000");
  ASSERT_EQ(r2.code, 0) << r2.output;
  std::ifstream fa(Path("a.h5"), std::ios::binary), fb(Path("b.h5"), std::ios::binary);
  std::string ba((std::istreambuf_iterator<char>(fa)), {}), bb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_EQ(ba, bb);

  // ground: exclude leaves the plate unsampled.
  RunResult r3 = Run("--mesh " + demo + " --output " + Path("c.h5") + " --ground exclude");
  ASSERT_EQ(r3.code, 0) << r3.output;
  SurfaceData c = ReadSurface(Path("c.h5"));
  for (uint32_t f : c.sample_face) EXPECT_EQ(c.face_ground[f], 0);
  EXPECT_LT(c.num_samples(), d.num_samples() / 2);
}

}  // namespace
}  // namespace viewtour
