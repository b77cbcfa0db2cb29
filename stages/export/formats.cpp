// Flight-plan formats: plan.csv, QGroundControl .plan and QGC WPL 110, DJI WPML .kmz, Litchi
// CSV, Google Earth KML and GeoJSON. The rules followed are those of ../shared/FORMATS.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include <zip.h>

#include "common/error.h"
#include "stages/export/writers.h"

namespace viewtour {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::ofstream OpenOut(const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot create the file");
  return out;
}

void CloseOut(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw Error(path + ": write failed");
}

double HoldSeconds(const ExportContext& ctx, const FlightWaypoint& w) {
  return static_cast<double>(w.photos.size()) * ctx.options->photo_time_s;
}

double ReturnHeight(const ExportContext& ctx) {
  if (ctx.options->rth_height_m > 0) return ctx.options->rth_height_m;
  double top = 0;
  for (const auto& w : ctx.flight.waypoints) top = std::max(top, w.height_rel_m);
  return std::max(20.0, std::ceil(top + 10.0));
}

}  // namespace

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, value);
  std::string s = buf;
  // "-0.000" → "0.000": keeps files stable across tiny rounding differences.
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s = s.substr(1);
  return s;
}

// ---------------------------------------------------------------------------------------------
// plan.csv: one row per photo (photo = 1) or per waypoint without photos (photo = 0).

void WritePlanCsv(const ExportContext& ctx, const std::string& path) {
  auto out = OpenOut(path);
  out << "waypoint,kind,viewpoint,x,y,z,lat,lon,height_m,heading_deg,gimbal_pitch_deg,photo,"
         "photo_sequence\n";
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    auto row = [&](double heading, double pitch, int photo, uint32_t seq) {
      out << i << ',' << WaypointKindName(w.kind) << ',' << w.viewpoint << ','
          << Fixed(w.local[0], 3) << ',' << Fixed(w.local[1], 3) << ',' << Fixed(w.local[2], 3)
          << ',' << (ctx.georeferenced ? Fixed(w.lat_deg, 9) : "") << ','
          << (ctx.georeferenced ? Fixed(w.lon_deg, 9) : "") << ',' << Fixed(w.height_rel_m, 3)
          << ',' << Fixed(heading, 2) << ',' << Fixed(pitch, 2) << ',' << photo << ','
          << (photo ? std::to_string(seq) : "") << '\n';
    };
    if (w.photos.empty()) {
      row(w.heading_deg, 0.0, 0, 0);
    } else {
      for (const auto& p : w.photos) row(p.heading_deg, p.pitch_deg, 1, p.sequence);
    }
  }
  CloseOut(out, path);
}

// ---------------------------------------------------------------------------------------------
// QGroundControl

