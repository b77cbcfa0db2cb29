// Helpers shared by the cross-stage tests in tests/: the bundled datasets, running a command,
// temporary folders. Stage unit tests keep their own helpers beside their code.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace viewtour {
namespace test {

namespace fs = std::filesystem;

// The repository's datasets/ folder (the real meshes tests read; see datasets/README.md).
inline fs::path DatasetsDir() { return fs::path(VIEWTOUR_DATASETS_DIR); }

// datasets/<rel>. A missing file is a test failure, never a skip: every clone carries the data.
inline std::string Dataset(const std::string& rel) {
  fs::path p = DatasetsDir() / rel;
  if (!fs::exists(p)) ADD_FAILURE() << "missing dataset " << p << " (datasets/ is part of the repository)";
  return p.string();
}

// Folder of the stage executables and the runner: build/bin, or $VIEWTOUR_STAGES_DIR.
inline fs::path BinDir() {
  const char* env = std::getenv("VIEWTOUR_STAGES_DIR");
  return env && *env ? fs::path(env) : fs::path(VIEWTOUR_BIN_DIR);
}

// An empty folder under the system temp folder, unique per process and test.
inline fs::path FreshTempDir(const std::string& tag) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::temp_directory_path() /
                 ("viewtour-" + tag + "-" + std::to_string(getpid()) + "-" + (info ? info->name() : "x"));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Runs a shell command; returns its exit status, with stdout+stderr in *output.
inline int RunCommand(const std::string& command, std::string* output = nullptr) {
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  std::string text;
  char buffer[4096];
  size_t got;
  while ((got = fread(buffer, 1, sizeof buffer, pipe)) > 0) text.append(buffer, got);
  int status = pclose(pipe);
  if (output) *output = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace test
}  // namespace viewtour
