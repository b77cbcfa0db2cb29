#include "stages/graph/clearance.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace viewtour {

double SegmentSegmentDistance(const Eigen::Vector3d& p1, const Eigen::Vector3d& q1,
                              const Eigen::Vector3d& p2, const Eigen::Vector3d& q2) {
  constexpr double kEps = 1e-18;
  Eigen::Vector3d d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  if (a <= kEps && e <= kEps) return r.norm();
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      double b = d1.dot(d2);
      double denom = a * e - b * b;
      s = denom > kEps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0, s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1, s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + d1 * s) - (p2 + d2 * t)).norm();
}

namespace {
// True iff segment p–q meets triangle (a, b, c) (Möller–Trumbore with t in [0, 1]).
bool SegmentHitsTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                         const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& c) {
  Eigen::Vector3d dir = q - p, e1 = b - a, e2 = c - a;
  Eigen::Vector3d h = dir.cross(e2);
  double det = e1.dot(h);
  // Parallel (or degenerate): the edge/endpoint distances decide.
  if (std::abs(det) < 1e-14 * std::max(1.0, e1.squaredNorm() * dir.norm())) return false;
  double inv = 1.0 / det;
  Eigen::Vector3d s = p - a;
  double u = inv * s.dot(h);
  if (u < 0 || u > 1) return false;
  Eigen::Vector3d qv = s.cross(e1);
  double v = inv * dir.dot(qv);
  if (v < 0 || u + v > 1) return false;
  double t = inv * e2.dot(qv);
  return t >= 0 && t <= 1;
}
}  // namespace

double SegmentTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                               const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c) {
  if (SegmentHitsTriangle(p, q, a, b, c)) return 0;
  // Two disjoint convex sets: the closest pair has an endpoint of the segment or a point of a
  // triangle edge.
  double d = std::min((ClosestPointOnTriangle(p, a, b, c) - p).norm(),
                      (ClosestPointOnTriangle(q, a, b, c) - q).norm());
  d = std::min(d, SegmentSegmentDistance(p, q, a, b));
  d = std::min(d, SegmentSegmentDistance(p, q, b, c));
  d = std::min(d, SegmentSegmentDistance(p, q, c, a));
  return d;
}

SegmentClearance::SegmentClearance(const std::vector<double>& vertices,
                                   const std::vector<uint32_t>& faces)
    : vertices_(vertices), faces_(faces), scene_(vertices, faces, BvhBuild::kParallel) {}

double SegmentClearance::FaceDistance(uint32_t face, const Eigen::Vector3d& p,
                                      const Eigen::Vector3d& q) const {
  const uint32_t* f = faces_.data() + 3 * size_t(face);
  return SegmentTriangleDistance(p, q, Vertex(f[0]), Vertex(f[1]), Vertex(f[2]));
}

namespace {
// Embree stores single-precision vertices: widen its point queries a little.
constexpr double kQueryPadM = 1e-3;
}  // namespace

bool SegmentClearance::Clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             double clearance) const {
  if (faces_.empty()) return true;
  // The centre ray: cheap, and rejects most segments that go through a wall.
  if (scene_.SegmentBlocked(a, b)) return false;
  if (clearance <= 0) {
    // Embree's ray is single precision: confirm with the exact test on the triangles nearby.
    return DistanceUntil(a, b, kQueryPadM, 0) > 0;
  }
  return DistanceUntil(a, b, clearance, clearance) >= clearance;
}

double SegmentClearance::Distance(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                  double max_distance) const {
  return DistanceUntil(a, b, max_distance, 0);
}

double SegmentClearance::DistanceUntil(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       double max_distance, double stop_below) const {
  if (faces_.empty()) return max_distance;
  // Cover the segment with pieces of length ≤ 2·max_distance; the sphere around a piece of
  // half-length h with radius h + max_distance holds every triangle closer than max_distance.
  double length = (b - a).norm();
  double reach = std::max(max_distance, kQueryPadM);
  int pieces = std::max(1, int(std::ceil(length / (2 * reach))));
  double best = max_distance;
  auto done = [&] { return best <= 0 || best < stop_below; };
  for (int k = 0; k < pieces && !done(); ++k) {
    Eigen::Vector3d p = a + (b - a) * (double(k) / pieces);
    Eigen::Vector3d q = a + (b - a) * (double(k + 1) / pieces);
    double half = 0.5 * length / pieces;
    scene_.ForEachFaceNear(0.5 * (p + q), half + reach + kQueryPadM, [&](uint32_t face) {
      best = std::min(best, FaceDistance(face, p, q));
      return done();
    });
  }
  return best;
}

}  // namespace viewtour
