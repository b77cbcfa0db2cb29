#include "stages/export/export.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <spdlog/spdlog.h>

#include "common/artifact.h"
#include "common/artifacts.h"
#include "common/error.h"
#include "common/ray_scene.h"
#include "stages/export/flight.h"
#include "stages/export/writers.h"

namespace fs = std::filesystem;

namespace viewtour {

const std::vector<std::string> kExportFormats = {"csv", "qgc_plan", "qgc_wpl", "dji_kmz", "litchi",
                                                 "kml", "geojson", "ply", "report"};

bool FormatIsGeographic(const std::string& f) {
  return f == "qgc_plan" || f == "qgc_wpl" || f == "dji_kmz" || f == "litchi" || f == "kml" ||
         f == "geojson";
}

std::vector<std::string> ParseFormats(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item.empty()) continue;
    if (item == "all") {
      for (const auto& f : kExportFormats) {
        if (std::find(out.begin(), out.end(), f) == out.end()) out.push_back(f);
      }
      continue;
    }
    if (std::find(kExportFormats.begin(), kExportFormats.end(), item) == kExportFormats.end()) {
      std::string known;
      for (const auto& f : kExportFormats) known += (known.empty() ? "" : ",") + f;
      throw UsageError("--formats: unknown format '" + item + "', expected all or some of " + known);
    }
    if (std::find(out.begin(), out.end(), item) == out.end()) out.push_back(item);
  }
  if (out.empty()) throw UsageError("--formats: '" + text + "' names no format");
  // Canonical order, so the option's meaning does not depend on how it was spelled.
  std::vector<std::string> ordered;
  for (const auto& f : kExportFormats) {
    if (std::find(out.begin(), out.end(), f) != out.end()) ordered.push_back(f);
  }
  return ordered;
}

void AddExportOptions(Options& o) {
  o.AddInput("surface", "surface.h5 (mesh, samples, crs, origin)");
  o.AddInput("viewpoints", "viewpoints.h5");
  o.AddInput("graph", "graph.h5 (edges, closure paths)");
  o.AddInput("solution", "solution.h5 (tour and photos)");
  o.AddInput("visibility", "visibility.h5, optional: per-sample view counts for the report",
             false);
  o.AddOutput("output folder (written atomically; an existing folder is replaced)");
  o.AddJson("geo_origin", nullptr,
            "WGS84 position of the mesh file's own (0,0,0) for a local mesh: LAT,LON,ALT or "
            "{lat, lon, alt}; ignored when surface.h5 has a crs");
  AddDroneOptions(o, DroneUse::kExport);
  o.AddString("firmware", "px4", {"px4", "ardupilot"}, "QGroundControl firmwareType (12 | 3)");
  o.AddInt("drone", 77, 0, 100000, "DJI droneEnumValue (77 Mavic 3E series, 60 M300, 89 M350)");
  o.AddInt("drone_sub", 0, 0, 100000, "DJI droneSubEnumValue");
  o.AddInt("payload", 66, 0, 100000, "DJI payloadEnumValue (66 Mavic 3E camera)");
  o.AddDouble("rth_height_m", 0.0, 0.0, 1500.0,
              "DJI return-to-home height above takeoff (m; 0 = highest waypoint + 10, at least 20)");
  o.AddDouble("frustum_m", 4.0, 0.1, 1000.0, "depth of the camera frusta in scene.ply (m)");
  o.AddInt("max_map_points", 20000, 0, 10000000,
           "coverage map: draw each sample up to this count, else bin them into cells");
  o.AddString("formats", "all", {},
              "formats to write: all, or a comma-separated list of csv, qgc_plan, qgc_wpl, "
              "dji_kmz, litchi, kml, geojson, ply, report (summary.json is always written)");
}

