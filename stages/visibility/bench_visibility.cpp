// bench-visibility: in one process on one scene, the stage's effective occlusion rays per second
// against raw Embree rtcOccluded1 throughput on random segments drawn from the same
// (viewpoint, sample) population (so the same length distribution), and the ratio.
//   bench-visibility --surface surface.h5 --viewpoints viewpoints.h5 [--segments N] [--threads N]
#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "common/log.h"
#include "common/ray_scene.h"
#include "common/stage_main.h"
#include "stages/visibility/visibility.h"

using namespace viewtour;

namespace {
double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

int main(int argc, char** argv) {
  std::string surface_path, viewpoints_path;
  size_t segments = 4000000;
  int threads = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--surface") surface_path = argv[i + 1];
    else if (a == "--viewpoints") viewpoints_path = argv[i + 1];
    else if (a == "--segments") segments = std::stoul(argv[i + 1]);
    else if (a == "--threads") threads = std::stoi(argv[i + 1]);
  }
  if (surface_path.empty() || viewpoints_path.empty()) {
    std::fprintf(stderr, "usage: bench-visibility --surface S --viewpoints V [--segments N] [--threads N]\n");
    return 2;
  }
  InitLogging("bench-visibility", "warn");
  std::unique_ptr<tbb::global_control> gc;
  if (threads > 0) gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  try {
    ArtifactHeader vh;
    SurfaceData s = ReadSurface(surface_path);
    ViewpointsData v = ReadViewpoints(viewpoints_path, &vh);
    VisibilityOptions opt;
    double min_d = 0, max_d = 0;
    ResolveDistances(opt, v, vh.params, &min_d, &max_d);
    const uint32_t n = uint32_t(v.num_viewpoints());

    // 1. The stage's own loop, in process.
    CoverageChunk c = ComputeCoverage(opt, s, v, min_d, max_d, 0, n);
    double stage_s = c.seconds;  // build + loop + assembly, not the stage's own probe
    double stage_rate = c.rays_cast / stage_s;

    // 2. Segments from the same population: random viewpoints, every sample in the distance
    //    window facing it within the incidence limit; then shuffled (random order).
    std::mt19937_64 rng(12345);
    const double cos_inc = std::cos(opt.max_incidence_deg * M_PI / 180);
    std::vector<float> seg;  // origin xyz, direction xyz (to v), per segment
    segments = std::min<size_t>(segments, std::max<uint64_t>(c.rays_cast, 1));
    for (int guard = 0; guard < 100000 && seg.size() / 6 < segments; ++guard) {
      uint32_t k = uint32_t(rng() % n);
      double vx = v.positions[3 * k], vy = v.positions[3 * k + 1], vz = v.positions[3 * k + 2];
      for (size_t l = 0; l < s.num_samples() && seg.size() / 6 < segments; ++l) {
        double tx = vx - s.points[3 * l], ty = vy - s.points[3 * l + 1], tz = vz - s.points[3 * l + 2];
        double d = std::sqrt(tx * tx + ty * ty + tz * tz);
        if (d < min_d || d > max_d || d <= 0) continue;
        double cn = (s.normals[3 * l] * tx + s.normals[3 * l + 1] * ty + s.normals[3 * l + 2] * tz) / d;
        if (cn < cos_inc || cn <= 0) continue;
        double ox = s.points[3 * l] + 0.01 * s.normals[3 * l], oy = s.points[3 * l + 1] + 0.01 * s.normals[3 * l + 1],
               oz = s.points[3 * l + 2] + 0.01 * s.normals[3 * l + 2];
        seg.insert(seg.end(), {float(ox), float(oy), float(oz), float(vx - ox), float(vy - oy), float(vz - oz)});
      }
    }
    size_t ns = seg.size() / 6;
    std::vector<uint32_t> order(ns);
    for (size_t i = 0; i < ns; ++i) order[i] = uint32_t(i);
    std::shuffle(order.begin(), order.end(), rng);

    // 3. Raw Embree: the same scene settings as common/ray_scene.cpp, rtcOccluded1 per segment.
    RTCDevice device = static_cast<RTCDevice>(NewEmbreeDevice());  // no TBB cap (ray_scene.h)
    RTCScene scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
    std::vector<float> verts(s.vertices.begin(), s.vertices.end());
    verts.push_back(0);
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, verts.data(), 0, 12, s.num_vertices());
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, s.faces.data(), 0, 12, s.num_faces());
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    CommitEmbreeScene(scene);
    auto cast = [&](bool shuffled) {
      double t = Now();
      size_t blocked = tbb::parallel_reduce(
          tbb::blocked_range<size_t>(0, ns, 4096), size_t(0),
          [&](const tbb::blocked_range<size_t>& r, size_t acc) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            for (size_t i = r.begin(); i != r.end(); ++i) {
              const float* g = &seg[6 * size_t(shuffled ? order[i] : i)];
              RTCRay ray;
              ray.org_x = g[0], ray.org_y = g[1], ray.org_z = g[2];
              ray.dir_x = g[3], ray.dir_y = g[4], ray.dir_z = g[5];
              ray.tnear = 0, ray.tfar = 1, ray.time = 0, ray.mask = 0xFFFFFFFF, ray.id = 0, ray.flags = 0;
              rtcOccluded1(scene, &ctx, &ray);
              acc += ray.tfar < 0;
            }
            return acc;
          },
          std::plus<size_t>());
      double dt = Now() - t;
      return std::make_pair(ns / dt, blocked);
    };
    auto raw_random = cast(true);
    auto raw_ordered = cast(false);
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);

    std::printf("scene: n=%u |A|=%zu m=%zu faces=%zu nnz=%zu\n", n, v.num_directions(), s.num_samples(),
                s.num_faces(), c.sample.size());
    std::printf("stage: %llu rays in %.2f s compute (%llu pairs in window, %llu visible) = %.2f M rays/s effective\n",
                (unsigned long long)c.rays_cast, stage_s, (unsigned long long)c.pairs_tested,
                (unsigned long long)c.visible_pairs, stage_rate / 1e6);
    std::printf("raw embree rtcOccluded1: %zu segments, random order %.2f M rays/s (%.1f%% blocked), "
                "viewpoint order %.2f M rays/s\n",
                ns, raw_random.first / 1e6, 100.0 * raw_random.second / std::max<size_t>(ns, 1), raw_ordered.first / 1e6);
    std::printf("ratio stage/raw(random) = %.2f   stage/raw(viewpoint order) = %.2f   (goal >= 0.5)\n",
                stage_rate / raw_random.first, stage_rate / raw_ordered.first);
    std::printf("the stage's own probe (every %uth viewpoint's rays, rtcOccluded1, viewpoint order): %llu rays, "
                "%.2f M rays/s; stage BVH build %.2f s, loop %.2f s\n", kRawProbeStride,
                (unsigned long long)c.probe_rays, c.probe_seconds > 0 ? c.probe_rays / c.probe_seconds / 1e6 : 0.0,
                c.build_seconds, c.loop_seconds);
    std::printf("peak memory %.1f MB\n", PeakMemoryMb());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-visibility: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
