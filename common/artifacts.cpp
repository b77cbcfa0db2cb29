#include "common/artifacts.h"

#include <cmath>

#include "common/error.h"

namespace viewtour {
namespace {

constexpr double kPi = 3.14159265358979323846;

void WriteStats(ArtifactWriter& w, const std::map<std::string, double>& stats) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : stats) {
    w.Attr(k, v);
    j[k] = v;
  }
  w.Attr("stats_json", j.dump());
}

std::map<std::string, double> ReadStats(const ArtifactReader& r) {
  std::map<std::string, double> stats;
  if (!r.HasAttr("stats_json")) return stats;
  auto j = nlohmann::json::parse(r.AttrString("stats_json"), nullptr, false);
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it->is_number()) stats[it.key()] = it->get<double>();
    }
  }
  return stats;
}

void FillHeader(const ArtifactReader& r, ArtifactHeader* header, const std::string& schema) {
  if (!header) return;
  header->schema = schema;
  header->schema_version = r.schema_version();
  header->producer = r.HasAttr("producer") ? r.AttrString("producer") : "";
  header->params = r.params();
  header->inputs = r.inputs();
}

ArtifactHeader Stamp(ArtifactHeader header, const char* schema) {
  header.schema = schema;
  header.schema_version = kSchemaVersion;
  return header;
}

void CheckIndexRange(const std::string& file, const std::string& what,
                     const std::vector<uint32_t>& idx, size_t limit) {
  for (size_t i = 0; i < idx.size(); ++i) {
    if (idx[i] >= limit) {
      throw InputError(file + ": " + what + "[" + std::to_string(i) + "] = " +
                       std::to_string(idx[i]) + " is out of range, expected < " +
                       std::to_string(limit));
    }
  }
}

}  // namespace

double CameraModel::hfov_deg() const {
  return 2 * std::atan(sensor_width_mm / (2 * focal_mm)) * 180 / kPi;
}
double CameraModel::vfov_deg() const {
  return 2 * std::atan(sensor_height_mm / (2 * focal_mm)) * 180 / kPi;
}

// --- surface ----------------------------------------------------------------------------------

void WriteSurface(const std::string& path, ArtifactHeader header, const SurfaceData& d) {
  ArtifactWriter w(path, Stamp(std::move(header), "surface"));
  w.Write("/mesh/vertices", d.vertices, {d.num_vertices(), 3});
  w.Write("/mesh/faces", d.faces, {d.num_faces(), 3});
  if (!d.face_ground.empty()) w.Write("/mesh/face_ground", d.face_ground);
  w.Write("/samples/points", d.points, {d.num_samples(), 3});
  w.Write("/samples/normals", d.normals, {d.num_samples(), 3});
  w.Write("/samples/face", d.sample_face);
  w.Attr("crs", d.crs);
  w.Attr("origin", std::vector<double>(d.origin.begin(), d.origin.end()));
  w.Attr("sample_spacing", d.sample_spacing);
  WriteStats(w, d.stats);
  w.Commit();
}

SurfaceData ReadSurface(const std::string& path, ArtifactHeader* header) {
  ArtifactReader r(path, "surface", kSchemaMajor);
  FillHeader(r, header, "surface");
  SurfaceData d;
  uint64_t nv = 0, nf = 0, m = 0, mn = 0;
  d.vertices = r.ReadMatrix<double>("/mesh/vertices", 3, &nv);
  d.faces = r.ReadMatrix<uint32_t>("/mesh/faces", 3, &nf);
  CheckIndexRange(path, "/mesh/faces", d.faces, nv);
  if (r.HasDataset("/mesh/face_ground")) d.face_ground = r.ReadVector<uint8_t>("/mesh/face_ground", nf);
  d.points = r.ReadMatrix<double>("/samples/points", 3, &m);
  d.normals = r.ReadMatrix<float>("/samples/normals", 3, &mn);
  if (mn != m) {
    throw InputError(path + ": /samples/normals has " + std::to_string(mn) + " rows, expected " +
                     std::to_string(m));
  }
  d.sample_face = r.ReadVector<uint32_t>("/samples/face", m);
  CheckIndexRange(path, "/samples/face", d.sample_face, nf);
  d.crs = r.AttrString("crs");
  auto origin = r.AttrDoubles("origin");
  if (origin.size() != 3) throw InputError(path + ": attribute origin has " +
                                           std::to_string(origin.size()) + " values, expected 3");
  d.origin = {origin[0], origin[1], origin[2]};
  d.sample_spacing = r.AttrDouble("sample_spacing");
  d.stats = ReadStats(r);
  return d;
}