ExportOptions ExportOptionsFrom(const Options& o) {
  ExportOptions e;
  const auto& geo = o.Get("geo_origin");
  if (!geo.is_null()) e.geo_origin = ParseGeoOrigin(geo.is_string() ? geo.get<std::string>() : geo.dump());
  e.drone = ResolveDrone(o);
  if (e.drone.max_mission_items == 1 || e.drone.max_mission_items == 2) {
    throw UsageError("--max_mission_items: " + std::to_string(e.drone.max_mission_items) +
                     " is too small for a mission (takeoff, one waypoint, return), expected 0 "
                     "(no limit) or at least 3");
  }
  e.firmware = o.GetString("firmware");
  e.dji_drone = o.GetInt("drone");
  e.drone_sub = o.GetInt("drone_sub");
  e.payload = o.GetInt("payload");
  // DJI aircraft and payload follow the profile unless given: the M350 class flies a Zenmuse
  // P1 (payloadEnumValue 50); other profiles keep the Mavic 3E (77, 66).
  if (e.drone.profile == "m350") {
    if (!o.IsSet("drone")) e.dji_drone = 89;
    if (!o.IsSet("payload")) e.payload = 50;
  }
  e.rth_height_m = o.GetDouble("rth_height_m");
  e.frustum_m = o.GetDouble("frustum_m");
  e.max_map_points = o.GetInt("max_map_points");
  e.formats = ParseFormats(o.GetString("formats"));
  return e;
}

namespace {

// A sibling folder that becomes `final` on Commit(); removed otherwise.
class StagingFolder {
 public:
  explicit StagingFolder(const fs::path& final) : final_(final) {
    fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (fs::exists(final_) && !fs::is_directory(final_)) {
      throw UsageError("--output " + final_.string() + " exists and is not a folder");
    }
    static std::atomic<int> counter{0};
    std::string stem = "." + final_.filename().string() + ".tmp-" + std::to_string(getpid()) +
                       "-" + std::to_string(counter++);
    temp_ = parent / stem;
    fs::remove_all(temp_, ec);
    if (!fs::create_directory(temp_, ec) || ec) {
      throw Error(temp_.string() + ": cannot create the temporary output folder (" +
                  ec.message() + ")");
    }
  }
  ~StagingFolder() {
    if (!committed_) {
      std::error_code ec;
      fs::remove_all(temp_, ec);
    }
  }
  const fs::path& path() const { return temp_; }
  void Commit() {
    std::error_code ec;
    fs::path old;
    if (fs::exists(final_)) {
      old = temp_;
      old += ".old";
      fs::rename(final_, old, ec);
      if (ec) throw Error(final_.string() + ": cannot move the old folder aside (" + ec.message() + ")");
    }
    fs::rename(temp_, final_, ec);
    if (ec) {
      if (!old.empty()) fs::rename(old, final_);
      throw Error(final_.string() + ": cannot rename the new folder into place (" + ec.message() + ")");
    }
    committed_ = true;
    if (!old.empty()) fs::remove_all(old, ec);
  }

 private:
  fs::path final_, temp_;
  bool committed_ = false;
};

long long EpochSeconds() {
  if (const char* s = std::getenv("SOURCE_DATE_EPOCH")) {
    char* end = nullptr;
    long long v = std::strtoll(s, &end, 10);
    if (end != s) return v;
  }
  return static_cast<long long>(std::time(nullptr));
}

double Round(double v, double scale) { return std::round(v * scale) / scale; }

}  // namespace

