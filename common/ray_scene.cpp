#include "common/ray_scene.h"

#include <embree3/rtcore.h>

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "common/error.h"

namespace viewtour {

void* NewEmbreeDevice() {
  RTCDevice device = rtcNewDevice(nullptr);
  if (!device) throw Error("embree: cannot create device");
  return device;
}

void CommitEmbreeScene(void* scene, BvhBuild build) {
  if (build == BvhBuild::kParallel) {
    rtcCommitScene(static_cast<RTCScene>(scene));
    return;
  }
  tbb::task_arena serial(1);
  serial.execute([&] { rtcCommitScene(static_cast<RTCScene>(scene)); });
}

RayScene::RayScene(const std::vector<double>& vertices, const std::vector<uint32_t>& faces,
                   BvhBuild build)
    : vertices_(vertices.begin(), vertices.end()), faces_(faces) {
  auto t0 = std::chrono::steady_clock::now();
  RTCDevice device = static_cast<RTCDevice>(NewEmbreeDevice());
  device_ = device;
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  scene_ = scene;
  size_t nv = vertices_.size() / 3, nf = faces_.size() / 3;
  if (nf > 0) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree may read 16 bytes at the last vertex: pad the buffer by one float.
    vertices_.push_back(0.f);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                               vertices_.data(), 0, 3 * sizeof(float), nv);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, faces_.data(),
                               0, 3 * sizeof(uint32_t), nf);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
  }
  CommitEmbreeScene(scene, build);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) throw Error("embree: scene build failed");
  build_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

RayScene::~RayScene() {
  if (scene_) rtcReleaseScene(static_cast<RTCScene>(scene_));
  if (device_) rtcReleaseDevice(static_cast<RTCDevice>(device_));
}

namespace {
void FillRay(RTCRay& ray, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double tnear,
             double tfar) {
  ray.org_x = float(o.x()), ray.org_y = float(o.y()), ray.org_z = float(o.z());
  ray.dir_x = float(d.x()), ray.dir_y = float(d.y()), ray.dir_z = float(d.z());
  ray.tnear = float(tnear), ray.tfar = float(tfar);
  ray.time = 0, ray.mask = 0xFFFFFFFF, ray.id = 0, ray.flags = 0;
}
}  // namespace

bool RayScene::Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tnear,
                        double tfar) const {
  if (tfar <= tnear) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  FillRay(ray, origin, dir, tnear, tfar);
  rtcOccluded1(static_cast<RTCScene>(scene_), &context, &ray);
  return ray.tfar < 0;  // Embree sets tfar = -inf on a hit
}

bool RayScene::SegmentBlocked(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                              double skip_start, double skip_end) const {
  Eigen::Vector3d d = b - a;
  double length = d.norm();
  if (length <= skip_start + skip_end) return false;
  return Occluded(a, d / length, skip_start, length - skip_end);
}

bool RayScene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tnear,
                         double tfar, Hit* hit) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  FillRay(rh.ray, origin, dir, tnear, tfar);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(static_cast<RTCScene>(scene_), &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  if (hit) {
    hit->t = rh.ray.tfar;
    hit->face = rh.hit.primID;
    hit->normal = Eigen::Vector3d(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  }
  return true;
}

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  Eigen::Vector3d bp = p - b;
  double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  Eigen::Vector3d cp = p - c;
  double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

namespace {
struct DistanceQuery {
  const RayScene* scene;
  const float* vertices;
  const uint32_t* faces;
  Eigen::Vector3d p;
  double best;
};

bool DistanceCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<DistanceQuery*>(args->userPtr);
  const uint32_t* f = q->faces + 3 * size_t(args->primID);
  auto vtx = [&](uint32_t i) {
    const float* v = q->vertices + 3 * size_t(i);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  };
  Eigen::Vector3d c = ClosestPointOnTriangle(q->p, vtx(f[0]), vtx(f[1]), vtx(f[2]));
  double d = (c - q->p).norm();
  if (d < q->best) {
    q->best = d;
    args->query->radius = float(d);
    return true;  // the query radius shrank
  }
  return false;
}
}  // namespace

double RayScene::Distance(const Eigen::Vector3d& p, double max_radius) const {
  if (faces_.empty()) return max_radius;
  DistanceQuery q{this, vertices_.data(), faces_.data(), p, max_radius};
  RTCPointQuery query;
  query.x = float(p.x()), query.y = float(p.y()), query.z = float(p.z());
  query.radius = float(max_radius), query.time = 0;
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(static_cast<RTCScene>(scene_), &query, &context, DistanceCallback, &q);
  return q.best;
}

namespace {
struct FaceVisitQuery {
  const std::function<bool(uint32_t)>* visit;
  bool stopped;
};

bool FaceVisitCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<FaceVisitQuery*>(args->userPtr);
  if (q->stopped) return false;
  if ((*q->visit)(args->primID)) {
    q->stopped = true;
    args->query->radius = 0;  // shrink the query so traversal ends quickly
    return true;
  }
  return false;
}
}  // namespace

void RayScene::ForEachFaceNear(const Eigen::Vector3d& centre, double radius,
                               const std::function<bool(uint32_t face)>& visit) const {
  if (faces_.empty()) return;
  FaceVisitQuery q{&visit, false};
  RTCPointQuery query;
  query.x = float(centre.x()), query.y = float(centre.y()), query.z = float(centre.z());
  query.radius = float(radius), query.time = 0;
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(static_cast<RTCScene>(scene_), &query, &context, FaceVisitCallback, &q);
}

int RayScene::CountCrossings(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
  int count = 0;
  double t0 = 0;
  Eigen::Vector3d d = dir.normalized();
  for (int guard = 0; guard < 10000; ++guard) {
    Hit hit;
    if (!Intersect(origin, d, t0, std::numeric_limits<float>::infinity(), &hit)) break;
    ++count;
    t0 = hit.t + 1e-4 * std::max(1.0, hit.t);
  }
  return count;
}

bool RayScene::Inside(const Eigen::Vector3d& p) const {
  static const Eigen::Vector3d kDirs[3] = {Eigen::Vector3d(0.0123, 0.0311, 1.0),
                                           Eigen::Vector3d(0.9713, 0.2124, 0.1071),
                                           Eigen::Vector3d(-0.3127, 0.9421, -0.1213)};
  int odd = 0;
  for (const auto& d : kDirs) odd += CountCrossings(p, d) % 2;
  return odd >= 2;
}

}  // namespace viewtour
