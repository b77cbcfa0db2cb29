// Double-precision OBJ and PLY readers (assimp in Debian is built in single precision, which
// moves georeferenced vertices by up to 0.25 m at UTM magnitudes; docs/surface.md).
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "common/error.h"
#include "common/log.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/polygon_triangulation.h"

namespace viewtour {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Splits a line into whitespace-separated tokens (views into `line`).
void Tokens(const char* b, const char* e, std::vector<std::pair<const char*, const char*>>* out) {
  out->clear();
  while (b < e) {
    while (b < e && IsSpace(*b)) ++b;
    const char* s = b;
    while (b < e && !IsSpace(*b)) ++b;
    if (s < b) out->emplace_back(s, b);
  }
}

bool ParseDouble(const char* b, const char* e, double* v) {
  if (b < e && *b == '+') ++b;
  auto r = std::from_chars(b, e, *v);
  return r.ec == std::errc() && r.ptr == e;
}

bool ParseLong(const char* b, const char* e, long long* v) {
  if (b < e && *b == '+') ++b;
  auto r = std::from_chars(b, e, *v);
  return r.ec == std::errc() && r.ptr == e;
}

// Appends polygon `poly` (vertex indices) as triangles; polygons with more than three corners
// go through the CGAL triangulation (holes none). Returns the number of triangles added.
size_t AddPolygon(MeshSoup* mesh, const std::vector<uint32_t>& poly, size_t* no_area) {
  if (poly.size() == 3) {
    mesh->faces.insert(mesh->faces.end(), poly.begin(), poly.end());
    return 1;
  }
  size_t before = mesh->faces.size();
  bool fallback = false;
  if (!TriangulatePolygon(mesh->vertices, {poly}, &mesh->faces, &fallback)) {
    ++*no_area;
    return 0;
  }
  return (mesh->faces.size() - before) / 3;
}

}  // namespace

MeshSoup ReadObj(const std::string& path) {
  const std::string text = Slurp(path);
  MeshSoup mesh;
  mesh.format = "obj";
  std::vector<std::pair<const char*, const char*>> tok;
  std::map<std::string, uint32_t> parts;  // "object|group|material" -> part index
  std::string object, group, material;
  uint32_t part = 0;
  bool ground = false;
  bool part_dirty = true;
  size_t line_no = 0, polygons = 0, polygons_short = 0, no_area = 0, lines_skipped = 0;
  size_t first_unknown_line = 0;  // an unknown statement: fine in an OBJ, fatal in a non-OBJ
  std::string first_unknown;
  std::vector<uint32_t> poly;
  const char* p = text.data();
  const char* end = p + text.size();
  std::string joined;  // a line continued with a trailing backslash
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', end - p));
    const char* le = nl ? nl : end;
    ++line_no;
    const char* lb = p;
    p = nl ? nl + 1 : end;
    // Continuation lines: "f 1 2 \" + "3".
    const char* ce = le;
    while (ce > lb && IsSpace(ce[-1])) --ce;
    if (ce > lb && ce[-1] == '\\') {
      joined.append(lb, ce - 1);
      joined.push_back(' ');
      continue;
    }
    if (!joined.empty()) {
      joined.append(lb, le);
      lb = joined.data();
      le = lb + joined.size();
    }
    const char* hash = static_cast<const char*>(std::memchr(lb, '#', le - lb));
    Tokens(lb, hash ? hash : le, &tok);
    auto bad = [&](const std::string& what) {
      throw InputError(path + ": line " + std::to_string(line_no) + ": " + what);
    };
    if (!tok.empty()) {
      std::string key(tok[0].first, tok[0].second);
      auto rest = [&]() {
        if (tok.size() < 2) return std::string();
        return std::string(tok[1].first, tok.back().second);
      };
      if (key == "v") {
        if (tok.size() < 4) bad("'v' needs three coordinates");
        for (int a = 0; a < 3; ++a) {
          double x;
          if (!ParseDouble(tok[1 + a].first, tok[1 + a].second, &x)) {
            bad("'" + std::string(tok[1 + a].first, tok[1 + a].second) + "' is not a number");
          }
          if (!std::isfinite(x)) {
            bad("vertex " + std::to_string(mesh.num_vertices() + 1) +
                " has a non-finite coordinate, expected numbers");
          }
          mesh.vertices.push_back(x);
        }
      } else if (key == "f" || key == "fo") {
        poly.clear();
        const long long nv = static_cast<long long>(mesh.num_vertices());
        for (size_t t = 1; t < tok.size(); ++t) {
          const char* slash = std::find(tok[t].first, tok[t].second, '/');
          long long i;
          if (!ParseLong(tok[t].first, slash, &i) || i == 0) {
            bad("'" + std::string(tok[t].first, tok[t].second) + "' is not a vertex index");
          }
          long long k = i > 0 ? i - 1 : nv + i;
          if (k < 0 || k >= nv) {
            bad("vertex index " + std::to_string(i) + " is out of range, expected 1.." +
                std::to_string(nv) + " (or -1..-" + std::to_string(nv) + ")");
          }
          uint32_t u = static_cast<uint32_t>(k);
          if (poly.empty() || poly.back() != u) poly.push_back(u);
        }
        while (poly.size() > 1 && poly.front() == poly.back()) poly.pop_back();
        ++polygons;
        if (poly.size() < 3) {
          ++polygons_short;
        } else {
          if (part_dirty) {
            std::string k = object + "|" + group + "|" + material;
            auto it = parts.emplace(k, static_cast<uint32_t>(parts.size())).first;
            part = it->second;
            ground = GroundName(object) || GroundName(group);
            part_dirty = false;
          }
          size_t added = AddPolygon(&mesh, poly, &no_area);
          mesh.face_ground.insert(mesh.face_ground.end(), added, ground);
          mesh.face_part.insert(mesh.face_part.end(), added, part);
        }
      } else if (key == "o") {
        object = rest(), group.clear(), part_dirty = true;
      } else if (key == "g") {
        group = rest(), part_dirty = true;
      } else if (key == "usemtl") {
        material = rest(), part_dirty = true;
      } else if (key == "l" || key == "p" || key == "curv" || key == "surf") {
        ++lines_skipped;
      } else if (first_unknown_line == 0 && key != "vt" && key != "vn" && key != "vp" &&
                 key != "mtllib" && key != "s") {
        first_unknown_line = line_no;
        first_unknown = key;
      }
    }
    joined.clear();
  }
  if (mesh.vertices.empty() && polygons == 0 && first_unknown_line > 0) {
    throw InputError(path + ": cannot read as a mesh (line " + std::to_string(first_unknown_line) +
                     ": '" + first_unknown.substr(0, 40) +
                     "' is not an OBJ statement, and there are no v or f lines), expected OBJ");
  }
  mesh.stats["polygons"] = static_cast<double>(polygons);
  mesh.stats["polygons_under_3_vertices"] = static_cast<double>(polygons_short);
  mesh.stats["polygons_without_area"] = static_cast<double>(no_area);
  mesh.stats["meshes"] = static_cast<double>(parts.size());
  return mesh;
}

