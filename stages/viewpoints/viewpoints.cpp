#include "stages/viewpoints/viewpoints.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <unordered_map>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>

#include "common/artifact.h"
#include "common/drone.h"
#include "common/error.h"
#include "common/free_cone.h"
#include "common/ray_scene.h"
#include "stages/viewpoints/home_geo.h"

namespace viewtour {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kEpsilonM = 0.01;  // ray start offset off the surface, as in SPEC §2.3
constexpr int kMinViews = 3;        // visibility's default min_views, for the coverage repair

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::array<double, 3> ParsePoint(const nlohmann::json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() ||
      !j[2].is_number()) {
    throw UsageError(what + ": expected [x, y, z] (three numbers), got " + j.dump());
  }
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

// A number as a user writes it: -10, 35, 12.5.
std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// One entry of --homes: a local point or a WGS84 latitude/longitude.
struct HomeSpec {
  bool geographic = false;
  double x = 0, y = 0, z = 0;  // local; z only with has_z
  bool has_z = false;
  double lat_deg = 0, lon_deg = 0;
};

HomeSpec ParseHome(const nlohmann::json& j) {
  HomeSpec h;
  auto fail = [&](const std::string& why) {
    return UsageError("--homes: " + j.dump() + " " + why +
                      ", expected [x, y, z] (local metres) or {lat: .., lon: ..} (WGS84 degrees)");
  };
  if (j.is_array()) {
    if (j.size() != 2 && j.size() != 3) throw fail("does not have 2 or 3 numbers");
    for (const auto& e : j)
      if (!e.is_number() || !std::isfinite(e.get<double>())) throw fail("has a non-numeric value");
    h.x = j[0].get<double>(), h.y = j[1].get<double>();
    if (j.size() == 3) h.z = j[2].get<double>(), h.has_z = true;
    return h;
  }
  if (!j.is_object()) throw fail("is neither a list nor a mapping");
  for (const auto& [k, v] : j.items())
    if (k != "lat" && k != "lon") throw fail("has the key '" + k + "'");
  if (!j.contains("lat") || !j.contains("lon")) throw fail("lacks lat or lon");
  if (!j["lat"].is_number() || !j["lon"].is_number()) throw fail("has a non-numeric value");
  h.geographic = true;
  h.lat_deg = j["lat"].get<double>(), h.lon_deg = j["lon"].get<double>();
  if (!(h.lat_deg >= -90 && h.lat_deg <= 90) || !(h.lon_deg >= -180 && h.lon_deg <= 180))
    throw fail("is out of range (latitude -90..90, longitude -180..180)");
  return h;
}

// Spatial hash of accepted points for the spacing test.
class PointHash {
 public:
  explicit PointHash(double cell) : cell_(cell) {}
  bool AnyWithin(const Eigen::Vector3d& p, double radius) const {
    auto key = Key(p);
    double r2 = radius * radius;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Pack(key[0] + dx, key[1] + dy, key[2] + dz));
          if (it == cells_.end()) continue;
          for (const auto& q : it->second)
            if ((q - p).squaredNorm() < r2) return true;
        }
    return false;
  }
  void Insert(const Eigen::Vector3d& p) {
    auto key = Key(p);
    cells_[Pack(key[0], key[1], key[2])].push_back(p);
  }

 private:
  std::array<int64_t, 3> Key(const Eigen::Vector3d& p) const {
    return {int64_t(std::floor(p.x() / cell_)), int64_t(std::floor(p.y() / cell_)),
            int64_t(std::floor(p.z() / cell_))};
  }
  static uint64_t Pack(int64_t x, int64_t y, int64_t z) {
    return (uint64_t(x & 0x1FFFFF) << 42) | (uint64_t(y & 0x1FFFFF) << 21) | uint64_t(z & 0x1FFFFF);
  }
  double cell_;
  std::unordered_map<uint64_t, std::vector<Eigen::Vector3d>> cells_;
};

struct Candidate {
  Eigen::Vector3d position;
  uint64_t slot;      // sample · (1 + orbit_layers) + layer: the deterministic identity
  uint64_t priority;  // hash of slot: a fixed pseudo-random thinning order
};

// Dart throwing in priority order; `inside` is evaluated lazily, only for points that would
// be accepted. Returns the indices (into cands) kept.
std::vector<size_t> Thin(const std::vector<Candidate>& cands, const std::vector<size_t>& order,
                         double spacing, std::vector<int8_t>* inside_cache,
                         const RayScene& scene) {
  PointHash hash(std::max(spacing, 1e-3));
  std::vector<size_t> kept;
  for (size_t idx : order) {
    const Eigen::Vector3d& p = cands[idx].position;
    if (spacing > 0 && hash.AnyWithin(p, spacing)) continue;
    int8_t& in = (*inside_cache)[idx];
    if (in < 0) in = scene.Inside(p) ? 1 : 0;
    if (in) continue;
    hash.Insert(p);
    kept.push_back(idx);
  }
  return kept;
}