// --- viewpoints -------------------------------------------------------------------------------

void WriteViewpoints(const std::string& path, ArtifactHeader header, const ViewpointsData& d) {
  ArtifactWriter w(path, Stamp(std::move(header), "viewpoints"));
  w.Write("/viewpoints/positions", d.positions, {d.num_viewpoints(), 3});
  w.Write("/viewpoints/mandatory", d.mandatory);
  w.Write("/viewpoints/homes", d.homes);
  w.Write("/directions/vectors", d.directions, {d.num_directions(), 3});
  w.Write("/directions/yaw_deg", d.yaw_deg);
  w.Write("/directions/pitch_deg", d.pitch_deg);
  w.Attr("hfov_deg", d.camera.hfov_deg());
  w.Attr("vfov_deg", d.camera.vfov_deg());
  w.Attr("image_width", d.camera.image_width);
  w.Attr("image_height", d.camera.image_height);
  w.Attr("focal_mm", d.camera.focal_mm);
  w.Attr("sensor_width_mm", d.camera.sensor_width_mm);
  w.Attr("sensor_height_mm", d.camera.sensor_height_mm);
  w.Attr("start", 0LL);
  if (!d.unseen_reason.empty()) w.Write("/samples/unseen_reason", d.unseen_reason);
  WriteStats(w, d.stats);
  w.Commit();
}

const char* UnseenReasonName(UnseenReason r) {
  static const char* const kNames[kUnseenReasons] = {
      "observed", "ground", "hidden_blocked", "hidden_band", "hidden_enclosed", "hidden_unclear",
      "not_framed", "sliver", "spacing", "cap", "other"};
  const int i = static_cast<int>(r);
  return i < kUnseenReasons ? kNames[i] : "unknown";
}

ViewpointsData ReadViewpoints(const std::string& path, ArtifactHeader* header) {
  ArtifactReader r(path, "viewpoints", kSchemaMajor);
  FillHeader(r, header, "viewpoints");
  ViewpointsData d;
  uint64_t n = 0, a = 0;
  d.positions = r.ReadMatrix<double>("/viewpoints/positions", 3, &n);
  if (n == 0) throw InputError(path + ": /viewpoints/positions is empty, expected the start");
  d.mandatory = r.Read<uint32_t>("/viewpoints/mandatory");
  CheckIndexRange(path, "/viewpoints/mandatory", d.mandatory, n);
  if (r.HasDataset("/viewpoints/homes")) {
    d.homes = r.Read<uint32_t>("/viewpoints/homes");
    CheckIndexRange(path, "/viewpoints/homes", d.homes, n);
    if (d.homes.empty() || d.homes[0] != 0)
      throw InputError(path + ": /viewpoints/homes must start with 0 (the start)");
  } else {
    d.homes = {0};
  }
  d.directions = r.ReadMatrix<float>("/directions/vectors", 3, &a);
  d.yaw_deg = r.ReadVector<float>("/directions/yaw_deg", a);
  d.pitch_deg = r.ReadVector<float>("/directions/pitch_deg", a);
  if (a == 0 || a > 64) {
    throw InputError(path + ": " + std::to_string(a) + " directions, expected 1 to 64");
  }
  d.camera.image_width = r.AttrInt("image_width");
  d.camera.image_height = r.AttrInt("image_height");
  d.camera.focal_mm = r.AttrDouble("focal_mm");
  d.camera.sensor_width_mm = r.AttrDouble("sensor_width_mm");
  d.camera.sensor_height_mm = r.AttrDouble("sensor_height_mm");
  if (r.HasDataset("/samples/unseen_reason")) {
    d.unseen_reason = r.Read<uint8_t>("/samples/unseen_reason");
    for (uint8_t v : d.unseen_reason)
      if (v >= kUnseenReasons)
        throw InputError(path + ": /samples/unseen_reason holds " + std::to_string(v) + ", expected 0 to " +
                         std::to_string(kUnseenReasons - 1));
  }
  d.stats = ReadStats(r);
  return d;
}

