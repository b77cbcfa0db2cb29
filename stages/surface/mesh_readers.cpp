#include "stages/surface/mesh_readers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "common/error.h"
#include "common/log.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string Head(const std::string& path, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string s(n, '\0');
  in.read(&s[0], static_cast<std::streamsize>(n));
  s.resize(static_cast<size_t>(in.gcount()));
  return s;
}

bool LooksLikeCityJson(const std::string& path) {
  std::string ext = Lower(path);
  if (EndsWith(ext, ".json") || EndsWith(ext, ".cityjson")) return true;
  std::string head = Head(path, 4096);
  size_t i = head.find_first_not_of(" \t\r\n");
  return i != std::string::npos && head[i] == '{' && head.find("\"CityJSON\"") != std::string::npos;
}

// COLLADA <up_axis> from the file's <asset> (assimp is told to leave the axis alone).
UpAxis ColladaUpAxis(const std::string& path) {
  std::string head = Head(path, 1 << 20);
  std::smatch m;
  static const std::regex re("<up_axis>\\s*([XYZxyz])_UP\\s*</up_axis>");
  if (std::regex_search(head, m, re)) {
    char c = static_cast<char>(std::toupper(m[1].str()[0]));
    return c == 'X' ? UpAxis::kX : c == 'Y' ? UpAxis::kY : UpAxis::kZ;
  }
  return UpAxis::kY;  // the COLLADA default
}

struct AssimpWalker {
  const aiScene* scene;
  MeshSoup* mesh;
  std::string path;
  size_t meshes = 0, flipped_meshes = 0;

  void Walk(const aiNode* node, const aiMatrix4x4& parent, bool ground_parent) {
    aiMatrix4x4 world = parent * node->mTransformation;
    bool ground_node = ground_parent || GroundName(node->mName.C_Str());
    aiMatrix3x3 linear(world);
    bool flip = linear.Determinant() < 0;
    for (unsigned i = 0; i < node->mNumMeshes; ++i) {
      const aiMesh* m = scene->mMeshes[node->mMeshes[i]];
      if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
      ++meshes;
      if (flip) ++flipped_meshes;
      bool ground = ground_node || GroundName(m->mName.C_Str());
      uint32_t base = static_cast<uint32_t>(mesh->num_vertices());
      for (unsigned v = 0; v < m->mNumVertices; ++v) {
        aiVector3D p = world * m->mVertices[v];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
          throw InputError(path + ": mesh '" + m->mName.C_Str() + "' vertex " +
                           std::to_string(v) + " has a non-finite coordinate, expected numbers");
        }
        mesh->vertices.insert(mesh->vertices.end(), {p.x, p.y, p.z});
      }
      for (unsigned f = 0; f < m->mNumFaces; ++f) {
        const aiFace& face = m->mFaces[f];
        if (face.mNumIndices != 3) continue;
        uint32_t a = base + face.mIndices[0], b = base + face.mIndices[1],
                 c = base + face.mIndices[2];
        if (flip) std::swap(b, c);
        mesh->faces.insert(mesh->faces.end(), {a, b, c});
        mesh->face_ground.push_back(ground);
        mesh->face_part.push_back(static_cast<uint32_t>(meshes - 1));
      }
    }
    for (unsigned c = 0; c < node->mNumChildren; ++c) Walk(node->mChildren[c], world, ground_node);
  }
};

// The largest |coordinate| and what single precision loses there: half the spacing of floats
// at that magnitude.
double SinglePrecisionLossM(const std::vector<double>& v, double* max_abs) {
  double m = 0;
  for (double x : v) m = std::max(m, std::fabs(x));
  *max_abs = m;
  float f = static_cast<float>(m);
  return (std::nextafter(f, INFINITY) - f) / 2.0;
}

}  // namespace

bool GroundName(const std::string& name) {
  static const char* kWords[] = {"ground", "terrain", "tinrelief", "landuse", "road",
                                 "waterbody", "plantcover"};
  std::string n = Lower(name);
  for (const char* w : kWords)
    if (n.find(w) != std::string::npos) return true;
  return false;
}

