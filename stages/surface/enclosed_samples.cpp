#include "stages/surface/enclosed_samples.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "common/error.h"
#include "common/free_cone.h"
#include "common/ray_scene.h"

namespace viewtour {
namespace {

// An intersect context that carries the list of every (component, triangle) a ray crosses.
struct HitCollector {
  RTCIntersectContext context;  // first member: Embree hands back a pointer to it
  std::vector<uint64_t>* hits;
};

// Records the hit and rejects it, so that Embree goes on to every triangle along the ray.
void CollectHit(const RTCFilterFunctionNArguments* args) {
  if (args->valid[0] == 0) return;
  auto* collector = reinterpret_cast<HitCollector*>(args->context);
  uint64_t geom = RTCHitN_geomID(args->hit, args->N, 0);
  uint64_t prim = RTCHitN_primID(args->hit, args->N, 0);
  collector->hits->push_back((geom << 32) | prim);
  args->valid[0] = 0;
}

// Every triangle the ray from q along d crosses, as sorted unique (component, triangle) keys
// (a triangle may be reported more than once: it can sit in several BVH leaves).
void CrossedTriangles(RTCScene scene, const double q[3], const double d[3], std::vector<uint64_t>* hits) {
  hits->clear();
  HitCollector collector;
  rtcInitIntersectContext(&collector.context);
  collector.hits = hits;
  RTCRayHit rh;
  rh.ray.org_x = float(q[0]), rh.ray.org_y = float(q[1]), rh.ray.org_z = float(q[2]);
  rh.ray.dir_x = float(d[0]), rh.ray.dir_y = float(d[1]), rh.ray.dir_z = float(d[2]);
  rh.ray.tnear = 0, rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.time = 0, rh.ray.mask = 0xFFFFFFFF, rh.ray.id = 0, rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene, &collector.context, &rh);
  std::sort(hits->begin(), hits->end());
  hits->erase(std::unique(hits->begin(), hits->end()), hits->end());
}

struct Box3 {
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  bool Contains(const double* q) const {
    return q[0] >= lo[0] && q[0] <= hi[0] && q[1] >= lo[1] && q[1] <= hi[1] && q[2] >= lo[2] &&
           q[2] <= hi[2];
  }
};

}  // namespace

