// Helpers shared by the surface tests (not part of the library).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

namespace viewtour::testing {

// Writes a triangle mesh as OBJ (1-based faces).
inline void WriteObj(const std::string& path, const std::vector<double>& v,
                     const std::vector<uint32_t>& f, const std::string& object = "part") {
  std::ofstream out(path);
  out << "o " << object << "\n";
  for (size_t i = 0; i < v.size(); i += 3) out << "v " << v[i] << " " << v[i + 1] << " " << v[i + 2] << "\n";
  for (size_t i = 0; i < f.size(); i += 3)
    out << "f " << f[i] + 1 << " " << f[i + 1] + 1 << " " << f[i + 2] + 1 << "\n";
}

// An axis-aligned box [0,sx]×[0,sy]×[0,sz], 12 triangles, outward (counter-clockwise).
inline void Box(double sx, double sy, double sz, std::vector<double>* v, std::vector<uint32_t>* f) {
  *v = {0, 0, 0, sx, 0, 0, sx, sy, 0, 0, sy, 0, 0, 0, sz, sx, 0, sz, sx, sy, sz, 0, sy, sz};
  *f = {0, 2, 1, 0, 3, 2,   // bottom (-z)
        4, 5, 6, 4, 6, 7,   // top (+z)
        0, 1, 5, 0, 5, 4,   // -y
        1, 2, 6, 1, 6, 5,   // +x
        2, 3, 7, 2, 7, 6,   // +y
        3, 0, 4, 3, 4, 7};  // -x
}

// Uniform 3D hash grid over points (m by 3) for nearest-neighbour queries in tests.
class PointGrid {
 public:
  PointGrid(const std::vector<double>& pts, double cell) : pts_(pts), cell_(cell) {
    for (uint32_t i = 0; i < pts.size() / 3; ++i) cells_[Key(Cell(&pts[3 * i]))].push_back(i);
  }
  // Distance to the nearest point other than `skip` (searching up to `rings` cells away).
  double Nearest(const double* p, int64_t skip = -1, int rings = 3) const {
    auto c = Cell(p);
    double best = 1e300;
    for (int dx = -rings; dx <= rings; ++dx)
      for (int dy = -rings; dy <= rings; ++dy)
        for (int dz = -rings; dz <= rings; ++dz) {
          auto it = cells_.find(Key({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells_.end()) continue;
          for (uint32_t j : it->second) {
            if (j == skip) continue;
            const double* q = &pts_[3 * j];
            double d = std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                 (p[2] - q[2]) * (p[2] - q[2]));
            best = std::min(best, d);
          }
        }
    return best;
  }

 private:
  std::array<int64_t, 3> Cell(const double* p) const {
    return {static_cast<int64_t>(std::floor(p[0] / cell_)),
            static_cast<int64_t>(std::floor(p[1] / cell_)),
            static_cast<int64_t>(std::floor(p[2] / cell_))};
  }
  static uint64_t Key(const std::array<int64_t, 3>& c) {
    return (static_cast<uint64_t>(c[0] + (1 << 20)) << 42) ^
           (static_cast<uint64_t>(c[1] + (1 << 20)) << 21) ^ static_cast<uint64_t>(c[2] + (1 << 20));
  }
  const std::vector<double>& pts_;
  double cell_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

// Minimum distance between two distinct samples (r: the spacing, for the grid cell size).
inline double MinPairDistance(const std::vector<double>& pts, double r) {
  PointGrid grid(pts, r);
  double best = 1e300;
  for (size_t i = 0; i < pts.size() / 3; ++i)
    best = std::min(best, grid.Nearest(&pts[3 * i], static_cast<int64_t>(i), 1));
  return best;
}

// `count` uniform random points on the triangles (area-weighted), optionally only on faces
// with mask[f] != 0.
inline std::vector<double> RandomSurfacePoints(const std::vector<double>& v,
                                               const std::vector<uint32_t>& f, size_t count,
                                               uint32_t seed,
                                               const std::vector<uint8_t>& mask = {}) {
  std::vector<double> cumulative;
  std::vector<uint32_t> ids;
  double total = 0;
  for (uint32_t t = 0; t < f.size() / 3; ++t) {
    if (!mask.empty() && !mask[t]) continue;
    const double *a = &v[3 * f[3 * t]], *b = &v[3 * f[3 * t + 1]], *c = &v[3 * f[3 * t + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double x = u[1] * w[2] - u[2] * w[1], y = u[2] * w[0] - u[0] * w[2], z = u[0] * w[1] - u[1] * w[0];
    total += 0.5 * std::sqrt(x * x + y * y + z * z);
    cumulative.push_back(total);
    ids.push_back(t);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0, 1);
  std::vector<double> out;
  for (size_t i = 0; i < count; ++i) {
    size_t k = std::lower_bound(cumulative.begin(), cumulative.end(), uni(rng) * total) - cumulative.begin();
    k = std::min(k, ids.size() - 1);
    uint32_t t = ids[k];
    double s = std::sqrt(uni(rng)), r = uni(rng);
    for (int a = 0; a < 3; ++a) {
      double p0 = v[3 * f[3 * t] + a], p1 = v[3 * f[3 * t + 1] + a], p2 = v[3 * f[3 * t + 2] + a];
      out.push_back((1 - s) * p0 + s * (1 - r) * p1 + s * r * p2);
    }
  }
  return out;
}

}  // namespace viewtour::testing