std::string NormalizeCrs(const std::string& crs) {
  std::string s = crs;
  s.erase(0, s.find_first_not_of(" \t"));
  s.erase(s.find_last_not_of(" \t") + 1);
  std::smatch m;
  static const std::regex url(R"(^https?://www\.opengis\.net/def/crs/EPSG/[0-9.]+/([0-9]+)/?$)",
                              std::regex::icase);
  static const std::regex urn(R"(^urn:ogc:def:crs:EPSG:[0-9.]*:([0-9]+)$)", std::regex::icase);
  static const std::regex epsg(R"(^EPSG:\s*([0-9]+)$)", std::regex::icase);
  if (std::regex_match(s, m, url) || std::regex_match(s, m, urn) || std::regex_match(s, m, epsg)) {
    return "EPSG:" + m[1].str();
  }
  // Compound CRS, as German CityGML writes it: horizontal + vertical -> "EPSG:25832+7837".
  static const std::regex compound(
      R"(^urn:ogc:def:crs,crs:EPSG:[0-9.]*:([0-9]+),crs:EPSG:[0-9.]*:([0-9]+)$)", std::regex::icase);
  static const std::regex plus(R"(^EPSG:\s*([0-9]+)\s*\+\s*([0-9]+)$)", std::regex::icase);
  if (std::regex_match(s, m, compound) || std::regex_match(s, m, plus)) {
    return "EPSG:" + m[1].str() + "+" + m[2].str();
  }
  return s;
}

namespace {
UpAxis AxisOf(int a) { return a == 0 ? UpAxis::kX : a == 1 ? UpAxis::kY : UpAxis::kZ; }
void Extent(const MeshSoup& mesh, double lo[3], double hi[3]) {
  for (int a = 0; a < 3; ++a) lo[a] = 1e300, hi[a] = -1e300;
  for (size_t i = 0; i < mesh.num_vertices(); ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], mesh.vertices[3 * i + a]);
      hi[a] = std::max(hi[a], mesh.vertices[3 * i + a]);
    }
}
}  // namespace

UpAxisGuess GuessUpAxis(const MeshSoup& mesh) {
  UpAxisGuess g;
  double up[3] = {0, 0, 0}, down[3] = {0, 0, 0}, tilt_up[3] = {0, 0, 0}, tilt_down[3] = {0, 0, 0};
  double total = 0;
  for (size_t f = 0; f < mesh.num_faces(); ++f) {
    const std::array<double, 3> n = FaceCross(mesh, f);
    double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0)) continue;
    double area = len / 2;
    total += area;
    for (int a = 0; a < 3; ++a) {
      double na = n[a] / len;
      if (na > 0.2) up[a] += area;
      else if (na < -0.2) down[a] += area;
      if (na > 0.2 && na < 0.98) tilt_up[a] += area;
      else if (na < -0.2 && na > -0.98) tilt_down[a] += area;
    }
  }
  double lo[3], hi[3];
  Extent(mesh, lo, hi);
  bool tilted[3];
  for (int a = 0; a < 3; ++a) {
    g.extent[a] = mesh.num_vertices() ? hi[a] - lo[a] : 0;
    g.net[a] = total > 0 ? (up[a] - down[a]) / total : 0;
    double t = tilt_up[a] + tilt_down[a];
    tilted[a] = total > 0 && t >= kTiltedShareMin * total;
    g.tilt[a] = tilted[a] ? (tilt_up[a] - tilt_down[a]) / t : 0;
  }
  UpAxis tilt_vote = UpAxis::kUnknown, net_vote = UpAxis::kUnknown;
  for (int a = 0; a < 3; ++a) {
    int b = (a + 1) % 3, c = (a + 2) % 3;
    if (g.tilt[a] >= 0.5 && std::fabs(g.tilt[b]) <= 0.25 && std::fabs(g.tilt[c]) <= 0.25)
      tilt_vote = AxisOf(a);
    if (g.net[a] >= 0.05 && g.net[a] >= 2 * std::fabs(g.net[b]) && g.net[a] >= 2 * std::fabs(g.net[c]))
      net_vote = AxisOf(a);
    if (g.extent[a] <= 0.5 * g.extent[b] && g.extent[a] <= 0.5 * g.extent[c] && g.extent[b] > 0)
      g.extent_vote = AxisOf(a);
  }
  auto name = [](UpAxis u) {
    return u == UpAxis::kX ? "x" : u == UpAxis::kY ? "y" : u == UpAxis::kZ ? "z" : "none";
  };
  bool conflict = false;
  if (tilt_vote != UpAxis::kUnknown && net_vote != UpAxis::kUnknown && tilt_vote != net_vote) {
    conflict = true;
  }
  g.face_vote = tilt_vote != UpAxis::kUnknown ? tilt_vote : net_vote;
  if (g.face_vote != UpAxis::kUnknown && g.extent_vote != UpAxis::kUnknown &&
      g.face_vote != g.extent_vote) {
    conflict = true;
  }
  g.axis = conflict ? UpAxis::kUnknown
                    : g.face_vote != UpAxis::kUnknown ? g.face_vote : g.extent_vote;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "extent x %.4g, y %.4g, z %.4g m (votes %s); sloped faces facing +axis minus -axis "
                "x %+.2f, y %+.2f, z %+.2f (votes %s); net upward-facing area share x %+.3f, "
                "y %+.3f, z %+.3f (votes %s)",
                g.extent[0], g.extent[1], g.extent[2], name(g.extent_vote), g.tilt[0], g.tilt[1],
                g.tilt[2], name(tilt_vote), g.net[0], g.net[1], g.net[2], name(net_vote));
  g.evidence = buf;
  return g;
}

