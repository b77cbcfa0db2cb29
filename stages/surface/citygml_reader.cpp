// Native CityGML 1.0 / 2.0 reader (tinyxml2; zlib for .gz). docs/surface.md, "CityGML".
#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include <tinyxml2.h>

#include "common/error.h"
#include "common/log.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/polygon_triangulation.h"

namespace viewtour {
namespace {

using tinyxml2::XMLElement;

// City object types that are ground or terrain (as for CityJSON, cityjson_reader.cpp).
const std::set<std::string> kGroundObjects = {
    "ReliefFeature", "TINRelief", "MassPointRelief", "BreaklineRelief", "LandUse",
    "TransportationComplex", "Road", "Railway", "Track", "Square", "WaterBody", "PlantCover"};
// Thematic surfaces that lie on the ground.
const std::set<std::string> kGroundSurfaces = {"GroundSurface", "TrafficArea",
                                               "AuxiliaryTrafficArea", "WaterGroundSurface"};
// Elements whose children are city objects of their own (their LoD is chosen separately).
const std::set<std::string> kObjectContainers = {
    "cityObjectMember", "featureMember", "consistsOfBuildingPart", "consistsOfBridgePart",
    "consistsOfTunnelPart", "reliefComponent", "groupMember"};
// Subtrees that never hold visible exterior geometry: appearance, and LoD4 interiors.
const std::set<std::string> kSkipped = {"appearance", "appearanceMember", "interiorRoom",
                                        "interiorFurniture", "roomInstallation",
                                        "interiorBuildingInstallation", "interiorBridgeRoom",
                                        "interiorBridgeInstallation", "interiorHollowSpace",
                                        "interiorTunnelInstallation"};
// lodN<suffix> geometry properties that carry surfaces.
const std::set<std::string> kSurfaceProperties = {"MultiSurface", "Solid", "MultiSolid",
                                                  "CompositeSurface", "Geometry", "Surface",
                                                  "FootPrint", "RoofEdge"};

std::string LocalName(const XMLElement* e) {
  const char* n = e->Name();
  const char* c = std::strrchr(n, ':');
  return c ? c + 1 : n;
}

// Attribute by local name (any namespace prefix): "gml:id", "xlink:href", "srsName".
const char* Attr(const XMLElement* e, const char* local) {
  for (const tinyxml2::XMLAttribute* a = e->FirstAttribute(); a; a = a->Next()) {
    const char* n = a->Name();
    const char* c = std::strrchr(n, ':');
    if (std::strcmp(c ? c + 1 : n, local) == 0) return a->Value();
  }
  return nullptr;
}

std::string ReadAll(const std::string& path, bool gz, size_t limit = 0) {
  std::string out;
  if (gz) {
    gzFile f = gzopen(path.c_str(), "rb");
    if (!f) throw InputError(path + ": cannot open the file");
    char buf[1 << 16];
    int n;
    while ((n = gzread(f, buf, sizeof buf)) > 0) {
      out.append(buf, static_cast<size_t>(n));
      if (limit && out.size() >= limit) break;
    }
    int err = 0;
    const char* msg = gzerror(f, &err);
    bool failed = n < 0 || (err != Z_OK && err != Z_STREAM_END);
    std::string why = failed ? msg : "";
    gzclose(f);
    if (failed && !limit) {
      throw InputError(path + ": cannot decompress (" + why + "), expected a gzip-compressed CityGML file");
    }
    return out;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file");
  if (limit) {
    out.resize(limit);
    in.read(&out[0], static_cast<std::streamsize>(limit));
    out.resize(static_cast<size_t>(in.gcount()));
    return out;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool EndsWithLower(const std::string& s, const char* suffix) {
  size_t n = std::strlen(suffix);
  if (s.size() < n) return false;
  for (size_t i = 0; i < n; ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - n + i])) != suffix[i]) return false;
  return true;
}

double LodOfProperty(const std::string& local, bool* is_surface) {
  // lod0MultiSurface, lod3Solid, lod2Geometry, ...
  *is_surface = false;
  if (local.size() < 5 || local.compare(0, 3, "lod") != 0 || local[3] < '0' || local[3] > '4') {
    return -1;
  }
  *is_surface = kSurfaceProperties.count(local.substr(4)) > 0;
  return local[3] - '0';
}

class CityGmlReader {
 public:
  CityGmlReader(std::string path, double lod_limit) : path_(std::move(path)), lod_limit_(lod_limit) {}

