// graph-bench-surface: a stand-in for viewtour-surface used only by tools/bench-graph when the
// surface stage is not built. Reads a triangulated OBJ (v/f lines, Z up) and writes surface.h5
// with area-weighted random samples thinned to the spacing (no CGAL cleaning). Not a stage.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <unordered_map>

#include "common/artifacts.h"

using namespace viewtour;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: graph-bench-surface mesh.obj surface.h5 [sample_spacing_m]\n";
    return 2;
  }
  double spacing = argc > 3 ? std::atof(argv[3]) : 1.0;
  std::ifstream in(argv[1]);
  if (!in) {
    std::cerr << argv[1] << ": cannot read\n";
    return 3;
  }
  SurfaceData s;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    ls >> tag;
    if (tag == "v") {
      double x, y, z;
      ls >> x >> y >> z;
      s.vertices.insert(s.vertices.end(), {x, y, z});
    } else if (tag == "f") {
      std::vector<uint32_t> idx;
      std::string tok;
      while (ls >> tok) idx.push_back(uint32_t(std::stoul(tok.substr(0, tok.find('/'))) - 1));
      for (size_t k = 1; k + 1 < idx.size(); ++k) {
        s.faces.insert(s.faces.end(), {idx[0], idx[k], idx[k + 1]});
      }
    }
  }
  auto vtx = [&](uint32_t i) {
    return Eigen::Vector3d(s.vertices[3 * i], s.vertices[3 * i + 1], s.vertices[3 * i + 2]);
  };
  // Area-weighted darts, ~4 per spacing², then greedy thinning on a hash grid.
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 1);
  std::unordered_map<int64_t, std::vector<uint32_t>> grid;
  auto key = [&](const Eigen::Vector3d& p, int dx, int dy, int dz) {
    int64_t x = int64_t(std::floor(p.x() / spacing)) + dx,
            y = int64_t(std::floor(p.y() / spacing)) + dy,
            z = int64_t(std::floor(p.z() / spacing)) + dz;
    return (x * 73856093) ^ (y * 19349663) ^ (z * 83492791);
  };
  for (size_t f = 0; f < s.num_faces(); ++f) {
    Eigen::Vector3d a = vtx(s.faces[3 * f]), b = vtx(s.faces[3 * f + 1]),
                    c = vtx(s.faces[3 * f + 2]);
    Eigen::Vector3d n = (b - a).cross(c - a);
    double area = 0.5 * n.norm();
    if (area <= 1e-12) continue;
    n.normalize();
    double expect = 4 * area / (spacing * spacing);
    int darts = int(expect) + (u(rng) < expect - std::floor(expect) ? 1 : 0);
    for (int k = 0; k < darts; ++k) {
      double r1 = std::sqrt(u(rng)), r2 = u(rng);
      Eigen::Vector3d p = (1 - r1) * a + r1 * (1 - r2) * b + r1 * r2 * c;
      bool near = false;
      for (int dx = -1; dx <= 1 && !near; ++dx)
        for (int dy = -1; dy <= 1 && !near; ++dy)
          for (int dz = -1; dz <= 1 && !near; ++dz) {
            auto it = grid.find(key(p, dx, dy, dz));
            if (it == grid.end()) continue;
            for (uint32_t j : it->second) {
              Eigen::Vector3d q(s.points[3 * j], s.points[3 * j + 1], s.points[3 * j + 2]);
              if ((p - q).norm() < spacing) near = true;
            }
          }
      if (near || n.z() < -std::cos(10 * M_PI / 180)) continue;
      grid[key(p, 0, 0, 0)].push_back(uint32_t(s.num_samples()));
      s.points.insert(s.points.end(), {p.x(), p.y(), p.z()});
      s.normals.insert(s.normals.end(), {float(n.x()), float(n.y()), float(n.z())});
      s.sample_face.push_back(uint32_t(f));
    }
  }
  s.sample_spacing = spacing;
  ArtifactHeader h;
  h.producer = "graph-bench-surface (tools/bench-graph stand-in)";
  h.params = {{"sample_spacing", spacing}};
  h.inputs = nlohmann::json::array({InputEntry("mesh", argv[1])});
  WriteSurface(argv[2], h, s);
  std::printf("%zu vertices, %zu faces, %zu samples\n", s.num_vertices(), s.num_faces(),
              s.num_samples());
  return 0;
}
