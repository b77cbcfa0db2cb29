#include "stages/surface/mesh_cleaning.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>
#include <unordered_map>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>

#include "common/log.h"

namespace viewtour {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
namespace PMP = CGAL::Polygon_mesh_processing;

uint64_t Mix(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  return x ^ (x >> 33);
}

// Vertex welding within `tol` on a hash grid of cell `tol`: each vertex maps to the first
// earlier vertex within tol (deterministic, sequential). Returns the number merged.
size_t WeldVertices(const std::vector<double>& v, double tol, std::vector<uint32_t>* map) {
  const size_t n = v.size() / 3;
  map->resize(n);
  size_t merged = 0;
  if (tol <= 0) {
    struct Hash {
      size_t operator()(const std::array<double, 3>& p) const {
        uint64_t h = 0;
        for (double x : p) {
          uint64_t bits;
          std::memcpy(&bits, &x, 8);
          h = Mix(h ^ bits);
        }
        return h;
      }
    };
    std::unordered_map<std::array<double, 3>, uint32_t, Hash> seen;
    seen.reserve(n);
    for (size_t i = 0; i < n; ++i) {
      auto [it, fresh] = seen.emplace(std::array<double, 3>{v[3 * i], v[3 * i + 1], v[3 * i + 2]},
                                      static_cast<uint32_t>(i));
      (*map)[i] = it->second;
      if (!fresh) ++merged;
    }
    return merged;
  }
  auto cell_key = [&](int64_t x, int64_t y, int64_t z) {
    return Mix(static_cast<uint64_t>(x) * 73856093ULL ^ static_cast<uint64_t>(y) * 19349663ULL ^
               static_cast<uint64_t>(z) * 83492791ULL);
  };
  std::unordered_multimap<uint64_t, uint32_t> grid;
  grid.reserve(n);
  // Pairs exactly tol apart (mm-rounded coordinates at the default 1 mm) merge whatever the
  // rounding of the re-centring subtraction: the test allows 1e-6 relative slack, and each
  // vertex takes the lowest-index match over all 27 cells, so the result does not depend on
  // the frame the coordinates were given in (issue 14: UTM and local copies weld alike).
  const double cell = tol * (1 + 1e-6);
  const double tol2 = cell * cell;
  for (size_t i = 0; i < n; ++i) {
    const double* p = &v[3 * i];
    int64_t c[3];
    for (int a = 0; a < 3; ++a) c[a] = static_cast<int64_t>(std::floor(p[a] / cell));
    int64_t best = -1;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto range = grid.equal_range(cell_key(c[0] + dx, c[1] + dy, c[2] + dz));
          for (auto it = range.first; it != range.second; ++it) {
            const double* q = &v[3 * it->second];
            double d2 = (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                        (p[2] - q[2]) * (p[2] - q[2]);
            if (d2 <= tol2 && (best < 0 || it->second < best)) best = it->second;
          }
        }
    if (best >= 0) {
      (*map)[i] = static_cast<uint32_t>(best);
      ++merged;
    } else {
      (*map)[i] = static_cast<uint32_t>(i);
      grid.emplace(cell_key(c[0], c[1], c[2]), static_cast<uint32_t>(i));
    }
  }
  return merged;
}

std::array<double, 3> FaceCross(const std::vector<K::Point_3>& pts, const std::array<size_t, 3>& f) {
  const auto &a = pts[f[0]], &b = pts[f[1]], &c = pts[f[2]];
  double u[3] = {b.x() - a.x(), b.y() - a.y(), b.z() - a.z()};
  double v[3] = {c.x() - a.x(), c.y() - a.y(), c.z() - a.z()};
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

struct DuplicationVisitor : public PMP::Default_orientation_visitor {
  std::vector<size_t>* source_of;
  void duplicated_vertex(std::size_t from, std::size_t to) {
    if (source_of->size() <= to) source_of->resize(to + 1);
    (*source_of)[to] = (*source_of)[from];
  }
};

uint32_t Find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

}  // namespace

void CleanMesh(MeshSoup* mesh, double merge_tolerance_m, std::map<std::string, double>* stats) {
  auto& s = *stats;
  const size_t n_in = mesh->num_vertices(), f_in = mesh->num_faces();
  s["vertices_in"] = static_cast<double>(n_in);
  s["faces_in"] = static_cast<double>(f_in);
  if (mesh->face_ground.size() != f_in) mesh->face_ground.assign(f_in, 0);
  if (mesh->face_part.size() != f_in) mesh->face_part.assign(f_in, 0);

  // 1. Weld.
  std::vector<uint32_t> weld;
  s["duplicate_vertices_merged"] =
      static_cast<double>(WeldVertices(mesh->vertices, merge_tolerance_m, &weld));

  // 2 + 3. Degenerate and duplicate faces.
  std::vector<std::array<uint32_t, 3>> tris;
  std::vector<uint8_t> ground;
  std::vector<uint32_t> part;
  std::vector<uint8_t> opposite;  // per kept face: a duplicate with the opposite winding was dropped
  tris.reserve(f_in);
  size_t degenerate = 0, duplicate = 0;
  std::unordered_map<uint64_t, std::vector<uint32_t>> seen;  // sorted-triple hash -> kept faces
  for (size_t f = 0; f < f_in; ++f) {
    std::array<uint32_t, 3> t{weld[mesh->faces[3 * f]], weld[mesh->faces[3 * f + 1]],
                              weld[mesh->faces[3 * f + 2]]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++degenerate;
      continue;
    }
    const double *a = &mesh->vertices[3 * t[0]], *b = &mesh->vertices[3 * t[1]],
                 *c = &mesh->vertices[3 * t[2]];
    K::Point_3 pa(a[0], a[1], a[2]), pb(b[0], b[1], b[2]), pc(c[0], c[1], c[2]);
    double cross_len2 = CGAL::to_double(CGAL::cross_product(pb - pa, pc - pa).squared_length());
    if (CGAL::collinear(pa, pb, pc) || cross_len2 < 4e-24) {
      ++degenerate;
      continue;
    }
    std::array<uint32_t, 3> sorted = t;
    std::sort(sorted.begin(), sorted.end());
    uint64_t h = Mix(sorted[0] ^ Mix(sorted[1] ^ Mix(sorted[2])));
    auto& bucket = seen[h];
    bool dup = false;
    for (uint32_t k : bucket) {
      std::array<uint32_t, 3> o = tris[k];
      std::sort(o.begin(), o.end());
      if (o != sorted) continue;
      dup = true;
      // Same winding iff t is a rotation of the kept triangle.
      const auto& q = tris[k];
      int i = q[0] == t[0] ? 0 : q[1] == t[0] ? 1 : 2;
      if (q[(i + 1) % 3] != t[1]) opposite[k] = 1;
    }
    if (dup) {
      ++duplicate;
      continue;
    }
    bucket.push_back(static_cast<uint32_t>(tris.size()));
    tris.push_back(t);
    opposite.push_back(0);
    ground.push_back(mesh->face_ground[f]);
    part.push_back(mesh->face_part[f]);
  }
  s["degenerate_faces_removed"] = static_cast<double>(degenerate);
  s["duplicate_faces_removed"] = static_cast<double>(duplicate);
  s["opposite_duplicate_faces"] =
      static_cast<double>(std::count(opposite.begin(), opposite.end(), uint8_t{1}));

  // Edge statistics of the welded mesh (before orientation splits anything).
  {
    std::unordered_map<uint64_t, uint32_t> edge_count;
    edge_count.reserve(tris.size() * 3);
    for (const auto& t : tris)
      for (int k = 0; k < 3; ++k) {
        uint64_t a = t[k], b = t[(k + 1) % 3];
        if (a > b) std::swap(a, b);
        ++edge_count[(a << 32) | b];
      }
    size_t open = 0, non_manifold = 0;
    for (const auto& [e, c] : edge_count) {
      if (c == 1) ++open;
      if (c > 2) ++non_manifold;
    }
    s["edges"] = static_cast<double>(edge_count.size());
    s["open_edges"] = static_cast<double>(open);
    s["non_manifold_edges"] = static_cast<double>(non_manifold);
  }

  // 4. Compact: drop vertices no face uses.
  std::vector<int64_t> remap(n_in, -1);
  std::vector<K::Point_3> points;
  std::vector<std::array<size_t, 3>> polygons(tris.size());
  for (size_t f = 0; f < tris.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      uint32_t v = tris[f][k];
      if (remap[v] < 0) {
        remap[v] = static_cast<int64_t>(points.size());
        points.emplace_back(mesh->vertices[3 * v], mesh->vertices[3 * v + 1],
                            mesh->vertices[3 * v + 2]);
      }
      polygons[f][k] = static_cast<size_t>(remap[v]);
    }
  size_t distinct = n_in - static_cast<size_t>(s["duplicate_vertices_merged"]);
  s["isolated_vertices_removed"] = static_cast<double>(distinct - points.size());

  // 5. Orientation.
  const auto before = polygons;
  const size_t points_before = points.size();
  std::vector<size_t> source_of(points.size());
  std::iota(source_of.begin(), source_of.end(), size_t{0});
  DuplicationVisitor visitor;
  visitor.source_of = &source_of;
  PMP::orient_polygon_soup(points, polygons, CGAL::parameters::visitor(visitor));
  source_of.resize(points.size());
  s["vertices_duplicated_by_orientation"] = static_cast<double>(points.size() - points_before);

  const size_t nf = polygons.size();
  std::vector<uint8_t> flipped(nf, 0);  // reversed relative to the source winding
  for (size_t f = 0; f < nf; ++f) {
    size_t a = source_of[polygons[f][0]], b = source_of[polygons[f][1]];
    const auto& o = before[f];
    int i = o[0] == a ? 0 : o[1] == a ? 1 : 2;
    flipped[f] = o[(i + 1) % 3] != b;
  }
  // Components: faces sharing a vertex after orientation (non-manifold points are split).
  std::vector<uint32_t> parent(points.size());
  std::iota(parent.begin(), parent.end(), 0u);
  for (const auto& p : polygons) {
    uint32_t r0 = Find(parent, static_cast<uint32_t>(p[0]));
    for (int k = 1; k < 3; ++k) {
      uint32_t rk = Find(parent, static_cast<uint32_t>(p[k]));
      if (rk != r0) parent[std::max(rk, r0)] = std::min(rk, r0);
      r0 = std::min(rk, r0);
    }
  }
  std::unordered_map<uint32_t, uint32_t> comp_id;
  std::vector<uint32_t> face_comp(nf);
  for (size_t f = 0; f < nf; ++f) {
    uint32_t root = Find(parent, static_cast<uint32_t>(polygons[f][0]));
    auto it = comp_id.emplace(root, static_cast<uint32_t>(comp_id.size())).first;
    face_comp[f] = it->second;
  }
  const size_t nc = comp_id.size();
  struct Comp {
    double area = 0, agree = 0, volume6 = 0, nz = 0, abs_nz = 0, outward = 0;
    double centroid[3] = {0, 0, 0};
    size_t open_edges = 0;
  };
  std::vector<Comp> comps(nc);
  std::vector<std::array<double, 3>> cross(nf);
  for (size_t f = 0; f < nf; ++f) {
    cross[f] = FaceCross(points, polygons[f]);
    double area2 = std::sqrt(cross[f][0] * cross[f][0] + cross[f][1] * cross[f][1] +
                             cross[f][2] * cross[f][2]);
    Comp& c = comps[face_comp[f]];
    c.area += area2;
    if (!flipped[f]) c.agree += area2;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) c.centroid[a] += area2 * points[polygons[f][k]][a] / 3;
  }
  for (auto& c : comps)
    for (double& x : c.centroid) x /= std::max(c.area, 1e-300);
  {
    std::unordered_map<uint64_t, uint32_t> edge_count;
    for (const auto& p : polygons)
      for (int k = 0; k < 3; ++k) {
        uint64_t a = p[k], b = p[(k + 1) % 3];
        if (a > b) std::swap(a, b);
        ++edge_count[(a << 32) | b];
      }
    for (size_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) {
        uint64_t a = polygons[f][k], b = polygons[f][(k + 1) % 3];
        if (a > b) std::swap(a, b);
        if (edge_count[(a << 32) | b] == 1) ++comps[face_comp[f]].open_edges;
      }
  }
  for (size_t f = 0; f < nf; ++f) {
    Comp& c = comps[face_comp[f]];
    const auto& p = polygons[f];
    double q[3][3];
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) q[k][a] = points[p[k]][a] - c.centroid[a];
    c.volume6 += q[0][0] * (q[1][1] * q[2][2] - q[1][2] * q[2][1]) -
                 q[0][1] * (q[1][0] * q[2][2] - q[1][2] * q[2][0]) +
                 q[0][2] * (q[1][0] * q[2][1] - q[1][1] * q[2][0]);
    c.nz += cross[f][2];
    c.abs_nz += std::fabs(cross[f][2]);
    double m[3];
    for (int a = 0; a < 3; ++a) m[a] = (q[0][a] + q[1][a] + q[2][a]) / 3;
    double len = std::sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]) + 1e-12;
    c.outward += (cross[f][0] * m[0] + cross[f][1] * m[1] + cross[f][2] * m[2]) / len;
  }
  // Winding convention of each source part, voted by the area of its closed components whose
  // source winding had positive (outward) or negative (inside-out) volume.
  std::vector<uint32_t> comp_part(nc, 0);
  for (size_t f = nf; f-- > 0;) comp_part[face_comp[f]] = part[f];
  std::unordered_map<uint32_t, double> part_vote;
  for (size_t i = 0; i < nc; ++i) {
    const Comp& c = comps[i];
    if (c.open_edges != 0 || !(c.agree >= 0.75 * c.area || c.agree <= 0.25 * c.area)) continue;
    bool source_outward = (c.volume6 > 0) == (c.agree >= 0.75 * c.area);
    part_vote[comp_part[i]] += source_outward ? c.area : -c.area;
  }
  size_t inverted_parts = 0;
  for (const auto& [p, vote] : part_vote) inverted_parts += vote < 0;
  std::vector<uint8_t> flip_comp(nc, 0);
  size_t closed = 0, by_volume = 0, by_source = 0, by_guess = 0;
  for (size_t i = 0; i < nc; ++i) {
    const Comp& c = comps[i];
    if (c.open_edges == 0) {
      ++closed;
      ++by_volume;
      flip_comp[i] = c.volume6 < 0;
    } else if (c.agree >= 0.75 * c.area || c.agree <= 0.25 * c.area) {
      ++by_source;
      auto vote = part_vote.find(comp_part[i]);
      bool inverted = vote != part_vote.end() && vote->second < 0;
      flip_comp[i] = (c.agree <= 0.25 * c.area) != inverted;
    } else {
      ++by_guess;
      if (c.abs_nz > 0.7 * c.area) flip_comp[i] = c.nz < 0;  // terrain, roofs: face up
      else flip_comp[i] = c.outward < 0;
    }
  }
  s["components"] = static_cast<double>(nc);
  s["closed_components"] = static_cast<double>(closed);
  s["components_oriented_by_source"] = static_cast<double>(by_source);
  s["components_oriented_by_guess"] = static_cast<double>(by_guess);
  s["parts_wound_inside_out"] = static_cast<double>(inverted_parts);

  size_t reoriented = 0;
  mesh->vertices.resize(points.size() * 3);
  for (size_t i = 0; i < points.size(); ++i)
    for (int a = 0; a < 3; ++a) mesh->vertices[3 * i + a] = points[i][a];
  mesh->faces.resize(nf * 3);
  for (size_t f = 0; f < nf; ++f) {
    auto p = polygons[f];
    if (flip_comp[face_comp[f]]) std::swap(p[1], p[2]);
    if (flipped[f] != flip_comp[face_comp[f]]) ++reoriented;
    for (int k = 0; k < 3; ++k) mesh->faces[3 * f + k] = static_cast<uint32_t>(p[k]);
  }
  mesh->face_ground = std::move(ground);
  mesh->face_part = std::move(part);
  mesh->face_component = std::move(face_comp);
  mesh->face_opposite_duplicate = std::move(opposite);
  mesh->component_closed.resize(nc);
  for (size_t i = 0; i < nc; ++i) mesh->component_closed[i] = comps[i].open_edges == 0;
  s["faces_reoriented"] = static_cast<double>(reoriented);
  s["vertices"] = static_cast<double>(mesh->num_vertices());
  s["faces"] = static_cast<double>(nf);
}

}  // namespace viewtour
