// The five artifacts of SPEC §3 as plain structs, with one reader and one writer each, so every
// stage reads and writes them the same way. Matrices are flat row-major vectors ("n by 3").
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/artifact.h"

namespace viewtour {

constexpr int kSchemaMajor = 1;
constexpr const char* kSchemaVersion = "1.0";

struct SurfaceData {
  std::vector<double> vertices;        // V by 3, local frame (source - origin)
  std::vector<uint32_t> faces;         // F by 3
  std::vector<uint8_t> face_ground;    // F (1 = ground/terrain face); optional extension
  std::vector<double> points;          // m by 3 samples
  std::vector<float> normals;          // m by 3 unit normals
  std::vector<uint32_t> sample_face;   // m
  std::string crs;                     // "EPSG:7415", or "" when unknown
  std::array<double, 3> origin{0, 0, 0};  // source = local + origin
  double sample_spacing = 0;
  std::map<std::string, double> stats;  // cleaning and sampling statistics (root attributes)

  size_t num_vertices() const { return vertices.size() / 3; }
  size_t num_faces() const { return faces.size() / 3; }
  size_t num_samples() const { return points.size() / 3; }
};

struct CameraModel {
  double sensor_width_mm = 13.2;
  double sensor_height_mm = 8.8;
  double focal_mm = 8.8;
  long long image_width = 5472;
  long long image_height = 3648;
  double hfov_deg() const;
  double vfov_deg() const;
};

// Why a sample has fewer than min_views poses by visibility's default rules, as the viewpoints
// stage's coverage repair leaves it (/samples/unseen_reason in viewpoints.h5, one per sample of
// surface.h5; docs/viewpoints-visibility.md "Samples no one sees"). Values are stored: append only.
enum class UnseenReason : uint8_t {
  kObserved = 0,        // min_views poses or more
  kGround = 1,          // a ground sample: not a target of the repair
  kHiddenBlocked = 2,   // no free direction in the cone: the mesh within near + safety (gap, yard, recess)
  kHiddenBand = 3,      // clear space only outside the altitude band (a wall base seen only from low)
  kHiddenEnclosed = 4,  // clear space only inside a closed part of the mesh (a roofed court)
  kHiddenUnclear = 5,   // every line of sight runs within safety_distance of the mesh in the window
  kNotFramed = 6,       // free positions exist, but no camera direction (gimbal pitch) frames the sample
  kSliver = 7,          // seen only through a sliver: every free position found was placed, too few poses
  kSpacing = 8,         // free positions exist but each lies within 1 m of a viewpoint already placed
  kCap = 9,             // the max_viewpoints cap stopped the repair
  kOther = 10,          // anything else (no usable normal, ...)
};
constexpr int kUnseenReasons = 11;
const char* UnseenReasonName(UnseenReason r);  // "observed", "hidden_blocked", ...

struct ViewpointsData {
  std::vector<double> positions;      // n by 3
  std::vector<uint32_t> mandatory;    // t, contains 0 (the start)
  std::vector<uint32_t> homes{0};     // h, contains 0: where sorties take off and land (SPEC 2.7)
  std::vector<float> directions;      // A by 3 unit optical axes
  std::vector<float> yaw_deg;         // A
  std::vector<float> pitch_deg;       // A
  CameraModel camera;
  std::map<std::string, double> stats;  // d_view, counts, ...
  std::vector<uint8_t> unseen_reason;   // m (UnseenReason) or empty: not classified (old files)