EnclosedSamplesResult FindEnclosedSamples(const std::vector<double>& vertices,
                                          const std::vector<uint32_t>& faces,
                                          const std::vector<uint32_t>& face_component,
                                          const std::vector<uint8_t>& component_closed,
                                          const std::vector<double>& points,
                                          const std::vector<float>& normals, double offset_m) {
  EnclosedSamplesResult result;
  const size_t m = points.size() / 3, nf = faces.size() / 3;
  result.enclosed.assign(m, 0);
  if (m == 0 || nf == 0) return result;

  // Closed components get dense ids 0..nc-1 (geometry ids of the Embree scene).
  std::vector<int64_t> closed_id(component_closed.size(), -1);
  std::vector<uint32_t> closed_ids;
  for (size_t c = 0; c < component_closed.size(); ++c)
    if (component_closed[c]) closed_id[c] = static_cast<int64_t>(closed_ids.size()), closed_ids.push_back(c);
  const size_t nc = closed_ids.size();
  if (nc == 0) return result;

  // Triangles of the closed components grouped by component (a stable order), and their boxes.
  std::vector<uint32_t> start(nc + 1, 0);
  for (size_t f = 0; f < nf; ++f)
    if (closed_id[face_component[f]] >= 0) ++start[closed_id[face_component[f]] + 1];
  for (size_t c = 0; c < nc; ++c) start[c + 1] += start[c];
  std::vector<uint32_t> index(3 * static_cast<size_t>(start[nc]));
  std::vector<Box3> box(nc);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t f = 0; f < nf; ++f) {
      int64_t c = closed_id[face_component[f]];
      if (c < 0) continue;
      uint32_t k = fill[c]++;
      for (int j = 0; j < 3; ++j) {
        uint32_t v = faces[3 * f + j];
        index[3 * k + j] = v;
        for (int a = 0; a < 3; ++a) {
          box[c].lo[a] = std::min(box[c].lo[a], vertices[3 * v + a]);
          box[c].hi[a] = std::max(box[c].hi[a], vertices[3 * v + a]);
        }
      }
    }
  }

  // Pre-filter: a 2D (x, y) grid of the closed components' boxes, CSR.
  double glo[2] = {1e300, 1e300}, ghi[2] = {-1e300, -1e300};
  for (const Box3& b : box)
    for (int a = 0; a < 2; ++a) glo[a] = std::min(glo[a], b.lo[a]), ghi[a] = std::max(ghi[a], b.hi[a]);
  const double cell = std::max({2.0, (ghi[0] - glo[0]) / 1024, (ghi[1] - glo[1]) / 1024});
  const int64_t gx = static_cast<int64_t>((ghi[0] - glo[0]) / cell) + 1;
  const int64_t gy = static_cast<int64_t>((ghi[1] - glo[1]) / cell) + 1;
  auto cell_of = [&](double x, int a) {
    return static_cast<int64_t>(std::floor((x - glo[a]) / cell));
  };
  std::vector<uint32_t> cell_start(gx * gy + 1, 0), cell_comp;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<uint32_t> fill;
    if (pass == 1) {
      for (int64_t i = 0; i < gx * gy; ++i) cell_start[i + 1] += cell_start[i];
      cell_comp.resize(cell_start[gx * gy]);
      fill.assign(cell_start.begin(), cell_start.end() - 1);
    }
    for (uint32_t c = 0; c < nc; ++c)
      for (int64_t y = cell_of(box[c].lo[1], 1); y <= cell_of(box[c].hi[1], 1); ++y)
        for (int64_t x = cell_of(box[c].lo[0], 0); x <= cell_of(box[c].hi[0], 0); ++x) {
          if (pass == 0) ++cell_start[y * gx + x + 1];
          else cell_comp[fill[y * gx + x]++] = c;  // ascending component ids per cell
        }
  }

  // Embree scene: one geometry per closed component, so that parity is counted per component.
  RTCDevice device = static_cast<RTCDevice>(NewEmbreeDevice());  // no TBB cap (ray_scene.h)
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  std::vector<float> fv(vertices.begin(), vertices.end());
  fv.push_back(0.f);  // Embree may read 16 bytes at the last vertex
  for (uint32_t c = 0; c < nc; ++c) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, fv.data(), 0,
                               3 * sizeof(float), vertices.size() / 3);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, index.data(),
                               3 * sizeof(uint32_t) * start[c], 3 * sizeof(uint32_t),
                               start[c + 1] - start[c]);
    rtcSetGeometryIntersectFilterFunction(geom, CollectHit);
    rtcCommitGeometry(geom);
    uint32_t id = rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    if (id != c) throw Error("embree: unexpected geometry id");
  }
  CommitEmbreeScene(scene, BvhBuild::kParallel);  // crossings counted: any tree
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) throw Error("embree: scene build failed");

  // Three fixed, generic directions (a majority vote protects against rays grazing edges).
  static const double kDirs[3][3] = {{0.0123, 0.0311, 1.0}, {0.9713, 0.2124, 0.1071},
                                     {-0.3127, 0.9421, -0.1213}};
  std::atomic<uint64_t> tested{0};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 512), [&](const tbb::blocked_range<size_t>& r) {
    std::vector<uint32_t> candidates;
    std::vector<uint64_t> hits;
    std::vector<uint8_t> odd_votes;
    uint64_t local_tested = 0;
    for (size_t s = r.begin(); s != r.end(); ++s) {
      double q[3];
      for (int a = 0; a < 3; ++a) q[a] = points[3 * s + a] + offset_m * normals[3 * s + a];
      int64_t x = cell_of(q[0], 0), y = cell_of(q[1], 1);
      if (x < 0 || y < 0 || x >= gx || y >= gy) continue;
      candidates.clear();
      for (uint32_t k = cell_start[y * gx + x]; k < cell_start[y * gx + x + 1]; ++k)
        if (box[cell_comp[k]].Contains(q)) candidates.push_back(cell_comp[k]);
      if (candidates.empty()) continue;
      ++local_tested;
      odd_votes.assign(candidates.size(), 0);
      for (const auto& d : kDirs) {
        CrossedTriangles(scene, q, d, &hits);
        size_t h = 0;
        for (size_t i = 0; i < candidates.size(); ++i) {
          uint64_t c = candidates[i];
          while (h < hits.size() && (hits[h] >> 32) < c) ++h;
          size_t count = 0;
          while (h < hits.size() && (hits[h] >> 32) == c) ++h, ++count;
          odd_votes[i] += count % 2;
        }
      }
      for (uint8_t v : odd_votes)
        if (v >= 2) result.enclosed[s] = 1;
    }
    tested += local_tested;
  });
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
  result.tested = tested.load();
  for (uint8_t e : result.enclosed) result.enclosed_count += e;
  return result;
}