std::vector<MissionItem> BuildMissionItems(const ExportContext& ctx) {
  std::vector<MissionItem> items;
  auto item = [&](int frame, int command, std::initializer_list<double> p) {
    MissionItem m;
    m.frame = frame;
    m.command = command;
    int i = 0;
    for (double v : p) m.params[i++] = v;
    for (; i < 7; ++i) m.params[i] = 0;
    items.push_back(m);
  };
  const auto& wps = ctx.flight.waypoints;
  // Takeoff (22) above the home point up to the start viewpoint's height.
  item(3, 22, {0, 0, 0, kNaN, ctx.takeoff_lat_deg, ctx.takeoff_lon_deg, wps[0].height_rel_m});
  // A new heading inside a hover: ArduPilot turns with CONDITION_YAW (115); PX4 missions do not
  // take 115, so there the hover goes on at a NAV_WAYPOINT at the same spot with the new yaw.
  const bool px4 = ctx.options->firmware != "ardupilot";
  auto same_heading = [](double a, double b) { return std::fabs(Wrap180(a - b)) < 1e-6; };
  // Photos from photo j on that share its heading (the hold of a PX4 waypoint).
  auto run_length = [&](const FlightWaypoint& w, size_t j) {
    size_t k = j;
    while (k < w.photos.size() && same_heading(w.photos[k].heading_deg, w.photos[j].heading_deg)) ++k;
    return static_cast<double>(k - j);
  };
  double current_heading = kNaN;
  for (const auto& w : wps) {
    double yaw = w.photos.empty() ? kNaN : w.photos.front().heading_deg;
    double hold = px4 && !w.photos.empty() ? run_length(w, 0) * ctx.options->photo_time_s
                                           : HoldSeconds(ctx, w);
    // NAV_WAYPOINT (16): p1 hold s, p2 acceptance radius, p3 pass radius, p4 yaw.
    item(3, 16, {hold, 0, 0, yaw, w.lat_deg, w.lon_deg, w.height_rel_m});
    if (!w.photos.empty()) current_heading = yaw;
    for (size_t j = 0; j < w.photos.size(); ++j) {
      const auto& p = w.photos[j];
      if (!same_heading(p.heading_deg, current_heading)) {
        if (px4) {
          item(3, 16, {run_length(w, j) * ctx.options->photo_time_s, 0, 0, p.heading_deg,
                       w.lat_deg, w.lon_deg, w.height_rel_m});
        } else {
          // CONDITION_YAW (115): p1 heading, p2 rate (0 = default), p3 direction (0 shortest),
          // p4 0 = absolute.
          item(2, 115, {p.heading_deg, 0, 0, 0, 0, 0, 0});
        }
        current_heading = p.heading_deg;
      }
      // DO_GIMBAL_MANAGER_PITCHYAW (1000): pitch (positive up), yaw 0 relative to the vehicle
      // (the camera looks along the aircraft heading), rates unset, flags 0, gimbal 0.
      item(2, 1000, {p.pitch_deg, 0, kNaN, kNaN, 0, 0, 0});
      // IMAGE_START_CAPTURE (2000): camera 0, interval 0, 1 image, sequence number.
      item(2, 2000, {0, 0, 1, static_cast<double>(p.sequence), 0, 0, 0});
    }
  }
  item(2, 20, {0, 0, 0, 0, 0, 0, 0});  // return to launch (lands at home)
  return items;
}

void WriteQgcPlan(const ExportContext& ctx, const std::string& path) {
  using nlohmann::json;
  json items = json::array();
  int jump = 1;
  for (const auto& m : BuildMissionItems(ctx)) {
    json params = json::array();
    for (double v : m.params) params.push_back(std::isnan(v) ? json(nullptr) : json(v));
    items.push_back({{"type", "SimpleItem"},
                     {"frame", m.frame},
                     {"command", m.command},
                     {"autoContinue", true},
                     {"doJumpId", jump++},
                     {"params", params}});
  }
  json plan = {
      {"fileType", "Plan"},
      {"version", 1},
      {"groundStation", "QGroundControl"},
      {"mission",
       {{"version", 2},
        {"firmwareType", ctx.options->firmware == "ardupilot" ? 3 : 12},
        {"vehicleType", 2},
        {"cruiseSpeed", ctx.options->speed_m_s},
        {"hoverSpeed", ctx.options->speed_m_s},
        {"plannedHomePosition", {ctx.takeoff_lat_deg, ctx.takeoff_lon_deg, ctx.takeoff_alt_m}},
        {"items", items}}},
      {"geoFence", {{"circles", json::array()}, {"polygons", json::array()}, {"version", 2}}},
      {"rallyPoints", {{"points", json::array()}, {"version", 2}}},
  };
  auto out = OpenOut(path);
  out << plan.dump(4) << "\n";
  CloseOut(out, path);
}

void WriteQgcWpl(const ExportContext& ctx, const std::string& path) {
  auto out = OpenOut(path);
  auto num = [](double v, int digits) { return std::isnan(v) ? std::string("0") : Fixed(v, digits); };
  out << "QGC WPL 110\n";
  // Line 0: home, absolute (frame 0).
  out << "0\t1\t0\t16\t0\t0\t0\t0\t" << Fixed(ctx.takeoff_lat_deg, 9) << '\t'
      << Fixed(ctx.takeoff_lon_deg, 9) << '\t' << Fixed(ctx.takeoff_alt_m, 3) << "\t1\n";
  int index = 1;
  for (const auto& m : BuildMissionItems(ctx)) {
    out << index++ << "\t0\t" << m.frame << '\t' << m.command;
    bool positional = m.command == 16 || m.command == 22;
    for (int i = 0; i < 7; ++i) {
      out << '\t' << num(m.params[i], positional && (i == 4 || i == 5) ? 9 : 6);
    }
    out << "\t1\n";
  }
  CloseOut(out, path);
}

