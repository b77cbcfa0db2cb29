#include "stages/visibility/visibility.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <sstream>

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <spdlog/spdlog.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "common/artifact.h"
#include "common/error.h"
#include "common/log.h"
#include "common/ray_scene.h"

namespace viewtour {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr const char* kChunkSchema = "visibility_chunk";

// Uniform grid over the samples: cells hold sample indices in ascending order (CSR).
struct SampleGrid {
  double cell = 1;
  Eigen::Vector3d lo{0, 0, 0};
  int nx = 1, ny = 1, nz = 1;
  std::vector<uint32_t> cell_ptr;  // nx·ny·nz + 1
  std::vector<uint32_t> samples;
  // The samples' data in cell order, so a viewpoint's scan reads memory sequentially.
  struct Packed {
    double x, y, z;
    double nx, ny, nz;  // unit normal
  };
  std::vector<Packed> packed;

  SampleGrid(const std::vector<double>& points, double cell_hint) {
    size_t m = points.size() / 3;
    Eigen::Vector3d hi(-1e300, -1e300, -1e300);
    lo = Eigen::Vector3d(1e300, 1e300, 1e300);
    for (size_t l = 0; l < m; ++l) {
      Eigen::Vector3d p(points[3 * l], points[3 * l + 1], points[3 * l + 2]);
      lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    }
    if (m == 0) lo = hi = Eigen::Vector3d::Zero();
    cell = std::max(cell_hint, 0.5);
    Eigen::Vector3d ext = hi - lo;
    // Keep the number of cells bounded (16M) on huge, sparse extents.
    while ((ext.x() / cell + 1) * (ext.y() / cell + 1) * (ext.z() / cell + 1) > 16e6) cell *= 1.5;
    nx = int(ext.x() / cell) + 1, ny = int(ext.y() / cell) + 1, nz = int(ext.z() / cell) + 1;
    size_t cells = size_t(nx) * ny * nz;
    std::vector<uint32_t> cell_of(m);
    cell_ptr.assign(cells + 1, 0);
    for (size_t l = 0; l < m; ++l) {
      int ix = std::min(nx - 1, int((points[3 * l] - lo.x()) / cell));
      int iy = std::min(ny - 1, int((points[3 * l + 1] - lo.y()) / cell));
      int iz = std::min(nz - 1, int((points[3 * l + 2] - lo.z()) / cell));
      cell_of[l] = uint32_t((size_t(iz) * ny + iy) * nx + ix);
      ++cell_ptr[cell_of[l] + 1];
    }
    for (size_t c = 0; c < cells; ++c) cell_ptr[c + 1] += cell_ptr[c];
    samples.resize(m);
    std::vector<uint32_t> fill(cell_ptr.begin(), cell_ptr.end() - 1);
    for (size_t l = 0; l < m; ++l) samples[fill[cell_of[l]]++] = uint32_t(l);
  }
  void Pack(const std::vector<double>& points, const std::vector<float>& normals) {
    packed.resize(samples.size());
    for (size_t j = 0; j < samples.size(); ++j) {
      size_t l = samples[j];
      Eigen::Vector3d n(normals[3 * l], normals[3 * l + 1], normals[3 * l + 2]);
      n.normalize();
      packed[j] = {points[3 * l], points[3 * l + 1], points[3 * l + 2], n.x(), n.y(), n.z()};
    }
  }
};

struct CameraAxes {
  Eigen::Vector3d d, r, u;
};

std::vector<CameraAxes> AxesOf(const ViewpointsData& vp) {
  std::vector<CameraAxes> axes(vp.num_directions());
  for (size_t a = 0; a < axes.size(); ++a) {
    Eigen::Vector3d d(vp.directions[3 * a], vp.directions[3 * a + 1], vp.directions[3 * a + 2]);
    d.normalize();
    Eigen::Vector3d r = d.cross(Eigen::Vector3d::UnitZ());
    if (r.norm() < 1e-6) {  // |pitch| = 90: r = (sin y, -cos y, 0)
      double y = vp.yaw_deg[a] * kDeg;
      r = Eigen::Vector3d(std::sin(y), -std::cos(y), 0);
    } else {
      r.normalize();
    }
    axes[a] = {d, r, r.cross(d)};
  }
  return axes;
}

// Per-thread scratch reused across viewpoints: no allocation per (pose, sample) pair.
struct Pending {
  uint32_t sample, bits;
  uint64_t mask;  // directions whose frame holds the sample
};

struct Scratch {
  std::vector<std::vector<uint64_t>> per_direction;  // (sample << 32) | hemi
  std::vector<Pending> pending;                      // pairs awaiting their ray
  std::vector<RTCRay> rays;                          // one per pending pair
};

struct ViewpointResult {
  std::vector<uint32_t> counts;  // A
  std::vector<uint32_t> sample, hemi;
  uint64_t rays = 0, pairs = 0, visible = 0;
  std::vector<RTCRay> probe;  // raw-Embree probe: this viewpoint's rays before the stream
};

}  // namespace