// Counts the poses that see a sample, with visibility's default rules (SPEC §2.3: distance
// window, incidence, frame with margin, one occlusion ray), stopping at `cap`.
class PoseCounter {
 public:
  PoseCounter(const ViewpointsData& vp, const RayScene& scene, double min_d, double max_d,
              double max_incidence_deg, double margin)
      : scene_(scene), min_d_(min_d), max_d_(max_d), cos_inc_(std::cos(max_incidence_deg * kDeg)) {
    tan_h_ = (1 - margin) * std::tan(vp.camera.hfov_deg() * kDeg / 2);
    tan_v_ = (1 - margin) * std::tan(vp.camera.vfov_deg() * kDeg / 2);
    for (size_t a = 0; a < vp.num_directions(); ++a) {
      Eigen::Vector3d d(vp.directions[3 * a], vp.directions[3 * a + 1], vp.directions[3 * a + 2]);
      d.normalize();
      Eigen::Vector3d r = d.cross(Eigen::Vector3d::UnitZ());
      if (r.norm() < 1e-6) {
        double y = vp.yaw_deg[a] * kDeg;
        r = Eigen::Vector3d(std::sin(y), -std::cos(y), 0);
      }
      r.normalize();
      d_.push_back(d), r_.push_back(r), u_.push_back(r.cross(d));
    }
  }
  void Insert(const Eigen::Vector3d& p) {
    cells_[Key(p)].push_back(uint32_t(positions_.size()));
    positions_.push_back(p);
  }
  void Reset(const ViewpointsData& vp) {
    cells_.clear();
    positions_.clear();
    for (size_t k = 0; k < vp.num_viewpoints(); ++k) {
      Eigen::Vector3d p(vp.positions[3 * k], vp.positions[3 * k + 1], vp.positions[3 * k + 2]);
      positions_.push_back(p);
      cells_[Key(p)].push_back(uint32_t(k));
    }
  }
  // Poses in frame of v for a sample at (w, n), ignoring occlusion; 0 outside window/incidence.
  int FramePoses(const Eigen::Vector3d& w, const Eigen::Vector3d& n, const Eigen::Vector3d& v) const {
    Eigen::Vector3d t = v - w;
    double dist = t.norm();
    if (dist < min_d_ || dist > max_d_ || dist <= 0) return 0;
    if (n.dot(t) / dist < cos_inc_) return 0;
    Eigen::Vector3d q = -t;
    int count = 0;
    for (size_t a = 0; a < d_.size(); ++a) {
      double dq = d_[a].dot(q);
      if (dq > 0 && std::abs(r_[a].dot(q)) <= tan_h_ * dq && std::abs(u_[a].dot(q)) <= tan_v_ * dq) ++count;
    }
    return count;
  }
  bool Sees(const Eigen::Vector3d& w, const Eigen::Vector3d& n, const Eigen::Vector3d& v) const {
    if (FramePoses(w, n, v) == 0) return false;
    Eigen::Vector3d o = w + kEpsilonM * n;
    return !scene_.Occluded(o, v - o, 0.0, 1.0);
  }
  int Count(const SurfaceData& s, uint32_t l, int cap) const {
    Eigen::Vector3d w(s.points[3 * l], s.points[3 * l + 1], s.points[3 * l + 2]);
    Eigen::Vector3d n(s.normals[3 * l], s.normals[3 * l + 1], s.normals[3 * l + 2]);
    if (n.norm() < 0.5) return 0;
    n.normalize();
    auto key = Key(w);
    int count = 0;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(std::array<int64_t, 3>{key[0] + dx, key[1] + dy, key[2] + dz});
          if (it == cells_.end()) continue;
          for (uint32_t k : it->second) {
            int poses = FramePoses(w, n, positions_[k]);
            if (poses == 0) continue;
            Eigen::Vector3d o = w + kEpsilonM * n;
            if (scene_.Occluded(o, positions_[k] - o, 0.0, 1.0)) continue;
            count += poses;
            if (count >= cap) return count;
          }
        }
    return count;
  }

 private:
  std::array<int64_t, 3> Key(const Eigen::Vector3d& p) const {
    return {int64_t(std::floor(p.x() / max_d_)), int64_t(std::floor(p.y() / max_d_)),
            int64_t(std::floor(p.z() / max_d_))};
  }
  const RayScene& scene_;
  double min_d_, max_d_, cos_inc_, tan_h_ = 0, tan_v_ = 0;
  std::vector<Eigen::Vector3d> d_, r_, u_, positions_;
  std::map<std::array<int64_t, 3>, std::vector<uint32_t>> cells_;
};

// Up to this many repair positions per sample from the whole-window search.
constexpr int kWindowSlots = 8;
// The cone search (the repair's last step): spiral directions over the incidence cone, metres
// between the points tried along a ray, free points kept per sample, and the least distance of
// a cone position to a viewpoint already placed (a near-duplicate guard, not a spacing rule).
constexpr int kConeDirections = 2400;
constexpr double kConeStepM = 1.0;
constexpr int kConeSlots = 32;
constexpr double kConeMinGapM = 1.0;

// What the cone search found for one sample still under min_views.
struct ConeResult {
  FreeCone cone;
  std::vector<Eigen::Vector3d> positions;  // their first free points (<= kConeSlots)
};

struct WindowSearch {
  std::vector<Eigen::Vector3d> positions; // safe positions that see the sample (<= kWindowSlots)
};

// The whole-window search of the coverage repair (docs/viewpoints-visibility.md): positions
// w + s·dir for every distance s of `distances` (the visibility window) and every direction
// of the incidence cone (tilts 0, 10, ..., 60, 69 degrees off the normal, 12 azimuths). Safe:
// inside the altitude band and `clearance_ok`; seeing: framed by some direction, unoccluded,
// and not inside a closed part. Stops after kWindowSlots seeing positions.
template <typename GroundT, typename ClearanceT, typename CounterT>
WindowSearch SearchWindow(const Eigen::Vector3d& w, const Eigen::Vector3d& n,
                          const std::vector<double>& distances, const GroundT& ground,
                          double min_altitude, double max_altitude, const ClearanceT& clearance_ok,
                          const CounterT& counter, const RayScene& scene) {
  WindowSearch res;
  const TangentFrame frame(n);
  const Eigen::Vector3d &side = frame.t1, &side2 = frame.t2;
  const double tilts[8] = {0, 10, 20, 30, 40, 50, 60, 69};
  for (double s : distances)
    for (double tilt : tilts)
      for (int a = 0; a < (tilt == 0 ? 1 : 12); ++a) {
        double t = tilt * kDeg, az = (a * 30 + (int(tilt) / 10 % 2) * 15) * kDeg;
        Eigen::Vector3d dir =
            std::cos(t) * n + std::sin(t) * (std::cos(az) * side + std::sin(az) * side2);
        Eigen::Vector3d c = w + s * dir;
        double g = ground.At(c.x(), c.y());
        if (c.z() < g + min_altitude || c.z() > g + max_altitude) continue;
        if (!clearance_ok(c)) continue;
        if (counter.FramePoses(w, n, c) == 0) continue;
        if (!counter.Sees(w, n, c) || scene.Inside(c)) continue;
        res.positions.push_back(c);
        if (int(res.positions.size()) >= kWindowSlots) return res;
      }
  return res;
}

}  // namespace

double ViewpointsOptions::StandoffM() const {
  // GSD [m/px] = d · sw / (f · N_w)  =>  d = GSD · f · N_w / sw.
  return target_gsd_cm / 100.0 * camera.focal_mm * double(camera.image_width) /
         camera.sensor_width_mm;
}

std::vector<double> ViewpointsOptions::UsablePitches() const {
  std::vector<double> usable;
  for (double p : pitch_deg)
    if (p >= gimbal_min_deg && p <= gimbal_max_deg) usable.push_back(p);
  return usable;
}

