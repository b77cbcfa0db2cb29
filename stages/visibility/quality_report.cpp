// quality-report: the share of non-ground samples that visibility.h5 marks constrained, over all
// non-ground samples and over the "open" ones: samples with at least one free line of sight of
// 2·safety_distance within the incidence cone (41 directions up to 70° off the normal) whose end
// point is safety_distance clear of the mesh (where a viewpoint could stand). Samples
// that are not open (walls shared by adjacent buildings, walls under overlapping roofs, gaps
// narrower than twice the safety distance) cannot be seen from any viewpoint the viewpoints
// stage may use. "Buried" samples lie under a ground-tagged face: a ray straight up from the
// sample meets the underside of the terrain, or a downward-facing ground face (a building's
// base) within 1 m; they are typically the lowest sample row of walls whose base is modelled
// below the terrain, and no viewpoint above ground sees them. Used by tools/quality-coverage.
//   quality-report --surface surface.h5 --visibility visibility.h5 [--safety_distance 5]
#include <cmath>
#include <cstdio>
#include <string>

#include <Eigen/Geometry>
#include <tbb/parallel_for.h>

#include "common/artifacts.h"
#include "common/ray_scene.h"

using namespace viewtour;

int main(int argc, char** argv) {
  std::string surface_path, visibility_path;
  double safety = 5;
  size_t list = 0;  // print every list-th open, unconstrained sample
  for (int i = 1; i + 1 < argc; i += 2) {
    std::string a = argv[i];
    if (a == "--surface") surface_path = argv[i + 1];
    else if (a == "--visibility") visibility_path = argv[i + 1];
    else if (a == "--safety_distance") safety = std::stod(argv[i + 1]);
    else if (a == "--list") list = std::stoul(argv[i + 1]);
  }
  if (surface_path.empty() || visibility_path.empty()) {
    std::fprintf(stderr, "usage: quality-report --surface S --visibility V [--safety_distance M]\n");
    return 2;
  }
  try {
    SurfaceData s = ReadSurface(surface_path);
    VisibilityData v = ReadVisibility(visibility_path);
    if (v.num_samples != s.num_samples()) {
      std::fprintf(stderr, "quality-report: %s has %u samples, %s %zu\n", visibility_path.c_str(), v.num_samples,
                   surface_path.c_str(), s.num_samples());
      return 3;
    }
    RayScene scene(s.vertices, s.faces);
    const size_t m = s.num_samples();
    const bool tagged = s.face_ground.size() == s.num_faces();
    std::vector<uint8_t> open(m, 0), ground(m, 0), buried(m, 0);
    const double kDeg = M_PI / 180, thetas[5] = {0, 20, 40, 60, 70};
    const int counts[5] = {1, 6, 10, 12, 12};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 256), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t l = r.begin(); l != r.end(); ++l) {
        ground[l] = tagged && s.face_ground[s.sample_face[l]];
        Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
        Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
        n.normalize();
        RayScene::Hit up;
        if (tagged && scene.Intersect(w + 0.01 * n, Eigen::Vector3d::UnitZ(), 0, 1e6, &up) &&
            s.face_ground[up.face] && (up.normal.z() > 0 || up.t <= 1.0))
          buried[l] = 1;
        Eigen::Vector3d e = std::abs(n.x()) > 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
        Eigen::Vector3d t1 = n.cross(e).normalized(), t2 = n.cross(t1);
        for (int i = 0; i < 5 && !open[l]; ++i)
          for (int j = 0; j < counts[i] && !open[l]; ++j) {
            double th = thetas[i] * kDeg, ph = 2 * M_PI * j / counts[i];
            Eigen::Vector3d d = std::cos(th) * n + std::sin(th) * (std::cos(ph) * t1 + std::sin(ph) * t2);
            if (!scene.Occluded(w + 0.01 * n, d, 0, 2 * safety) &&
                scene.Distance(w + 2 * safety * d, safety) >= safety)
              open[l] = 1;
          }
      }
    });
    size_t ng = 0, ng_ok = 0, ng_open = 0, ng_open_ok = 0, ng_buried = 0, ng_buried_ok = 0;
    for (size_t l = 0; l < m; ++l) {
      if (ground[l]) continue;
      ++ng, ng_ok += v.constrained[l];
      if (open[l]) ++ng_open, ng_open_ok += v.constrained[l];
      if (buried[l]) ++ng_buried, ng_buried_ok += v.constrained[l];
      if (list && open[l] && !v.constrained[l] && (ng_open - ng_open_ok) % list == 0) {
        std::printf("open unconstrained %zu: %.1f %.1f %.1f n %.2f %.2f %.2f views %u\n", l, s.points[3 * l],
                    s.points[3 * l + 1], s.points[3 * l + 2], s.normals[3 * l], s.normals[3 * l + 1],
                    s.normals[3 * l + 2], v.view_count[l]);
      }
    }
    const size_t unburied = ng - ng_buried, unburied_ok = ng_ok - ng_buried_ok;
    std::printf("samples %zu non_ground %zu constrained %.2f%% open %zu (%.1f%%) open_constrained %.2f%% nnz %zu poses %zu"
                " buried %zu unburied_constrained %.2f%%\n",
                m, ng, ng ? 100.0 * ng_ok / ng : 0.0, ng_open, ng ? 100.0 * ng_open / ng : 0.0,
                ng_open ? 100.0 * ng_open_ok / ng_open : 0.0, v.nnz(), v.num_poses(), ng_buried,
                unburied ? 100.0 * unburied_ok / unburied : 0.0);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "quality-report: error: %s\n", e.what());
    return 3;
  }
  return 0;
}