std::vector<uint8_t> FindSoupEnclosedSamples(const std::vector<double>& vertices,
                                             const std::vector<uint32_t>& faces,
                                             const std::vector<uint8_t>& face_ground,
                                             const std::vector<double>& points,
                                             const std::vector<float>& normals,
                                             const std::vector<uint8_t>& skip, double offset_m) {
  const size_t m = points.size() / 3;
  std::vector<uint8_t> marked(m, 0);
  std::vector<uint32_t> kept;  // the faces not tagged ground
  kept.reserve(faces.size());
  for (size_t f = 0; f < faces.size() / 3; ++f)
    if (f >= face_ground.size() || !face_ground[f]) kept.insert(kept.end(), &faces[3 * f], &faces[3 * f] + 3);
  const size_t nf = kept.size() / 3;
  if (m == 0 || nf == 0) return marked;
  RTCDevice device = static_cast<RTCDevice>(NewEmbreeDevice());
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  std::vector<float> fv(vertices.begin(), vertices.end());
  fv.push_back(0.f);  // Embree may read 16 bytes at the last vertex
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, fv.data(), 0,
                             3 * sizeof(float), vertices.size() / 3);
  rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, kept.data(), 0,
                             3 * sizeof(uint32_t), nf);
  rtcSetGeometryIntersectFilterFunction(geom, CollectHit);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  CommitEmbreeScene(scene, BvhBuild::kParallel);  // crossings counted: any tree
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) throw Error("embree: scene build failed");
  // Rising directions (elevations about 35, 42, 50, 56, 62 deg) at generic azimuths.
  static const double kDirs[kSoupDirections][3] = {{0.8012, 0.1431, 0.5812},
                                                   {-0.2234, 0.7105, 0.6674},
                                                   {-0.5521, -0.3874, 0.7384},
                                                   {0.1877, -0.5329, 0.8251},
                                                   {0.3650, 0.3302, 0.8705}};
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 256), [&](const tbb::blocked_range<size_t>& r) {
    std::vector<uint64_t> hits;
    for (size_t s = r.begin(); s != r.end(); ++s) {
      if (skip[s]) continue;
      double q[3];
      for (int a = 0; a < 3; ++a) q[a] = points[3 * s + a] + offset_m * normals[3 * s + a];
      int odd = 0;
      for (int k = 0; k < kSoupDirections; ++k) {
        // Early out: the remaining rays cannot make the vote any more.
        if (odd + (kSoupDirections - k) < kSoupVotesNeeded) break;
        CrossedTriangles(scene, q, kDirs[k], &hits);
        odd += hits.size() % 2;
      }
      marked[s] = odd >= kSoupVotesNeeded;
    }
  });
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
  return marked;
}

std::vector<uint8_t> FindCrackSamples(const std::vector<double>& vertices,
                                      const std::vector<uint32_t>& faces,
                                      const std::vector<double>& points,
                                      const std::vector<float>& normals,
                                      const std::vector<uint8_t>& skip, double gap_m) {
  const size_t m = points.size() / 3;
  std::vector<uint8_t> marked(m, 0);
  if (m == 0 || faces.empty() || !(gap_m > 0)) return marked;
  const RayScene scene(vertices, faces);
  const double tilt = kCrackTiltDeg * M_PI / 180, reach_tilted = gap_m / std::cos(tilt);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t s = r.begin(); s != r.end(); ++s) {
      if (skip[s]) continue;
      Eigen::Vector3d n(normals[3 * s], normals[3 * s + 1], normals[3 * s + 2]);
      if (n.norm() < 0.5) continue;
      n.normalize();
      const Eigen::Vector3d p(points[3 * s], points[3 * s + 1], points[3 * s + 2]);
      const TangentFrame frame(n);
      bool closed = true;
      for (int k = 0; k < kCrackRays && closed; ++k) {
        Eigen::Vector3d d = n;
        double reach = gap_m;
        if (k > 0) {
          const double az = (k - 1) * M_PI / 2;
          d = std::cos(tilt) * n + std::sin(tilt) * (std::cos(az) * frame.t1 + std::sin(az) * frame.t2);
          reach = reach_tilted;
        }
        // The first face along d that faces back at the sample, passing through up to three
        // faces that face the sample's way (bumps of the jittered surface in front of it).
        Eigen::Vector3d o = p + 0.01 * n;
        double travelled = 0;
        bool found = false;
        for (int pass = 0; pass < 4 && !found; ++pass) {
          RayScene::Hit hit;
          if (!scene.Intersect(o, d, 0, reach - travelled, &hit)) break;
          const Eigen::Vector3d ng = hit.normal.normalized();
          if (ng.dot(n) < -0.3) {
            found = true;
            break;
          }
          const double step = hit.t + 1e-4;
          o += step * d;
          travelled += step;
        }
        closed = found;
      }
      marked[s] = closed;
    }
  });
  return marked;
}