  size_t num_viewpoints() const { return positions.size() / 3; }
  size_t num_directions() const { return yaw_deg.size(); }
};

struct VisibilityData {
  uint32_t num_viewpoints = 0, num_directions = 0, num_samples = 0;
  std::vector<uint64_t> pose_ptr;   // n*A + 1
  std::vector<uint32_t> sample;     // nnz, ascending within a pose
  std::vector<uint32_t> hemi;       // nnz, bit h set iff d(p,l,h) = 1
  std::vector<float> hemi_directions;  // K by 3 (local frame)
  std::vector<float> hemi_gamma;       // K
  std::vector<uint32_t> view_count;    // m
  std::vector<uint8_t> constrained;    // m
  long long min_views = 3;
  double hemisphere_radius_deg = 25, max_incidence_deg = 70;
  double min_distance = 0, max_distance = 0, frame_margin = 0.05;
  std::map<std::string, double> stats;  // rays_cast, seconds, rays_per_second, ...

  size_t num_poses() const { return pose_ptr.empty() ? 0 : pose_ptr.size() - 1; }
  size_t nnz() const { return sample.size(); }
};

struct GraphData {
  std::vector<uint64_t> src_ptr;  // n + 1
  std::vector<uint32_t> dst;      // E, sorted per source
  std::vector<double> energy;     // E, joules
  std::vector<double> length;     // E, metres (closure edges: path length)
  std::vector<uint64_t> via_ptr;  // E + 1
  std::vector<uint32_t> via;      // intermediate viewpoints of closure edges
  std::vector<uint8_t> kept;      // n
  std::string energy_model = "measured";
  double c_h_j_per_m = 20, c_up_j_per_m = 119, c_down_j_per_m = 166;
  double adjacency_radius = 0, clearance = 0, path_closure_radius = 0;
  std::map<std::string, double> stats;

  size_t num_viewpoints() const { return kept.size(); }
  size_t num_edges() const { return dst.size(); }
};

struct SolutionData {
  std::vector<uint32_t> tour;               // s + 1, starts with 0
  std::vector<uint32_t> photo_viewpoint;    // q, flight order
  std::vector<uint16_t> photo_direction;    // q
  std::vector<double> history;              // G by 4 (generation, best F, mean F, seconds)
  // Sorties (SPEC 2.7): position in `tour` of each sortie's first stop (S + 1 entries, first
  // = 1, last = s + 1), the home of each, and each one's energy. Empty = one sortie from 0.
  std::vector<uint32_t> sortie_first;
  std::vector<uint32_t> sortie_home;
  std::vector<double> sortie_energy_j;
  double battery_budget_j = 0;   // B, 0 = unlimited
  double hover_j_per_photo = 0;  // hover_power_w * photo_time_s
  size_t num_sorties() const { return sortie_home.size(); }
  double fitness = 0, energy_j = 0, coverage = 0;
  long long photos = 0;
  bool feasible = false;
  double w_e = 1, w_c = 1, w_p = 1, E_norm = 0, C_max = 0, P_norm = 0;
  std::string solver, preset, status;
  long long seed = 0;
  double seconds = 0;
  double bound = 0, gap = 0;  // mip / bound only
  bool has_bound = false;
  std::map<std::string, double> stats;  // extra figures (nodes, generations, ...)
};

// Writers: header.schema/schema_version are filled in; the caller gives producer, params, inputs.
void WriteSurface(const std::string& path, ArtifactHeader header, const SurfaceData& data);
void WriteViewpoints(const std::string& path, ArtifactHeader header, const ViewpointsData& data);
void WriteVisibility(const std::string& path, ArtifactHeader header, const VisibilityData& data);
void WriteGraph(const std::string& path, ArtifactHeader header, const GraphData& data);
void WriteSolution(const std::string& path, ArtifactHeader header, const SolutionData& data);

// Readers check schema, version and shapes; `header` (optional) receives params/inputs.
SurfaceData ReadSurface(const std::string& path, ArtifactHeader* header = nullptr);
ViewpointsData ReadViewpoints(const std::string& path, ArtifactHeader* header = nullptr);
VisibilityData ReadVisibility(const std::string& path, ArtifactHeader* header = nullptr);
GraphData ReadGraph(const std::string& path, ArtifactHeader* header = nullptr);
SolutionData ReadSolution(const std::string& path, ArtifactHeader* header = nullptr);

}  // namespace viewtour
