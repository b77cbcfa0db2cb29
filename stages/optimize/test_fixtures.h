// Test fixtures shared by the optimize tests: a seeded synthetic instance (viewpoints in a box,
// asymmetric SPEC §2.4 energies, random coverage), its artifacts on disk, and running a command.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "common/artifacts.h"

namespace viewtour {
namespace testing_fixtures {
namespace fs = std::filesystem;

struct Synthetic {
  ViewpointsData vp;
  VisibilityData vis;
  GraphData graph;
};

// n viewpoints in a 60 x 60 x 20 m box, edges within `radius` (energies per SPEC §2.4, so
// asymmetric), A directions, m samples seen by each pose with probability `p_see`, K = 4.
inline Synthetic MakeSynthetic(uint64_t seed, uint32_t n, uint32_t A, uint32_t m, double radius = 40,
                        double p_see = 0.3) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Synthetic s;
  for (uint32_t k = 0; k < n; ++k) {
    s.vp.positions.push_back(k == 0 ? 0 : 60 * U(rng));
    s.vp.positions.push_back(k == 0 ? 0 : 60 * U(rng));
    s.vp.positions.push_back(k == 0 ? 2 : 5 + 20 * U(rng));
  }
  s.vp.mandatory = {0};
  for (uint32_t a = 0; a < A; ++a) {
    s.vp.directions.insert(s.vp.directions.end(), {1, 0, 0});
    s.vp.yaw_deg.push_back(static_cast<float>(360.0 * a / A));
    s.vp.pitch_deg.push_back(-45);
  }
  const uint32_t K = 4;
  s.vis.num_viewpoints = n;
  s.vis.num_directions = A;
  s.vis.num_samples = m;
  s.vis.pose_ptr = {0};
  std::vector<uint32_t> count(m, 0);
  for (uint32_t p = 0; p < n * A; ++p) {
    for (uint32_t l = 0; l < m; ++l) {
      if (U(rng) < p_see) {
        s.vis.sample.push_back(l);
        s.vis.hemi.push_back(static_cast<uint32_t>(1 + rng() % ((1u << K) - 1)));
        ++count[l];
      }
    }
    s.vis.pose_ptr.push_back(s.vis.sample.size());
  }
  for (uint32_t h = 0; h < K; ++h) {
    s.vis.hemi_directions.insert(s.vis.hemi_directions.end(), {0, 0, 1});
    s.vis.hemi_gamma.push_back(static_cast<float>(std::cos(0.3 * h)));
  }
  s.vis.view_count = count;
  for (uint32_t l = 0; l < m; ++l) s.vis.constrained.push_back(count[l] >= 3);
  s.vis.min_views = 3;
  s.graph.src_ptr = {0};
  auto P = [&](uint32_t k, int c) { return s.vp.positions[3 * k + c]; };
  for (uint32_t i = 0; i < n; ++i) {
    for (uint32_t j = 0; j < n; ++j) {
      if (i == j) continue;
      double dx = P(j, 0) - P(i, 0), dy = P(j, 1) - P(i, 1), dz = P(j, 2) - P(i, 2);
      double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      if (d > radius && i != 0 && j != 0) continue;
      s.graph.dst.push_back(j);
      s.graph.energy.push_back(20 * d + 119 * std::max(dz, 0.0) + 166 * std::max(-dz, 0.0));
      s.graph.length.push_back(d);
    }
    s.graph.src_ptr.push_back(s.graph.dst.size());
  }
  s.graph.via_ptr.assign(s.graph.dst.size() + 1, 0);
  s.graph.kept.assign(n, 1);
  return s;
}

inline fs::path TempDir() {
  fs::path dir = fs::temp_directory_path() / ("viewtour_optimize_test_" + std::to_string(getpid()));
  fs::create_directories(dir);
  return dir;
}

struct Files {
  std::string vp, vis, graph;
};

inline Files WriteArtifacts(const Synthetic& s, const fs::path& dir, const std::string& tag) {
  Files f{(dir / (tag + "_viewpoints.h5")).string(), (dir / (tag + "_visibility.h5")).string(),
          (dir / (tag + "_graph.h5")).string()};
  ArtifactHeader h;
  h.producer = "optimize_test";
  WriteViewpoints(f.vp, h, s.vp);
  h.inputs = nlohmann::json::array({InputEntry("viewpoints", f.vp)});
  WriteVisibility(f.vis, h, s.vis);
  WriteGraph(f.graph, h, s.graph);
  return f;
}

// Runs a command; returns its exit status, with stderr+stdout in *output.
inline int RunCommand(const std::string& command, std::string* output) {
  std::string full = command + " 2>&1";
  FILE* pipe = popen(full.c_str(), "r");
  std::string text;
  char buffer[4096];
  size_t got;
  while ((got = fread(buffer, 1, sizeof buffer, pipe)) > 0) text.append(buffer, got);
  int status = pclose(pipe);
  if (output) *output = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string Bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace testing_fixtures
}  // namespace viewtour