void VisibilityOptions::Check() const {
  if (min_views < 1) throw UsageError("--min_views: expected >= 1");
  if (hemisphere_points < 1 || hemisphere_points > 32) {
    throw UsageError("--hemisphere_points: " + std::to_string(hemisphere_points) +
                     " is outside [1, 32] (the hemisphere bits are a 32-bit mask)");
  }
  if (!(hemisphere_radius_deg > 0 && hemisphere_radius_deg <= 180))
    throw UsageError("--hemisphere_radius_deg: expected in (0, 180]");
  if (!(max_incidence_deg >= 0 && max_incidence_deg <= 90))
    throw UsageError("--max_incidence_deg: expected in [0, 90]");
  if (!(frame_margin >= 0 && frame_margin < 1)) throw UsageError("--frame_margin: expected in [0, 1)");
  if (min_distance >= 0 && max_distance >= 0 && max_distance < min_distance)
    throw UsageError("--max_distance: below --min_distance");
}

void DeclareVisibilityOptions(Options& o) {
  o.AddInput("surface", "surface.h5 from viewtour-surface");
  o.AddInput("viewpoints", "viewpoints.h5 from viewtour-viewpoints (made from this surface.h5)");
  o.AddOutput("visibility.h5 to write (or a chunk file with --range_size)");
  o.AddInt("min_views", 3, 1, 1000000, "views a sample needs to be constrained (kappa)");
  o.AddInt("hemisphere_points", 16, 1, 32, "Fibonacci hemisphere directions per sample (K <= 32)");
  o.AddDouble("hemisphere_radius_deg", 25, 0.001, 180, "cone radius around each hemisphere direction, deg");
  o.AddDouble("max_incidence_deg", 70, 0, 90, "largest angle between normal and viewing ray, deg");
  o.AddJson("min_distance", "auto", "nearest usable distance, m (auto = safety distance of viewpoints.h5)");
  o.AddJson("max_distance", "auto", "farthest usable distance, m (auto = 2 x d_view of viewpoints.h5)");
  o.AddDouble("frame_margin", 0.05, 0, 0.99, "fraction of the half-FOV tangent left as frame margin");
  o.AddInt("range_start", 0, 0, 4294967295.0, "first viewpoint of a chunk run", false);
  o.AddInt("range_size", 0, 0, 4294967295.0,
           "viewpoints in a chunk run (0 = all, a normal run); the output is then a chunk file", false);
  o.AddString("merge", "", {}, "comma-separated chunk files to merge into --output", false);
}

namespace {
double DistanceOption(const Options& o, const std::string& name) {
  const auto& j = o.Get(name);
  if (j.is_string() && j.get<std::string>() == "auto") return -1;
  if (j.is_number() && j.get<double>() >= 0) return j.get<double>();
  throw UsageError("--" + name + ": expected auto or a distance >= 0 in metres, got " + j.dump());
}
}  // namespace

VisibilityOptions VisibilityOptionsFrom(const Options& o) {
  VisibilityOptions v;
  v.min_views = o.GetInt("min_views");
  v.hemisphere_points = o.GetInt("hemisphere_points");
  v.hemisphere_radius_deg = o.GetDouble("hemisphere_radius_deg");
  v.max_incidence_deg = o.GetDouble("max_incidence_deg");
  v.min_distance = DistanceOption(o, "min_distance");
  v.max_distance = DistanceOption(o, "max_distance");
  v.frame_margin = o.GetDouble("frame_margin");
  v.Check();
  return v;
}

void FibonacciHemisphere(int k, std::vector<float>* directions, std::vector<float>* gamma) {
  directions->clear(), gamma->clear();
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < k; ++i) {
    double z = 1.0 - (i + 0.5) / k;  // equal-area bands in z on (0, 1)
    double r = std::sqrt(std::max(0.0, 1 - z * z));
    double phi = golden * i;
    directions->push_back(float(r * std::cos(phi)));
    directions->push_back(float(r * std::sin(phi)));
    directions->push_back(float(z));
    gamma->push_back(float(z));
  }
}

