// make-city's library (city.h; the design and its reasons: docs/city.md).
#include "tools/city/city.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "common/error.h"

namespace viewtour {
namespace {

using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr double kScale = 0.001;  // output vertices are integer millimetres
constexpr double kZurichSinkM = 0.5;  // Zurich bases go this far below the ground plane

// SplitMix64: a portable stream (std:: distributions differ between standard libraries, and
// the output must be byte-identical for a seed everywhere).
class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream) : state_(seed * 0x9E3779B97F4A7C15ull ^ (stream + 1) * 0xD1B54A32D192ED03ull) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  int Below(int n) { return static_cast<int>(Next() % static_cast<uint64_t>(n)); }
  template <class T>
  void Shuffle(std::vector<T>& v) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[static_cast<size_t>(Below(static_cast<int>(i)))]);
  }

 private:
  uint64_t state_;
};

struct Vec3 {
  double x, y, z;
};

// One CityJSON source: vertices in its CRS (metres), its objects, its buildings (a Building
// with its parts, or a lone part), its TIN triangles.
struct Source {
  std::string path;
  std::vector<Vec3> vertices;
  json objects;
  std::vector<std::vector<std::string>> buildings;  // root id first, then its descendants
  std::vector<std::array<int, 3>> tin;
  std::vector<std::string> tin_ids;
  double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300;
};

void CollectIndices(const json& b, std::vector<int>& out) {
  if (b.is_number_integer()) {
    out.push_back(b.get<int>());
  } else if (b.is_array()) {
    for (const json& c : b) CollectIndices(c, out);
  }
}

Source LoadCityJson(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw InputError(path + ": not valid JSON (" + std::string(e.what()) + "), expected CityJSON");
  }
  if (!doc.is_object() || doc.value("type", "") != "CityJSON" || !doc.contains("CityObjects") ||
      !doc["CityObjects"].is_object() || !doc.contains("vertices") || !doc["vertices"].is_array()) {
    throw InputError(path + ": not a CityJSON file (expected \"type\": \"CityJSON\", CityObjects, vertices)");
  }
  Source s;
  s.path = path;
  double scale[3] = {1, 1, 1}, translate[3] = {0, 0, 0};
  if (doc.contains("transform")) {
    for (int a = 0; a < 3; ++a) {
      scale[a] = doc["transform"].at("scale").at(a).get<double>();
      translate[a] = doc["transform"].at("translate").at(a).get<double>();
    }
  }
  for (const json& v : doc["vertices"]) {
    if (!v.is_array() || v.size() < 3) throw InputError(path + ": a vertex is not [x, y, z]");
    s.vertices.push_back({v[0].get<double>() * scale[0] + translate[0],
                          v[1].get<double>() * scale[1] + translate[1],
                          v[2].get<double>() * scale[2] + translate[2]});
  }
  s.objects = std::move(doc["CityObjects"]);
  const int nv = static_cast<int>(s.vertices.size());
  auto extend = [&](const json& geometry) {
    std::vector<int> idx;
    CollectIndices(geometry.value("boundaries", json::array()), idx);
    for (int i : idx) {
      if (i < 0 || i >= nv) throw InputError(path + ": vertex index " + std::to_string(i) + " out of range");
      s.min_x = std::min(s.min_x, s.vertices[i].x), s.max_x = std::max(s.max_x, s.vertices[i].x);
      s.min_y = std::min(s.min_y, s.vertices[i].y), s.max_y = std::max(s.max_y, s.vertices[i].y);
    }
  };
  for (auto it = s.objects.begin(); it != s.objects.end(); ++it) {
    const json& o = it.value();
    for (const json& g : o.value("geometry", json::array())) extend(g);
    if (o.value("type", "") == "TINRelief") {
      s.tin_ids.push_back(it.key());
      for (const json& g : o.value("geometry", json::array())) {
        for (const json& surface : g.value("boundaries", json::array())) {
          if (!surface.is_array() || surface.empty() || !surface[0].is_array()) continue;
          const json& ring = surface[0];
          for (size_t k = 1; k + 1 < ring.size(); ++k) {  // a fan (TIN faces are triangles)
            s.tin.push_back({ring[0].get<int>(), ring[k].get<int>(), ring[k + 1].get<int>()});
          }
        }
      }
      continue;
    }
    if (o.contains("parents") && o["parents"].is_array() && !o["parents"].empty()) continue;
    // A root: itself and its descendants, depth first.
    std::vector<std::string> group{it.key()};
    for (size_t k = 0; k < group.size(); ++k) {
      const json& obj = s.objects.at(group[k]);
      for (const json& c : obj.value("children", json::array())) {
        if (!c.is_string() || !s.objects.contains(c.get<std::string>())) {
          throw InputError(path + ": object '" + group[k] + "' names a child that is not in CityObjects");
        }
        group.push_back(c.get<std::string>());
      }
    }
    s.buildings.push_back(std::move(group));
  }
  if (s.buildings.empty()) throw InputError(path + ": no buildings in CityObjects");
  return s;
}

