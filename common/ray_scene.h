// A compact wrapper of an Embree 3 triangle scene (after libigl's EmbreeIntersector): occlusion
// of segments, first hits, point-to-mesh distance and an inside test. Coordinates are the local
// (re-centred) frame of surface.h5, so Embree's single precision is enough. Thread-safe: every
// query may be called from TBB workers concurrently.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

namespace viewtour {

// A new Embree device that leaves TBB alone. Embree 3 with TBB tasking turns the device
// config "threads=N" into a process-wide tbb::global_control(max_allowed_parallelism, N) for
// as long as the device lives: the "threads=1" devices the stages used to create ran every
// TBB loop of the process (the stage's own parallel_for included) on one core. Returns an
// RTCDevice; throws on failure.
void* NewEmbreeDevice();
// How a scene's BVH is built. kSerial: rtcCommitScene inside a one-thread TBB arena, the
// single-threaded build the "threads=1" devices made (the same tree whatever --threads).
// kParallel: on the caller's TBB threads (about 2x faster on 2 cores); only for callers that
// ask occlusion questions only: whether some triangle meets a segment does not depend on the
// tree (each triangle's test is the same arithmetic wherever it sits; robust traversal),
// whereas the face reported for an exact tie of a first hit could.
enum class BvhBuild { kSerial, kParallel };
void CommitEmbreeScene(void* scene, BvhBuild build = BvhBuild::kSerial);

class RayScene {
 public:
  // vertices: V by 3 (flat), faces: F by 3 (flat).
  RayScene(const std::vector<double>& vertices, const std::vector<uint32_t>& faces,
           BvhBuild build = BvhBuild::kSerial);
  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  // True iff some triangle meets origin + t*dir for t in [tnear, tfar] (dir need not be unit).
  bool Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tnear,
                double tfar) const;
  // True iff the segment a -> b (shortened by `skip_start` and `skip_end` metres) is blocked.
  bool SegmentBlocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double skip_start = 0,
                      double skip_end = 0) const;

  struct Hit {
    double t = 0;
    uint32_t face = 0;
    Eigen::Vector3d normal{0, 0, 0};  // geometric normal, not normalised
  };
  // First hit along origin + t*dir, t in [tnear, tfar].
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tnear,
                 double tfar, Hit* hit) const;

  // Distance from p to the nearest triangle, or `max_radius` when none is closer.
  double Distance(const Eigen::Vector3d& p, double max_radius) const;

  // Calls visit(face) for every triangle whose bounds meet the sphere (centre, radius), in
  // Embree's traversal order; visit returns true to stop early. Lets a caller run its own exact
  // geometric test (the graph stage's segment clearance) on the few triangles nearby.
  void ForEachFaceNear(const Eigen::Vector3d& centre, double radius,
                       const std::function<bool(uint32_t face)>& visit) const;

  // Crossings of the ray origin + t*dir (t > 0) with the mesh, counting every triangle once.
  int CountCrossings(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const;
  // True iff p is inside a closed part: an odd number of crossings along each of three
  // fixed directions (a majority vote protects against rays grazing edges).
  bool Inside(const Eigen::Vector3d& p) const;

  size_t num_faces() const { return faces_.size() / 3; }
  // The committed RTCScene, for callers that cast ray streams (rtcOccluded1M) themselves.
  void* embree_scene() const { return scene_; }
  // Seconds the BVH build took (the constructor's rtcCommitScene).
  double build_seconds() const { return build_seconds_; }

 private:
  std::vector<float> vertices_;
  std::vector<uint32_t> faces_;
  void* device_ = nullptr;  // RTCDevice
  void* scene_ = nullptr;   // RTCScene
  double build_seconds_ = 0;
};

// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection §5.1.5).
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace viewtour