void ResolveDistances(const VisibilityOptions& opt, const ViewpointsData& vp,
                      const nlohmann::json& params, double* min_distance, double* max_distance) {
  *min_distance = opt.min_distance;
  if (*min_distance < 0) {
    auto it = vp.stats.find("safety_distance");
    if (it != vp.stats.end()) *min_distance = it->second;
    else if (params.contains("safety_distance") && params["safety_distance"].is_number())
      *min_distance = params["safety_distance"].get<double>();
    else throw InputError("viewpoints.h5: records no safety_distance; give --min_distance");
  }
  *max_distance = opt.max_distance;
  if (*max_distance < 0) {
    auto it = vp.stats.find("d_view_m");
    if (it == vp.stats.end()) throw InputError("viewpoints.h5: records no d_view_m; give --max_distance");
    *max_distance = 2 * it->second;
  }
  if (*max_distance < *min_distance) {
    throw UsageError("max_distance " + std::to_string(*max_distance) + " is below min_distance " +
                     std::to_string(*min_distance));
  }
}

CoverageChunk ComputeCoverage(const VisibilityOptions& opt, const SurfaceData& surface,
                              const ViewpointsData& vp, double min_distance, double max_distance,
                              uint32_t first, uint32_t count) {
  opt.Check();
  auto t0 = std::chrono::steady_clock::now();
  const uint32_t n = uint32_t(vp.num_viewpoints()), A = uint32_t(vp.num_directions());
  const uint32_t m = uint32_t(surface.num_samples());
  if (A == 0 || A > 64) throw InputError("viewpoints.h5: " + std::to_string(A) + " directions, expected 1 to 64");
  const CameraModel& cam = vp.camera;
  if (!(cam.sensor_width_mm > 0 && cam.sensor_height_mm > 0 && cam.focal_mm > 0 &&
        std::isfinite(cam.hfov_deg()) && std::isfinite(cam.vfov_deg()))) {
    throw InputError("viewpoints.h5: impossible camera (sensor " + std::to_string(cam.sensor_width_mm) +
                     " x " + std::to_string(cam.sensor_height_mm) + " mm, focal " +
                     std::to_string(cam.focal_mm) + " mm), expected positive sizes");
  }
  if (first > n) throw UsageError("--range_start: " + std::to_string(first) + " is beyond the " + std::to_string(n) + " viewpoints");
  count = std::min<uint32_t>(count, n - first);
  CoverageChunk out;
  out.first_viewpoint = first, out.num_viewpoints_in_chunk = count;
  out.num_viewpoints = n, out.num_directions = A, out.num_samples = m;
  out.min_distance = min_distance, out.max_distance = max_distance;

  // The shared scene (common/ray_scene.cpp); its RTCScene casts the streams below. Occlusion
  // only, so the BVH is built on all threads (the answers do not depend on the tree).
  const RayScene scene(surface.vertices, surface.faces, BvhBuild::kParallel);
  const RTCScene rtc_scene = static_cast<RTCScene>(scene.embree_scene());
  out.build_seconds = scene.build_seconds();
  SampleGrid grid(surface.points, std::max(max_distance / 2, 1.0));
  grid.Pack(surface.points, surface.normals);
  const std::vector<CameraAxes> axes = AxesOf(vp);
  // The axes as structure-of-arrays, padded to 64, for a branch-free (vectorizable) frame test.
  alignas(64) double dx[64] = {}, dy[64] = {}, dz[64] = {}, rx[64] = {}, ry[64] = {}, rz[64] = {},
                     ux[64] = {}, uy[64] = {}, uz[64] = {};
  for (uint32_t a = 0; a < A; ++a) {
    dx[a] = axes[a].d.x(), dy[a] = axes[a].d.y(), dz[a] = axes[a].d.z();
    rx[a] = axes[a].r.x(), ry[a] = axes[a].r.y(), rz[a] = axes[a].r.z();
    ux[a] = axes[a].u.x(), uy[a] = axes[a].u.y(), uz[a] = axes[a].u.z();
  }
  const double tan_h = (1 - opt.frame_margin) * std::tan(vp.camera.hfov_deg() * kDeg / 2);
  const double tan_v = (1 - opt.frame_margin) * std::tan(vp.camera.vfov_deg() * kDeg / 2);
  const double cos_inc = std::cos(opt.max_incidence_deg * kDeg);
  const double cos_hemi = std::cos(opt.hemisphere_radius_deg * kDeg);
  const double min2 = min_distance * min_distance, max2 = max_distance * max_distance;
  std::vector<float> hemi_dirs, hemi_gamma;
  FibonacciHemisphere(int(opt.hemisphere_points), &hemi_dirs, &hemi_gamma);
  const int K = int(opt.hemisphere_points);
  std::vector<Eigen::Vector3d> hemi(K);
  for (int h = 0; h < K; ++h) hemi[h] = Eigen::Vector3d(hemi_dirs[3 * h], hemi_dirs[3 * h + 1], hemi_dirs[3 * h + 2]);

  std::vector<ViewpointResult> results(count);
  tbb::enumerable_thread_specific<Scratch> scratch([A] {
    Scratch s;
    s.per_direction.resize(A);
    return s;
  });
  std::atomic<uint64_t> probe_budget{kRawProbeMaxRays};
  const auto loop0 = std::chrono::steady_clock::now();
  Progress progress("visibility", count, "viewpoints");
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, count, 1), [&](const tbb::blocked_range<uint32_t>& range) {
    Scratch& s = scratch.local();
    for (uint32_t i = range.begin(); i != range.end(); ++i) {
      const uint32_t k = first + i;
      ViewpointResult& res = results[i];
      for (auto& list : s.per_direction) list.clear();
      s.pending.clear(), s.rays.clear();
      const Eigen::Vector3d v(vp.positions[3 * k], vp.positions[3 * k + 1], vp.positions[3 * k + 2]);
      auto cell_lo = [&](int axis, int dims) {
        return std::clamp(int(std::floor((v[axis] - max_distance - grid.lo[axis]) / grid.cell)), 0, dims - 1);
      };
      auto cell_hi = [&](int axis, int dims) {
        return std::clamp(int(std::floor((v[axis] + max_distance - grid.lo[axis]) / grid.cell)), 0, dims - 1);
      };
      int x0 = cell_lo(0, grid.nx), x1 = cell_hi(0, grid.nx);
      int y0 = cell_lo(1, grid.ny), y1 = cell_hi(1, grid.ny);
      int z0 = cell_lo(2, grid.nz), z1 = cell_hi(2, grid.nz);
      for (int iz = z0; iz <= z1; ++iz) {
        for (int iy = y0; iy <= y1; ++iy) {
          for (int ix = x0; ix <= x1; ++ix) {
            // Skip cells entirely beyond max_distance.
            Eigen::Vector3d c_lo = grid.lo + grid.cell * Eigen::Vector3d(ix, iy, iz);
            Eigen::Vector3d gap = (c_lo - v).cwiseMax(v - c_lo - Eigen::Vector3d::Constant(grid.cell)).cwiseMax(0.0);
            if (gap.squaredNorm() > max2) continue;
            size_t cell = (size_t(iz) * grid.ny + iy) * grid.nx + ix;
            for (uint32_t j = grid.cell_ptr[cell]; j < grid.cell_ptr[cell + 1]; ++j) {
              const uint32_t l = grid.samples[j];
              const SampleGrid::Packed& ps = grid.packed[j];
              const Eigen::Vector3d w(ps.x, ps.y, ps.z);
              const Eigen::Vector3d t = v - w;
              const double d2 = t.squaredNorm();
              if (d2 > max2 || d2 < min2 || d2 <= 0) continue;
              const Eigen::Vector3d nrm(ps.nx, ps.ny, ps.nz);
              const double dist = std::sqrt(d2);
              const Eigen::Vector3d c = t / dist;
              const double cos_n = nrm.dot(c);
              if (cos_n < cos_inc || cos_n <= 0) continue;  // back-facing or too oblique
              ++res.pairs;
              const Eigen::Vector3d q = -t;  // w - v
              const double qx = q.x(), qy = q.y(), qz = q.z();
              alignas(64) uint8_t in[64];
              for (uint32_t a = 0; a < A; ++a) {
                const double dq = dx[a] * qx + dy[a] * qy + dz[a] * qz;
                const double rq = rx[a] * qx + ry[a] * qy + rz[a] * qz;
                const double uq = ux[a] * qx + uy[a] * qy + uz[a] * qz;
                in[a] = (dq > 0) & (std::abs(rq) <= tan_h * dq) & (std::abs(uq) <= tan_v * dq);
              }
              uint64_t mask = 0;
              for (uint32_t a = 0; a < A; ++a) mask |= uint64_t(in[a]) << a;
              if (!mask) continue;  // in no frame: no ray needed
              // Hemisphere bits in the sample's frame (SPEC §2.3).
              const Eigen::Vector3d e = std::abs(nrm.x()) > 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
              const Eigen::Vector3d t1 = nrm.cross(e).normalized();
              const Eigen::Vector3d t2 = nrm.cross(t1);
              const Eigen::Vector3d cl(c.dot(t1), c.dot(t2), c.dot(nrm));
              uint32_t bits = 0;
              for (int h = 0; h < K; ++h)
                if (cl.dot(hemi[h]) >= cos_hemi) bits |= uint32_t(1) << h;
              // One occlusion ray from w + eps·n to v, t in [0, 1], cast below as a stream.
              const Eigen::Vector3d o = w + opt.epsilon_m * nrm;
              const Eigen::Vector3d dir = v - o;
              s.pending.push_back({l, bits, mask});
              RTCRay ray;
              ray.org_x = float(o.x()), ray.org_y = float(o.y()), ray.org_z = float(o.z());
              ray.dir_x = float(dir.x()), ray.dir_y = float(dir.y()), ray.dir_z = float(dir.z());
              ray.tnear = 0.f, ray.tfar = 1.f, ray.time = 0.f, ray.mask = 0xFFFFFFFFu, ray.id = 0, ray.flags = 0;
              s.rays.push_back(ray);
            }
          }
        }
      }
      if (k % kRawProbeStride == 0 && !s.rays.empty()) {
        uint64_t want = s.rays.size(), left = probe_budget.load();
        while (left >= want && !probe_budget.compare_exchange_weak(left, left - want)) {}
        if (left >= want) res.probe = s.rays;
      }
      // All rays of one viewpoint share an end point: a coherent stream for Embree.
      if (!s.rays.empty()) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        rtcOccluded1M(rtc_scene, &context, s.rays.data(), unsigned(s.rays.size()), sizeof(RTCRay));
      }
      for (size_t r = 0; r < res.probe.size(); ++r) res.probe[r].id = s.rays[r].tfar < 0;  // the stream's answer
      res.rays += s.rays.size();
      for (size_t i = 0; i < s.rays.size(); ++i) {
        if (s.rays[i].tfar < 0) continue;  // Embree sets tfar = -inf when occluded
        ++res.visible;
        const Pending& pd = s.pending[i];
        const uint64_t packed = (uint64_t(pd.sample) << 32) | pd.bits;
        uint64_t mask = pd.mask;
        while (mask) {
          int a = __builtin_ctzll(mask);
          mask &= mask - 1;
          s.per_direction[a].push_back(packed);
        }
      }
      res.counts.assign(A, 0);
      size_t total = 0;
      for (const auto& list : s.per_direction) total += list.size();
      res.sample.reserve(total), res.hemi.reserve(total);
      for (uint32_t a = 0; a < A; ++a) {
        auto& list = s.per_direction[a];
        std::sort(list.begin(), list.end());
        res.counts[a] = uint32_t(list.size());
        for (uint64_t x : list) {
          res.sample.push_back(uint32_t(x >> 32));
          res.hemi.push_back(uint32_t(x & 0xFFFFFFFFu));
        }
      }
      progress.Add(1);
    }
  });
  progress.Finish();
  out.loop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - loop0).count();

  // Raw-Embree probe (timings only): the kept rays again, one rtcOccluded1 each, viewpoint
  // order, the same scene and threads; answers that differ from the stream's are counted.
  {
    std::vector<uint32_t> probed;
    for (uint32_t i = 0; i < count; ++i)
      if (!results[i].probe.empty()) probed.push_back(i), out.probe_rays += results[i].probe.size();
    std::atomic<uint64_t> differ{0};
    const auto p0 = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<size_t>(0, probed.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
      RTCIntersectContext context;
      rtcInitIntersectContext(&context);
      for (size_t j = r.begin(); j != r.end(); ++j) {
        for (RTCRay& ray : results[probed[j]].probe) {
          const unsigned stream_blocked = ray.id;
          ray.id = 0;
          rtcOccluded1(rtc_scene, &context, &ray);
          if ((ray.tfar < 0) != (stream_blocked != 0)) ++differ;
        }
      }
    });
    out.probe_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - p0).count();
    out.probe_differ = differ;
    for (uint32_t i : probed) results[i].probe = std::vector<RTCRay>();
  }

  out.pose_ptr.assign(size_t(count) * A + 1, 0);
  out.view_count.assign(m, 0);
  size_t nnz = 0;
  for (const auto& r : results) nnz += r.sample.size();
  out.sample.reserve(nnz), out.hemi.reserve(nnz);
  for (uint32_t i = 0; i < count; ++i) {
    ViewpointResult& r = results[i];
    for (uint32_t a = 0; a < A; ++a) out.pose_ptr[size_t(i) * A + a + 1] = out.pose_ptr[size_t(i) * A + a] + r.counts[a];
    out.sample.insert(out.sample.end(), r.sample.begin(), r.sample.end());
    out.hemi.insert(out.hemi.end(), r.hemi.begin(), r.hemi.end());
    for (uint32_t l : r.sample) ++out.view_count[l];
    out.rays_cast += r.rays, out.pairs_tested += r.pairs, out.visible_pairs += r.visible;
    r = ViewpointResult();  // free as we go
  }
  // The stage's compute time: scene build, grid, loop and assembly, not the probe.
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() - out.probe_seconds;
  return out;
}

