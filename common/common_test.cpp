#include <hdf5.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/artifacts.h"
#include "common/error.h"
#include "common/hash.h"
#include "common/options.h"
#include "common/ray_scene.h"

namespace viewtour {
namespace {
namespace fs = std::filesystem;

fs::path TempDir() {
  fs::path dir = fs::temp_directory_path() / ("viewtour_common_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

SurfaceData TinySurface() {
  SurfaceData s;
  s.vertices = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  s.faces = {0, 1, 2};
  s.points = {0.2, 0.2, 0};
  s.normals = {0, 0, 1};
  s.sample_face = {0};
  s.crs = "EPSG:7415";
  s.origin = {80000, 450000, 0};
  s.sample_spacing = 0.5;
  s.stats["duplicate_vertices_merged"] = 2;
  return s;
}

TEST(Hash, KnownSha256) {
  EXPECT_EQ(Sha256Hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  fs::path f = TempDir() / "abc.txt";
  std::ofstream(f) << "abc";
  EXPECT_EQ(Sha256File(f.string()), Sha256Hex("abc"));
  EXPECT_THROW(Sha256File((TempDir() / "missing").string()), InputError);
}

TEST(Artifact, SurfaceRoundTrip) {
  fs::path f = TempDir() / "surface.h5";
  ArtifactHeader h;
  h.producer = "test 0";
  h.params = {{"sample_spacing", 0.5}};
  WriteSurface(f.string(), h, TinySurface());
  ArtifactHeader back;
  SurfaceData s = ReadSurface(f.string(), &back);
  EXPECT_EQ(s.vertices, TinySurface().vertices);
  EXPECT_EQ(s.faces, TinySurface().faces);
  EXPECT_EQ(s.crs, "EPSG:7415");
  EXPECT_DOUBLE_EQ(s.origin[1], 450000);
  EXPECT_EQ(s.stats.at("duplicate_vertices_merged"), 2);
  EXPECT_EQ(back.params["sample_spacing"], 0.5);
  EXPECT_EQ(back.schema_version, "1.0");
  // No temporary file is left behind.
  int files = 0;
  for (auto& e : fs::directory_iterator(f.parent_path())) files += e.path().filename().string().rfind(".surface", 0) == 0;
  EXPECT_EQ(files, 0);
}

TEST(Artifact, ReproducibleBytes) {
  setenv("SOURCE_DATE_EPOCH", "1700000000", 1);
  fs::path a = TempDir() / "a.h5", b = TempDir() / "b.h5";
  WriteSurface(a.string(), {}, TinySurface());
  sleep(1);
  WriteSurface(b.string(), {}, TinySurface());
  unsetenv("SOURCE_DATE_EPOCH");
  EXPECT_EQ(Sha256File(a.string()), Sha256File(b.string()));
}

TEST(Artifact, RefusesNewerMajorAndWrongSchema) {
  fs::path f = TempDir() / "future.h5";
  {
    ArtifactHeader h;
    h.schema = "surface";
    h.schema_version = "2.0";
    ArtifactWriter w(f.string(), h);
    w.Commit();
  }
  try {
    ReadSurface(f.string());
    FAIL() << "a newer major must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("newer"), std::string::npos) << e.what();
  }
  fs::path g = TempDir() / "s.h5";
  WriteSurface(g.string(), {}, TinySurface());
  EXPECT_THROW(ReadViewpoints(g.string()), InputError);
}

TEST(Artifact, UnwritableFolderAndUncommittedWriterLeaveNothing) {
  EXPECT_THROW(WriteSurface("/nonexistent_dir/x.h5", {}, TinySurface()), InputError);
  fs::path f = TempDir() / "partial.h5";
  {
    ArtifactHeader h;
    h.schema = "surface";
    h.schema_version = "1.0";
    ArtifactWriter w(f.string(), h);
    w.Write<double>("/mesh/vertices", {1, 2, 3}, {1, 3});
    // destroyed without Commit(): as if the stage failed
  }
  EXPECT_FALSE(fs::exists(f));
  for (auto& e : fs::directory_iterator(f.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find(".partial.h5.tmp"), std::string::npos);
  }
}

TEST(Options, ParsesValidatesAndRefusesUnknown) {
  Options o("viewtour-test");
  o.AddDouble("sample_spacing", 1.0, 0.001, 100, "spacing m");
  o.AddDoubleList("pitch_deg", {-10, -45}, -90, 90, "pitches");
  o.AddString("up_axis", "auto", {"auto", "z", "y"}, "up axis");
  o.AddInt("threads", 0, 0, 64, "threads", false);
  o.AddBool("flag", false, "a flag");
  o.AddOutput("out");
  o.Parse({"--sample_spacing", "0.5", "--pitch_deg", "-10,-80", "--up_axis=y", "--flag",
           "--output", "x.h5", "--threads", "2"});
  EXPECT_DOUBLE_EQ(o.GetDouble("sample_spacing"), 0.5);
  EXPECT_EQ(o.GetDoubleList("pitch_deg"), (std::vector<double>{-10, -80}));
  EXPECT_TRUE(o.GetBool("flag"));
  auto params = o.OutputParams();
  EXPECT_FALSE(params.contains("threads"));
  EXPECT_FALSE(params.contains("output"));
  EXPECT_TRUE(params.contains("sample_spacing"));
  EXPECT_THROW(o.Parse({"--bogus", "1"}), UsageError);
  EXPECT_THROW(o.Parse({"--sample_spacing", "-1"}), UsageError);
  EXPECT_THROW(o.Parse({"--sample_spacing", "abc"}), UsageError);
  EXPECT_THROW(o.Parse({"--up_axis", "x"}), UsageError);
  EXPECT_THROW(o.Parse({"positional"}), UsageError);
}

TEST(RayScene, OcclusionDistanceInside) {
  // Unit cube, outward faces.
  std::vector<double> v = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
  std::vector<uint32_t> f = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                             1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};
  RayScene scene(v, f);
  EXPECT_TRUE(scene.SegmentBlocked({-1, 0.5, 0.5}, {2, 0.5, 0.5}));
  EXPECT_FALSE(scene.SegmentBlocked({-1, 0.5, 0.5}, {-1, 3, 0.5}));
  EXPECT_NEAR(scene.Distance({0.5, 0.5, 3}, 10), 2.0, 1e-6);
  EXPECT_NEAR(scene.Distance({0.5, 0.5, 30}, 10), 10.0, 1e-6);
  EXPECT_TRUE(scene.Inside({0.5, 0.5, 0.5}));
  EXPECT_FALSE(scene.Inside({1.5, 0.5, 0.5}));
}

}  // namespace
}  // namespace viewtour
