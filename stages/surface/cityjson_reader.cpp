// Native CityJSON 1.0 / 1.1 / 2.0 reader (nlohmann-json).
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/log.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/polygon_triangulation.h"

namespace viewtour {
namespace {

using nlohmann::json;

// City object types that are ground or terrain (tagged so `ground: exclude` drops them).
const std::set<std::string> kGroundObjects = {
    "TINRelief", "LandUse", "Road", "Railway", "TransportSquare", "Waterway", "WaterBody",
    "PlantCover", "TransportationSquare"};
// Semantic surface types that lie on the ground.
const std::set<std::string> kGroundSurfaces = {
    "GroundSurface", "TrafficArea", "AuxiliaryTrafficArea", "TransportationMarking",
    "WaterGroundSurface", "TerrainIntersectionCurve"};

double LodValue(const json& lod) {
  if (lod.is_number()) return lod.get<double>();
  if (lod.is_string()) {
    try {
      return std::stod(lod.get<std::string>());
    } catch (const std::exception&) {
    }
  }
  return -1;
}

class CityJsonReader {
 public:
  CityJsonReader(std::string path, double lod_limit) : path_(std::move(path)), lod_limit_(lod_limit) {}

  MeshSoup Read() {
    std::ifstream in(path_, std::ios::binary);
    if (!in) throw InputError(path_ + ": cannot open the file");
    json doc;
    try {
      doc = json::parse(in);
    } catch (const json::parse_error& e) {
      throw InputError(path_ + ": not valid JSON (" + std::string(e.what()) +
                       "), expected a CityJSON file");
    }
    if (!doc.is_object() || doc.value("type", "") != "CityJSON") {
      throw InputError(path_ + ": \"type\" is not \"CityJSON\", expected a CityJSON file");
    }
    std::string version = doc.value("version", "");
    if (version != "1.0" && version != "1.1" && version != "2.0") {
      spdlog::warn("{}: CityJSON version '{}' is not 1.0, 1.1 or 2.0; reading it anyway", path_,
                   version);
    }
    mesh_.format = "cityjson";
    mesh_.declared_up = UpAxis::kZ;
    if (doc.contains("metadata") && doc["metadata"].is_object()) {
      const json& rs = doc["metadata"].value("referenceSystem", json());
      if (rs.is_string()) mesh_.crs = rs.get<std::string>();
    }
    double scale[3] = {1, 1, 1}, translate[3] = {0, 0, 0};
    if (doc.contains("transform")) {
      const json& t = doc["transform"];
      for (int a = 0; a < 3; ++a) {
        scale[a] = Number(t.at("scale").at(a), "transform.scale");
        translate[a] = Number(t.at("translate").at(a), "transform.translate");
      }
    }
    const json& verts = doc.value("vertices", json::array());
    if (!verts.is_array()) throw InputError(path_ + ": \"vertices\" is not an array");
    mesh_.vertices.reserve(verts.size() * 3);
    for (size_t i = 0; i < verts.size(); ++i) {
      const json& v = verts[i];
      if (!v.is_array() || v.size() < 3) {
        throw InputError(path_ + ": vertices[" + std::to_string(i) +
                         "] is not a list of 3 numbers");
      }
      for (int a = 0; a < 3; ++a) {
        double x = Number(v[a], "vertices[" + std::to_string(i) + "]") * scale[a] + translate[a];
        mesh_.vertices.push_back(x);
      }
    }
    num_file_vertices_ = verts.size();
    if (doc.contains("geometry-templates")) templates_ = doc["geometry-templates"];

    const json& objects = doc.value("CityObjects", json::object());
    if (!objects.is_object()) throw InputError(path_ + ": \"CityObjects\" is not an object");
    for (auto it = objects.begin(); it != objects.end(); ++it) ReadObject(it.key(), it.value());
    mesh_.stats["city_objects"] = static_cast<double>(objects.size());
    mesh_.stats["city_objects_used"] = static_cast<double>(objects_used_);
    mesh_.stats["polygons"] = static_cast<double>(polygons_);
    mesh_.stats["polygon_holes"] = static_cast<double>(holes_);
    mesh_.stats["polygons_fan_fallback"] = static_cast<double>(fallback_);
    mesh_.stats["polygons_without_area"] = static_cast<double>(no_area_);
    if (lod_min_ <= lod_max_) {
      mesh_.stats["lod_min"] = lod_min_;
      mesh_.stats["lod_max"] = lod_max_;
    }
    return std::move(mesh_);
  }