// ---------------------------------------------------------------------------------------------
// DJI WPML

namespace {

std::string MissionConfig(const ExportContext& ctx) {
  std::ostringstream s;
  const auto& o = *ctx.options;
  s << "    <wpml:missionConfig>\n"
    << "      <wpml:flyToWaylineMode>safely</wpml:flyToWaylineMode>\n"
    << "      <wpml:finishAction>goHome</wpml:finishAction>\n"
    << "      <wpml:exitOnRCLost>executeLostAction</wpml:exitOnRCLost>\n"
    << "      <wpml:executeRCLostAction>goBack</wpml:executeRCLostAction>\n"
    << "      <wpml:takeOffSecurityHeight>" << Fixed(std::max(2.0, std::min(
           1500.0, ctx.flight.waypoints[0].height_rel_m)), 1)
    << "</wpml:takeOffSecurityHeight>\n"
    << "      <wpml:globalTransitionalSpeed>" << Fixed(o.speed_m_s, 1)
    << "</wpml:globalTransitionalSpeed>\n"
    << "      <wpml:globalRTHHeight>" << Fixed(ReturnHeight(ctx), 1) << "</wpml:globalRTHHeight>\n"
    << "      <wpml:droneInfo>\n"
    << "        <wpml:droneEnumValue>" << o.drone << "</wpml:droneEnumValue>\n"
    << "        <wpml:droneSubEnumValue>" << o.drone_sub << "</wpml:droneSubEnumValue>\n"
    << "      </wpml:droneInfo>\n"
    << "      <wpml:payloadInfo>\n"
    << "        <wpml:payloadEnumValue>" << o.payload << "</wpml:payloadEnumValue>\n"
    << "        <wpml:payloadSubEnumValue>0</wpml:payloadSubEnumValue>\n"
    << "        <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n"
    << "      </wpml:payloadInfo>\n"
    << "    </wpml:missionConfig>\n";
  return s.str();
}

constexpr const char* kXmlHead =
    "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    "<kml xmlns=\"http://www.opengis.net/kml/2.2\" xmlns:wpml=\"http://www.dji.com/wpmz/1.0.2\">\n"
    "  <Document>\n";

// DJI gimbal pitch range of the Mavic 3E (FORMATS.md): [-90, 35].
double DjiPitch(double pitch) { return std::max(-90.0, std::min(35.0, pitch)); }

std::string DjiTemplate(const ExportContext& ctx) {
  std::ostringstream s;
  long long ms = ctx.epoch_s * 1000;
  s << kXmlHead << "    <wpml:author>viewtour</wpml:author>\n"
    << "    <wpml:createTime>" << ms << "</wpml:createTime>\n"
    << "    <wpml:updateTime>" << ms << "</wpml:updateTime>\n"
    << MissionConfig(ctx) << "    <Folder>\n"
    << "      <wpml:templateType>waypoint</wpml:templateType>\n"
    << "      <wpml:templateId>0</wpml:templateId>\n"
    << "      <wpml:waylineCoordinateSysParam>\n"
    << "        <wpml:coordinateMode>WGS84</wpml:coordinateMode>\n"
    << "        <wpml:heightMode>relativeToStartPoint</wpml:heightMode>\n"
    << "      </wpml:waylineCoordinateSysParam>\n"
    << "      <wpml:autoFlightSpeed>" << Fixed(ctx.options->speed_m_s, 1)
    << "</wpml:autoFlightSpeed>\n"
    << "      <wpml:globalHeight>" << Fixed(ctx.flight.waypoints[0].height_rel_m, 2)
    << "</wpml:globalHeight>\n"
    << "      <wpml:caliFlightEnable>0</wpml:caliFlightEnable>\n"
    << "      <wpml:gimbalPitchMode>usePointSetting</wpml:gimbalPitchMode>\n"
    << "      <wpml:globalWaypointHeadingParam>\n"
    << "        <wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode>\n"
    << "      </wpml:globalWaypointHeadingParam>\n"
    << "      <wpml:globalWaypointTurnMode>toPointAndStopWithDiscontinuityCurvature"
       "</wpml:globalWaypointTurnMode>\n"
    << "      <wpml:globalUseStraightLine>1</wpml:globalUseStraightLine>\n";
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    s << "      <Placemark>\n"
      << "        <Point><coordinates>" << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9)
      << "</coordinates></Point>\n"
      << "        <wpml:index>" << i << "</wpml:index>\n"
      << "        <wpml:height>" << Fixed(w.height_rel_m, 2) << "</wpml:height>\n"
      << "        <wpml:useGlobalHeight>0</wpml:useGlobalHeight>\n"
      << "        <wpml:useGlobalSpeed>1</wpml:useGlobalSpeed>\n"
      << "        <wpml:useGlobalHeadingParam>1</wpml:useGlobalHeadingParam>\n"
      << "        <wpml:useGlobalTurnParam>1</wpml:useGlobalTurnParam>\n"
      << "        <wpml:useStraightLine>1</wpml:useStraightLine>\n"
      << "      </Placemark>\n";
  }
  s << "    </Folder>\n  </Document>\n</kml>\n";
  return s.str();
}