int WarnAboutFrame(const std::string& what, const MeshSoup& mesh) {
  if (mesh.num_vertices() == 0) return 0;
  double lo[3], hi[3];
  Extent(mesh, lo, hi);
  const double ex = hi[0] - lo[0], ey = hi[1] - lo[1], ez = hi[2] - lo[2];
  int warnings = 0;
  if (ez > std::max(ex, ey)) {
    spdlog::warn("{}: the scene is taller ({:.4g} m) than it is wide ({:.4g} × {:.4g} m): if it is "
                 "not a single tower, the up axis is wrong; set --up_axis", what, ez, ex, ey);
    ++warnings;
  }
  if (ez > 1000) {
    spdlog::warn("{}: the scene is {:.4g} m tall, more than any building: wrong up axis "
                 "(--up_axis) or units (--scale 0.01 for centimetres, 0.001 for millimetres)?",
                 what, ez);
    ++warnings;
  }
  if (std::max({ex, ey, ez}) > 100000) {
    spdlog::warn("{}: the scene is {:.4g} km across: are the units centimetres or millimetres? "
                 "Set --scale 0.01 or 0.001", what, std::max({ex, ey, ez}) / 1000);
    ++warnings;
  }
  return warnings;
}

MeshSoup ReadMeshes(const std::vector<std::string>& files, const std::string& lod,
                    bool crs_given, bool up_given) {
  if (files.empty()) throw InputError("no mesh file given, expected --mesh FILE");
  if (files.size() == 1) return ReadMesh(files[0], lod);
  MeshSoup all;
  std::string crs_file, none_file, up_file;
  std::string crs;
  std::vector<std::string> formats;
  uint32_t parts = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    MeshSoup m = ReadMesh(files[i], lod);
    const std::string c = m.crs.empty() ? "" : NormalizeCrs(m.crs);
    if (!c.empty()) {
      if (crs_file.empty()) {
        crs = c, crs_file = files[i], all.crs = m.crs;
      } else if (c != crs) {
        throw InputError(files[i] + ": CRS " + c + " differs from " + crs + " of " + crs_file +
                         ", expected every file of a dataset in one CRS");
      }
    } else if (none_file.empty()) {
      none_file = files[i];
    }
    if (i == 0) {
      all.declared_up = m.declared_up, up_file = files[i];
    } else if (m.declared_up != all.declared_up && !up_given) {
      throw InputError(files[i] + ": its format declares a different up axis than " + up_file +
                       ", expected one frame for every file (or set --up_axis)");
    }
    if (std::find(formats.begin(), formats.end(), m.format) == formats.end())
      formats.push_back(m.format);
    const uint32_t base = static_cast<uint32_t>(all.num_vertices());
    all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (uint32_t v : m.faces) all.faces.push_back(v + base);
    all.face_ground.insert(all.face_ground.end(), m.face_ground.begin(), m.face_ground.end());
    uint32_t used = 1;
    if (m.face_part.empty()) {
      all.face_part.insert(all.face_part.end(), m.num_faces(), parts);
    } else {
      used = 0;
      for (uint32_t p : m.face_part) {
        all.face_part.push_back(parts + p);
        used = std::max(used, p + 1);
      }
    }
    parts += used;
    for (const auto& [k, v] : m.stats) {
      auto it = all.stats.find(k);
      if (it == all.stats.end()) all.stats[k] = v;
      else if (k == "lod_min") it->second = std::min(it->second, v);
      else if (k == "lod_max" || k == "single_precision_loss_m") it->second = std::max(it->second, v);
      else if (k != "unit_scale") it->second += v;
    }
    spdlog::info("{}: {} {} vertices, {} faces", files[i], m.format, m.num_vertices(), m.num_faces());
  }
  if (!crs_file.empty() && !none_file.empty() && !crs_given) {
    throw InputError(none_file + ": names no CRS while " + crs_file + " names " + crs +
                     ", expected one CRS for every file (or set --crs)");
  }
  all.format = formats[0];
  for (size_t i = 1; i < formats.size(); ++i) all.format += "+" + formats[i];
  all.stats["files"] = static_cast<double>(files.size());
  return all;
}