 private:
  double Number(const json& v, const std::string& what) const {
    if (!v.is_number()) throw InputError(path_ + ": " + what + " is not a number");
    double x = v.get<double>();
    if (!std::isfinite(x)) throw InputError(path_ + ": " + what + " is not finite");
    return x;
  }

  double GeometryLod(const json& g) const {
    if (g.value("type", "") == "GeometryInstance") {
      size_t t = g.value("template", size_t{0});
      const json& list = templates_.value("templates", json::array());
      if (t < list.size()) return LodValue(list[t].value("lod", json()));
      return -1;
    }
    return LodValue(g.value("lod", json()));
  }

  static bool HasSurfaces(const std::string& type) {
    return type == "MultiSurface" || type == "CompositeSurface" || type == "Solid" ||
           type == "MultiSolid" || type == "CompositeSolid" || type == "GeometryInstance";
  }

  void ReadObject(const std::string& id, const json& obj) {
    if (!obj.is_object() || !obj.contains("geometry")) return;
    const json& geoms = obj["geometry"];
    if (!geoms.is_array()) return;
    bool ground_object = kGroundObjects.count(obj.value("type", "")) > 0;
    double best = -1e300;
    for (const json& g : geoms) {
      if (!g.is_object() || !HasSurfaces(g.value("type", ""))) continue;
      double lod = GeometryLod(g);
      if (lod_limit_ >= 0 && lod > lod_limit_ + 1e-9) continue;
      best = std::max(best, lod);
    }
    if (best == -1e300) return;
    lod_min_ = std::min(lod_min_, best);
    lod_max_ = std::max(lod_max_, best);
    ++objects_used_;
    for (size_t gi = 0; gi < geoms.size(); ++gi) {
      const json& g = geoms[gi];
      if (!g.is_object() || !HasSurfaces(g.value("type", ""))) continue;
      if (std::fabs(GeometryLod(g) - best) > 1e-9) continue;
      std::string where = "CityObject '" + id + "' geometry " + std::to_string(gi);
      ReadGeometry(g, ground_object, where);
    }
  }

  void ReadGeometry(const json& g, bool ground_object, const std::string& where) {
    std::string type = g.value("type", "");
    if (type == "GeometryInstance") {
      ReadInstance(g, ground_object, where);
      return;
    }
    const json& b = g.value("boundaries", json::array());
    const json* sem = g.contains("semantics") ? &g["semantics"] : nullptr;
    const json* surfaces = sem ? &(*sem)["surfaces"] : nullptr;
    const json* values = sem && sem->contains("values") ? &(*sem)["values"] : nullptr;
    auto value_at = [](const json* v, size_t i) -> const json* {
      if (!v || !v->is_array() || i >= v->size()) return nullptr;
      return &(*v)[i];
    };
    auto surface = [&](const json& rings, const json* value) {
      bool ground = ground_object;
      if (value && value->is_number_integer() && surfaces && surfaces->is_array()) {
        size_t si = value->get<size_t>();
        if (si < surfaces->size()) {
          ground = ground || kGroundSurfaces.count((*surfaces)[si].value("type", "")) > 0;
        }
      }
      AddSurface(rings, ground, where);
    };
    auto multi_surface = [&](const json& list, const json* vals) {
      if (!list.is_array()) Bad(where, "boundaries are not nested lists");
      for (size_t i = 0; i < list.size(); ++i) surface(list[i], value_at(vals, i));
    };
    auto solid = [&](const json& shells, const json* vals) {
      if (!shells.is_array()) Bad(where, "boundaries are not nested lists");
      for (size_t s = 0; s < shells.size(); ++s) multi_surface(shells[s], value_at(vals, s));
    };
    if (type == "MultiSurface" || type == "CompositeSurface") {
      multi_surface(b, values);
    } else if (type == "Solid") {
      solid(b, values);
    } else {  // MultiSolid, CompositeSolid
      if (!b.is_array()) Bad(where, "boundaries are not nested lists");
      for (size_t k = 0; k < b.size(); ++k) solid(b[k], value_at(values, k));
    }
  }