std::string DjiWaylines(const ExportContext& ctx) {
  std::ostringstream s;
  s << kXmlHead << MissionConfig(ctx) << "    <Folder>\n"
    << "      <wpml:templateId>0</wpml:templateId>\n"
    << "      <wpml:executeHeightMode>relativeToStartPoint</wpml:executeHeightMode>\n"
    << "      <wpml:waylineId>0</wpml:waylineId>\n"
    << "      <wpml:distance>" << Fixed(ctx.flight.path_length_m, 1) << "</wpml:distance>\n"
    << "      <wpml:duration>"
    << Fixed(ctx.summary.at("flight").at("flight_time_s").get<double>(), 1)
    << "</wpml:duration>\n"
    << "      <wpml:autoFlightSpeed>" << Fixed(ctx.options->speed_m_s, 1)
    << "</wpml:autoFlightSpeed>\n";
  int group = 0, action = 0;
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    double heading = Wrap180(w.heading_deg);
    s << "      <Placemark>\n"
      << "        <Point><coordinates>" << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9)
      << "</coordinates></Point>\n"
      << "        <wpml:index>" << i << "</wpml:index>\n"
      << "        <wpml:executeHeight>" << Fixed(w.height_rel_m, 2) << "</wpml:executeHeight>\n"
      << "        <wpml:waypointSpeed>" << Fixed(ctx.options->speed_m_s, 1)
      << "</wpml:waypointSpeed>\n"
      << "        <wpml:waypointHeadingParam>\n";
    if (w.photos.empty()) {
      s << "          <wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode>\n";
    } else {
      s << "          <wpml:waypointHeadingMode>smoothTransition</wpml:waypointHeadingMode>\n"
        << "          <wpml:waypointHeadingAngle>" << Fixed(heading, 2)
        << "</wpml:waypointHeadingAngle>\n";
    }
    s << "          <wpml:waypointHeadingPathMode>followBadArc</wpml:waypointHeadingPathMode>\n"
      << "        </wpml:waypointHeadingParam>\n"
      << "        <wpml:waypointTurnParam>\n"
      << "          <wpml:waypointTurnMode>toPointAndStopWithDiscontinuityCurvature"
         "</wpml:waypointTurnMode>\n"
      << "          <wpml:waypointTurnDampingDist>0</wpml:waypointTurnDampingDist>\n"
      << "        </wpml:waypointTurnParam>\n"
      << "        <wpml:useStraightLine>1</wpml:useStraightLine>\n";
    if (!w.photos.empty()) {
      // One hover: a sequence of rotateYaw, gimbalRotate, takePhoto per photo.
      s << "        <wpml:actionGroup>\n"
        << "          <wpml:actionGroupId>" << group++ << "</wpml:actionGroupId>\n"
        << "          <wpml:actionGroupStartIndex>" << i << "</wpml:actionGroupStartIndex>\n"
        << "          <wpml:actionGroupEndIndex>" << i << "</wpml:actionGroupEndIndex>\n"
        << "          <wpml:actionGroupMode>sequence</wpml:actionGroupMode>\n"
        << "          <wpml:actionTrigger>\n"
        << "            <wpml:actionTriggerType>reachPoint</wpml:actionTriggerType>\n"
        << "          </wpml:actionTrigger>\n";
      double current = heading;
      for (const auto& p : w.photos) {
        double h = Wrap180(p.heading_deg);
        const char* dir = Wrap180(h - current) >= 0 ? "clockwise" : "counterClockwise";
        current = h;
        s << "          <wpml:action>\n"
          << "            <wpml:actionId>" << action++ << "</wpml:actionId>\n"
          << "            <wpml:actionActuatorFunc>rotateYaw</wpml:actionActuatorFunc>\n"
          << "            <wpml:actionActuatorFuncParam>\n"
          << "              <wpml:aircraftHeading>" << Fixed(h, 2) << "</wpml:aircraftHeading>\n"
          << "              <wpml:aircraftPathMode>" << dir << "</wpml:aircraftPathMode>\n"
          << "            </wpml:actionActuatorFuncParam>\n"
          << "          </wpml:action>\n"
          << "          <wpml:action>\n"
          << "            <wpml:actionId>" << action++ << "</wpml:actionId>\n"
          << "            <wpml:actionActuatorFunc>gimbalRotate</wpml:actionActuatorFunc>\n"
          << "            <wpml:actionActuatorFuncParam>\n"
          << "              <wpml:gimbalHeadingYawBase>aircraft</wpml:gimbalHeadingYawBase>\n"
          << "              <wpml:gimbalRotateMode>absoluteAngle</wpml:gimbalRotateMode>\n"
          << "              <wpml:gimbalPitchRotateEnable>1</wpml:gimbalPitchRotateEnable>\n"
          << "              <wpml:gimbalPitchRotateAngle>" << Fixed(DjiPitch(p.pitch_deg), 2)
          << "</wpml:gimbalPitchRotateAngle>\n"
          << "              <wpml:gimbalRollRotateEnable>0</wpml:gimbalRollRotateEnable>\n"
          << "              <wpml:gimbalRollRotateAngle>0</wpml:gimbalRollRotateAngle>\n"
          << "              <wpml:gimbalYawRotateEnable>0</wpml:gimbalYawRotateEnable>\n"
          << "              <wpml:gimbalYawRotateAngle>0</wpml:gimbalYawRotateAngle>\n"
          << "              <wpml:gimbalRotateTimeEnable>0</wpml:gimbalRotateTimeEnable>\n"
          << "              <wpml:gimbalRotateTime>0</wpml:gimbalRotateTime>\n"
          << "              <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n"
          << "            </wpml:actionActuatorFuncParam>\n"
          << "          </wpml:action>\n"
          << "          <wpml:action>\n"
          << "            <wpml:actionId>" << action++ << "</wpml:actionId>\n"
          << "            <wpml:actionActuatorFunc>takePhoto</wpml:actionActuatorFunc>\n"
          << "            <wpml:actionActuatorFuncParam>\n"
          << "              <wpml:fileSuffix>vt" << p.sequence << "</wpml:fileSuffix>\n"
          << "              <wpml:payloadPositionIndex>0</wpml:payloadPositionIndex>\n"
          << "            </wpml:actionActuatorFuncParam>\n"
          << "          </wpml:action>\n";
      }
      s << "        </wpml:actionGroup>\n";
    }
    s << "      </Placemark>\n";
  }
  s << "    </Folder>\n  </Document>\n</kml>\n";
  return s.str();
}