ExportResult RunExport(const ExportOptions& opt, const ExportInputs& in,
                       const nlohmann::json& params) {
  // 1. Inputs and their provenance: everything is checked before any output exists.
  {
    ArtifactReader vp_reader(in.viewpoints, "viewpoints", kSchemaMajor);
    CheckDerivedFrom(vp_reader, "surface", in.surface);
    ArtifactReader graph_reader(in.graph, "graph", kSchemaMajor);
    CheckDerivedFrom(graph_reader, "viewpoints", in.viewpoints);
    ArtifactReader sol_reader(in.solution, "solution", kSchemaMajor);
    try {
      CheckDerivedFrom(sol_reader, "viewpoints", in.viewpoints);
      CheckDerivedFrom(sol_reader, "graph", in.graph);
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()) +
                       ": the solution belongs to another instance, expected one optimised from "
                       "these viewpoints.h5 and graph.h5");
    }
    if (!in.visibility.empty()) {
      ArtifactReader vis_reader(in.visibility, "visibility", kSchemaMajor);
      CheckDerivedFrom(vis_reader, "viewpoints", in.viewpoints);
      if (!sol_reader.InputHash("visibility").empty()) {
        CheckDerivedFrom(sol_reader, "visibility", in.visibility);
      }
    }
  }
  SurfaceData surface = ReadSurface(in.surface);
  ViewpointsData viewpoints = ReadViewpoints(in.viewpoints);
  GraphData graph = ReadGraph(in.graph);
  SolutionData solution = ReadSolution(in.solution);
  VisibilityData visibility;
  const bool has_vis = !in.visibility.empty();
  if (has_vis) {
    visibility = ReadVisibility(in.visibility);
    if (visibility.num_viewpoints != viewpoints.num_viewpoints() ||
        visibility.num_directions != viewpoints.num_directions() ||
        visibility.num_samples != surface.num_samples()) {
      throw InputError(in.visibility + ": sized for " + std::to_string(visibility.num_viewpoints) +
                       " viewpoints, " + std::to_string(visibility.num_directions) +
                       " directions, " + std::to_string(visibility.num_samples) +
                       " samples, expected " + std::to_string(viewpoints.num_viewpoints()) + ", " +
                       std::to_string(viewpoints.num_directions()) + ", " +
                       std::to_string(surface.num_samples()) + " (viewpoints.h5, surface.h5)");
    }
  }
  if (viewpoints.num_viewpoints() == 0) throw InputError(in.viewpoints + ": no viewpoints");

  // 2. Geo-reference (or its absence) decides which formats can be written.
  std::optional<GeoReference> geo;
  if (!surface.crs.empty()) {
    geo.emplace(GeoReference::FromCrs(surface.crs, surface.origin, in.surface));
    if (opt.geo_origin) spdlog::warn("surface.h5 has crs {}: --geo_origin ignored", surface.crs);
  } else if (opt.geo_origin) {
    geo.emplace(GeoReference::FromGeoOrigin(*opt.geo_origin, surface.origin));
  } else {
    std::string geographic;
    for (const auto& f : opt.formats) {
      if (FormatIsGeographic(f)) geographic += (geographic.empty() ? "" : ",") + f;
    }
    if (!geographic.empty()) {
      throw UsageError(in.surface + ": the mesh is local (no crs), so the geographic formats " +
                       geographic + " need --geo_origin LAT,LON,ALT (the WGS84 position of the "
                       "mesh file's (0,0,0)), or leave them out with --formats csv,ply,report");
    }
  }

  // 3. The flight, the takeoff point of each sortie (the ground under its home) and headings.
  ExportContext ctx;
  ctx.options = &opt;
  ctx.inputs = &in;
  ctx.surface = &surface;
  ctx.viewpoints = &viewpoints;
  ctx.graph = &graph;
  ctx.solution = &solution;
  ctx.visibility = has_vis ? &visibility : nullptr;
  ctx.flight = BuildFlight(viewpoints, graph, solution, in.solution);
  ctx.epoch_s = EpochSeconds();
  Flight& flight = ctx.flight;
  const auto& drone = opt.drone;
  {
    std::optional<RayScene> scene;
    if (surface.num_faces() > 0) scene.emplace(surface.vertices, surface.faces);
    double lowest = std::numeric_limits<double>::infinity();
    for (size_t i = 2; i < surface.vertices.size(); i += 3) lowest = std::min(lowest, surface.vertices[i]);
    for (auto& s : flight.sorties) {
      const auto home = flight.waypoints[s.first_waypoint].local;
      double ground_z = home[2];
      RayScene::Hit hit;
      if (scene && scene->Intersect(Eigen::Vector3d(home[0], home[1], home[2]),
                                    Eigen::Vector3d(0, 0, -1), 0.0, 1e6, &hit)) {
        ground_z = home[2] - hit.t;
      } else if (scene) {
        // Nothing below the home: the lowest point of the mesh is the ground.
        ground_z = std::min(ground_z, lowest);
      }
      s.takeoff = {home[0], home[1], ground_z};
      if (geo) {
        Geodetic t = geo->ToWgs84(s.takeoff);
        s.takeoff_lat_deg = t.lat_deg;
        s.takeoff_lon_deg = t.lon_deg;
        s.takeoff_alt_m = t.alt_m;
      } else {
        s.takeoff_alt_m = ground_z + surface.origin[2];
      }
    }
  }
  const FlightSortie& first_sortie = flight.sorties.front();
  flight.takeoff = first_sortie.takeoff;
  const auto start = flight.waypoints.front().local;
  ctx.georeferenced = geo.has_value();
  ctx.takeoff_lat_deg = first_sortie.takeoff_lat_deg;
  ctx.takeoff_lon_deg = first_sortie.takeoff_lon_deg;
  ctx.takeoff_alt_m = first_sortie.takeoff_alt_m;
  if (geo) {
    ctx.georef_description = geo->description();
    ctx.grid_convergence_deg = geo->GridConvergenceDeg(start);
  }
  double max_height = 0;
  std::vector<double> sortie_max_height(flight.sorties.size(), 0.0);
  for (auto& w : flight.waypoints) {
    w.height_rel_m = w.local[2] - flight.sorties[w.sortie].takeoff[2];
    max_height = std::max(max_height, w.height_rel_m);
    sortie_max_height[w.sortie] = std::max(sortie_max_height[w.sortie], w.height_rel_m);
    auto heading = [&](double yaw) {
      return geo ? geo->TrueHeadingDeg(w.local, yaw) : Wrap360(90.0 - yaw);
    };
    for (auto& p : w.photos) p.heading_deg = heading(p.yaw_deg);
    w.heading_deg = w.photos.empty() ? heading(w.travel_yaw_deg) : w.photos.front().heading_deg;
    if (geo) {
      Geodetic g = geo->ToWgs84(w.local);
      w.lat_deg = g.lat_deg;
      w.lon_deg = g.lon_deg;
      w.alt_m = g.alt_m;
    } else {
      w.alt_m = w.local[2] + surface.origin[2];
    }
  }

  // 4. Figures.
  if (has_vis) {
    ctx.photo_views.assign(surface.num_samples(), 0);
    const size_t num_dirs = viewpoints.num_directions();
    for (size_t i = 0; i < solution.photo_viewpoint.size(); ++i) {
      size_t pose = solution.photo_viewpoint[i] * num_dirs + solution.photo_direction[i];
      for (uint64_t e = visibility.pose_ptr[pose]; e < visibility.pose_ptr[pose + 1]; ++e) {
        ctx.photo_views[visibility.sample[e]]++;
      }
    }
  }
  const double hover_s = static_cast<double>(flight.num_photos) * drone.photo_time_s;
  const double cruise_s = flight.path_length_m / drone.cruise_speed_m_s;
  const double tour_wh = flight.energy_j / 3600.0;
  const double hover_wh = drone.hover_power_w * hover_s / 3600.0;
  const double usable_wh = drone.battery_wh * (1.0 - drone.battery_reserve);
  // The budget per sortie: the one the solution was planned with, else the drone's (SPEC 2.7).
  const double budget_j = solution.battery_budget_j > 0 ? solution.battery_budget_j : drone.BudgetJ();
  const size_t num_sorties = flight.sorties.size();
  // Batteries: one per sortie when the plan has a budget; an unlimited single tour needs
  // ceil(energy / usable) (it cannot be flown as one mission when that is above 1).
  const long long batteries_min =
      usable_wh > 0 ? std::max(1LL, static_cast<long long>(std::ceil((tour_wh + hover_wh) / usable_wh - 1e-9)))
                    : 1LL;
  const long long batteries =
      solution.battery_budget_j > 0 ? static_cast<long long>(num_sorties) : batteries_min;
  size_t photo_stops = 0, max_photos = 0;
  for (const auto& w : flight.waypoints) {
    if (!w.photos.empty()) ++photo_stops;
    max_photos = std::max(max_photos, w.photos.size());
  }
  using nlohmann::json;
  json sol = {{"solver", solution.solver},       {"preset", solution.preset},
              {"status", solution.status},       {"seed", solution.seed},
              {"feasible", solution.feasible},   {"fitness", solution.fitness},
              {"energy_j", solution.energy_j},   {"coverage", solution.coverage},
              {"photos", solution.photos},       {"w_e", solution.w_e},
              {"w_c", solution.w_c},             {"w_p", solution.w_p},
              {"E_norm", solution.E_norm},       {"C_max", solution.C_max},
              {"P_norm", solution.P_norm},       {"seconds", RecordedSeconds(solution.seconds)},
              {"generations", solution.history.size() / 4},
              {"sorties", solution.num_sorties()},
              {"battery_budget_j", solution.battery_budget_j},
              {"hover_j_per_photo", solution.hover_j_per_photo}};
  if (solution.has_bound) {
    sol["bound"] = solution.bound;
    sol["gap"] = solution.gap;
  }
  json counts = {{"tour_viewpoints", solution.tour.size()},
                 {"legs", flight.legs.size()},
                 {"waypoints", flight.waypoints.size()},
                 {"transit_waypoints", flight.num_transit},
                 {"photos", flight.num_photos},
                 {"photo_stops", photo_stops},
                 {"max_photos_at_one_stop", max_photos},
                 {"sorties", num_sorties},
                 {"viewpoints", viewpoints.num_viewpoints()},
                 {"directions", viewpoints.num_directions()},
                 {"samples", surface.num_samples()},
                 {"mesh_faces", surface.num_faces()}};
  json fl = {{"length_m", Round(flight.path_length_m, 1000)},
             {"graph_length_m", Round(flight.graph_length_m, 1000)},
             {"energy_j", Round(flight.energy_j, 1000)},
             {"energy_wh", Round(tour_wh, 1000)},
             {"hover_energy_wh", Round(hover_wh, 1000)},
             {"total_energy_wh", Round(tour_wh + hover_wh, 1000)},
             {"speed_m_s", drone.cruise_speed_m_s},
             {"cruise_speed_m_s", drone.cruise_speed_m_s},
             {"photo_time_s", drone.photo_time_s},
             {"hover_power_w", drone.hover_power_w},
             {"cruise_time_s", Round(cruise_s, 10)},
             {"hover_time_s", Round(hover_s, 10)},
             {"flight_time_s", Round(cruise_s + hover_s, 10)},
             {"flight_time_min", Round((cruise_s + hover_s) / 60.0, 100)},
             {"profile", drone.profile},
             {"battery_wh", drone.battery_wh},
             {"battery_reserve", drone.battery_reserve},
             {"budget_j", Round(budget_j, 1000)},
             {"budget_wh", Round(budget_j / 3600.0, 1000)},
             {"max_mission_items", drone.max_mission_items},
             {"batteries", batteries},
             {"batteries_min", batteries_min},
             {"sorties", num_sorties},
             {"legs", flight.legs_are_paths ? "cheapest paths from and to the homes"
                                            : "graph edges from and to the home"},
             {"max_height_above_takeoff_m", Round(max_height, 100)}};
  // One entry per sortie (docs/export.md, "summary.json sorties"); the files are added below.
  json sorties = json::array();
  double total_s = 0, max_battery_share = 0, max_budget_share = 0;
  size_t over_budget = 0;
  for (size_t k = 0; k < num_sorties; ++k) {
    const FlightSortie& s = flight.sorties[k];
    const double s_hover_s = static_cast<double>(s.photos) * drone.photo_time_s;
    const double s_cruise_s = s.path_length_m / drone.cruise_speed_m_s;
    const double s_hover_j = drone.hover_power_w * s_hover_s;
    const double s_energy_j = s.energy_j + s_hover_j;
    const auto& home = flight.waypoints[s.first_waypoint].local;
    json e = {{"sortie", k + 1},
              {"home", s.home_index},
              {"home_viewpoint", s.home},
              {"home_local", {Round(home[0], 1000), Round(home[1], 1000), Round(home[2], 1000)}},
              {"takeoff_local", {Round(s.takeoff[0], 1000), Round(s.takeoff[1], 1000),
                                 Round(s.takeoff[2], 1000)}},
              {"takeoff_alt_m", Round(s.takeoff_alt_m, 1000)},
              {"stops", s.stops},
              {"photos", s.photos},
              {"waypoints", s.end_waypoint - s.first_waypoint},
              {"transit_waypoints", s.transit},
              {"first_waypoint", s.first_waypoint},
              {"last_waypoint", s.end_waypoint - 1},
              {"length_m", Round(s.path_length_m, 1000)},
              {"graph_length_m", Round(s.graph_length_m, 1000)},
              {"legs_energy_j", Round(s.energy_j, 1000)},
              {"out_leg_energy_j", Round(s.out_energy_j, 1000)},
              {"back_leg_energy_j", Round(s.back_energy_j, 1000)},
              {"hover_energy_j", Round(s_hover_j, 1000)},
              {"energy_j", Round(s_energy_j, 1000)},
              {"energy_wh", Round(s_energy_j / 3600.0, 1000)},
              {"cruise_time_s", Round(s_cruise_s, 10)},
              {"hover_time_s", Round(s_hover_s, 10)},
              {"flight_time_s", Round(s_cruise_s + s_hover_s, 10)},
              {"flight_time_min", Round((s_cruise_s + s_hover_s) / 60.0, 100)},
              {"max_height_above_takeoff_m", Round(sortie_max_height[k], 100)}};
    if (geo) {
      e["home_lat_deg"] = Round(s.takeoff_lat_deg, 1e9);
      e["home_lon_deg"] = Round(s.takeoff_lon_deg, 1e9);
    } else {
      e["home_lat_deg"] = nullptr;
      e["home_lon_deg"] = nullptr;
    }
    if (drone.battery_wh > 0) {
      double share = s_energy_j / (drone.battery_wh * 3600.0);
      e["battery_share"] = Round(share, 1e6);
      max_battery_share = std::max(max_battery_share, share);
    } else {
      e["battery_share"] = nullptr;
    }
    if (budget_j > 0) {
      double share = s_energy_j / budget_j;
      e["budget_share"] = Round(share, 1e6);
      e["within_budget"] = s_energy_j <= budget_j * (1 + 1e-9);
      if (s_energy_j > budget_j * (1 + 1e-9)) ++over_budget;
      max_budget_share = std::max(max_budget_share, share);
    } else {
      e["budget_share"] = nullptr;
      e["within_budget"] = true;
    }
    if (!std::isnan(s.recorded_energy_j)) {
      e["solution_energy_j"] = Round(s.recorded_energy_j, 1000);
      if (std::fabs(s.recorded_energy_j - s_energy_j) > 1e-6 * std::max(1.0, s_energy_j)) {
        spdlog::warn("sortie {}: {:.1f} J here, {:.1f} J in solution.h5 (different drone "
                     "options for export and optimize?)", k + 1, s_energy_j, s.recorded_energy_j);
      }
    }
    e["files"] = json::object();
    total_s += s_cruise_s + s_hover_s;
    sorties.push_back(e);
  }
  if (over_budget > 0) {
    spdlog::warn("{} of {} sortie(s) need more than the budget of {:.1f} Wh per battery: plan "
                 "with the same drone options in optimize", over_budget, num_sorties, budget_j / 3600.0);
  }
  json sortie_totals = {{"sorties", num_sorties},
                        {"batteries", batteries},
                        {"batteries_min", batteries_min},
                        {"energy_wh", Round(tour_wh + hover_wh, 1000)},
                        {"length_m", Round(flight.path_length_m, 1000)},
                        {"flight_time_s", Round(total_s, 10)},
                        {"photos", flight.num_photos},
                        {"budget_wh", Round(budget_j / 3600.0, 1000)},
                        {"max_battery_share", Round(max_battery_share, 1e6)},
                        {"max_budget_share", Round(max_budget_share, 1e6)},
                        {"sorties_over_budget", over_budget}};
  json georef = {{"crs", surface.crs},
                 {"origin", {surface.origin[0], surface.origin[1], surface.origin[2]}},
                 {"method", geo ? geo->method() : std::string("none")},
                 {"description", geo ? geo->description() : std::string("local frame only")},
                 {"takeoff_local", {Round(flight.takeoff[0], 1000), Round(flight.takeoff[1], 1000),
                                    Round(flight.takeoff[2], 1000)}},
                 {"takeoff_alt_m", Round(ctx.takeoff_alt_m, 1000)}};
  if (geo) {
    georef["takeoff_lat_deg"] = Round(ctx.takeoff_lat_deg, 1e9);
    georef["takeoff_lon_deg"] = Round(ctx.takeoff_lon_deg, 1e9);
    georef["grid_convergence_deg"] = Round(ctx.grid_convergence_deg, 1e6);
  }
  json cov = {{"visibility_given", has_vis}};
  if (has_vis) {
    size_t constrained = 0, satisfied = 0, unseen = 0;
    double sum = 0;
    for (size_t l = 0; l < ctx.photo_views.size(); ++l) {
      sum += ctx.photo_views[l];
      if (ctx.photo_views[l] == 0) ++unseen;
      if (visibility.constrained[l]) {
        ++constrained;
        if (ctx.photo_views[l] >= static_cast<uint32_t>(visibility.min_views)) ++satisfied;
      }
    }
    cov["min_views"] = visibility.min_views;
    cov["constrained_samples"] = constrained;
    cov["constrained_with_min_views"] = satisfied;
    cov["samples_unseen"] = unseen;
    cov["mean_views_per_sample"] =
        ctx.photo_views.empty() ? 0.0 : Round(sum / ctx.photo_views.size(), 1000);
    // Why the unconstrained samples stay so, by viewpoints.h5's /samples/unseen_reason (when
    // classified), zero counts left out. Like every object of summary.json (nlohmann::json) its
    // keys are written sorted by name, so the file does not depend on the order of insertion.
    const std::vector<size_t> by_reason = UnobservableByReason(ctx);
    if (!by_reason.empty()) {
      json why = json::object();
      for (int r = 0; r < kUnseenReasons; ++r)
        if (by_reason[r] > 0) why[UnseenReasonName(static_cast<UnseenReason>(r))] = by_reason[r];
      cov["unobservable_by_reason"] = why;
    }
  } else {
    cov["note"] = "no visibility.h5 given: per-sample view counts unavailable";
  }
  json input_list = json::array();
  input_list.push_back(InputEntry("surface", in.surface));
  input_list.push_back(InputEntry("viewpoints", in.viewpoints));
  input_list.push_back(InputEntry("graph", in.graph));
  input_list.push_back(InputEntry("solution", in.solution));
  if (has_vis) input_list.push_back(InputEntry("visibility", in.visibility));
  ctx.summary = {{"schema", "export_summary"}, {"schema_version", "1.1"},
                 {"solution", sol},            {"counts", counts},
                 {"flight", fl},               {"sorties", sorties},
                 {"sortie_totals", sortie_totals},
                 {"georef", georef},
                 {"coverage", cov},            {"inputs", input_list},
                 {"params", params},           {"formats", opt.formats}};

  // 5. Files, into a temporary sibling folder renamed into place at the end.
  StagingFolder staging(in.output);
  const std::string dir = staging.path().string();
  ExportResult result;
  auto wants = [&](const char* f) {
    return std::find(opt.formats.begin(), opt.formats.end(), f) != opt.formats.end();
  };
  std::vector<std::string> files;
  // Ground-station files, per sortie; their names go into summary.json's sorties too.
  auto per_sortie = [&](const char* format, const std::vector<std::vector<std::string>>& names) {
    for (size_t k = 0; k < names.size(); ++k) {
      ctx.summary["sorties"][k]["files"][format] = names[k];
      for (const auto& name : names[k]) files.push_back(name);
    }
  };
  if (wants("csv")) { WritePlanCsv(ctx, dir + "/plan.csv"); files.push_back("plan.csv"); }
  if (wants("qgc_plan")) per_sortie("qgc_plan", WriteQgcPlans(ctx, dir));
  if (wants("qgc_wpl")) per_sortie("qgc_wpl", WriteQgcWpls(ctx, dir));
  if (wants("dji_kmz")) per_sortie("dji_kmz", WriteDjiKmzs(ctx, dir));
  if (wants("litchi")) per_sortie("litchi", WriteLitchi(ctx, dir));
  if (wants("kml")) { WriteKml(ctx, dir + "/flight.kml"); files.push_back("flight.kml"); }
  if (wants("geojson")) { WriteGeoJson(ctx, dir + "/flight.geojson"); files.push_back("flight.geojson"); }
  if (wants("ply")) { WriteScenePly(ctx, dir + "/scene.ply"); files.push_back("scene.ply"); }
  files.push_back("summary.json");
  if (wants("report")) files.push_back("report.html");
  ctx.summary["files"] = files;
  if (wants("report")) WriteReportHtml(ctx, dir + "/report.html");
  {
    std::ofstream out(dir + "/summary.json", std::ios::binary);
    out << ctx.summary.dump(2) << "\n";
    out.flush();
    if (!out) throw Error(dir + "/summary.json: write failed");
  }
  staging.Commit();
  spdlog::info("export: {} sortie(s), {} waypoints ({} transit), {} photos, {:.0f} m, {:.1f} Wh, "
               "{:.1f} min, {} battery(ies) -> {}", num_sorties, flight.waypoints.size(),
               flight.num_transit, flight.num_photos, flight.path_length_m, tour_wh + hover_wh,
               (cruise_s + hover_s) / 60.0, batteries, in.output);
  result.files = files;
  result.summary = ctx.summary;
  return result;
}

}  // namespace viewtour