namespace {

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

bool PlyTypeOf(const std::string& s, PlyType* t) {
  static const std::map<std::string, PlyType> kTypes = {
      {"char", PlyType::kI8},    {"int8", PlyType::kI8},     {"uchar", PlyType::kU8},
      {"uint8", PlyType::kU8},   {"short", PlyType::kI16},   {"int16", PlyType::kI16},
      {"ushort", PlyType::kU16}, {"uint16", PlyType::kU16},  {"int", PlyType::kI32},
      {"int32", PlyType::kI32},  {"uint", PlyType::kU32},    {"uint32", PlyType::kU32},
      {"float", PlyType::kF32},  {"float32", PlyType::kF32}, {"double", PlyType::kF64},
      {"float64", PlyType::kF64}};
  auto it = kTypes.find(s);
  if (it == kTypes.end()) return false;
  *t = it->second;
  return true;
}

size_t PlySize(PlyType t) {
  switch (t) {
    case PlyType::kI8: case PlyType::kU8: return 1;
    case PlyType::kI16: case PlyType::kU16: return 2;
    case PlyType::kI32: case PlyType::kU32: case PlyType::kF32: return 4;
    default: return 8;
  }
}

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType count_type = PlyType::kU8, type = PlyType::kF32;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> props;
};

// Reads values from the body: ASCII tokens or binary of either byte order.
class PlyBody {
 public:
  PlyBody(const std::string& path, const std::string& data, size_t pos, int format)
      : path_(path), d_(data), pos_(pos), format_(format) {}