void ZipAdd(zip_t* zip, const std::string& name, const std::string& content, time_t mtime,
            const std::string& path) {
  // libzip copies nothing: keep the buffer alive until zip_close by giving it ownership.
  char* copy = static_cast<char*>(std::malloc(content.size() ? content.size() : 1));
  std::memcpy(copy, content.data(), content.size());
  zip_source_t* src = zip_source_buffer(zip, copy, content.size(), 1);
  if (!src) {
    std::free(copy);
    throw Error(path + ": libzip: " + zip_strerror(zip));
  }
  zip_int64_t idx = zip_file_add(zip, name.c_str(), src, ZIP_FL_ENC_UTF_8 | ZIP_FL_OVERWRITE);
  if (idx < 0) {
    zip_source_free(src);
    throw Error(path + ": libzip: " + zip_strerror(zip));
  }
  zip_file_set_mtime(zip, static_cast<zip_uint64_t>(idx), mtime, 0);
}

}  // namespace

void WriteDjiKmz(const ExportContext& ctx, const std::string& path) {
  int err = 0;
  zip_t* zip = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!zip) throw Error(path + ": libzip cannot create the archive (error " +
                        std::to_string(err) + ")");
  try {
    time_t mtime = static_cast<time_t>(std::max(ctx.epoch_s, 315532800LL));  // zip epoch 1980
    zip_int64_t dir = zip_dir_add(zip, "wpmz", ZIP_FL_ENC_UTF_8);
    if (dir >= 0) zip_file_set_mtime(zip, static_cast<zip_uint64_t>(dir), mtime, 0);
    ZipAdd(zip, "wpmz/template.kml", DjiTemplate(ctx), mtime, path);
    ZipAdd(zip, "wpmz/waylines.wpml", DjiWaylines(ctx), mtime, path);
  } catch (...) {
    zip_discard(zip);
    throw;
  }
  if (zip_close(zip) != 0) {
    std::string why = zip_strerror(zip);
    zip_discard(zip);
    throw Error(path + ": libzip cannot write the archive: " + why);
  }
}