  MeshSoup Read() {
    const bool gz = EndsWithLower(path_, ".gz");
    std::string text = ReadAll(path_, gz);
    tinyxml2::XMLDocument doc;
    if (doc.Parse(text.data(), text.size()) != tinyxml2::XML_SUCCESS) {
      throw InputError(path_ + ": not well-formed XML (" + std::string(doc.ErrorStr()) +
                       "), expected a CityGML file");
    }
    const XMLElement* root = doc.RootElement();
    if (!root || LocalName(root) != "CityModel") {
      throw InputError(path_ + ": the XML root is '" + std::string(root ? root->Name() : "") +
                       "', expected a CityGML core:CityModel");
    }
    mesh_.format = "citygml";
    mesh_.declared_up = UpAxis::kZ;
    Index(root);
    if (!srs_names_.empty()) {
      mesh_.crs = srs_names_.front();
      for (const std::string& s : srs_names_) {
        if (NormalizeCrs(s) != NormalizeCrs(mesh_.crs)) {
          spdlog::warn("{}: srsName '{}' differs from the first one, '{}'; using '{}'", path_, s,
                       mesh_.crs, mesh_.crs);
          break;
        }
      }
    }
    FindObjects(root, false);
    mesh_.stats["city_objects"] = static_cast<double>(objects_);
    mesh_.stats["city_objects_used"] = static_cast<double>(objects_used_);
    mesh_.stats["polygons"] = static_cast<double>(polygons_);
    mesh_.stats["polygon_holes"] = static_cast<double>(holes_);
    mesh_.stats["polygons_fan_fallback"] = static_cast<double>(fallback_);
    mesh_.stats["polygons_without_area"] = static_cast<double>(no_area_);
    mesh_.stats["implicit_geometries_skipped"] = static_cast<double>(implicit_);
    if (lod_min_ <= lod_max_) {
      mesh_.stats["lod_min"] = lod_min_;
      mesh_.stats["lod_max"] = lod_max_;
    }
    if (implicit_ > 0) {
      spdlog::warn("{}: {} implicit geometries (lodNImplicitRepresentation) are not read", path_,
                   implicit_);
    }
    return std::move(mesh_);
  }

 private:
  // gml:id -> element, and every srsName in document order.
  void Index(const XMLElement* e) {
    if (kSkipped.count(LocalName(e))) return;
    if (const char* id = Attr(e, "id")) ids_.emplace(id, e);
    if (const char* srs = Attr(e, "srsName")) {
      if (std::find(srs_names_.begin(), srs_names_.end(), srs) == srs_names_.end())
        srs_names_.push_back(srs);
    }
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) Index(c);
  }

  // Walks to the city objects: the children of cityObjectMember and the other containers.
  void FindObjects(const XMLElement* e, bool ground_parent) {
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
      std::string name = LocalName(c);
      if (kSkipped.count(name)) continue;
      if (!kObjectContainers.count(name)) continue;
      for (const XMLElement* o = c->FirstChildElement(); o; o = o->NextSiblingElement()) {
        ReadObject(o, ground_parent);
      }
    }
  }

  struct Found {
    const XMLElement* polygon;
    bool flip;
    double lod;
  };

  void ReadObject(const XMLElement* obj, bool ground_parent) {
    ++objects_;
    const std::string type = LocalName(obj);
    const bool ground_object = ground_parent || kGroundObjects.count(type) > 0;
    std::vector<Found> found;
    double relief_lod = -1;
    if (const XMLElement* l = Child(obj, "lod")) relief_lod = std::atof(l->GetText() ? l->GetText() : "-1");
    Collect(obj, relief_lod, &found);
    double best = -1e300;
    for (const Found& f : found) {
      if (lod_limit_ >= 0 && f.lod > lod_limit_ + 1e-9) continue;
      best = std::max(best, f.lod);
    }
    if (best != -1e300) {
      lod_min_ = std::min(lod_min_, best);
      lod_max_ = std::max(lod_max_, best);
      ++objects_used_;
      std::unordered_set<const XMLElement*> seen;
      for (const Found& f : found) {
        if (f.lod != best || !seen.insert(f.polygon).second) continue;
        AddPolygon(f.polygon, f.flip, ground_object || GroundSurfaceAncestor(f.polygon));
      }
    }
    // Nested objects: building parts, relief components, group members.
    FindObjects(obj, ground_object);
  }

