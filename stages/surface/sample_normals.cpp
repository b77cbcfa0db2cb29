#include "stages/surface/sample_normals.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "common/ray_scene.h"

namespace viewtour {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Crease limits of the two passes (docs/surface.md): wide enough for a few degrees of noise on
// a triangle, narrow enough that a wall never borrows from the roof or the ground next to it.
const double kCosFirst = std::cos(45 * kPi / 180);
const double kCosSecond = std::cos(25 * kPi / 180);
// Below this change (radians) the face normal is kept bit for bit (planar clean models).
constexpr double kKeepRad = 1e-4;

}  // namespace

SampleNormalsResult SmoothSampleNormals(const std::vector<double>& vertices,
                                        const std::vector<uint32_t>& faces,
                                        const std::vector<float>& face_normal,
                                        const std::vector<double>& points,
                                        const std::vector<uint32_t>& sample_face, double radius) {
  SampleNormalsResult res;
  const size_t m = sample_face.size();
  res.normals.resize(3 * m);
  for (size_t s = 0; s < m; ++s)
    for (int k = 0; k < 3; ++k) res.normals[3 * s + k] = face_normal[3 * sample_face[s] + k];
  if (!(radius > 0) || m == 0) return res;
  RayScene scene(vertices, faces);
  const double max_weight = kPi * radius * radius;
  auto corner = [&](uint32_t f, int k) {
    const double* p = &vertices[3 * faces[3 * f + k]];
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  auto fnormal = [&](uint32_t f) {
    return Eigen::Vector3d(face_normal[3 * f], face_normal[3 * f + 1], face_normal[3 * f + 2]);
  };
  std::vector<double> change(m, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 256), [&](const tbb::blocked_range<size_t>& r) {
    std::vector<uint32_t> near;
    std::vector<double> weight;
    for (size_t s = r.begin(); s != r.end(); ++s) {
      const Eigen::Vector3d p(points[3 * s], points[3 * s + 1], points[3 * s + 2]);
      const Eigen::Vector3d own = fnormal(sample_face[s]);
      near.clear();
      scene.ForEachFaceNear(p, radius, [&](uint32_t f) {
        near.push_back(f);
        return false;
      });
      // Embree's traversal order is not fixed: sum in face order.
      std::sort(near.begin(), near.end());
      near.erase(std::unique(near.begin(), near.end()), near.end());
      weight.assign(near.size(), 0);
      for (size_t i = 0; i < near.size(); ++i) {
        const uint32_t f = near[i];
        Eigen::Vector3d a = corner(f, 0), b = corner(f, 1), c = corner(f, 2);
        if ((ClosestPointOnTriangle(p, a, b, c) - p).norm() > radius) continue;
        weight[i] = std::min(0.5 * (b - a).cross(c - a).norm(), max_weight);
      }
      Eigen::Vector3d ref = own;
      for (double cos_limit : {kCosFirst, kCosSecond}) {
        Eigen::Vector3d sum(0, 0, 0);
        for (size_t i = 0; i < near.size(); ++i) {
          if (weight[i] <= 0) continue;
          Eigen::Vector3d n = fnormal(near[i]);
          if (n.dot(ref) >= cos_limit) sum += weight[i] * n;
        }
        if (sum.norm() < 1e-12) break;  // (only a degenerate neighbourhood: keep the last)
        ref = sum.normalized();
      }
      double angle = std::acos(std::clamp(ref.dot(own.normalized()), -1.0, 1.0));
      change[s] = angle;
      if (angle < kKeepRad) continue;
      for (int k = 0; k < 3; ++k) res.normals[3 * s + k] = static_cast<float>(ref[k]);
    }
  });
  double total = 0;
  for (double a : change) {
    total += a;
    res.changed += a > kPi / 180;
  }
  res.mean_change_deg = total / m * 180 / kPi;
  return res;
}

}  // namespace viewtour
