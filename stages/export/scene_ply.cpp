// scene.ply (ASCII, local frame): the mesh in grey, the flight path as edges through its
// waypoints, and a camera frustum (apex + 4 corners, side triangles and outline edges) at every
// photo pose; path and frusta coloured by flight order (blue → red) for one sortie, by sortie
// (a distinct colour each, lighter towards its end) for several.
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "stages/export/writers.h"

namespace viewtour {

namespace {

using Vec3 = std::array<double, 3>;
using Rgb = std::array<int, 3>;

Rgb OrderColour(double t) {
  // Blue → cyan → green → yellow → red.
  static const double stops[5][3] = {
      {30, 60, 230}, {0, 200, 230}, {40, 200, 60}, {240, 220, 0}, {230, 30, 30}};
  t = std::max(0.0, std::min(1.0, t)) * 4.0;
  int i = std::min(3, static_cast<int>(t));
  double f = t - i;
  Rgb c;
  for (int k = 0; k < 3; ++k) c[k] = static_cast<int>(std::lround(stops[i][k] * (1 - f) + stops[i + 1][k] * f));
  return c;
}

// Sortie k's colour, blended towards white by up to 40% along the sortie (t in [0, 1]).
Rgb SortieColour(size_t k, double t) {
  const Rgb c = SortieRgb(k);
  t = std::max(0.0, std::min(1.0, t)) * 0.4;
  Rgb out;
  for (int i = 0; i < 3; ++i) out[i] = static_cast<int>(std::lround(c[i] + (255 - c[i]) * t));
  return out;
}

Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

Vec3 Normalized(const Vec3& a) {
  double l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  return l > 0 ? Vec3{a[0] / l, a[1] / l, a[2] / l} : a;
}

}  // namespace

void WriteScenePly(const ExportContext& ctx, const std::string& path) {
  const auto& mesh = *ctx.surface;
  const auto& vp = *ctx.viewpoints;
  const auto& wps = ctx.flight.waypoints;
  const double pi = 3.14159265358979323846;
  const double tan_h = std::tan(vp.camera.hfov_deg() * pi / 360.0);
  const double tan_v = std::tan(vp.camera.vfov_deg() * pi / 360.0);
  const double depth = ctx.options->frustum_m;

  struct Vertex { Vec3 p; Rgb c; };
  std::vector<Vertex> verts;
  std::vector<std::array<uint32_t, 3>> faces;
  std::vector<Rgb> face_colour;
  std::vector<std::array<uint32_t, 2>> edges;
  std::vector<Rgb> edge_colour;

  for (size_t i = 0; i < mesh.num_vertices(); ++i) {
    verts.push_back({{mesh.vertices[3 * i], mesh.vertices[3 * i + 1], mesh.vertices[3 * i + 2]},
                     {180, 180, 180}});
  }
  for (size_t f = 0; f < mesh.num_faces(); ++f) {
    faces.push_back({mesh.faces[3 * f], mesh.faces[3 * f + 1], mesh.faces[3 * f + 2]});
    face_colour.push_back({180, 180, 180});
  }
  const uint32_t path_base = static_cast<uint32_t>(verts.size());
  const auto& sorties = ctx.flight.sorties;
  const bool by_sortie = sorties.size() > 1;
  const double last = std::max<size_t>(1, wps.size() - 1);
  // Position of waypoint i within its sortie, in [0, 1].
  auto along = [&](size_t i, double offset) {
    const FlightSortie& s = sorties[wps[i].sortie];
    double span = std::max<size_t>(1, s.end_waypoint - s.first_waypoint - 1);
    return (i - s.first_waypoint + offset) / span;
  };
  auto path_colour = [&](size_t i, double offset) {
    return by_sortie ? SortieColour(wps[i].sortie, along(i, offset)) : OrderColour((i + offset) / last);
  };
  for (size_t i = 0; i < wps.size(); ++i) verts.push_back({wps[i].local, path_colour(i, 0)});
  for (size_t i = 0; i + 1 < wps.size(); ++i) {
    if (wps[i].sortie != wps[i + 1].sortie) continue;  // the next sortie starts anew at its home
    edges.push_back({path_base + static_cast<uint32_t>(i), path_base + static_cast<uint32_t>(i + 1)});
    edge_colour.push_back(path_colour(i, 0.5));
  }
  const double photo_last = std::max<size_t>(1, ctx.flight.num_photos - 1);
  for (size_t i = 0; i < wps.size(); ++i) {
    const auto& w = wps[i];
    for (const auto& p : w.photos) {
      Rgb c = by_sortie ? SortieColour(w.sortie, along(i, 0)) : OrderColour((p.sequence - 1) / photo_last);
      Vec3 d = {vp.directions[3 * p.direction], vp.directions[3 * p.direction + 1],
                vp.directions[3 * p.direction + 2]};
      d = Normalized(d);
      Vec3 r = Cross(d, {0, 0, 1});
      if (std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) < 1e-9) {
        double y = p.yaw_deg * pi / 180.0;
        r = {std::sin(y), -std::cos(y), 0};
      }
      r = Normalized(r);
      Vec3 u = Cross(r, d);
      uint32_t apex = static_cast<uint32_t>(verts.size());
      verts.push_back({w.local, c});
      const int signs[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& s : signs) {
        Vec3 q;
        for (int k = 0; k < 3; ++k) {
          q[k] = w.local[k] + depth * (d[k] + s[0] * tan_h * r[k] + s[1] * tan_v * u[k]);
        }
        verts.push_back({q, c});
      }
      for (uint32_t k = 0; k < 4; ++k) {
        uint32_t a = apex + 1 + k, b = apex + 1 + (k + 1) % 4;
        faces.push_back({apex, a, b});
        face_colour.push_back(c);
        edges.push_back({apex, a});
        edge_colour.push_back(c);
        edges.push_back({a, b});
        edge_colour.push_back(c);
      }
    }
  }

  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot create the file");
  out << "ply\nformat ascii 1.0\n"
      << "comment viewtour scene: mesh (grey), flight path (edges), camera frusta; local frame\n"
      << (by_sortie ? "comment " + std::to_string(sorties.size()) +
                          " sorties: path and frusta coloured by sortie\n"
                    : std::string())
      << "comment path vertices " << path_base << ".." << path_base + wps.size() << " (exclusive)\n"
      << "element vertex " << verts.size() << "\n"
      << "property double x\nproperty double y\nproperty double z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element face " << faces.size() << "\n"
      << "property list uchar int vertex_indices\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element edge " << edges.size() << "\n"
      << "property int vertex1\nproperty int vertex2\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "end_header\n";
  for (const auto& v : verts) {
    out << Fixed(v.p[0], 4) << ' ' << Fixed(v.p[1], 4) << ' ' << Fixed(v.p[2], 4) << ' '
        << v.c[0] << ' ' << v.c[1] << ' ' << v.c[2] << '\n';
  }
  for (size_t f = 0; f < faces.size(); ++f) {
    out << "3 " << faces[f][0] << ' ' << faces[f][1] << ' ' << faces[f][2] << ' '
        << face_colour[f][0] << ' ' << face_colour[f][1] << ' ' << face_colour[f][2] << '\n';
  }
  for (size_t e = 0; e < edges.size(); ++e) {
    out << edges[e][0] << ' ' << edges[e][1] << ' ' << edge_colour[e][0] << ' '
        << edge_colour[e][1] << ' ' << edge_colour[e][2] << '\n';
  }
  out.flush();
  if (!out) throw Error(path + ": write failed");
}

}  // namespace viewtour
