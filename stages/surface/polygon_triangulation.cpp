#include "stages/surface/polygon_triangulation.h"

#include <cmath>
#include <list>

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

namespace viewtour {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
constexpr uint32_t kNoIndex = 0xffffffffu;
// Vertices created by constraint intersections keep the default kNoIndex.
struct VertexInfo {
  uint32_t index = kNoIndex;
};
using Vb = CGAL::Triangulation_vertex_base_with_info_2<VertexInfo, K>;
using Fb0 = CGAL::Constrained_triangulation_face_base_2<K>;
using Fb = CGAL::Triangulation_face_base_with_info_2<int, K, Fb0>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<K, Tds, CGAL::Exact_predicates_tag>;

// Nesting depth of every face from the infinite face (CGAL's polygon_triangulation example):
// odd depth = inside the polygon.
void MarkDomains(Cdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::list<Cdt::Face_handle> border{cdt.infinite_face()};
  int depth = 0;
  while (!border.empty()) {
    std::list<Cdt::Face_handle> next;
    for (auto start : border) {
      if (start->info() != -1) continue;
      std::list<Cdt::Face_handle> queue{start};
      while (!queue.empty()) {
        auto f = queue.front();
        queue.pop_front();
        if (f->info() != -1) continue;
        f->info() = depth;
        for (int i = 0; i < 3; ++i) {
          auto n = f->neighbor(i);
          if (n->info() != -1) continue;
          if (cdt.is_constrained(Cdt::Edge(f, i))) next.push_back(n);
          else queue.push_back(n);
        }
      }
    }
    border.swap(next);
    ++depth;
  }
}

}  // namespace

bool TriangulatePolygon(const std::vector<double>& vertices,
                        const std::vector<std::vector<uint32_t>>& rings,
                        std::vector<uint32_t>* triangles, bool* used_fallback) {
  *used_fallback = false;
  if (rings.empty() || rings[0].size() < 3) return false;
  const auto& outer = rings[0];
  auto p = [&](uint32_t i) { return &vertices[3 * i]; };
  // Newell normal of the outer ring.
  double n[3] = {0, 0, 0};
  for (size_t i = 0; i < outer.size(); ++i) {
    const double *a = p(outer[i]), *b = p(outer[(i + 1) % outer.size()]);
    n[0] += (a[1] - b[1]) * (a[2] + b[2]);
    n[1] += (a[2] - b[2]) * (a[0] + b[0]);
    n[2] += (a[0] - b[0]) * (a[1] + b[1]);
  }
  double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(len > 1e-12)) return false;
  for (double& x : n) x /= len;
  if (outer.size() == 3 && rings.size() == 1) {
    triangles->insert(triangles->end(), outer.begin(), outer.end());
    return true;
  }
  // Basis (u, v) of the plane with u × v = n, so counter-clockwise in 2D is the ring's sense.
  double e[3] = {0, 0, 0};
  int axis = std::fabs(n[0]) < std::fabs(n[1]) ? (std::fabs(n[0]) < std::fabs(n[2]) ? 0 : 2)
                                                 : (std::fabs(n[1]) < std::fabs(n[2]) ? 1 : 2);
  e[axis] = 1;
  double u[3] = {e[1] * n[2] - e[2] * n[1], e[2] * n[0] - e[0] * n[2], e[0] * n[1] - e[1] * n[0]};
  double ul = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  for (double& x : u) x /= ul;
  double v[3] = {n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]};
  const double* o = p(outer[0]);
  auto project = [&](uint32_t i) {
    const double* q = p(i);
    double d[3] = {q[0] - o[0], q[1] - o[1], q[2] - o[2]};
    return K::Point_2(d[0] * u[0] + d[1] * u[1] + d[2] * u[2],
                      d[0] * v[0] + d[1] * v[1] + d[2] * v[2]);
  };

  bool ok = true;
  size_t first_new = triangles->size();
  try {
    Cdt cdt;
    for (const auto& ring : rings) {
      if (ring.size() < 3) continue;
      std::vector<Cdt::Vertex_handle> handles;
      for (uint32_t i : ring) {
        auto vh = cdt.insert(project(i));
        // A point equal to an earlier one keeps the earlier index (welding merges them).
        if (vh->info().index == kNoIndex) vh->info().index = i;
        handles.push_back(vh);
      }
      for (size_t k = 0; k < handles.size(); ++k) {
        auto a = handles[k], b = handles[(k + 1) % handles.size()];
        if (a != b) cdt.insert_constraint(a, b);
      }
    }
    MarkDomains(cdt);
    for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
      if (f->info() % 2 != 1) continue;
      uint32_t idx[3];
      for (int k = 0; k < 3; ++k) {
        idx[k] = f->vertex(k)->info().index;
        if (idx[k] == kNoIndex) ok = false;  // a constraint intersection created a new point
      }
      if (!ok) break;
      triangles->insert(triangles->end(), idx, idx + 3);
    }
  } catch (const std::exception&) {
    ok = false;
  }
  if (!ok) {
    triangles->resize(first_new);
    *used_fallback = true;
    for (size_t i = 1; i + 1 < outer.size(); ++i) {
      triangles->push_back(outer[0]);
      triangles->push_back(outer[i]);
      triangles->push_back(outer[i + 1]);
    }
  }
  return true;
}

}  // namespace viewtour
