#include "stages/surface/mesh_readers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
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

// Names that mark an assimp mesh or node as ground / terrain.
bool GroundName(const std::string& name) {
  static const char* kWords[] = {"ground", "terrain", "tinrelief", "landuse", "road",
                                 "waterbody", "plantcover"};
  std::string n = Lower(name);
  for (const char* w : kWords)
    if (n.find(w) != std::string::npos) return true;
  return false;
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

}  // namespace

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
  return s;
}

UpAxis GuessUpAxis(const MeshSoup& mesh) {
  double score[2] = {0, 0};  // Y, Z
  for (size_t f = 0; f < mesh.num_faces(); ++f) {
    const std::array<double, 3> n = FaceCross(mesh, f);
    double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0)) continue;
    double area = len / 2;
    for (int k = 0; k < 2; ++k) {
      double na = n[k + 1] / len;
      if (std::fabs(na) > 0.98) score[k] += area;
      else if (na > 0.2) score[k] += 3 * area;
      else if (na < -0.2) score[k] -= 3 * area;
    }
  }
  return score[0] > score[1] ? UpAxis::kY : UpAxis::kZ;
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
  MeshSoup mesh = LooksLikeCityJson(path) ? ReadCityJson(path, lod) : ReadWithAssimp(path);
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