void ViewpointsOptions::Check() const {
  if (!(camera.sensor_width_mm > 0) || !(camera.sensor_height_mm > 0) || !(camera.focal_mm > 0))
    throw UsageError("camera: sensor_width_mm, sensor_height_mm and focal_mm must be > 0");
  if (camera.image_width < 1 || camera.image_height < 1)
    throw UsageError("camera: image_width and image_height must be >= 1 px");
  if (!(target_gsd_cm > 0)) throw UsageError("--target_gsd_cm: must be > 0");
  if (!(max_altitude > min_altitude)) {
    throw UsageError("--max_altitude: " + std::to_string(max_altitude) +
                     " must be above --min_altitude " + std::to_string(min_altitude));
  }
  if (pitch_deg.empty()) throw UsageError("--pitch_deg: expected at least one pitch");
  for (double p : pitch_deg)
    if (p < -90 || p > 90) throw UsageError("--pitch_deg: " + std::to_string(p) + " is outside [-90, 90]");
  if (yaw_count < 1) throw UsageError("--yaw_count: expected >= 1");
  if (!(gimbal_min_deg <= gimbal_max_deg)) {
    throw UsageError("--gimbal_pitch_deg: min " + std::to_string(gimbal_min_deg) + " is above max " +
                     std::to_string(gimbal_max_deg));
  }
  if (UsablePitches().empty()) {
    std::string list;
    for (double p : pitch_deg) list += (list.empty() ? "" : ", ") + Num(p);
    throw UsageError("--gimbal_pitch_deg: the gimbal range [" + Num(gimbal_min_deg) + ", " +
                     Num(gimbal_max_deg) + "] (drone profile " + drone_profile +
                     ") leaves no direction of --pitch_deg [" + list +
                     "], expected at least one pitch inside it");
  }
  long long a = (long long)UsablePitches().size() * yaw_count;
  if (a > 64) {
    throw UsageError("--pitch_deg/--yaw_count: " + std::to_string(UsablePitches().size()) +
                     " pitches x " + std::to_string(yaw_count) + " yaws = " + std::to_string(a) +
                     " directions, expected at most 64");
  }
  if (!(start.is_string() && start.get<std::string>() == "auto")) ParsePoint(start, "--start");
  if (!mandatory.is_array()) throw UsageError("--mandatory: expected [[x, y, z], ...]");
  for (const auto& p : mandatory) ParsePoint(p, "--mandatory");
  if (!homes.is_array()) throw UsageError("--homes: expected a list of [x, y, z] or {lat: .., lon: ..}");
  for (const auto& h : homes) ParseHome(h);
  ParseHomeGeoOrigin(geo_origin);
  if (max_viewpoints < 1 + (long long)mandatory.size() + (long long)homes.size())
    throw UsageError("--max_viewpoints: must leave room for the start, the mandatory points and the homes");
  double d = StandoffM();
  if (!(d > 0) || !std::isfinite(d)) throw UsageError("camera: the standoff distance is not positive");
}

void DeclareViewpointsOptions(Options& o) {
  o.AddInput("surface", "surface.h5 from viewtour-surface");
  o.AddOutput("viewpoints.h5 to write");
  o.AddDouble("sensor_width_mm", 13.2, 0.1, 200, "camera sensor width, mm");
  o.AddDouble("sensor_height_mm", 8.8, 0.1, 200, "camera sensor height, mm");
  o.AddDouble("focal_mm", 8.8, 0.1, 2000, "lens focal length, mm");
  o.AddInt("image_width", 5472, 1, 1000000, "image width, px");
  o.AddInt("image_height", 3648, 1, 1000000, "image height, px");
  o.AddDouble("target_gsd_cm", 1.0, 0.01, 1000,
              "target ground sample distance, cm/px; sets the standoff distance d_view");
  o.AddDouble("viewpoint_spacing", 12.0, 0, 10000,
              "minimum distance between generated candidate viewpoints, m");
  o.AddInt("orbit_layers", 2, 0, 4,
           "extra raised candidate layers in front of facades (elevation steps of "
           "orbit_layer_step_deg)");
  o.AddDouble("orbit_layer_step_deg", 30, 5, 85, "elevation step between orbit layers, degrees");
  o.AddDouble("safety_distance", 5.0, 0, 1000, "minimum clearance of a viewpoint to the mesh, m");
  o.AddDouble("min_altitude", 5.0, -10000, 100000, "lowest viewpoint height above ground, m");
  o.AddDouble("max_altitude", 120.0, -10000, 100000, "highest viewpoint height above ground, m");
  o.AddInt("max_viewpoints", 20000, 1, 100000000,
           "cap on the number of viewpoints (even spatial thinning)");
  o.AddJson("start", "auto", "start/home: auto (ground-level corner at takeoff_height) or [x,y,z]");
  o.AddDouble("takeoff_height", 10.0, 0, 10000, "height of start: auto and of the homes above the ground, m");
  o.AddJson("mandatory", nlohmann::json::array(), "user viewpoints [[x,y,z],...] in the local frame");
  o.AddJson("homes", nlohmann::json::array(),
            "extra takeoff/landing points besides the start: [[x,y,z] or {lat: .., lon: ..}, ...], "
            "each takeoff_height above the ground there");
  o.AddJson("geo_origin", nullptr,
            "WGS84 position of the mesh file's (0,0,0) for lat/lon homes on a mesh without crs "
            "(as export's: LAT,LON,ALT or {lat, lon, alt})");
  o.AddDoubleList("pitch_deg", {-10, -45, -80}, -90, 90, "camera pitches, degrees (negative is down)");
  o.AddInt("yaw_count", 8, 1, 64, "evenly spaced yaws per pitch (yaw 0 = +X, counter-clockwise)");
  o.AddInt("coverage_repair", 2, 0, 4,
           "rounds adding viewpoints for samples seen by fewer than 3 poses (0 = off)");
  AddDroneOptions(o, DroneUse::kViewpoints);  // profile, gimbal_pitch_deg
}

ViewpointsOptions ViewpointsOptionsFrom(const Options& o) {
  ViewpointsOptions v;
  v.camera.sensor_width_mm = o.GetDouble("sensor_width_mm");
  v.camera.sensor_height_mm = o.GetDouble("sensor_height_mm");
  v.camera.focal_mm = o.GetDouble("focal_mm");
  v.camera.image_width = o.GetInt("image_width");
  v.camera.image_height = o.GetInt("image_height");
  v.target_gsd_cm = o.GetDouble("target_gsd_cm");
  v.viewpoint_spacing = o.GetDouble("viewpoint_spacing");
  v.orbit_layers = int(o.GetInt("orbit_layers"));
  v.orbit_layer_step_deg = o.GetDouble("orbit_layer_step_deg");
  v.safety_distance = o.GetDouble("safety_distance");
  v.min_altitude = o.GetDouble("min_altitude");
  v.max_altitude = o.GetDouble("max_altitude");
  v.max_viewpoints = o.GetInt("max_viewpoints");
  v.start = o.Get("start");
  v.takeoff_height = o.GetDouble("takeoff_height");
  v.mandatory = o.Get("mandatory");
  v.homes = o.Get("homes");
  v.geo_origin = o.Get("geo_origin");
  v.pitch_deg = o.GetDoubleList("pitch_deg");
  v.yaw_count = o.GetInt("yaw_count");
  v.coverage_repair = int(o.GetInt("coverage_repair"));
  DroneParams drone = ResolveDrone(o);
  v.drone_profile = drone.profile;
  v.gimbal_min_deg = drone.gimbal_min_deg;
  v.gimbal_max_deg = drone.gimbal_max_deg;
  v.Check();
  return v;
}

void MakeDirections(const std::vector<double>& pitch_deg, long long yaw_count,
                    ViewpointsData* out) {
  out->directions.clear(), out->yaw_deg.clear(), out->pitch_deg.clear();
  for (double p : pitch_deg) {
    for (long long j = 0; j < yaw_count; ++j) {
      double y = 360.0 * double(j) / double(yaw_count);
      double pr = p * kDeg, yr = y * kDeg;
      out->directions.push_back(float(std::cos(pr) * std::cos(yr)));
      out->directions.push_back(float(std::cos(pr) * std::sin(yr)));
      out->directions.push_back(float(std::sin(pr)));
      out->yaw_deg.push_back(float(y));
      out->pitch_deg.push_back(float(p));
    }
  }
}