  double Next(PlyType t) {
    if (format_ == 0) {
      while (pos_ < d_.size() && (IsSpace(d_[pos_]) || d_[pos_] == '\n')) ++pos_;
      size_t s = pos_;
      while (pos_ < d_.size() && !IsSpace(d_[pos_]) && d_[pos_] != '\n') ++pos_;
      if (s == pos_) Truncated();
      double v;
      if (!ParseDouble(d_.data() + s, d_.data() + pos_, &v)) {
        throw InputError(path_ + ": '" + d_.substr(s, pos_ - s) + "' in the PLY body is not a number");
      }
      return v;
    }
    size_t n = PlySize(t);
    if (pos_ + n > d_.size()) Truncated();
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    pos_ += n;
    bool little = format_ == 1;
    if (!little) std::reverse(b, b + n);  // this machine is little-endian (x86-64, arm64)
    switch (t) {
      case PlyType::kI8: return static_cast<int8_t>(b[0]);
      case PlyType::kU8: return b[0];
      case PlyType::kI16: { int16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::kU16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
      case PlyType::kI32: { int32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::kU32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
      case PlyType::kF32: { float v; std::memcpy(&v, b, 4); return v; }
      default: { double v; std::memcpy(&v, b, 8); return v; }
    }
  }

 private:
  [[noreturn]] void Truncated() const {
    throw InputError(path_ + ": the PLY body ends early (truncated file?), expected more values");
  }
  const std::string& path_;
  const std::string& d_;
  size_t pos_;
  int format_;  // 0 ascii, 1 binary little endian, 2 binary big endian
};

}  // namespace

MeshSoup ReadPly(const std::string& path) {
  const std::string data = Slurp(path);
  auto bad = [&](const std::string& what) { throw InputError(path + ": " + what); };
  if (data.compare(0, 3, "ply") != 0) bad("does not start with 'ply', expected a PLY file");
  size_t header_end = data.find("end_header");
  if (header_end == std::string::npos) bad("no 'end_header' line, expected a PLY header");
  size_t body = data.find('\n', header_end);
  if (body == std::string::npos) bad("nothing after 'end_header', expected the PLY body");
  ++body;
  std::istringstream header(data.substr(0, header_end));
  std::string line;
  int format = -1;
  std::vector<PlyElement> elements;
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "format") {
      std::string f;
      ls >> f;
      format = f == "ascii" ? 0 : f == "binary_little_endian" ? 1 : f == "binary_big_endian" ? 2 : -1;
      if (format < 0) bad("PLY format '" + f + "' is unknown, expected ascii or binary_*_endian");
    } else if (key == "element") {
      PlyElement e;
      long long n = -1;
      ls >> e.name >> n;
      if (n < 0) bad("element '" + e.name + "' has no count");
      e.count = static_cast<size_t>(n);
      elements.push_back(e);
    } else if (key == "property") {
      if (elements.empty()) bad("a property before any element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.list = true;
        if (!PlyTypeOf(ct, &p.count_type) || !PlyTypeOf(it, &p.type)) {
          bad("property list '" + line + "' has an unknown type");
        }
      } else {
        ls >> p.name;
        if (!PlyTypeOf(t, &p.type)) bad("property type '" + t + "' is unknown");
      }
      elements.back().props.push_back(p);
    }
  }
  if (format < 0) bad("no 'format' line, expected a PLY header");
  MeshSoup mesh;
  mesh.format = "ply";
  PlyBody in(path, data, body, format);
  size_t polygons = 0, polygons_short = 0, no_area = 0;
  size_t nv = 0;
  bool have_vertices = false;
  std::vector<uint32_t> poly;
  for (const PlyElement& e : elements) {
    int xyz[3] = {-1, -1, -1};
    int indices = -1;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const std::string& n = e.props[k].name;
      if (!e.props[k].list && (n == "x" || n == "y" || n == "z")) xyz[n[0] - 'x'] = static_cast<int>(k);
      if (e.props[k].list && (n == "vertex_indices" || n == "vertex_index")) indices = static_cast<int>(k);
    }
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    if (is_vertex) {
      if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) bad("element vertex lacks x, y or z");
      mesh.vertices.reserve(3 * e.count);
      nv = e.count;
      have_vertices = true;
    }
    if (is_face && indices < 0) bad("element face lacks a vertex_indices list");
    if (is_face && !have_vertices) bad("element face comes before element vertex");
    for (size_t i = 0; i < e.count; ++i) {
      double p[3] = {0, 0, 0};
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& pr = e.props[k];
        if (!pr.list) {
          double v = in.Next(pr.type);
          if (is_vertex)
            for (int a = 0; a < 3; ++a)
              if (xyz[a] == static_cast<int>(k)) p[a] = v;
          continue;
        }
        double cnt = in.Next(pr.count_type);
        if (!(cnt >= 0) || cnt != std::floor(cnt)) bad("a list count is not a whole number");
        const bool want = is_face && static_cast<int>(k) == indices;
        if (want) poly.clear();
        for (size_t j = 0; j < static_cast<size_t>(cnt); ++j) {
          double v = in.Next(pr.type);
          if (!want) continue;
          if (!(v >= 0) || v >= static_cast<double>(nv) || v != std::floor(v)) {
            bad("face " + std::to_string(i) + ": vertex index " + std::to_string(v) +
                " is out of range, expected 0.." + std::to_string(nv == 0 ? 0 : nv - 1));
          }
          uint32_t u = static_cast<uint32_t>(v);
          if (poly.empty() || poly.back() != u) poly.push_back(u);
        }
        if (want) {
          while (poly.size() > 1 && poly.front() == poly.back()) poly.pop_back();
          ++polygons;
          if (poly.size() < 3) {
            ++polygons_short;
          } else {
            size_t added = AddPolygon(&mesh, poly, &no_area);
            mesh.face_ground.insert(mesh.face_ground.end(), added, 0);
          }
        }
      }
      if (is_vertex) {
        for (int a = 0; a < 3; ++a) {
          if (!std::isfinite(p[a])) {
            bad("vertex " + std::to_string(i) + " has a non-finite coordinate, expected numbers");
          }
          mesh.vertices.push_back(p[a]);
        }
      }
    }
  }
  mesh.stats["polygons"] = static_cast<double>(polygons);
  mesh.stats["polygons_under_3_vertices"] = static_cast<double>(polygons_short);
  mesh.stats["polygons_without_area"] = static_cast<double>(no_area);
  return mesh;
}

}  // namespace viewtour