VisibilityData AssembleVisibility(const VisibilityOptions& opt, const SurfaceData& surface,
                                  std::vector<CoverageChunk> chunks) {
  if (chunks.empty()) throw InputError("merge: no chunk files");
  std::sort(chunks.begin(), chunks.end(), [](const CoverageChunk& a, const CoverageChunk& b) {
    return a.first_viewpoint < b.first_viewpoint;
  });
  VisibilityData d;
  d.num_viewpoints = chunks[0].num_viewpoints, d.num_directions = chunks[0].num_directions;
  d.num_samples = chunks[0].num_samples;
  const uint32_t A = d.num_directions;
  if (d.num_samples != surface.num_samples()) {
    throw InputError("merge: chunks have " + std::to_string(d.num_samples) + " samples, the surface " +
                     std::to_string(surface.num_samples()));
  }
  uint32_t next = 0;
  size_t nnz = 0;
  for (const auto& c : chunks) {
    if (c.num_viewpoints != d.num_viewpoints || c.num_directions != A || c.num_samples != d.num_samples ||
        c.min_distance != chunks[0].min_distance || c.max_distance != chunks[0].max_distance) {
      throw InputError("merge: chunk at viewpoint " + std::to_string(c.first_viewpoint) +
                       " has other sizes or distances than the first chunk");
    }
    if (c.first_viewpoint != next) {
      throw InputError("merge: chunks do not tile the viewpoints: expected one starting at " +
                       std::to_string(next) + ", got " + std::to_string(c.first_viewpoint));
    }
    next += c.num_viewpoints_in_chunk;
    nnz += c.sample.size();
  }
  if (next != d.num_viewpoints) {
    throw InputError("merge: chunks cover viewpoints [0, " + std::to_string(next) + "), expected [0, " +
                     std::to_string(d.num_viewpoints) + ")");
  }
  uint64_t rays = 0, pairs = 0, visible = 0, probe_rays = 0;
  double seconds = 0, build_seconds = 0, probe_seconds = 0;
  d.min_distance = chunks[0].min_distance, d.max_distance = chunks[0].max_distance;
  if (chunks.size() > 1) {
    d.pose_ptr.reserve(size_t(d.num_viewpoints) * A + 1);
    d.pose_ptr.push_back(0);
    d.sample.reserve(nnz), d.hemi.reserve(nnz);
    d.view_count.assign(d.num_samples, 0);
  }
  if (chunks.size() == 1) {  // a single run: move instead of copying (peak memory)
    CoverageChunk& c = chunks[0];
    d.pose_ptr = std::move(c.pose_ptr);
    d.sample = std::move(c.sample);
    d.hemi = std::move(c.hemi);
    d.view_count = std::move(c.view_count);
    rays = c.rays_cast, pairs = c.pairs_tested, visible = c.visible_pairs, seconds = c.seconds;
    build_seconds = c.build_seconds, probe_rays = c.probe_rays, probe_seconds = c.probe_seconds;
    chunks.clear();
  }
  for (auto& c : chunks) {
    uint64_t base = d.sample.size();
    for (size_t p = 1; p < c.pose_ptr.size(); ++p) d.pose_ptr.push_back(base + c.pose_ptr[p]);
    d.sample.insert(d.sample.end(), c.sample.begin(), c.sample.end());
    d.hemi.insert(d.hemi.end(), c.hemi.begin(), c.hemi.end());
    for (size_t l = 0; l < d.num_samples; ++l) d.view_count[l] += c.view_count[l];
    rays += c.rays_cast, pairs += c.pairs_tested, visible += c.visible_pairs, seconds += c.seconds;
    c = CoverageChunk();
  }
  FibonacciHemisphere(int(opt.hemisphere_points), &d.hemi_directions, &d.hemi_gamma);
  d.constrained.assign(d.num_samples, 0);
  size_t constrained = 0, nonground = 0, nonground_constrained = 0;
  const bool tagged = surface.face_ground.size() == surface.num_faces();
  for (size_t l = 0; l < d.num_samples; ++l) {
    d.constrained[l] = d.view_count[l] >= uint64_t(opt.min_views) ? 1 : 0;
    constrained += d.constrained[l];
    bool ground = tagged && surface.face_ground[surface.sample_face[l]];
    if (!ground) ++nonground, nonground_constrained += d.constrained[l];
  }
  d.min_views = opt.min_views;
  d.hemisphere_radius_deg = opt.hemisphere_radius_deg;
  d.max_incidence_deg = opt.max_incidence_deg;
  d.frame_margin = opt.frame_margin;
  d.stats["rays_cast"] = double(rays);
  d.stats["pairs_tested"] = double(pairs);
  d.stats["visible_pairs"] = double(visible);
  d.stats["nnz"] = double(d.sample.size());
  d.stats["seconds"] = RecordedSeconds(seconds);
  d.stats["rays_per_second"] = seconds > 0 ? RecordedSeconds(double(rays) / seconds) : 0.0;
  // The raw-Embree probe of a single run (0 after a merge: chunk files carry no probe).
  d.stats["build_seconds"] = RecordedSeconds(build_seconds);
  d.stats["raw_rays_per_second"] = probe_seconds > 0 ? RecordedSeconds(double(probe_rays) / probe_seconds) : 0.0;
  d.stats["constrained_samples"] = double(constrained);
  d.stats["constrained_fraction"] = d.num_samples ? double(constrained) / d.num_samples : 0.0;
  d.stats["nonground_samples"] = double(nonground);
  d.stats["nonground_constrained_fraction"] = nonground ? double(nonground_constrained) / nonground : 0.0;
  return d;
}