double SmoothStep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Streams the output CityJSON: objects first (one at a time), vertices at the end.
class CityWriter {
 public:
  explicit CityWriter(const std::string& path) : out_(path, std::ios::binary | std::ios::trunc) {
    if (!out_) throw Error(path + ": cannot create the file");
    out_ << "{\"type\":\"CityJSON\",\"version\":\"2.0\",\"CityObjects\":{";
  }
  // Adds a vertex in the output frame (metres from the origin); returns its index.
  int AddVertex(double x, double y, double z) {
    vertices_.push_back({std::llround(x / kScale), std::llround(y / kScale), std::llround(z / kScale)});
    return static_cast<int>(vertices_.size() - 1);
  }
  void AddObject(const std::string& id, const json& object) {
    if (objects_++ > 0) out_ << ',';
    out_ << json(id).dump() << ':' << object.dump();
  }
  long long objects() const { return objects_; }
  // The smallest coordinate on each axis, metres in the output frame.
  std::array<double, 3> Minimum() const {
    std::array<double, 3> m = {0, 0, 0};
    for (size_t i = 0; i < vertices_.size(); ++i) {
      for (int a = 0; a < 3; ++a) m[a] = i == 0 ? vertices_[i][a] * kScale : std::min(m[a], vertices_[i][a] * kScale);
    }
    return m;
  }
  long long vertices() const { return static_cast<long long>(vertices_.size()); }
  void Finish(const json& transform, json metadata) {
    long long lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (size_t i = 0; i < vertices_.size(); ++i) {
      for (int a = 0; a < 3; ++a) {
        lo[a] = i == 0 ? vertices_[i][a] : std::min(lo[a], vertices_[i][a]);
        hi[a] = i == 0 ? vertices_[i][a] : std::max(hi[a], vertices_[i][a]);
      }
    }
    json extent = json::array();
    for (int a = 0; a < 6; ++a) {
      double t = transform["translate"][a % 3].get<double>();
      extent.push_back(std::round((t + (a < 3 ? lo[a] : hi[a - 3]) * kScale) * 1000) / 1000);
    }
    metadata["geographicalExtent"] = extent;
    out_ << "},\"vertices\":[";
    for (size_t i = 0; i < vertices_.size(); ++i) {
      if (i) out_ << ',';
      out_ << '[' << vertices_[i][0] << ',' << vertices_[i][1] << ',' << vertices_[i][2] << ']';
    }
    out_ << "],\"transform\":" << transform.dump() << ",\"metadata\":" << metadata.dump() << "}\n";
    out_.flush();
    if (!out_) throw Error("writing the city failed (disk full?)");
    out_.close();
  }

 private:
  std::ofstream out_;
  std::vector<std::array<long long, 3>> vertices_;
  long long objects_ = 0;
};