// --- visibility -------------------------------------------------------------------------------

void WriteVisibility(const std::string& path, ArtifactHeader header, const VisibilityData& d) {
  ArtifactWriter w(path, Stamp(std::move(header), "visibility"));
  w.Write("/coverage/pose_ptr", d.pose_ptr);
  w.Write("/coverage/sample", d.sample);
  w.Write("/coverage/hemi", d.hemi);
  w.Write("/hemisphere/directions", d.hemi_directions, {d.hemi_gamma.size(), 3});
  w.Write("/hemisphere/gamma", d.hemi_gamma);
  w.Write("/samples/view_count", d.view_count);
  w.Write("/samples/constrained", d.constrained);
  w.Attr("num_viewpoints", static_cast<long long>(d.num_viewpoints));
  w.Attr("num_directions", static_cast<long long>(d.num_directions));
  w.Attr("num_samples", static_cast<long long>(d.num_samples));
  w.Attr("min_views", d.min_views);
  w.Attr("hemisphere_radius_deg", d.hemisphere_radius_deg);
  w.Attr("max_incidence_deg", d.max_incidence_deg);
  w.Attr("min_distance", d.min_distance);
  w.Attr("max_distance", d.max_distance);
  w.Attr("frame_margin", d.frame_margin);
  WriteStats(w, d.stats);
  w.Commit();
}

VisibilityData ReadVisibility(const std::string& path, ArtifactHeader* header) {
  ArtifactReader r(path, "visibility", kSchemaMajor);
  FillHeader(r, header, "visibility");
  VisibilityData d;
  d.num_viewpoints = static_cast<uint32_t>(r.AttrInt("num_viewpoints"));
  d.num_directions = static_cast<uint32_t>(r.AttrInt("num_directions"));
  d.num_samples = static_cast<uint32_t>(r.AttrInt("num_samples"));
  uint64_t poses = uint64_t(d.num_viewpoints) * d.num_directions;
  d.pose_ptr = r.ReadVector<uint64_t>("/coverage/pose_ptr", poses + 1);
  d.sample = r.Read<uint32_t>("/coverage/sample");
  d.hemi = r.ReadVector<uint32_t>("/coverage/hemi", d.sample.size());
  if (d.pose_ptr.front() != 0 || d.pose_ptr.back() != d.sample.size()) {
    throw InputError(path + ": /coverage/pose_ptr does not span /coverage/sample");
  }
  for (size_t p = 0; p + 1 < d.pose_ptr.size(); ++p) {
    if (d.pose_ptr[p] > d.pose_ptr[p + 1]) {
      throw InputError(path + ": /coverage/pose_ptr decreases at pose " + std::to_string(p));
    }
  }
  CheckIndexRange(path, "/coverage/sample", d.sample, d.num_samples);
  uint64_t k = 0;
  d.hemi_directions = r.ReadMatrix<float>("/hemisphere/directions", 3, &k);
  d.hemi_gamma = r.ReadVector<float>("/hemisphere/gamma", k);
  d.view_count = r.ReadVector<uint32_t>("/samples/view_count", d.num_samples);
  d.constrained = r.ReadVector<uint8_t>("/samples/constrained", d.num_samples);
  d.min_views = r.AttrInt("min_views");
  d.hemisphere_radius_deg = r.AttrDouble("hemisphere_radius_deg");
  d.max_incidence_deg = r.AttrDouble("max_incidence_deg");
  d.min_distance = r.AttrDouble("min_distance");
  d.max_distance = r.AttrDouble("max_distance");
  d.frame_margin = r.AttrDouble("frame_margin");
  d.stats = ReadStats(r);
  return d;
}