  void ReadInstance(const json& g, bool ground_object, const std::string& where) {
    const json& list = templates_.value("templates", json::array());
    const json& tverts = templates_.value("vertices-templates", json::array());
    size_t t = g.value("template", size_t{0});
    if (t >= list.size()) Bad(where, "template " + std::to_string(t) + " does not exist");
    const json& b = g.value("boundaries", json::array());
    if (!b.is_array() || b.empty() || !b[0].is_number_integer() ||
        b[0].get<long long>() < 0 || b[0].get<size_t>() >= num_file_vertices_) {
      Bad(where, "reference point is not a valid vertex index");
    }
    const size_t ref_index = b[0].get<size_t>() + index_offset_;
    const double ref[3] = {mesh_.vertices[3 * ref_index], mesh_.vertices[3 * ref_index + 1],
                           mesh_.vertices[3 * ref_index + 2]};
    std::vector<double> m(16, 0);
    m[0] = m[5] = m[10] = m[15] = 1;
    const json& tm = g.value("transformationMatrix", json());
    if (tm.is_array() && tm.size() == 16)
      for (int i = 0; i < 16; ++i) m[i] = Number(tm[i], where + " transformationMatrix");
    // Append transformed template vertices; surfaces index them through an offset.
    size_t base = mesh_.num_vertices();
    for (size_t i = 0; i < tverts.size(); ++i) {
      double p[3];
      for (int a = 0; a < 3; ++a) p[a] = Number(tverts[i].at(a), "vertices-templates");
      for (int r = 0; r < 3; ++r)
        mesh_.vertices.push_back(m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] +
                                 m[4 * r + 3] + ref[r]);
    }
    json tg = list[t];
    size_t saved_limit = num_file_vertices_;
    size_t saved_offset = index_offset_;
    num_file_vertices_ = tverts.size();
    index_offset_ = base;
    ReadGeometry(tg, ground_object, where + " (template " + std::to_string(t) + ")");
    num_file_vertices_ = saved_limit;
    index_offset_ = saved_offset;
  }

  [[noreturn]] void Bad(const std::string& where, const std::string& what) const {
    throw InputError(path_ + ": " + where + ": " + what);
  }

  void AddSurface(const json& rings, bool ground, const std::string& where) {
    if (!rings.is_array()) Bad(where, "a surface is not a list of rings");
    std::vector<std::vector<uint32_t>> idx;
    for (const json& ring : rings) {
      if (!ring.is_array()) Bad(where, "a ring is not a list of vertex indices");
      std::vector<uint32_t> r;
      for (const json& v : ring) {
        if (!v.is_number_integer() || v.get<long long>() < 0 ||
            v.get<unsigned long long>() >= num_file_vertices_) {
          Bad(where, "vertex index " + v.dump() + " is out of range, expected 0.." +
                         std::to_string(num_file_vertices_ == 0 ? 0 : num_file_vertices_ - 1));
        }
        uint32_t i = static_cast<uint32_t>(v.get<size_t>() + index_offset_);
        if (r.empty() || r.back() != i) r.push_back(i);
      }
      while (r.size() > 1 && r.front() == r.back()) r.pop_back();
      idx.push_back(std::move(r));
    }
    ++polygons_;
    if (idx.size() > 1) holes_ += idx.size() - 1;
    size_t before = mesh_.faces.size();
    bool fallback = false;
    if (!TriangulatePolygon(mesh_.vertices, idx, &mesh_.faces, &fallback)) {
      ++no_area_;
      return;
    }
    if (fallback) ++fallback_;
    mesh_.face_ground.resize(mesh_.faces.size() / 3, 0);
    for (size_t f = before / 3; f < mesh_.faces.size() / 3; ++f) mesh_.face_ground[f] = ground;
  }

  std::string path_;
  double lod_limit_;
  MeshSoup mesh_;
  json templates_ = json::object();
  size_t num_file_vertices_ = 0, index_offset_ = 0;
  size_t objects_used_ = 0, polygons_ = 0, holes_ = 0, fallback_ = 0, no_area_ = 0;
  double lod_min_ = 1e300, lod_max_ = -1e300;
};

}  // namespace

MeshSoup ReadCityJson(const std::string& path, const std::string& lod) {
  double limit = -1;
  if (lod != "highest") limit = std::stod(lod);
  return CityJsonReader(path, limit).Read();
}

}  // namespace viewtour