GroundModel::GroundModel(const SurfaceData& s, double cell_m) : cell_m_(cell_m) {
  size_t nf = s.num_faces();
  std::vector<uint8_t> use(s.num_vertices(), 0);
  if (s.face_ground.size() == nf) {
    for (size_t f = 0; f < nf; ++f)
      if (s.face_ground[f])
        for (int c = 0; c < 3; ++c) use[s.faces[3 * f + c]] = 1;
  }
  from_ground_faces_ = std::any_of(use.begin(), use.end(), [](uint8_t u) { return u != 0; });
  if (!from_ground_faces_) std::fill(use.begin(), use.end(), 1);
  double xmin = 1e300, ymin = 1e300, xmax = -1e300, ymax = -1e300;
  global_min_z_ = 1e300;
  for (size_t i = 0; i < use.size(); ++i) {
    if (!use[i]) continue;
    xmin = std::min(xmin, s.vertices[3 * i]), xmax = std::max(xmax, s.vertices[3 * i]);
    ymin = std::min(ymin, s.vertices[3 * i + 1]), ymax = std::max(ymax, s.vertices[3 * i + 1]);
    global_min_z_ = std::min(global_min_z_, s.vertices[3 * i + 2]);
  }
  if (global_min_z_ > 1e299) {  // no vertices at all
    global_min_z_ = 0, x0_ = 0, y0_ = 0, nx_ = ny_ = 1;
    cell_min_z_.assign(1, std::numeric_limits<double>::infinity());
    return;
  }
  // Keep the grid small on huge extents.
  cell_m_ = std::max(cell_m_, std::max(xmax - xmin, ymax - ymin) / 2000.0);
  x0_ = xmin, y0_ = ymin;
  nx_ = int((xmax - xmin) / cell_m_) + 1, ny_ = int((ymax - ymin) / cell_m_) + 1;
  cell_min_z_.assign(size_t(nx_) * ny_, std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < use.size(); ++i) {
    if (!use[i]) continue;
    int cx = std::min(nx_ - 1, int((s.vertices[3 * i] - x0_) / cell_m_));
    int cy = std::min(ny_ - 1, int((s.vertices[3 * i + 1] - y0_) / cell_m_));
    double& z = cell_min_z_[size_t(cy) * nx_ + cx];
    z = std::min(z, s.vertices[3 * i + 2]);
  }
}

double GroundModel::At(double x, double y) const {
  int cx = int(std::floor((x - x0_) / cell_m_)), cy = int(std::floor((y - y0_) / cell_m_));
  cx = std::clamp(cx, 0, nx_ - 1), cy = std::clamp(cy, 0, ny_ - 1);
  double best = std::numeric_limits<double>::infinity();
  int max_ring = std::max(nx_, ny_);
  for (int r = 0; r <= max_ring; ++r) {
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        if (std::max(std::abs(dx), std::abs(dy)) != r) continue;
        int gx = cx + dx, gy = cy + dy;
        if (gx < 0 || gy < 0 || gx >= nx_ || gy >= ny_) continue;
        best = std::min(best, cell_min_z_[size_t(gy) * nx_ + gx]);
      }
    }
    // The lowest point within two rings (about 2.5 cells) is the local ground.
    if (r >= 2 && std::isfinite(best)) return best;
  }
  return std::isfinite(best) ? best : global_min_z_;
}

namespace {

constexpr double kHomeMaxDistanceM = 10000;  // a home farther from the scene is a mistake
constexpr double kHomePickAboveM = 0.5;      // [x, y, z]: surfaces up to this above z count

std::vector<HomePlacement> PlaceHomesIn(const ViewpointsOptions& opt, const SurfaceData& surface,
                                        const RayScene& scene, const GroundModel& ground) {
  std::vector<HomePlacement> out;
  if (opt.homes.empty()) return out;
  const double safety = opt.safety_distance;
  const auto geo = ParseHomeGeoOrigin(opt.geo_origin);
  if (geo && !surface.crs.empty())
    spdlog::warn("surface.h5 has crs {}: --geo_origin ignored for the homes", surface.crs);
  double xmin = 0, ymin = 0, xmax = 0, ymax = 0, ztop = 0;
  if (surface.num_vertices() > 0) {
    xmin = ymin = 1e300, xmax = ymax = ztop = -1e300;
    for (size_t i = 0; i < surface.num_vertices(); ++i) {
      xmin = std::min(xmin, surface.vertices[3 * i]), xmax = std::max(xmax, surface.vertices[3 * i]);
      ymin = std::min(ymin, surface.vertices[3 * i + 1]), ymax = std::max(ymax, surface.vertices[3 * i + 1]);
      ztop = std::max(ztop, surface.vertices[3 * i + 2]);
    }
  }
  const bool tagged = surface.face_ground.size() == surface.num_faces() &&
                      std::any_of(surface.face_ground.begin(), surface.face_ground.end(),
                                  [](uint8_t g) { return g != 0; });
  for (size_t i = 0; i < opt.homes.size(); ++i) {
    const nlohmann::json& entry = opt.homes[i];
    const std::string what = "--homes[" + std::to_string(i) + "] " + entry.dump();
    HomeSpec h = ParseHome(entry);
    if (h.geographic) {
      auto xy = LocalFromLatLon(h.lat_deg, h.lon_deg, surface.crs, surface.origin, geo, what);
      h.x = xy[0], h.y = xy[1];
    }
    double dx = std::max({xmin - h.x, h.x - xmax, 0.0}), dy = std::max({ymin - h.y, h.y - ymax, 0.0});
    double off = std::hypot(dx, dy);
    if (off > kHomeMaxDistanceM) {
      char buf[160];
      std::snprintf(buf, sizeof buf, ": at local (%.1f, %.1f), %.1f km from the scene, expected a home "
                    "within %.0f km of it%s", h.x, h.y, off / 1000, kHomeMaxDistanceM / 1000,
                    h.geographic ? " (lat and lon swapped?)" : "");
      throw InputError(what + buf);
    }
    // The ground below: the first surface under the point ([x, y, z]: from just above z; lat/lon
    // and [x, y]: from above the scene, through non-ground faces when the mesh tags its ground);
    // nothing below: the ground model, as for start: auto.
    HomePlacement place;
    const bool pick_z = h.has_z && !h.geographic;
    Eigen::Vector3d o(h.x, h.y, pick_z ? h.z + kHomePickAboveM : ztop + 1.0);
    const Eigen::Vector3d down(0, 0, -1);
    RayScene::Hit hit;
    double t0 = 0;
    for (int step = 0; step < 10000 && scene.Intersect(o, down, t0, 1e7, &hit); ++step) {
      if (pick_z || !tagged || surface.face_ground[hit.face]) {
        place.ground_z = o.z() - hit.t, place.ground_from_ray = true;
        break;
      }
      t0 = hit.t + 1e-3;  // a roof over the lat/lon: look for the terrain below it
    }
    if (!place.ground_from_ray) place.ground_z = ground.At(h.x, h.y);
    place.position = Eigen::Vector3d(h.x, h.y, place.ground_z + opt.takeoff_height);
    char at[120];
    std::snprintf(at, sizeof at, ": placed at local (%.2f, %.2f, %.2f), %.1f m above the ground",
                  place.position.x(), place.position.y(), place.position.z(), opt.takeoff_height);
    if (scene.Inside(place.position)) {
      throw InputError(what + at + ", is inside the mesh, expected a takeoff point outside the buildings");
    }
    double d = safety > 0 ? scene.Distance(place.position, safety) : safety;
    if (d < safety) {
      char buf[120];
      std::snprintf(buf, sizeof buf, ", is %.2f m from the mesh, expected at least safety_distance %.2f m",
                    d, safety);
      throw InputError(what + at + buf);
    }
    out.push_back(place);
  }
  return out;
}

}  // namespace