// --- graph ------------------------------------------------------------------------------------

void WriteGraph(const std::string& path, ArtifactHeader header, const GraphData& d) {
  ArtifactWriter w(path, Stamp(std::move(header), "graph"));
  w.Write("/graph/src_ptr", d.src_ptr);
  w.Write("/graph/dst", d.dst);
  w.Write("/graph/energy", d.energy);
  w.Write("/graph/length", d.length);
  w.Write("/graph/via_ptr", d.via_ptr);
  w.Write("/graph/via", d.via);
  w.Write("/viewpoints/kept", d.kept);
  w.Attr("energy_model", d.energy_model);
  w.Attr("c_h_j_per_m", d.c_h_j_per_m);
  w.Attr("c_up_j_per_m", d.c_up_j_per_m);
  w.Attr("c_down_j_per_m", d.c_down_j_per_m);
  w.Attr("adjacency_radius", d.adjacency_radius);
  w.Attr("clearance", d.clearance);
  w.Attr("path_closure_radius", d.path_closure_radius);
  WriteStats(w, d.stats);
  w.Commit();
}

GraphData ReadGraph(const std::string& path, ArtifactHeader* header) {
  ArtifactReader r(path, "graph", kSchemaMajor);
  FillHeader(r, header, "graph");
  GraphData d;
  d.kept = r.Read<uint8_t>("/viewpoints/kept");
  size_t n = d.kept.size();
  d.src_ptr = r.ReadVector<uint64_t>("/graph/src_ptr", n + 1);
  d.dst = r.Read<uint32_t>("/graph/dst");
  size_t e = d.dst.size();
  if (d.src_ptr.front() != 0 || d.src_ptr.back() != e) {
    throw InputError(path + ": /graph/src_ptr does not span /graph/dst");
  }
  CheckIndexRange(path, "/graph/dst", d.dst, n);
  d.energy = r.ReadVector<double>("/graph/energy", e);
  d.length = r.ReadVector<double>("/graph/length", e);
  d.via_ptr = r.ReadVector<uint64_t>("/graph/via_ptr", e + 1);
  d.via = r.Read<uint32_t>("/graph/via");
  if (d.via_ptr.back() != d.via.size()) {
    throw InputError(path + ": /graph/via_ptr does not span /graph/via");
  }
  CheckIndexRange(path, "/graph/via", d.via, n);
  d.energy_model = r.AttrString("energy_model");
  d.c_h_j_per_m = r.AttrDouble("c_h_j_per_m");
  d.c_up_j_per_m = r.AttrDouble("c_up_j_per_m");
  d.c_down_j_per_m = r.AttrDouble("c_down_j_per_m");
  d.adjacency_radius = r.AttrDouble("adjacency_radius");
  d.clearance = r.AttrDouble("clearance");
  d.path_closure_radius = r.AttrDouble("path_closure_radius");
  d.stats = ReadStats(r);
  return d;
}

// --- solution ---------------------------------------------------------------------------------