// One object copied with new ids (prefix), its vertices through `vertex` (source index ->
// output index), ground-irrelevant extras (materials, textures, attributes that name heights)
// dropped.
template <class VertexFn>
json CopyObject(const std::string& prefix, const std::string& id, const json& o,
                const std::string& source_name, VertexFn&& vertex) {
  json c = json::object();
  c["type"] = o.at("type");
  c["attributes"] = json{{"viewtour_source", source_name + ":" + id}};
  for (const char* key : {"children", "parents"}) {
    if (!o.contains(key)) continue;
    json ids = json::array();
    for (const json& r : o[key]) ids.push_back(prefix + r.get<std::string>());
    c[key] = ids;
  }
  json geometries = json::array();
  std::function<json(const json&)> remap = [&](const json& b) -> json {
    if (b.is_number_integer()) return vertex(b.get<int>());
    json a = json::array();
    for (const json& e : b) a.push_back(remap(e));
    return a;
  };
  for (const json& g : o.value("geometry", json::array())) {
    json ng = json::object();
    ng["type"] = g.at("type");
    if (g.contains("lod")) ng["lod"] = g["lod"];
    ng["boundaries"] = remap(g.at("boundaries"));
    if (g.contains("semantics")) ng["semantics"] = g["semantics"];
    geometries.push_back(std::move(ng));
  }
  if (!geometries.empty()) c["geometry"] = std::move(geometries);
  return c;
}

}  // namespace