// ---------------------------------------------------------------------------------------------
// Litchi

std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx) {
  std::vector<LitchiRow> rows;
  double pitch = 0;
  auto litchi_pitch = [](double p) { return std::max(-90.0, std::min(30.0, p)); };
  for (const auto& w : ctx.flight.waypoints) {
    LitchiRow r;
    r.lat = w.lat_deg;
    r.lon = w.lon_deg;
    r.alt = w.height_rel_m;
    r.heading = Wrap360(w.heading_deg);
    if (!w.photos.empty()) pitch = litchi_pitch(w.photos.front().pitch_deg);
    r.pitch = pitch;
    double heading = r.heading;
    for (const auto& p : w.photos) {
      std::vector<std::pair<int, double>> acts;
      double h = Wrap360(p.heading_deg), g = litchi_pitch(p.pitch_deg);
      if (std::fabs(Wrap180(h - heading)) > 1e-6) acts.push_back({4, h});
      if (std::fabs(g - pitch) > 1e-6) acts.push_back({5, g});
      acts.push_back({1, 0});
      heading = h;
      pitch = g;
      if (r.actions.size() + acts.size() > 15) {
        // Too many actions for one waypoint: continue at the same spot in a new row.
        rows.push_back(r);
        LitchiRow next = r;
        next.actions.clear();
        next.heading = rows.back().heading;
        r = next;
      }
      r.actions.insert(r.actions.end(), acts.begin(), acts.end());
    }
    rows.push_back(r);
  }
  return rows;
}

std::vector<size_t> LitchiSplit(size_t rows) {
  std::vector<size_t> sizes;
  if (rows == 0) return sizes;
  size_t parts = (rows + 98) / 99;
  for (size_t i = 0; i < parts; ++i) sizes.push_back(rows / parts + (i < rows % parts ? 1 : 0));
  return sizes;
}

std::vector<std::string> WriteLitchi(const ExportContext& ctx, const std::string& folder) {
  auto rows = BuildLitchiRows(ctx);
  std::vector<std::string> names;
  size_t at = 0;
  int part = 0;
  for (size_t size : LitchiSplit(rows.size())) {
    char name[32];
    std::snprintf(name, sizeof name, "litchi_%02d.csv", ++part);
    std::string path = folder + "/" + name;
    auto out = OpenOut(path);
    out << "latitude,longitude,altitude(m),heading(deg),curvesize(m),rotationdir,gimbalmode,"
           "gimbalpitchangle";
    for (int i = 1; i <= 15; ++i) out << ",actiontype" << i << ",actionparam" << i;
    out << ",altitudemode,speed(m/s),poi_latitude,poi_longitude,poi_altitude(m),"
           "poi_altitudemode,photo_timeinterval,photo_distinterval\n";
    for (size_t i = at; i < at + size; ++i) {
      const auto& r = rows[i];
      out << Fixed(r.lat, 9) << ',' << Fixed(r.lon, 9) << ',' << Fixed(r.alt, 2) << ','
          << Fixed(r.heading, 2) << ",0,0,2," << Fixed(r.pitch, 2);
      for (size_t a = 0; a < 15; ++a) {
        if (a < r.actions.size()) {
          out << ',' << r.actions[a].first << ',' << Fixed(r.actions[a].second, 2);
        } else {
          out << ",-1,0";
        }
      }
      out << ",0," << Fixed(ctx.options->speed_m_s, 1) << ",0,0,0,0,-1,-1\n";
    }
    CloseOut(out, path);
    names.push_back(name);
    at += size;
  }
  return names;
}