void WriteSolution(const std::string& path, ArtifactHeader header, const SolutionData& d) {
  ArtifactWriter w(path, Stamp(std::move(header), "solution"));
  w.Write("/tour", d.tour);
  w.Write("/photos/viewpoint", d.photo_viewpoint);
  w.Write("/photos/direction", d.photo_direction);
  w.Write("/history", d.history, {d.history.size() / 4, 4});
  w.Write("/sorties/first", d.sortie_first);
  w.Write("/sorties/home", d.sortie_home);
  w.Write("/sorties/energy_j", d.sortie_energy_j);
  w.Attr("sorties", static_cast<long long>(d.sortie_home.size()));
  w.Attr("battery_budget_j", d.battery_budget_j);
  w.Attr("hover_j_per_photo", d.hover_j_per_photo);
  w.Attr("fitness", d.fitness);
  w.Attr("energy_j", d.energy_j);
  w.Attr("coverage", d.coverage);
  w.Attr("photos", d.photos);
  w.Attr("feasible", static_cast<long long>(d.feasible ? 1 : 0));
  w.Attr("w_e", d.w_e);
  w.Attr("w_c", d.w_c);
  w.Attr("w_p", d.w_p);
  w.Attr("E_norm", d.E_norm);
  w.Attr("C_max", d.C_max);
  w.Attr("P_norm", d.P_norm);
  w.Attr("solver", d.solver);
  w.Attr("preset", d.preset);
  w.Attr("seed", d.seed);
  w.Attr("seconds", RecordedSeconds(d.seconds));
  w.Attr("status", d.status);
  if (d.has_bound) {
    w.Attr("bound", d.bound);
    w.Attr("gap", d.gap);
  }
  WriteStats(w, d.stats);
  w.Commit();
}

SolutionData ReadSolution(const std::string& path, ArtifactHeader* header) {
  ArtifactReader r(path, "solution", kSchemaMajor);
  FillHeader(r, header, "solution");
  SolutionData d;
  d.tour = r.Read<uint32_t>("/tour");
  if (d.tour.empty() || d.tour[0] != 0) {
    throw InputError(path + ": /tour must start with viewpoint 0 (the start)");
  }
  d.photo_viewpoint = r.Read<uint32_t>("/photos/viewpoint");
  d.photo_direction = r.ReadVector<uint16_t>("/photos/direction", d.photo_viewpoint.size());
  uint64_t g = 0;
  d.history = r.ReadMatrix<double>("/history", 4, &g);
  if (r.HasDataset("/sorties/home")) d.sortie_home = r.Read<uint32_t>("/sorties/home");
  if (!d.sortie_home.empty()) {
    d.sortie_first = r.ReadVector<uint32_t>("/sorties/first", d.sortie_home.size() + 1);
    d.sortie_energy_j = r.ReadVector<double>("/sorties/energy_j", d.sortie_home.size());
    for (size_t i = 0; i < d.sortie_first.size(); ++i) {
      bool ok = i == 0 ? d.sortie_first[0] == 1 : d.sortie_first[i] > d.sortie_first[i - 1];
      if (i + 1 == d.sortie_first.size()) ok = ok && d.sortie_first[i] == d.tour.size();
      if (!ok)
        throw InputError(path + ": /sorties/first must rise from 1 to the tour length (" +
                         std::to_string(d.tour.size()) + ")");
    }
  }
  if (r.HasAttr("battery_budget_j")) d.battery_budget_j = r.AttrDouble("battery_budget_j");
  if (r.HasAttr("hover_j_per_photo")) d.hover_j_per_photo = r.AttrDouble("hover_j_per_photo");
  d.fitness = r.AttrDouble("fitness");
  d.energy_j = r.AttrDouble("energy_j");
  d.coverage = r.AttrDouble("coverage");
  d.photos = r.AttrInt("photos");
  d.feasible = r.AttrInt("feasible") != 0;
  d.w_e = r.AttrDouble("w_e");
  d.w_c = r.AttrDouble("w_c");
  d.w_p = r.AttrDouble("w_p");
  d.E_norm = r.AttrDouble("E_norm");
  d.C_max = r.AttrDouble("C_max");
  d.P_norm = r.AttrDouble("P_norm");
  d.solver = r.AttrString("solver");
  d.preset = r.AttrString("preset");
  d.seed = r.AttrInt("seed");
  d.seconds = r.AttrDouble("seconds");
  d.status = r.AttrString("status");
  if (r.HasAttr("bound")) {
    d.has_bound = true;
    d.bound = r.AttrDouble("bound");
    d.gap = r.AttrDouble("gap");
  }
  d.stats = ReadStats(r);
  return d;
}

}  // namespace viewtour