std::vector<uint8_t> FindCoincidentSamples(const std::vector<double>& vertices,
                                           const std::vector<uint32_t>& faces,
                                           const std::vector<uint32_t>& face_component,
                                           const std::vector<double>& points,
                                           const std::vector<uint32_t>& sample_face,
                                           double offset_m, uint64_t* faces_flagged) {
  const size_t m = sample_face.size(), nf = faces.size() / 3;
  std::vector<uint8_t> marked(m, 0);
  if (m == 0 || nf == 0) return marked;
  constexpr double kOppositeCos = -0.985;  // normals within ~10° of opposite
  constexpr double kOnFaceM = 1e-3;        // in-plane tolerance of "the sample lies on g"
  auto corner = [&](size_t f, int k) {
    const double* p = &vertices[3 * faces[3 * f + k]];
    return Eigen::Vector3d(p[0], p[1], p[2]);
  };
  std::vector<Eigen::Vector3d> normal(nf);
  for (size_t f = 0; f < nf; ++f)
    normal[f] = (corner(f, 1) - corner(f, 0)).cross(corner(f, 2) - corner(f, 0)).normalized();
  RayScene scene(vertices, faces);
  // Faces with an opposite-facing, coplanar (within offset_m) face of another component nearby.
  std::vector<uint8_t> flagged(nf, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, 64), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t f = r.begin(); f != r.end(); ++f) {
      Eigen::Vector3d c = (corner(f, 0) + corner(f, 1) + corner(f, 2)) / 3;
      double radius = 0;
      for (int k = 0; k < 3; ++k) radius = std::max(radius, (corner(f, k) - c).norm());
      scene.ForEachFaceNear(c, radius + offset_m, [&](uint32_t g) {
        if (face_component[g] == face_component[f] || normal[f].dot(normal[g]) > kOppositeCos)
          return false;
        const Eigen::Vector3d a = corner(g, 0);
        for (int k = 0; k < 3; ++k)
          if (std::fabs(normal[g].dot(corner(f, k) - a)) > offset_m) return false;
        flagged[f] = 1;
        return true;
      });
    }
  });
  if (faces_flagged) {
    *faces_flagged = 0;
    for (uint8_t x : flagged) *faces_flagged += x;
  }
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 512), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t s = r.begin(); s != r.end(); ++s) {
      const uint32_t f = sample_face[s];
      if (!flagged[f]) continue;
      Eigen::Vector3d p(points[3 * s], points[3 * s + 1], points[3 * s + 2]);
      scene.ForEachFaceNear(p, offset_m, [&](uint32_t g) {
        if (face_component[g] == face_component[f] || normal[f].dot(normal[g]) > kOppositeCos)
          return false;
        // On g: within offset_m of its plane, and its projection inside g (1 mm tolerance).
        Eigen::Vector3d d =
            ClosestPointOnTriangle(p, corner(g, 0), corner(g, 1), corner(g, 2)) - p;
        const double across = normal[g].dot(d);
        if (std::fabs(across) > offset_m || (d - across * normal[g]).norm() > kOnFaceM)
          return false;
        marked[s] = 1;
        return true;
      });
    }
  });
  return marked;
}

std::vector<uint8_t> FindBuriedSamples(const std::vector<double>& vertices,
                                       const std::vector<uint32_t>& faces,
                                       const std::vector<uint8_t>& face_ground,
                                       const std::vector<double>& points,
                                       const std::vector<float>& normals, double offset_m,
                                       double base_reach_m) {
  const size_t m = points.size() / 3, nf = faces.size() / 3;
  std::vector<uint8_t> buried(m, 0);
  // The ground-tagged faces alone, in their original order (ground_face maps back).
  std::vector<uint32_t> ground_faces, ground_face;
  for (size_t f = 0; f < nf && f < face_ground.size(); ++f) {
    if (!face_ground[f]) continue;
    ground_face.push_back(static_cast<uint32_t>(f));
    for (int k = 0; k < 3; ++k) ground_faces.push_back(faces[3 * f + k]);
  }
  if (m == 0 || ground_face.empty()) return buried;
  // Orientation from the vertices: Embree's geometric normal follows its own convention.
  std::vector<uint8_t> faces_up(ground_face.size(), 0);
  for (size_t g = 0; g < ground_face.size(); ++g) {
    const double* a = &vertices[3 * ground_faces[3 * g]];
    const double* b = &vertices[3 * ground_faces[3 * g + 1]];
    const double* c = &vertices[3 * ground_faces[3 * g + 2]];
    const double nz = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    faces_up[g] = nz > 0;
  }
  RayScene scene(vertices, ground_faces);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 512), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t s = r.begin(); s != r.end(); ++s) {
      Eigen::Vector3d q;
      for (int a = 0; a < 3; ++a) q[a] = points[3 * s + a] + offset_m * normals[3 * s + a];
      RayScene::Hit hit;
      if (!scene.Intersect(q, Eigen::Vector3d::UnitZ(), 0, 1e7, &hit)) continue;
      if (faces_up[hit.face] || hit.t <= base_reach_m) buried[s] = 1;
    }
  });
  return buried;
}

}  // namespace viewtour
