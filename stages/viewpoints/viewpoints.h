// Stage viewpoints (SPEC §2.2): the candidate viewpoints V (index 0 = the start), the mandatory
// set T and the camera direction set A. All positions are in surface.h5's local frame (metres,
// Z up). See docs/viewpoints-visibility.md for the defaults and the choices made.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "common/artifacts.h"
#include "common/options.h"

namespace viewtour {

struct ViewpointsOptions {
  CameraModel camera;
  double target_gsd_cm = 1.0;        // ground sample distance at the standoff, cm/px
  double viewpoint_spacing = 12.0;   // m, no two generated candidates closer than this
  int orbit_layers = 2;              // extra raised layers in front of façades
  double orbit_layer_step_deg = 30;  // elevation step between layers, degrees
  double safety_distance = 5.0;      // m, minimum clearance to the mesh
  double min_altitude = 5.0;         // m above the local ground level
  double max_altitude = 120.0;       // m above the local ground level
  long long max_viewpoints = 20000;  // cap on n (start and mandatory included)
  nlohmann::json start = "auto";     // "auto" or [x, y, z]
  double takeoff_height = 10.0;      // m above ground, for start: auto
  nlohmann::json mandatory = nlohmann::json::array();  // [[x, y, z], ...]
  // Extra takeoff/landing points (SPEC 2.7): [x, y, z] (z picks the surface below) or
  // {lat: .., lon: ..}; each placed takeoff_height above the ground there, appended to V.
  nlohmann::json homes = nlohmann::json::array();
  nlohmann::json geo_origin;         // null, or export's --geo_origin (lat/lon homes, local mesh)
  std::vector<double> pitch_deg{-10, -45, -80};
  long long yaw_count = 8;
  // Drone gimbal pitch range (SPEC 2.7, `drone:`), degrees: pitches outside it make no direction.
  std::string drone_profile = "mavic3e";
  double gimbal_min_deg = -90, gimbal_max_deg = 35;
  int coverage_repair = 2;           // rounds of adding viewpoints for under-observed samples

  // The pitches of pitch_deg inside [gimbal_min_deg, gimbal_max_deg], in the given order.
  std::vector<double> UsablePitches() const;
  // Standoff distance from the GSD target: GSD = d · sw / (f · N_w).
  double StandoffM() const;
  // Throws UsageError naming the bad option.
  void Check() const;
};

// Declares every option of the stage (with its defaults) in `options`.
void DeclareViewpointsOptions(Options& options);
// Reads the parsed registry into the struct (and checks it).
ViewpointsOptions ViewpointsOptionsFrom(const Options& options);

// The direction set A: pitch-major (a = pitch_index · yaw_count + yaw_index), yaw 0 = +X,
// counter-clockwise, optical axis d = (cos p cos y, cos p sin y, sin p).
void MakeDirections(const std::vector<double>& pitch_deg, long long yaw_count,
                    ViewpointsData* out);

// Ground level of the scene: from ground faces when surface.face_ground tags some, else from
// all mesh vertices. Ground(x, y) = lowest such vertex z within a few grid cells around (x, y).
class GroundModel {
 public:
  explicit GroundModel(const SurfaceData& surface, double cell_m = 25.0);
  double At(double x, double y) const;
  bool from_ground_faces() const { return from_ground_faces_; }

 private:
  double cell_m_;
  double x0_ = 0, y0_ = 0;
  int nx_ = 1, ny_ = 1;
  std::vector<double> cell_min_z_;  // +inf where no vertex
  double global_min_z_ = 0;
  bool from_ground_faces_ = false;
};

// Where the homes of `opt.homes` go (SPEC 2.7), in the given order: takeoff_height above the
// ground below each, `ground_z` that ground. Throws InputError (one line naming the home) for a
// home inside the mesh, closer to it than safety_distance, far from the scene (> 10 km), or a
// lat/lon that cannot be converted.
struct HomePlacement {
  Eigen::Vector3d position;
  double ground_z = 0;
  bool ground_from_ray = false;  // false: the ground model (nothing below)
};
std::vector<HomePlacement> PlaceHomes(const ViewpointsOptions& opt, const SurfaceData& surface);

// The whole stage without file I/O. Throws UsageError for bad options or user points,
// InputError for bad homes (PlaceHomes).
ViewpointsData RunViewpoints(const ViewpointsOptions& options, const SurfaceData& surface);

// File to file: reads surface.h5, writes viewpoints.h5 with params/inputs.
void RunViewpointsStage(const Options& options, const std::string& producer);

}  // namespace viewtour
