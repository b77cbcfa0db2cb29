// Segment clearance against the mesh (SPEC §2.4): is every point of a straight flight segment
// at least `clearance` metres from every triangle? Exact: a centre ray through Embree rejects
// segments that cross the mesh, then the exact segment–triangle distance is computed for the
// triangles an Embree point query finds near each piece of the segment. Local frame, metres.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "common/ray_scene.h"

namespace viewtour {

// Closest distance between segments p1–q1 and p2–q2 (Ericson, Real-Time Collision Detection
// §5.1.9); degenerate (zero-length) segments allowed.
double SegmentSegmentDistance(const Eigen::Vector3d& p1, const Eigen::Vector3d& q1,
                              const Eigen::Vector3d& p2, const Eigen::Vector3d& q2);

// Closest distance between segment p–q and triangle (a, b, c); 0 when the segment meets it.
double SegmentTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                               const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c);

class SegmentClearance {
 public:
  // vertices: V by 3 (flat), faces: F by 3 (flat), as in surface.h5. Keeps a copy. The BVH is
  // built on all threads: occlusion, distances and the faces near a point (whose minimum is
  // taken) do not depend on the tree.
  SegmentClearance(const std::vector<double>& vertices, const std::vector<uint32_t>& faces);

  // True iff the segment a–b keeps at least `clearance` (≥ 0) from every triangle; with
  // clearance 0, iff it crosses none. Thread-safe.
  bool Clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double clearance) const;

  // Exact distance from the segment a–b to the mesh, or `max_distance` when none is closer.
  double Distance(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double max_distance) const;

  // Distance from point p to the mesh, capped at max_distance.
  double PointDistance(const Eigen::Vector3d& p, double max_distance) const {
    return scene_.Distance(p, max_distance);
  }

  const RayScene& scene() const { return scene_; }

 private:
  Eigen::Vector3d Vertex(uint32_t v) const {
    return Eigen::Vector3d(vertices_[3 * size_t(v)], vertices_[3 * size_t(v) + 1],
                           vertices_[3 * size_t(v) + 2]);
  }
  double FaceDistance(uint32_t face, const Eigen::Vector3d& p, const Eigen::Vector3d& q) const;
  // Distance capped at max_distance; stops as soon as it is known to be below stop_below.
  double DistanceUntil(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double max_distance,
                       double stop_below) const;

  std::vector<double> vertices_;
  std::vector<uint32_t> faces_;
  RayScene scene_;
};

}  // namespace viewtour
