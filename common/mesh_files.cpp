#include "common/mesh_files.h"

#include <glob.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <set>

#include "common/error.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;

// ".gml", ".obj", ... of a file name, with a trailing ".gz" kept (".gml.gz"); lower case.
std::string MeshExtension(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  std::string gz;
  if (n.size() > 3 && n.compare(n.size() - 3, 3, ".gz") == 0) gz = ".gz", n.resize(n.size() - 3);
  size_t dot = n.rfind('.');
  if (dot == std::string::npos) return "";
  std::string ext = n.substr(dot);
  static const std::set<std::string> kMesh = {".obj", ".ply", ".stl", ".off", ".gltf",
                                              ".glb", ".fbx", ".dae", ".zae", ".json",
                                              ".cityjson", ".gml", ".xml"};
  return kMesh.count(ext) ? ext + gz : "";
}

void ExpandOne(const std::string& item, std::vector<std::string>* out) {
  std::error_code ec;
  if (fs::is_directory(item, ec)) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(item, ec)) {
      if (!e.is_regular_file(ec)) continue;
      if (MeshExtension(e.path().filename().string()).empty()) continue;
      files.push_back(e.path().string());
    }
    if (ec) throw InputError(item + ": cannot list the folder (" + ec.message() + ")");
    std::sort(files.begin(), files.end());
    if (files.empty()) {
      throw InputError(item + ": the folder holds no mesh files (.obj, .ply, .gml, .json, ...)");
    }
    const std::string first = MeshExtension(fs::path(files[0]).filename().string());
    for (const std::string& f : files) {
      if (MeshExtension(fs::path(f).filename().string()) != first) {
        throw InputError(f + ": the folder " + item + " holds " + first + " files and this " +
                         MeshExtension(fs::path(f).filename().string()) +
                         " file, expected one kind (name them with a glob, e.g. " +
                         (fs::path(item) / ("*" + first)).string() + ")");
      }
    }
    out->insert(out->end(), files.begin(), files.end());
    return;
  }
  if (item.find_first_of("*?[") != std::string::npos && !fs::exists(item, ec)) {
    glob_t g{};
    int rc = glob(item.c_str(), 0, nullptr, &g);
    std::vector<std::string> files;
    if (rc == 0)
      for (size_t i = 0; i < g.gl_pathc; ++i)
        if (fs::is_regular_file(g.gl_pathv[i], ec)) files.push_back(g.gl_pathv[i]);
    globfree(&g);
    if (files.empty()) throw InputError(item + ": the pattern matches no file, expected mesh files");
    std::sort(files.begin(), files.end());
    out->insert(out->end(), files.begin(), files.end());
    return;
  }
  out->push_back(item);
}

}  // namespace

std::vector<std::string> ExpandMeshSpec(const std::string& spec) {
  std::vector<std::string> raw;
  std::error_code ec;
  if (spec.find(',') == std::string::npos || fs::exists(spec, ec)) {
    ExpandOne(spec, &raw);
  } else {
    size_t start = 0;
    while (start <= spec.size()) {
      size_t comma = spec.find(',', start);
      if (comma == std::string::npos) comma = spec.size();
      std::string item = spec.substr(start, comma - start);
      item.erase(0, item.find_first_not_of(" \t"));
      item.erase(item.find_last_not_of(" \t") + 1);
      if (!item.empty()) ExpandOne(item, &raw);
      start = comma + 1;
    }
    if (raw.empty()) throw InputError("'" + spec + "': names no mesh file");
  }
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const std::string& f : raw)
    if (seen.insert(f).second) out.push_back(f);
  return out;
}

std::string JoinMeshSpec(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& i : items) s += (s.empty() ? "" : ",") + i;
  return s;
}

}  // namespace viewtour