std::vector<HomePlacement> PlaceHomes(const ViewpointsOptions& opt, const SurfaceData& surface) {
  opt.Check();
  RayScene scene(surface.vertices, surface.faces);
  GroundModel ground(surface);
  return PlaceHomesIn(opt, surface, scene, ground);
}

ViewpointsData RunViewpoints(const ViewpointsOptions& opt, const SurfaceData& surface) {
  opt.Check();
  const double d_view = opt.StandoffM();
  const double safety = opt.safety_distance;
  RayScene scene(surface.vertices, surface.faces);
  GroundModel ground(surface);
  const size_t m = surface.num_samples();
  const bool tagged = surface.face_ground.size() == surface.num_faces() &&
                      std::any_of(surface.face_ground.begin(), surface.face_ground.end(),
                                  [](uint8_t g) { return g != 0; });
  auto clearance_ok = [&](const Eigen::Vector3d& p) {
    return safety <= 0 || scene.Distance(p, safety) >= safety;
  };
  // Homes first: a bad one fails before the expensive part.
  const std::vector<HomePlacement> homes = PlaceHomesIn(opt, surface, scene, ground);
  const size_t cap = size_t(opt.max_viewpoints) - homes.size();  // room left by the homes

  // A candidate along `dir` from sample (w, n): at d_view, pulled in when something (the other
  // side of a street) is in the way, clamped into the altitude band, lifted a little when not
  // clear. False when no clear position exists.
  auto place = [&](const Eigen::Vector3d& w, const Eigen::Vector3d& n, const Eigen::Vector3d& dir,
                   Eigen::Vector3d* out_c, double standoff = -1) {
    const double d_max = standoff > 0 ? standoff : d_view;
    double s = d_max;
    RayScene::Hit hit;
    Eigen::Vector3d o = w + kEpsilonM * n;
    if (scene.Intersect(o, dir, 0, d_max + 2 * safety, &hit)) {
      s = std::min(d_max, std::max(hit.t / 2, hit.t - 2 * safety));
    }
    if (s < std::max(safety, 1e-3)) return false;
    Eigen::Vector3d c = w + s * dir;
    double g = ground.At(c.x(), c.y());
    c.z() = std::clamp(c.z(), g + opt.min_altitude, g + opt.max_altitude);
    // Not clear (terrain rising under a raised point, an eave): try a little higher.
    bool clear = clearance_ok(c);
    for (int lift = 0; lift < 4 && !clear; ++lift) {
      c.z() += std::max(safety, 1.0) / 2;
      if (c.z() > g + opt.max_altitude) break;
      clear = clearance_ok(c);
    }
    if (!clear) return false;
    *out_c = c;
    return true;
  };

  // 1. One candidate slot per (sample, layer); layer 0 along the normal, layers j >= 1 raised
  //    by j · step in elevation (façade samples only).
  const int layers = 1 + opt.orbit_layers;
  std::vector<uint8_t> valid(m * layers, 0);
  std::vector<Eigen::Vector3d> pos(m * layers);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m, 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t l = r.begin(); l != r.end(); ++l) {
      if (tagged && surface.face_ground[surface.sample_face[l]]) continue;
      Eigen::Vector3d w(surface.points[3 * l], surface.points[3 * l + 1], surface.points[3 * l + 2]);
      Eigen::Vector3d n(surface.normals[3 * l], surface.normals[3 * l + 1], surface.normals[3 * l + 2]);
      if (n.norm() < 0.5) continue;
      n.normalize();
      Eigen::Vector3d nh(n.x(), n.y(), 0);
      bool facade = std::abs(n.z()) < 0.5 && nh.norm() > 1e-6;
      if (facade) nh.normalize();
      for (int j = 0; j < layers; ++j) {
        if (j > 0 && !facade) break;
        Eigen::Vector3d dir = n;
        if (j > 0) {
          double phi = std::min(85.0, j * opt.orbit_layer_step_deg) * kDeg;
          dir = std::cos(phi) * nh + std::sin(phi) * Eigen::Vector3d::UnitZ();
        }
        Eigen::Vector3d c;
        if (!place(w, n, dir, &c)) continue;
        pos[l * layers + j] = c;
        valid[l * layers + j] = 1;
      }
    }
  });
  std::vector<Candidate> cands;
  for (size_t i = 0; i < valid.size(); ++i) {
    if (valid[i]) cands.push_back({pos[i], uint64_t(i), SplitMix64(uint64_t(i))});
  }
  std::vector<size_t> order(cands.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return cands[a].priority != cands[b].priority ? cands[a].priority < cands[b].priority
                                                  : cands[a].slot < cands[b].slot;
  });

  // 2. Start and mandatory points.
  ViewpointsData out;
  out.camera = opt.camera;
  const std::vector<double> pitches = opt.UsablePitches();
  if (pitches.size() < opt.pitch_deg.size()) {
    std::string dropped;
    for (double p : opt.pitch_deg)
      if (std::find(pitches.begin(), pitches.end(), p) == pitches.end())
        dropped += (dropped.empty() ? "" : ", ") + Num(p);
    spdlog::warn("pitch_deg: {} outside the gimbal range [{}, {}] of drone {}: no direction made there",
                 dropped, opt.gimbal_min_deg, opt.gimbal_max_deg, opt.drone_profile);
  }
  MakeDirections(pitches, opt.yaw_count, &out);
  auto push = [&](const Eigen::Vector3d& p) {
    out.positions.insert(out.positions.end(), {p.x(), p.y(), p.z()});
  };
  Eigen::Vector3d start;
  if (opt.start.is_string()) {
    double xmin = 0, ymin = 0;
    if (surface.num_vertices() > 0) {
      xmin = ymin = 1e300;
      for (size_t i = 0; i < surface.num_vertices(); ++i) {
        xmin = std::min(xmin, surface.vertices[3 * i]);
        ymin = std::min(ymin, surface.vertices[3 * i + 1]);
      }
    }
    // The bbox corner moved outwards (diagonally) until it is clear of the mesh.
    Eigen::Vector3d step(-std::max(safety, 1.0) / std::sqrt(2.0), -std::max(safety, 1.0) / std::sqrt(2.0), 0);
    Eigen::Vector3d p(xmin, ymin, 0);
    bool found = false;
    for (int i = 1; i <= 100 && !found; ++i) {
      p = Eigen::Vector3d(xmin, ymin, 0) + double(i) * step;
      p.z() = ground.At(p.x(), p.y()) + opt.takeoff_height;
      found = clearance_ok(p) && !scene.Inside(p);
    }
    if (!found) throw Error("start: auto: found no clear point near the scene's corner; give --start [x,y,z]");
    start = p;
  } else {
    auto s = ParsePoint(opt.start, "--start");
    start = Eigen::Vector3d(s[0], s[1], s[2]);
    if (scene.Inside(start)) throw UsageError("--start: " + opt.start.dump() + " is inside the mesh");
    if (!clearance_ok(start)) {
      spdlog::warn("--start {} is closer than safety_distance {} m to the mesh", opt.start.dump(), safety);
    }
  }
  push(start);
  out.mandatory.push_back(0);
  for (const auto& mj : opt.mandatory) {
    auto q = ParsePoint(mj, "--mandatory");
    Eigen::Vector3d p(q[0], q[1], q[2]);
    if (scene.Inside(p)) throw UsageError("--mandatory: " + mj.dump() + " is inside the mesh");
    double d = scene.Distance(p, safety);
    if (d < safety) {
      throw UsageError("--mandatory: " + mj.dump() + " is " + std::to_string(d) +
                       " m from the mesh, expected at least safety_distance " + std::to_string(safety));
    }
    out.mandatory.push_back(uint32_t(out.num_viewpoints()));
    push(p);
  }

  // 3. Thin to the spacing; widen it until the cap holds (even thinning, no truncation).
  std::vector<int8_t> inside_cache(cands.size(), -1);
  size_t room = cap - out.num_viewpoints();
  double spacing = opt.viewpoint_spacing;
  std::vector<size_t> kept = Thin(cands, order, spacing, &inside_cache, scene);
  int widenings = 0;
  while (kept.size() > room) {
    double factor = std::max(1.02, std::sqrt(double(kept.size()) / double(room)) * 1.01);
    spacing = std::max(spacing * factor, 0.1);
    kept = Thin(cands, kept, spacing, &inside_cache, scene);  // kept keeps priority order
    ++widenings;
  }
  std::sort(kept.begin(), kept.end());  // by slot: deterministic, sample order
  for (size_t idx : kept) push(cands[idx].position);

  // 4. Coverage repair: count each sample's poses against V with visibility's default rules;
  //    for samples below min_views, add extra candidates around their normal that see them.
  size_t repaired = 0, under_before = 0, under_after = 0;
  std::vector<uint8_t> window_tried;  // per target of a round: the whole-window search ran
  size_t window_searched = 0, window_found = 0;
  // The whole distance window of visibility's defaults, [safety, 2 d_view], near the standoff
  // first (docs/viewpoints-visibility.md "Samples no one sees").
  std::vector<double> window_distances;
  for (double d : {d_view, 0.5 * d_view, 1.5 * d_view, 1.98 * d_view, 3 * safety, 2 * safety,
                   1.25 * safety}) {
    if (d < 1.05 * safety || d > 1.99 * d_view) continue;
    bool dup = false;
    for (double e : window_distances) dup |= std::abs(e - d) < 0.05 * d;
    if (!dup) window_distances.push_back(d);
  }
  size_t cone_searched = 0, cone_found = 0, cone_added = 0;
  // Per sample: ground samples are no target; the rest observed unless the repair leaves them.
  std::vector<uint8_t> unseen(m, uint8_t(UnseenReason::kObserved));
  if (tagged)
    for (size_t l = 0; l < m; ++l)
      if (surface.face_ground[surface.sample_face[l]]) unseen[l] = uint8_t(UnseenReason::kGround);
  if (opt.coverage_repair > 0 && m > 0) {
    PoseCounter counter(out, scene, safety, 2 * d_view, 70.0, 0.05);
    std::vector<uint32_t> targets;
    for (size_t l = 0; l < m; ++l)
      if (!(tagged && surface.face_ground[surface.sample_face[l]])) targets.push_back(uint32_t(l));
    PointHash all(std::max(opt.viewpoint_spacing, 1.0));
    for (size_t k = 0; k < out.num_viewpoints(); ++k)
      all.Insert(Eigen::Vector3d(out.positions[3 * k], out.positions[3 * k + 1], out.positions[3 * k + 2]));
    for (int round = 0; round < opt.coverage_repair; ++round) {
      counter.Reset(out);
      std::vector<int> have_all(targets.size(), 0);
      tbb::parallel_for(tbb::blocked_range<size_t>(0, targets.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) have_all[i] = counter.Count(surface, targets[i], kMinViews);
      });
      std::vector<uint32_t> next;
      std::vector<int> have;
      for (size_t i = 0; i < targets.size(); ++i)
        if (have_all[i] < kMinViews) next.push_back(targets[i]), have.push_back(have_all[i]);
      targets.swap(next);
      if (round == 0) under_before = targets.size();
      if (targets.empty()) break;
      // Repair candidates per under-observed sample, computed in parallel into fixed slots:
      // 25 around the normal, then up to kWindowSlots from the whole-window search.
      const int kSlots = 25 + kWindowSlots;
      std::vector<Eigen::Vector3d> rpos(targets.size() * kSlots);
      std::vector<uint8_t> rvalid(targets.size() * kSlots, 0);
      window_tried.assign(targets.size(), 0);
      tbb::parallel_for(tbb::blocked_range<size_t>(0, targets.size(), 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
          uint32_t l = targets[i];
          Eigen::Vector3d w(surface.points[3 * l], surface.points[3 * l + 1], surface.points[3 * l + 2]);
          Eigen::Vector3d n(surface.normals[3 * l], surface.normals[3 * l + 1], surface.normals[3 * l + 2]);
          if (n.norm() < 0.5) continue;
          n.normalize();
          Eigen::Vector3d nh(n.x(), n.y(), 0);
          if (nh.norm() < 1e-6) nh = Eigen::Vector3d::UnitX();
          nh.normalize();
          const TangentFrame frame(n);
          const double elev[5] = {0, 20, 40, 55, 68}, az[5] = {0, -30, 30, -60, 60};
          for (int e = 0; e < 5; ++e)
            for (int a = 0; a < 5; ++a) {
              Eigen::Vector3d dir;
              if (std::abs(n.z()) < 0.5) {  // façade: rotate the horizontal normal, then raise
                double ca = std::cos(az[a] * kDeg), sa = std::sin(az[a] * kDeg);
                Eigen::Vector3d h(ca * nh.x() - sa * nh.y(), sa * nh.x() + ca * nh.y(), 0);
                dir = std::cos(elev[e] * kDeg) * h + std::sin(elev[e] * kDeg) * Eigen::Vector3d::UnitZ();
              } else {  // roof: tilt the normal by 0..58 deg towards five azimuths
                double tilt = elev[e] * 0.85 * kDeg, ang = (a * 72 + e * 30) * kDeg;
                dir = std::cos(tilt) * n + std::sin(tilt) * (std::cos(ang) * frame.t1 + std::sin(ang) * frame.t2);
              }
              if (n.dot(dir) < std::cos(68 * kDeg)) continue;
              // The standoff, else closer ones (3x, 2x the safety distance) in tight spaces.
              Eigen::Vector3d c;
              bool ok = false;
              for (double standoff : {d_view, 3 * safety, 2 * safety}) {
                if (standoff > d_view || standoff < safety) continue;
                ok = place(w, n, dir, &c, standoff) && counter.Sees(w, n, c);
                if (ok) break;
              }
              if (!ok) continue;
              rpos[i * kSlots + e * 5 + a] = c;
              rvalid[i * kSlots + e * 5 + a] = 1;
            }
          // Too few seeing slots: search the whole distance window and incidence cone.
          int valid_slots = 0;
          for (int j = 0; j < 25; ++j) valid_slots += rvalid[i * kSlots + j];
          if (valid_slots >= kMinViews - have[i]) continue;
          window_tried[i] = 1;
          WindowSearch found = SearchWindow(w, n, window_distances, ground, opt.min_altitude,
                                            opt.max_altitude, clearance_ok, counter, scene);
          for (size_t j = 0; j < found.positions.size(); ++j) {
            rpos[i * kSlots + 25 + j] = found.positions[j];
            rvalid[i * kSlots + 25 + j] = 1;
          }
        }
      });
      for (size_t i = 0; i < targets.size(); ++i) {
        window_searched += window_tried[i];
        bool any = false;
        for (int j = 25; j < kSlots; ++j) any |= rvalid[i * kSlots + j] != 0;
        window_found += any;
      }
      // Sequentially, in a fixed pseudo-random order of the samples: add a sample's repair
      // candidates (dart throwing, spacing halved each round) until it has min_views poses,
      // counting the poses that viewpoints added in this round already give it.
      double rspacing = opt.viewpoint_spacing / double(2 << round);
      std::vector<size_t> sorder(targets.size());
      std::iota(sorder.begin(), sorder.end(), 0);
      std::sort(sorder.begin(), sorder.end(), [&](size_t a, size_t b) {
        uint64_t ha = SplitMix64(targets[a] ^ 0x5555), hb = SplitMix64(targets[b] ^ 0x5555);
        return ha != hb ? ha < hb : a < b;
      });
      ViewpointsData none = out;
      none.positions.clear();
      PoseCounter added(out, scene, safety, 2 * d_view, 70.0, 0.05);
      added.Reset(none);
      for (size_t i : sorder) {
        if (out.num_viewpoints() >= cap) break;
        const uint32_t l = targets[i];
        int count = have[i] + added.Count(surface, l, kMinViews);
        if (count >= kMinViews) continue;
        Eigen::Vector3d w(surface.points[3 * l], surface.points[3 * l + 1], surface.points[3 * l + 2]);
        Eigen::Vector3d n(surface.normals[3 * l], surface.normals[3 * l + 1], surface.normals[3 * l + 2]);
        n.normalize();
        for (int j = 0; j < kSlots && count < kMinViews; ++j) {
          if (!rvalid[i * kSlots + j]) continue;
          const Eigen::Vector3d& c = rpos[i * kSlots + j];
          if (all.AnyWithin(c, rspacing)) continue;
          if (scene.Inside(c)) continue;
          all.Insert(c);
          added.Insert(c);
          push(c);
          ++repaired;
          count += counter.FramePoses(w, n, c);  // Sees() was checked when it was made
        }
      }
    }
    // 4b. Cone search (docs/viewpoints-visibility.md "Samples no one sees"): every sample still
    //     under min_views after the rounds is searched over kConeDirections directions of its
    //     incidence cone (common/free_cone.h: a point of the window, in the altitude band,
    //     safety_distance clear, outside every closed part, with a free line of sight); the
    //     free points framed by some camera direction become its last repair candidates, added
    //     with only a near-duplicate guard. What stays under min_views is classified by the
    //     same search, one reason per sample (UnseenReason).
    counter.Reset(out);
    std::vector<int> have_now(targets.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, targets.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) have_now[i] = counter.Count(surface, targets[i], kMinViews);
    });
    std::vector<size_t> left;
    for (size_t i = 0; i < targets.size(); ++i)
      if (have_now[i] < kMinViews) left.push_back(i);
    FreeConeOptions copt;
    copt.near = safety, copt.far = 2 * d_view, copt.safety = safety;
    copt.min_altitude = opt.min_altitude, copt.max_altitude = opt.max_altitude;
    copt.max_incidence_deg = 70.0, copt.directions = kConeDirections;
    copt.offset = kEpsilonM, copt.step = kConeStepM;
    auto ground_at = [&](double x, double y) { return ground.At(x, y); };
    std::vector<ConeResult> cone(left.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, left.size(), 4), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t k = r.begin(); k != r.end(); ++k) {
        const uint32_t l = targets[left[k]];
        Eigen::Vector3d w(surface.points[3 * l], surface.points[3 * l + 1], surface.points[3 * l + 2]);
        Eigen::Vector3d n(surface.normals[3 * l], surface.normals[3 * l + 1], surface.normals[3 * l + 2]);
        if (n.norm() < 0.5) continue;
        n.normalize();
        ConeResult& res = cone[k];
        res.cone = MeasureFreeCone(scene, w, n, ground_at, copt,
                                   [&](const Eigen::Vector3d&, const Eigen::Vector3d& p) {
                                     // One framing test per direction: along a ray the sample
                                     // is seen from the same side, only the distance changes.
                                     if (counter.FramePoses(w, n, p) == 0) return true;
                                     res.positions.push_back(p);
                                     return int(res.positions.size()) < kConeSlots;
                                   });
      }
    });
    std::vector<uint8_t> spacing_hit(left.size(), 0), cone_placed(left.size(), 0);
    {
      ViewpointsData none = out;
      none.positions.clear();
      PoseCounter added(out, scene, safety, 2 * d_view, 70.0, 0.05);
      added.Reset(none);
      std::vector<size_t> korder(left.size());
      std::iota(korder.begin(), korder.end(), 0);
      std::sort(korder.begin(), korder.end(), [&](size_t a, size_t b) {
        uint64_t ha = SplitMix64(targets[left[a]] ^ 0xC0DE), hb = SplitMix64(targets[left[b]] ^ 0xC0DE);
        return ha != hb ? ha < hb : a < b;
      });
      for (size_t k : korder) {
        if (out.num_viewpoints() >= cap) break;
        const uint32_t l = targets[left[k]];
        int count = have_now[left[k]] + added.Count(surface, l, kMinViews);
        if (count >= kMinViews || cone[k].positions.empty()) continue;
        Eigen::Vector3d w(surface.points[3 * l], surface.points[3 * l + 1], surface.points[3 * l + 2]);
        Eigen::Vector3d n(surface.normals[3 * l], surface.normals[3 * l + 1], surface.normals[3 * l + 2]);
        n.normalize();
        auto add = [&](const Eigen::Vector3d& c) {
          all.Insert(c);
          added.Insert(c);
          push(c);
          ++repaired, ++cone_added;
          cone_placed[k] = 1;
          count += counter.FramePoses(w, n, c);
        };
        for (const Eigen::Vector3d& c : cone[k].positions) {
          if (count >= kMinViews || out.num_viewpoints() >= cap) break;
          if (all.AnyWithin(c, kConeMinGapM)) {
            spacing_hit[k] = 1;
            continue;
          }
          add(c);
        }
        // Seen through a sliver only: more positions along the same free lines of sight, 2 m
        // apart, out to the end of the window (poses along one line have no baseline to each
        // other, but each is a pose of SPEC 2.3 that sees the sample).
        for (const Eigen::Vector3d& p : cone[k].positions) {
          const Eigen::Vector3d dir = (p - w).normalized();
          for (double t = 2; count < kMinViews && out.num_viewpoints() < cap; t += 2) {
            const Eigen::Vector3d c = p + t * dir;
            if ((c - w).norm() > 2 * d_view) break;
            const double g = ground.At(c.x(), c.y());
            if (c.z() < g + opt.min_altitude || c.z() > g + opt.max_altitude) continue;
            if (!clearance_ok(c) || all.AnyWithin(c, kConeMinGapM) || !counter.Sees(w, n, c) || scene.Inside(c)) continue;
            add(c);
          }
          if (count >= kMinViews) break;
        }
      }
    }
    // Final count and the reason of what stays under min_views.
    counter.Reset(out);
    std::vector<uint8_t> under(left.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, left.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t k = r.begin(); k != r.end(); ++k) under[k] = counter.Count(surface, targets[left[k]], kMinViews) < kMinViews;
    });
    cone_searched = left.size();
    for (size_t k = 0; k < left.size(); ++k) {
      cone_found += !cone[k].positions.empty();
      if (!under[k]) continue;
      ++under_after;
      const FreeCone& c = cone[k].cone;
      UnseenReason why = UnseenReason::kOther;
      if (c.directions == 0) why = UnseenReason::kOther;  // no usable normal
      else if (c.free == 0) why = HiddenReason(c);
      else if (cone[k].positions.empty()) why = UnseenReason::kNotFramed;  // none framed
      else if (out.num_viewpoints() >= cap) why = UnseenReason::kCap;
      else if (spacing_hit[k] && !cone_placed[k]) why = UnseenReason::kSpacing;
      else why = UnseenReason::kSliver;
      unseen[targets[left[k]]] = uint8_t(why);
    }
  }

  // 5. Homes (SPEC 2.7): appended last, after the repair (they take no photos, so they must not
  //    count as seeing samples); not mandatory.
  out.homes.assign(1, 0);
  for (size_t i = 0; i < homes.size(); ++i) {
    out.homes.push_back(uint32_t(out.num_viewpoints()));
    const Eigen::Vector3d& p = homes[i].position;
    spdlog::info("home {} (viewpoint {}): local ({:.2f}, {:.2f}, {:.2f}), ground {:.2f} m ({})", i + 1,
                 out.homes.back(), p.x(), p.y(), p.z(), homes[i].ground_z,
                 homes[i].ground_from_ray ? "surface below" : "ground model");
    push(p);
  }

  out.stats["d_view_m"] = d_view;
  out.stats["homes"] = double(out.homes.size());
  out.stats["safety_distance"] = safety;
  out.stats["min_altitude"] = opt.min_altitude;
  out.stats["max_altitude"] = opt.max_altitude;
  out.stats["num_candidates_clear"] = double(cands.size());
  out.stats["num_viewpoints"] = double(out.num_viewpoints());
  out.stats["viewpoint_spacing_used"] = spacing;
  out.stats["spacing_widenings"] = widenings;
  out.stats["repair_viewpoints"] = double(repaired);
  out.stats["under_observed_before_repair"] = double(under_before);
  out.stats["under_observed_after_repair"] = double(under_after);
  for (int r = int(UnseenReason::kHiddenBlocked); r < kUnseenReasons; ++r)
    out.stats[std::string("left_") + UnseenReasonName(UnseenReason(r))] = 0;
  for (uint8_t r : unseen)
    if (r >= uint8_t(UnseenReason::kHiddenBlocked)) out.stats[std::string("left_") + UnseenReasonName(UnseenReason(r))] += 1;
  out.stats["repair_window_searched"] = double(window_searched);
  out.stats["repair_window_found"] = double(window_found);
  out.stats["repair_cone_searched"] = double(cone_searched);
  out.stats["repair_cone_found"] = double(cone_found);
  out.stats["repair_cone_viewpoints"] = double(cone_added);
  out.stats["ground_from_faces"] = ground.from_ground_faces() ? 1 : 0;
  out.stats["gimbal_min_deg"] = opt.gimbal_min_deg;
  out.stats["gimbal_max_deg"] = opt.gimbal_max_deg;
  out.stats["pitches_outside_gimbal"] = double(opt.pitch_deg.size() - pitches.size());
  out.stats["start_x"] = start.x(), out.stats["start_y"] = start.y(), out.stats["start_z"] = start.z();
  if (opt.coverage_repair > 0) out.unseen_reason = std::move(unseen);
  return out;
}