CityStats BuildCity(const CityOptions& opt, const std::string& output_path) {
  if (!(opt.area_km2 > 0)) throw UsageError("--area_km2 must be positive");
  if (!(opt.terrain_spacing_m > 0)) throw UsageError("--terrain_spacing_m must be positive");
  if (!(opt.gap_m >= 4)) throw UsageError("--gap_m must be at least 4");
  const Source dh = LoadCityJson(opt.denhaag_path);
  if (dh.tin.empty()) throw InputError(opt.denhaag_path + ": no TINRelief triangles (expected the Den Haag tile with terrain)");
  const bool use_zurich = opt.zurich_share > 0;
  Source zh;
  if (use_zurich) zh = LoadCityJson(opt.zurich_path);

  CityStats st;
  // The tile's box (buildings and TIN) and its common ground level: the median TIN height.
  const double tile_w = dh.max_x - dh.min_x, tile_h = dh.max_y - dh.min_y;
  const double tile_cx = 0.5 * (dh.min_x + dh.max_x), tile_cy = 0.5 * (dh.min_y + dh.max_y);
  {
    std::vector<double> z;
    std::vector<char> seen(dh.vertices.size(), 0);
    for (const auto& t : dh.tin) {
      for (int i : t) {
        if (!seen[i]) seen[i] = 1, z.push_back(dh.vertices[i].z);
      }
    }
    std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
    st.ground_z = z[z.size() / 2];
  }
  const double g = st.ground_z;
  const double cell = std::max(tile_w, tile_h) + opt.gap_m;
  const double area_m2 = opt.area_km2 * 1e6;
  const long long min_cells = static_cast<long long>(std::ceil(area_m2 / (cell * cell) - 1e-9));
  if (min_cells > 10000) throw UsageError("--area_km2: more than 10,000 cells; ask for less");
  st.cells_x = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(min_cells))));
  st.cells_y = static_cast<int>((min_cells + st.cells_x - 1) / st.cells_x);
  st.cell_m = cell;
  st.width_m = st.cells_x * cell, st.height_m = st.cells_y * cell;
  st.area_km2 = st.width_m * st.height_m / 1e6;
  const int n_cells = st.cells_x * st.cells_y;

  // Which cells hold Zurich buildings; each tile's rotation and offset in its cell.
  Rng layout(opt.seed, 1);
  std::vector<int> order(n_cells);
  for (int i = 0; i < n_cells; ++i) order[i] = i;
  layout.Shuffle(order);
  int n_zurich = use_zurich ? std::max(1, static_cast<int>(std::llround(n_cells * opt.zurich_share))) : 0;
  n_zurich = std::min(n_zurich, n_cells - 1);  // at least one tile (its terrain, its buildings)
  std::vector<char> is_zurich(n_cells, 0);
  for (int i = 0; i < n_zurich; ++i) is_zurich[order[i]] = 1;
  struct Placement {
    int rotation = 0;          // quarter turns
    double cx = 0, cy = 0;     // tile centre in the output frame
    double w = 0, h = 0;       // rotated extent
  };
  std::vector<Placement> placement(n_cells);
  for (int c = 0; c < n_cells; ++c) {
    Placement& p = placement[c];
    p.rotation = layout.Below(4);
    const double ux = layout.Uniform(), uy = layout.Uniform();
    if (is_zurich[c]) continue;
    p.w = p.rotation % 2 ? tile_h : tile_w, p.h = p.rotation % 2 ? tile_w : tile_h;
    const int ix = c % st.cells_x, iy = c / st.cells_x;
    // At least gap/4 from the cell border: copies stand >= gap/2 apart.
    p.cx = ix * cell + opt.gap_m / 4 + ux * (cell - p.w - opt.gap_m / 2) + p.w / 2;
    p.cy = iy * cell + opt.gap_m / 4 + uy * (cell - p.h - opt.gap_m / 2) + p.h / 2;
  }
  auto to_city = [&](const Placement& p, const Vec3& v) {
    const double x = v.x - tile_cx, y = v.y - tile_cy;
    double rx = x, ry = y;
    switch (p.rotation) {
      case 1: rx = -y, ry = x; break;
      case 2: rx = -x, ry = -y; break;
      case 3: rx = y, ry = -x; break;
      default: break;
    }
    return Vec3{p.cx + rx, p.cy + ry, v.z};
  };

  // The terrain grid: each tile's TIN resampled, blended to g over blend_m inside its border.
  const int nx = static_cast<int>(std::ceil(st.width_m / opt.terrain_spacing_m)) + 1;
  const int ny = static_cast<int>(std::ceil(st.height_m / opt.terrain_spacing_m)) + 1;
  if (static_cast<double>(nx) * ny > 5e7) throw UsageError("--terrain_spacing_m: the terrain grid would exceed 50 M points");
  const double dx = st.width_m / (nx - 1), dy = st.height_m / (ny - 1);
  std::vector<double> h_tin(static_cast<size_t>(nx) * ny, g), h(static_cast<size_t>(nx) * ny, g);
  std::vector<char> covered(static_cast<size_t>(nx) * ny, 0);
  for (int c = 0; c < n_cells; ++c) {
    if (is_zurich[c]) continue;
    for (const auto& t : dh.tin) {
      const Vec3 a = to_city(placement[c], dh.vertices[t[0]]), b = to_city(placement[c], dh.vertices[t[1]]),
                 d = to_city(placement[c], dh.vertices[t[2]]);
      const double det = (b.x - a.x) * (d.y - a.y) - (d.x - a.x) * (b.y - a.y);
      if (std::abs(det) < 1e-12) continue;
      const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x, b.x, d.x}) / dx)));
      const int x1 = std::min(nx - 1, static_cast<int>(std::floor(std::max({a.x, b.x, d.x}) / dx)));
      const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y, b.y, d.y}) / dy)));
      const int y1 = std::min(ny - 1, static_cast<int>(std::floor(std::max({a.y, b.y, d.y}) / dy)));
      for (int j = y0; j <= y1; ++j) {
        for (int i = x0; i <= x1; ++i) {
          const double px = i * dx, py = j * dy;
          const double l1 = ((px - a.x) * (d.y - a.y) - (d.x - a.x) * (py - a.y)) / det;
          const double l2 = ((b.x - a.x) * (py - a.y) - (px - a.x) * (b.y - a.y)) / det;
          const double l0 = 1 - l1 - l2;
          if (l0 < -1e-9 || l1 < -1e-9 || l2 < -1e-9) continue;
          const size_t k = static_cast<size_t>(j) * nx + i;
          h_tin[k] = l0 * a.z + l1 * b.z + l2 * d.z;
          covered[k] = 1;
        }
      }
    }
  }
  {
    const int rx = static_cast<int>(std::ceil(opt.blend_m / dx)), ry = static_cast<int>(std::ceil(opt.blend_m / dy));
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const size_t k = static_cast<size_t>(j) * nx + i;
        if (!covered[k]) continue;
        double best2 = opt.blend_m * opt.blend_m;
        for (int jj = std::max(0, j - ry); jj <= std::min(ny - 1, j + ry); ++jj) {
          for (int ii = std::max(0, i - rx); ii <= std::min(nx - 1, i + rx); ++ii) {
            if (covered[static_cast<size_t>(jj) * nx + ii]) continue;
            const double ddx = (ii - i) * dx, ddy = (jj - j) * dy;
            best2 = std::min(best2, ddx * ddx + ddy * ddy);
          }
        }
        // A point at the grid's outer edge counts as next to uncovered ground.
        if (i == 0 || j == 0 || i == nx - 1 || j == ny - 1) best2 = 0;
        h[k] = opt.blend_m > 0 ? g + (h_tin[k] - g) * SmoothStep(std::sqrt(best2) / opt.blend_m) : h_tin[k];
      }
    }
  }

  const std::string tmp = output_path + ".tmp." + std::to_string(::getpid());
  try {
    CityWriter w(tmp);
    // Den Haag tiles: every non-terrain object; a building moves up or down with the terrain
    // blend under the centre of its footprint (0 away from the tile's border).
    for (int c = 0; c < n_cells; ++c) {
      const int ix = c % st.cells_x, iy = c / st.cells_x;
      CityCopy copy;
      copy.cell_x = ix, copy.cell_y = iy;
      if (is_zurich[c]) continue;
      const Placement& p = placement[c];
      copy.source = "denhaag";
      copy.rotation_deg = 90 * p.rotation;
      copy.min_x = p.cx - p.w / 2, copy.max_x = p.cx + p.w / 2;
      copy.min_y = p.cy - p.h / 2, copy.max_y = p.cy + p.h / 2;
      const std::string prefix = "dh" + std::to_string(c) + "_";
      std::vector<int> remap(dh.vertices.size(), -1);
      for (const auto& group : dh.buildings) {
        double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
        std::vector<int> idx;
        for (const std::string& id : group) {
          for (const json& geom : dh.objects.at(id).value("geometry", json::array())) CollectIndices(geom.at("boundaries"), idx);
        }
        for (int i : idx) {
          const Vec3 q = to_city(p, dh.vertices[i]);
          bx0 = std::min(bx0, q.x), bx1 = std::max(bx1, q.x), by0 = std::min(by0, q.y), by1 = std::max(by1, q.y);
        }
        double dz = 0;
        if (!idx.empty()) {
          const int gi = std::clamp(static_cast<int>(std::lround(0.5 * (bx0 + bx1) / dx)), 0, nx - 1);
          const int gj = std::clamp(static_cast<int>(std::lround(0.5 * (by0 + by1) / dy)), 0, ny - 1);
          const size_t k = static_cast<size_t>(gj) * nx + gi;
          if (covered[k]) dz = h[k] - h_tin[k];
        }
        // Vertices shared between buildings keep the first building's shift.
        auto vertex = [&](int i) {
          if (remap[i] < 0) {
            const Vec3 q = to_city(p, dh.vertices[i]);
            remap[i] = w.AddVertex(q.x, q.y, q.z + dz);
          }
          return remap[i];
        };
        for (const std::string& id : group) {
          w.AddObject(prefix + id, CopyObject(prefix, id, dh.objects.at(id), "denhaag_tile01", vertex));
        }
        ++copy.buildings;
      }
      st.buildings += copy.buildings;
      ++st.denhaag_copies;
      st.copies.push_back(copy);
    }
    // Zurich cells: slots on a square sub-grid, each holding one Zurich building (cycling
    // through seeded shuffles of all 49) at an arbitrary angle, base kZurichSinkM below g.
    if (n_zurich > 0) {
      struct ZurichBuilding {
        size_t group;
        double cx, cy, min_z, radius;
      };
      std::vector<ZurichBuilding> zb;
      double r_max = 0;
      for (size_t b = 0; b < zh.buildings.size(); ++b) {
        std::vector<int> idx;
        for (const std::string& id : zh.buildings[b]) {
          for (const json& geom : zh.objects.at(id).value("geometry", json::array())) CollectIndices(geom.at("boundaries"), idx);
        }
        if (idx.empty()) continue;
        double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300, z0 = 1e300;
        for (int i : idx) {
          const Vec3& v = zh.vertices[i];
          x0 = std::min(x0, v.x), x1 = std::max(x1, v.x), y0 = std::min(y0, v.y), y1 = std::max(y1, v.y), z0 = std::min(z0, v.z);
        }
        ZurichBuilding z{b, 0.5 * (x0 + x1), 0.5 * (y0 + y1), z0, 0.5 * std::hypot(x1 - x0, y1 - y0)};
        r_max = std::max(r_max, z.radius);
        zb.push_back(z);
      }
      if (zb.empty()) throw InputError(opt.zurich_path + ": no building has geometry");
      const double inner = cell - opt.gap_m / 2;
      const int slots = std::max(1, static_cast<int>(std::floor(inner / (2 * r_max + opt.gap_m / 2))));
      const double pitch = inner / slots;
      Rng zr(opt.seed, 2);
      std::vector<size_t> deck;
      size_t next = 0;
      int zcell = 0;
      for (int c = 0; c < n_cells; ++c) {
        if (!is_zurich[c]) continue;
        const int ix = c % st.cells_x, iy = c / st.cells_x;
        CityCopy copy;
        copy.source = "zurich";
        copy.cell_x = ix, copy.cell_y = iy;
        copy.min_x = copy.min_y = 1e300, copy.max_x = copy.max_y = -1e300;
        for (int s = 0; s < slots * slots; ++s) {
          if (next == deck.size()) {
            deck.resize(zb.size());
            for (size_t k = 0; k < zb.size(); ++k) deck[k] = k;
            zr.Shuffle(deck);
            next = 0;
          }
          const ZurichBuilding& b = zb[deck[next++]];
          const double angle = 2 * kPi * zr.Uniform();
          const double free = std::max(0.0, pitch / 2 - b.radius - opt.gap_m / 8);
          const double ox = (2 * zr.Uniform() - 1) * free, oy = (2 * zr.Uniform() - 1) * free;
          const double sx = ix * cell + opt.gap_m / 4 + (s % slots + 0.5) * pitch + ox;
          const double sy = iy * cell + opt.gap_m / 4 + (s / slots + 0.5) * pitch + oy;
          const double ca = std::cos(angle), sa = std::sin(angle);
          copy.min_x = std::min(copy.min_x, sx - b.radius), copy.max_x = std::max(copy.max_x, sx + b.radius);
          copy.min_y = std::min(copy.min_y, sy - b.radius), copy.max_y = std::max(copy.max_y, sy + b.radius);
          std::map<int, int> remap;
          auto vertex = [&](int i) {
            auto it = remap.find(i);
            if (it != remap.end()) return it->second;
            const Vec3& v = zh.vertices[i];
            const double x = v.x - b.cx, y = v.y - b.cy;
            const int k = w.AddVertex(sx + ca * x - sa * y, sy + sa * x + ca * y, v.z - b.min_z + g - kZurichSinkM);
            remap.emplace(i, k);
            return k;
          };
          const std::string prefix = "zh" + std::to_string(c) + "_" + std::to_string(s) + "_";
          for (const std::string& id : zh.buildings[b.group]) {
            w.AddObject(prefix + id, CopyObject(prefix, id, zh.objects.at(id), "zurich_subset_lod2", vertex));
          }
          ++copy.buildings;
        }
        st.buildings += copy.buildings;
        ++zcell;
        st.copies.push_back(copy);
      }
      st.zurich_cells = zcell;
    }
    // The terrain: one TINRelief, two triangles per grid cell, counter-clockwise from above.
    {
      const int base = static_cast<int>(w.vertices());
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) w.AddVertex(i * dx, j * dy, h[static_cast<size_t>(j) * nx + i]);
      }
      json faces = json::array();
      for (int j = 0; j + 1 < ny; ++j) {
        for (int i = 0; i + 1 < nx; ++i) {
          const int a = base + j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
          faces.push_back(json::array({json::array({a, b, c})}));
          faces.push_back(json::array({json::array({a, c, d})}));
        }
      }
      st.terrain_triangles = static_cast<long long>(faces.size());
      json terrain = {{"type", "TINRelief"},
                      {"attributes", {{"viewtour_source", "denhaag_tile01 TIN resampled and blended; flat between copies"}}},
                      {"geometry", json::array({json{{"type", "CompositeSurface"}, {"lod", "1"}, {"boundaries", std::move(faces)}}})}};
      w.AddObject("terrain", terrain);
    }
    st.city_objects = w.objects();
    st.vertices = w.vertices();
    // The output frame's origin is the tile's south-west corner in EPSG:7415 (RD New + NAP);
    // the city extends east and north from there (a synthetic layout, not a real place).
    json transform = {{"scale", {kScale, kScale, kScale}},
                      {"translate", {std::round(dh.min_x * 1000) / 1000, std::round(dh.min_y * 1000) / 1000, 0.0}}};
    char title[256];
    std::snprintf(title, sizeof title,
                  "viewtour synthetic city: seed %llu, %d x %d cells of %.1f m, %.2f km^2, %d Den Haag tiles, %d Zurich cells",
                  static_cast<unsigned long long>(opt.seed), st.cells_x, st.cells_y, cell, st.area_km2,
                  st.denhaag_copies, st.zurich_cells);
    json metadata = {{"referenceSystem", "https://www.opengis.net/def/crs/EPSG/0/7415"},
                     {"title", title},
                     {"viewtour_city", {{"seed", opt.seed}, {"area_km2", opt.area_km2}, {"gap_m", opt.gap_m},
                                        {"terrain_spacing_m", opt.terrain_spacing_m}, {"blend_m", opt.blend_m},
                                        {"zurich_share", opt.zurich_share}, {"ground_z", g},
                                        {"width_m", st.width_m}, {"height_m", st.height_m}}},
                     {"licence", "derived from Gemeente Den Haag open data (via dtcc-core, MIT) and Stadt Zuerich "
                                 "OGD 3D-Dachmodell LoD2 (via cjio, MIT); see datasets/*/SOURCE.txt"}};
    // The surface stage's local frame and the homes at the cell corners in it.
    const std::array<double, 3> lo = w.Minimum();
    const double translate[3] = {transform["translate"][0].get<double>(), transform["translate"][1].get<double>(), 0.0};
    for (int a = 0; a < 3; ++a) st.origin[a] = std::floor((translate[a] + lo[a]) / 100) * 100;
    for (int j = 0; j <= st.cells_y; ++j) {
      for (int i = 0; i <= st.cells_x; ++i) {
        st.homes_local.push_back({std::round((translate[0] + i * cell - st.origin[0]) * 100) / 100,
                                  std::round((translate[1] + j * cell - st.origin[1]) * 100) / 100});
      }
    }
    w.Finish(transform, metadata);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), output_path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw Error(output_path + ": cannot rename the temporary file into place");
  }
  return st;
}

}  // namespace viewtour