// ---------------------------------------------------------------------------------------------
// KML and GeoJSON (absolute heights: the source vertical datum, ≈ mean sea level)

void WriteKml(const ExportContext& ctx, const std::string& path) {
  auto out = OpenOut(path);
  const auto& wps = ctx.flight.waypoints;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n"
      << "  <name>viewtour flight</name>\n"
      << "  <Style id=\"path\"><LineStyle><color>ff00a5ff</color><width>3</width></LineStyle>"
         "</Style>\n"
      << "  <Placemark>\n    <name>flight path</name>\n    <styleUrl>#path</styleUrl>\n"
      << "    <LineString>\n      <altitudeMode>absolute</altitudeMode>\n      <coordinates>";
  for (const auto& w : wps) {
    out << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2) << ' ';
  }
  out << "</coordinates>\n    </LineString>\n  </Placemark>\n";
  out << "  <Folder>\n    <name>waypoints</name>\n";
  for (size_t i = 0; i < wps.size(); ++i) {
    const auto& w = wps[i];
    out << "    <Placemark>\n      <name>WP" << i << "</name>\n      <description>"
        << WaypointKindName(w.kind) << ", viewpoint " << w.viewpoint << ", " << w.photos.size()
        << " photo(s), " << Fixed(w.height_rel_m, 1) << " m above takeoff</description>\n"
        << "      <Point><altitudeMode>absolute</altitudeMode><coordinates>"
        << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2)
        << "</coordinates></Point>\n    </Placemark>\n";
  }
  out << "  </Folder>\n  <Folder>\n    <name>photos</name>\n";
  for (const auto& w : wps) {
    for (const auto& p : w.photos) {
      out << "    <Placemark>\n      <name>photo " << p.sequence << "</name>\n"
          << "      <Camera><longitude>" << Fixed(w.lon_deg, 9) << "</longitude><latitude>"
          << Fixed(w.lat_deg, 9) << "</latitude><altitude>" << Fixed(w.alt_m, 2)
          << "</altitude><heading>" << Fixed(p.heading_deg, 2) << "</heading><tilt>"
          << Fixed(90.0 + p.pitch_deg, 2)
          << "</tilt><roll>0</roll><altitudeMode>absolute</altitudeMode></Camera>\n"
          << "      <Point><altitudeMode>absolute</altitudeMode><coordinates>"
          << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2)
          << "</coordinates></Point>\n    </Placemark>\n";
    }
  }
  out << "  </Folder>\n</Document>\n</kml>\n";
  CloseOut(out, path);
}

void WriteGeoJson(const ExportContext& ctx, const std::string& path) {
  using nlohmann::json;
  json features = json::array();
  json line = json::array();
  auto round = [](double v, double scale) { return std::round(v * scale) / scale; };
  for (const auto& w : ctx.flight.waypoints) {
    line.push_back({round(w.lon_deg, 1e9), round(w.lat_deg, 1e9), round(w.alt_m, 100)});
  }
  features.push_back({{"type", "Feature"},
                      {"geometry", {{"type", "LineString"}, {"coordinates", line}}},
                      {"properties",
                       {{"name", "flight path"},
                        {"length_m", round(ctx.flight.path_length_m, 100)},
                        {"altitude", "source vertical datum (about mean sea level)"}}}});
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    json photos = json::array();
    for (const auto& p : w.photos) {
      photos.push_back({{"sequence", p.sequence},
                        {"heading_deg", round(p.heading_deg, 100)},
                        {"gimbal_pitch_deg", round(p.pitch_deg, 100)}});
    }
    features.push_back(
        {{"type", "Feature"},
         {"geometry",
          {{"type", "Point"}, {"coordinates", line[i]}}},
         {"properties",
          {{"waypoint", i},
           {"kind", WaypointKindName(w.kind)},
           {"viewpoint", w.viewpoint},
           {"height_m", round(w.height_rel_m, 100)},
           {"heading_deg", round(w.heading_deg, 100)},
           {"photos", photos}}}});
  }
  json doc = {{"type", "FeatureCollection"}, {"features", features}};
  auto out = OpenOut(path);
  out << doc.dump(1) << "\n";
  CloseOut(out, path);
}

}  // namespace viewtour