  static const XMLElement* Child(const XMLElement* e, const char* local) {
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement())
      if (LocalName(c) == local) return c;
    return nullptr;
  }

  // Finds the object's polygons below lodN geometry properties (and the TIN of a relief
  // component), without entering nested objects.
  void Collect(const XMLElement* e, double relief_lod, std::vector<Found>* out) {
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement()) {
      std::string name = LocalName(c);
      if (kSkipped.count(name) || kObjectContainers.count(name)) continue;
      bool surface = false;
      double l = LodOfProperty(name, &surface);
      if (l >= 0) {
        if (name.find("ImplicitRepresentation") != std::string::npos) ++implicit_;
        if (surface) Geometry(c, false, l, out, 0);
        continue;
      }
      if (name == "tin" && relief_lod >= 0) {
        Geometry(c, false, relief_lod, out, 0);
        continue;
      }
      if (name == "extent") continue;  // a relief component's outline, not a surface
      Collect(c, relief_lod, out);
    }
  }

  // Collects the polygons of a geometry subtree, following xlink:href references.
  void Geometry(const XMLElement* e, bool flip, double lod, std::vector<Found>* out, int depth) {
    if (depth > 64) throw InputError(path_ + ": geometry nested or referenced more than 64 deep (a reference cycle?)");
    if (const char* href = Attr(e, "href")) {
      std::string id = href;
      if (!id.empty() && id[0] == '#') id.erase(0, 1);
      auto it = ids_.find(id);
      if (it == ids_.end()) {
        ++unresolved_;
        if (unresolved_ == 1) {
          spdlog::warn("{}: xlink:href '{}' names no gml:id in the file; skipped", path_, href);
        }
        return;
      }
      Geometry(it->second, flip, lod, out, depth + 1);
      return;
    }
    std::string name = LocalName(e);
    if (name == "Polygon" || name == "Triangle" || name == "Rectangle") {
      out->push_back({e, flip, lod});
      return;
    }
    if (name == "OrientableSurface" || name == "TexturedSurface") {
      const char* o = Attr(e, "orientation");
      if (o && std::strcmp(o, "-") == 0) flip = !flip;
    }
    if (name == "LineString" || name == "MultiCurve" || name == "Point" || name == "MultiPoint" ||
        name == "controlPoint" || kSkipped.count(name)) {
      return;
    }
    for (const XMLElement* c = e->FirstChildElement(); c; c = c->NextSiblingElement())
      Geometry(c, flip, lod, out, depth + 1);
  }

  bool GroundSurfaceAncestor(const XMLElement* e) const {
    for (const tinyxml2::XMLNode* n = e; n && n->ToElement(); n = n->Parent()) {
      if (kGroundSurfaces.count(LocalName(n->ToElement()))) return true;
    }
    return false;
  }

  int Dimension(const XMLElement* e) const {
    for (const tinyxml2::XMLNode* n = e; n && n->ToElement(); n = n->Parent()) {
      const XMLElement* x = n->ToElement();
      const char* d = Attr(x, "srsDimension");
      if (!d) d = Attr(x, "dimension");
      if (d) return std::atoi(d);
    }
    return 3;
  }

  void Numbers(const char* text, const std::string& where, std::vector<double>* out, char extra_sep) {
    if (!text) return;
    const char* p = text;
    const char* end = p + std::strlen(p);
    while (p < end) {
      while (p < end && (std::isspace(static_cast<unsigned char>(*p)) || *p == extra_sep)) ++p;
      if (p >= end) break;
      const char* s = p;
      while (p < end && !std::isspace(static_cast<unsigned char>(*p)) && *p != extra_sep) ++p;
      double v;
      const char* b = *s == '+' ? s + 1 : s;
      auto r = std::from_chars(b, p, v);
      if (r.ec != std::errc() || r.ptr != p || !std::isfinite(v)) {
        throw InputError(path_ + ": " + where + ": '" + std::string(s, p) +
                         "' is not a finite number, expected coordinates");
      }
      out->push_back(v);
    }
  }

  // One LinearRing's corners as vertex indices (closing corner dropped).
  std::vector<uint32_t> Ring(const XMLElement* ring, const std::string& where) {
    std::vector<double> c;
    int dim = 3;
    for (const XMLElement* k = ring->FirstChildElement(); k; k = k->NextSiblingElement()) {
      std::string n = LocalName(k);
      if (n == "posList") {
        dim = Dimension(k);
        Numbers(k->GetText(), where, &c, 0);
      } else if (n == "pos") {
        dim = Dimension(k);
        Numbers(k->GetText(), where, &c, 0);
      } else if (n == "coordinates") {  // GML 2: "x,y,z x,y,z"
        Numbers(k->GetText(), where, &c, ',');
      } else if (n == "pointProperty" || n == "pointRep") {
        if (const XMLElement* pt = k->FirstChildElement())
          if (const XMLElement* pos = pt->FirstChildElement()) Numbers(pos->GetText(), where, &c, ',');
      }
    }
    if (dim != 3) {
      throw InputError(path_ + ": " + where + ": srsDimension " + std::to_string(dim) +
                       ", expected 3D coordinates");
    }
    if (c.size() % 3 != 0) {
      throw InputError(path_ + ": " + where + ": " + std::to_string(c.size()) +
                       " numbers, expected x y z triples");
    }
    std::vector<uint32_t> idx;
    for (size_t i = 0; i + 2 < c.size(); i += 3) {
      uint32_t v = static_cast<uint32_t>(mesh_.num_vertices());
      if (!idx.empty()) {
        const double* q = &mesh_.vertices[3 * idx.back()];
        if (q[0] == c[i] && q[1] == c[i + 1] && q[2] == c[i + 2]) continue;
      }
      mesh_.vertices.insert(mesh_.vertices.end(), {c[i], c[i + 1], c[i + 2]});
      idx.push_back(v);
    }
    if (idx.size() > 1) {
      const double* a = &mesh_.vertices[3 * idx.front()];
      const double* b = &mesh_.vertices[3 * idx.back()];
      if (a[0] == b[0] && a[1] == b[1] && a[2] == b[2]) idx.pop_back();
    }
    return idx;
  }

  void AddPolygon(const XMLElement* poly, bool flip, bool ground) {
    const char* id = Attr(poly, "id");
    std::string where = std::string("polygon '") + (id ? id : "(no gml:id)") + "'";
    std::vector<std::vector<uint32_t>> rings;
    const std::string name = LocalName(poly);
    if (name == "Triangle" || name == "Rectangle") {
      if (const XMLElement* ext = Child(poly, "exterior"))
        if (const XMLElement* r = ext->FirstChildElement()) rings.push_back(Ring(r, where));
    } else {
      for (const XMLElement* c = poly->FirstChildElement(); c; c = c->NextSiblingElement()) {
        std::string n = LocalName(c);
        bool outer = n == "exterior" || n == "outerBoundaryIs";
        bool inner = n == "interior" || n == "innerBoundaryIs";
        if (!outer && !inner) continue;
        const XMLElement* r = c->FirstChildElement();
        if (!r) continue;
        if (outer) rings.insert(rings.begin(), Ring(r, where));
        else rings.push_back(Ring(r, where));
      }
    }
    ++polygons_;
    if (rings.empty() || rings[0].size() < 3) {
      ++no_area_;
      return;
    }
    if (rings.size() > 1) holes_ += rings.size() - 1;
    if (flip)
      for (auto& r : rings) std::reverse(r.begin(), r.end());
    size_t before = mesh_.faces.size();
    bool fallback = false;
    if (rings.size() == 1 && rings[0].size() == 3) {
      mesh_.faces.insert(mesh_.faces.end(), rings[0].begin(), rings[0].end());
    } else if (!TriangulatePolygon(mesh_.vertices, rings, &mesh_.faces, &fallback)) {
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
  std::unordered_map<std::string, const XMLElement*> ids_;
  std::vector<std::string> srs_names_;
  size_t objects_ = 0, objects_used_ = 0, polygons_ = 0, holes_ = 0, fallback_ = 0, no_area_ = 0;
  size_t implicit_ = 0, unresolved_ = 0;
  double lod_min_ = 1e300, lod_max_ = -1e300;
};

}  // namespace

bool LooksLikeCityGml(const std::string& path) {
  const bool gz = EndsWithLower(path, ".gz");
  std::string stem = gz ? path.substr(0, path.size() - 3) : path;
  if (EndsWithLower(stem, ".gml")) return true;
  if (!EndsWithLower(stem, ".xml")) return false;
  std::string head;
  try {
    head = ReadAll(path, gz, 1 << 16);
  } catch (const InputError&) {
    return false;
  }
  return head.find("CityModel") != std::string::npos;
}

MeshSoup ReadCityGml(const std::string& path, const std::string& lod) {
  double limit = -1;
  if (lod != "highest") limit = std::stod(lod);
  return CityGmlReader(path, limit).Read();
}

}  // namespace viewtour