MeshSoup ReadWithAssimp(const std::string& path) {
  std::string ext = Lower(fs::path(path).extension().string());
  Assimp::Importer importer;
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_ValidateDataStructure);
  if (!scene) {
    throw InputError(path + ": cannot read as a mesh (" + importer.GetErrorString() +
                     "), expected OBJ, PLY, STL, OFF, glTF/GLB, FBX, COLLADA or CityJSON");
  }
  if (!scene->mRootNode) throw InputError(path + ": the file holds no scene, expected a mesh");
  MeshSoup mesh;
  mesh.format = ext.empty() ? "unknown" : ext.substr(1);
  aiMatrix4x4 root;  // identity
  if (ext == ".dae" || ext == ".zae") {
    mesh.format = "collada";
    mesh.declared_up = ColladaUpAxis(path);
  } else if (ext == ".gltf" || ext == ".glb") {
    mesh.format = "gltf";
    mesh.declared_up = UpAxis::kY;
  } else if (ext == ".fbx" && scene->mMetaData) {
    mesh.format = "fbx";
    int32_t up = 1;
    double unit_cm = 1;
    float unit_f;
    if (scene->mMetaData->Get("UpAxis", up)) {
      mesh.declared_up = up == 0 ? UpAxis::kX : up == 2 ? UpAxis::kZ : UpAxis::kY;
    } else {
      mesh.declared_up = UpAxis::kY;
    }
    if (scene->mMetaData->Get("UnitScaleFactor", unit_f)) unit_cm = unit_f;
    else scene->mMetaData->Get("UnitScaleFactor", unit_cm);
    double s = unit_cm / 100.0;  // FBX units are centimetres times UnitScaleFactor
    aiMatrix4x4::Scaling(aiVector3D(static_cast<float>(s)), root);
    mesh.stats["unit_scale"] = s;
  }
  AssimpWalker walker{scene, &mesh, path};
  walker.Walk(scene->mRootNode, root, false);
  mesh.stats["meshes"] = static_cast<double>(walker.meshes);
  mesh.stats["meshes_mirrored"] = static_cast<double>(walker.flipped_meshes);
  double max_abs = 0;
  double loss = SinglePrecisionLossM(mesh.vertices, &max_abs);
  mesh.stats["single_precision_loss_m"] = loss;
  if (loss >= kPrecisionWarnM) {
    spdlog::warn("{}: coordinates reach {:.0f} m and assimp reads {} in single precision: vertices "
                 "may be off by up to {:.3g} m (faces may collapse); re-centre the file near 0 or "
                 "use OBJ, PLY, CityJSON or CityGML, which are read in double precision",
                 path, max_abs, mesh.format, loss);
  }
  return mesh;
}

MeshSoup ReadMesh(const std::string& path, const std::string& lod) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": no such file, expected a mesh file");
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": not a regular file, expected a mesh file");
  if (fs::file_size(path, ec) == 0) throw InputError(path + ": the file is empty, expected a mesh");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path + ": cannot open the file (permission?)");
  }
  const std::string ext = Lower(path);
  MeshSoup mesh;
  if (LooksLikeCityGml(path)) mesh = ReadCityGml(path, lod);
  else if (LooksLikeCityJson(path)) mesh = ReadCityJson(path, lod);
  else if (EndsWith(ext, ".obj")) mesh = ReadObj(path);
  else if (EndsWith(ext, ".ply")) mesh = ReadPly(path);
  else mesh = ReadWithAssimp(path);
  for (double x : mesh.vertices) {
    if (!std::isfinite(x)) {
      throw InputError(path + ": a vertex has a non-finite coordinate (NaN or infinity), "
                       "expected numbers");
    }
  }
  if (mesh.num_faces() == 0) {
    throw InputError(path + ": the file holds no faces (" + std::to_string(mesh.num_vertices()) +
                     " vertices), expected a surface mesh");
  }
  return mesh;
}

}  // namespace viewtour