void RunViewpointsStage(const Options& options, const std::string& producer) {
  ViewpointsOptions opt = ViewpointsOptionsFrom(options);
  std::string surface_path = options.GetString("surface");
  std::string output = options.GetString("output");
  auto t0 = std::chrono::steady_clock::now();
  SurfaceData surface = ReadSurface(surface_path);
  ViewpointsData data = RunViewpoints(opt, surface);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  data.stats["seconds"] = RecordedSeconds(seconds);
  ArtifactHeader header;
  header.producer = producer;
  header.params = options.OutputParams();
  header.inputs = nlohmann::json::array({InputEntry("surface", surface_path)});
  WriteViewpoints(output, header, data);
  spdlog::info("{} viewpoints ({} clear candidates, spacing {:.2f} m, d_view {:.2f} m), {} directions -> {}",
               data.num_viewpoints(), data.stats["num_candidates_clear"], data.stats["viewpoint_spacing_used"],
               data.stats["d_view_m"], data.num_directions(), output);
  std::string left;
  for (int r = int(UnseenReason::kHiddenBlocked); r < kUnseenReasons; ++r) {
    const std::string key = std::string("left_") + UnseenReasonName(UnseenReason(r));
    left += std::string(left.empty() ? "" : ", ") + UnseenReasonName(UnseenReason(r)) + " " +
            std::to_string(std::llround(data.stats[key]));
  }
  spdlog::info("coverage repair: {} viewpoints added ({} samples searched over the whole window, "
               "{} found positions there; {} searched over the cone, {} found positions there, "
               "{} viewpoints added); under-observed samples {} before, {} after (left: {})",
               data.stats["repair_viewpoints"], data.stats["repair_window_searched"],
               data.stats["repair_window_found"], data.stats["repair_cone_searched"],
               data.stats["repair_cone_found"], data.stats["repair_cone_viewpoints"],
               data.stats["under_observed_before_repair"], data.stats["under_observed_after_repair"], left);
}

}  // namespace viewtour