namespace {

void WriteChunk(const std::string& path, ArtifactHeader header, const CoverageChunk& c) {
  header.schema = kChunkSchema;
  header.schema_version = kSchemaVersion;
  ArtifactWriter w(path, header);
  w.Write("/coverage/pose_ptr", c.pose_ptr);
  w.Write("/coverage/sample", c.sample);
  w.Write("/coverage/hemi", c.hemi);
  w.Write("/samples/view_count", c.view_count);
  w.Attr("range_start", (long long)c.first_viewpoint);
  w.Attr("range_size", (long long)c.num_viewpoints_in_chunk);
  w.Attr("num_viewpoints", (long long)c.num_viewpoints);
  w.Attr("num_directions", (long long)c.num_directions);
  w.Attr("num_samples", (long long)c.num_samples);
  w.Attr("min_distance", c.min_distance);
  w.Attr("max_distance", c.max_distance);
  w.Attr("rays_cast", (long long)c.rays_cast);
  w.Attr("pairs_tested", (long long)c.pairs_tested);
  w.Attr("visible_pairs", (long long)c.visible_pairs);
  w.Attr("seconds", RecordedSeconds(c.seconds));
  w.Commit();
}

CoverageChunk ReadChunk(const std::string& path, const std::string& surface_path,
                        const std::string& viewpoints_path, const nlohmann::json& params) {
  ArtifactReader r(path, kChunkSchema, kSchemaMajor);
  CheckDerivedFrom(r, "surface", surface_path);
  CheckDerivedFrom(r, "viewpoints", viewpoints_path);
  if (r.params() != params) {
    throw InputError(path + ": was made with other options (" + r.params().dump() +
                     ") than this merge (" + params.dump() + ")");
  }
  CoverageChunk c;
  c.first_viewpoint = uint32_t(r.AttrInt("range_start"));
  c.num_viewpoints_in_chunk = uint32_t(r.AttrInt("range_size"));
  c.num_viewpoints = uint32_t(r.AttrInt("num_viewpoints"));
  c.num_directions = uint32_t(r.AttrInt("num_directions"));
  c.num_samples = uint32_t(r.AttrInt("num_samples"));
  c.min_distance = r.AttrDouble("min_distance");
  c.max_distance = r.AttrDouble("max_distance");
  c.rays_cast = uint64_t(r.AttrInt("rays_cast"));
  c.pairs_tested = uint64_t(r.AttrInt("pairs_tested"));
  c.visible_pairs = uint64_t(r.AttrInt("visible_pairs"));
  c.seconds = r.AttrDouble("seconds");
  c.pose_ptr = r.ReadVector<uint64_t>("/coverage/pose_ptr", uint64_t(c.num_viewpoints_in_chunk) * c.num_directions + 1);
  c.sample = r.Read<uint32_t>("/coverage/sample");
  c.hemi = r.ReadVector<uint32_t>("/coverage/hemi", c.sample.size());
  c.view_count = r.ReadVector<uint32_t>("/samples/view_count", c.num_samples);
  if (c.pose_ptr.front() != 0 || c.pose_ptr.back() != c.sample.size())
    throw InputError(path + ": /coverage/pose_ptr does not span /coverage/sample");
  return c;
}

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

void RunVisibilityStage(const Options& options, const std::string& producer) {
  VisibilityOptions opt = VisibilityOptionsFrom(options);
  const std::string surface_path = options.GetString("surface");
  const std::string viewpoints_path = options.GetString("viewpoints");
  const std::string output = options.GetString("output");
  ArtifactHeader header;
  header.producer = producer;
  header.params = options.OutputParams();
  header.inputs = nlohmann::json::array({InputEntry("surface", surface_path),
                                         InputEntry("viewpoints", viewpoints_path)});
  SurfaceData surface = ReadSurface(surface_path);
  ArtifactHeader vp_header;
  ViewpointsData vp = ReadViewpoints(viewpoints_path, &vp_header);
  {
    ArtifactReader r(viewpoints_path, "viewpoints", kSchemaMajor);
    CheckDerivedFrom(r, "surface", surface_path);
  }
  VisibilityData data;
  const std::string merge = options.GetString("merge");
  if (!merge.empty()) {
    if (options.GetInt("range_size") > 0) throw UsageError("--merge: cannot be combined with --range_size");
    std::vector<CoverageChunk> chunks;
    for (const auto& path : SplitList(merge)) chunks.push_back(ReadChunk(path, surface_path, viewpoints_path, header.params));
    size_t count = chunks.size();
    data = AssembleVisibility(opt, surface, std::move(chunks));
    spdlog::info("merged {} chunks", count);
  } else {
    double min_d = 0, max_d = 0;
    ResolveDistances(opt, vp, vp_header.params, &min_d, &max_d);
    const uint32_t n = uint32_t(vp.num_viewpoints());
    long long range_start = options.GetInt("range_start"), range_size = options.GetInt("range_size");
    if (range_size == 0 && range_start != 0) throw UsageError("--range_start: needs --range_size");
    if (range_size > 0 && range_start >= n) {
      throw UsageError("--range_start: " + std::to_string(range_start) + " is not below the " +
                       std::to_string(n) + " viewpoints of " + viewpoints_path);
    }
    uint32_t first = uint32_t(range_start), count = range_size > 0 ? uint32_t(std::min<long long>(range_size, n - range_start)) : n;
    spdlog::info("{} viewpoints x {} directions, {} samples, distance window [{:.2f}, {:.2f}] m", n,
                 vp.num_directions(), surface.num_samples(), min_d, max_d);
    CoverageChunk chunk = ComputeCoverage(opt, surface, vp, min_d, max_d, first, count);
    const double effective = chunk.seconds > 0 ? chunk.rays_cast / chunk.seconds : 0.0;
    const double raw = chunk.probe_seconds > 0 ? chunk.probe_rays / chunk.probe_seconds : 0.0;
    spdlog::info("{} rays in {:.2f} s ({:.2f} M rays/s effective: BVH build {:.2f} s over {} faces, "
                 "loop {:.2f} s), {} pairs in the window", chunk.rays_cast, chunk.seconds, effective / 1e6,
                 chunk.build_seconds, surface.num_faces(), chunk.loop_seconds, chunk.pairs_tested);
    spdlog::info("raw embree rtcOccluded1 on the same scene: {} of the stage's rays (every {}th viewpoint) in "
                 "{:.2f} s = {:.2f} M rays/s, viewpoint order; effective / raw = {:.2f} ({} answered otherwise "
                 "than in the stream: edge-grazing rays)", chunk.probe_rays, kRawProbeStride, chunk.probe_seconds,
                 raw / 1e6, raw > 0 ? effective / raw : 0.0, chunk.probe_differ);
    if (range_size > 0) {
      WriteChunk(output, header, chunk);
      spdlog::info("chunk [{}, {}) with {} entries -> {}", first, first + count, chunk.sample.size(), output);
      return;
    }
    std::vector<CoverageChunk> chunks;
    chunks.push_back(std::move(chunk));
    data = AssembleVisibility(opt, surface, std::move(chunks));
  }
  WriteVisibility(output, header, data);
  spdlog::info("nnz {}, constrained {:.2f}% of samples, non-ground constrained {:.2f}% -> {}", data.nnz(),
               100 * data.stats["constrained_fraction"], 100 * data.stats["nonground_constrained_fraction"], output);
}

}  // namespace viewtour
