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
  return static_cast<double>(w.photos.size()) * ctx.options->drone.photo_time_s;
}

const FlightSortie& SortieOf(const ExportContext& ctx, const MissionPart& part) {
  return ctx.flight.sorties.at(part.sortie);
}

// DJI/Litchi return height: the option, or the sortie's highest waypoint + 10 m, at least 20 m.
double ReturnHeight(const ExportContext& ctx, size_t sortie) {
  if (ctx.options->rth_height_m > 0) return ctx.options->rth_height_m;
  const FlightSortie& s = ctx.flight.sorties.at(sortie);
  double top = 0;
  for (size_t i = s.first_waypoint; i < s.end_waypoint; ++i) {
    top = std::max(top, ctx.flight.waypoints[i].height_rel_m);
  }
  return std::max(20.0, std::ceil(top + 10.0));
}

// Polyline length of waypoints [first, end) (one sortie's).
double PartLength(const ExportContext& ctx, size_t first, size_t end) {
  double length = 0;
  for (size_t i = first; i + 1 < end; ++i) {
    const auto& p = ctx.flight.waypoints[i].local;
    const auto& q = ctx.flight.waypoints[i + 1].local;
    double dx = q[0] - p[0], dy = q[1] - p[1], dz = q[2] - p[2];
    length += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return length;
}

size_t PartPhotos(const ExportContext& ctx, size_t first, size_t end) {
  size_t photos = 0;
  for (size_t i = first; i < end; ++i) photos += ctx.flight.waypoints[i].photos.size();
  return photos;
}

std::string Digits(size_t value, size_t width) {
  std::string s = std::to_string(value);
  if (s.size() < width) s.insert(0, width - s.size(), '0');
  return s;
}

// The gimbal pitch a format may command: the drone's range within the format's own limits.
double ClampPitch(const ExportContext& ctx, double pitch, double lo, double hi) {
  lo = std::max(lo, ctx.options->drone.gimbal_min_deg);
  hi = std::min(hi, ctx.options->drone.gimbal_max_deg);
  if (lo > hi) return std::max(-90.0, std::min(0.0, pitch));
  return std::max(lo, std::min(hi, pitch));
}

// Balanced parts of at most `cap` waypoints of a sortie (DJI, and the Litchi rows).
size_t CapFor(const ExportContext& ctx, size_t format_cap) {
  long long limit = ctx.options->drone.max_mission_items;
  return limit > 0 ? std::min(format_cap, static_cast<size_t>(limit)) : format_cap;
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

std::array<int, 3> SortieRgb(size_t sortie) {
  static const std::array<int, 3> kColours[] = {
      {31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},  {148, 103, 189},
      {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return kColours[sortie % (sizeof(kColours) / sizeof(kColours[0]))];
}

std::string SortieColourHex(size_t sortie) {
  auto c = SortieRgb(sortie);
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

MissionPart WholeSortie(const ExportContext& ctx, size_t sortie) {
  const FlightSortie& s = ctx.flight.sorties.at(sortie);
  MissionPart p;
  p.sortie = sortie;
  p.first = s.first_waypoint;
  p.end = s.end_waypoint;
  return p;
}

std::string MissionFileName(const std::string& stem, const std::string& ext,
                            const MissionPart& part, size_t sorties, bool always_part) {
  const size_t width = std::max<size_t>(2, std::to_string(sorties).size());
  std::string name = stem + "_" + Digits(part.sortie + 1, width);
  if (always_part || part.parts > 1) {
    name += "_" + Digits(part.part + 1, std::to_string(part.parts).size());
  }
  return name + "." + ext;
}

// ---------------------------------------------------------------------------------------------
// plan.csv: one row per photo (photo = 1) or per waypoint without photos (photo = 0).

void WritePlanCsv(const ExportContext& ctx, const std::string& path) {
  auto out = OpenOut(path);
  out << "waypoint,kind,viewpoint,x,y,z,lat,lon,height_m,heading_deg,gimbal_pitch_deg,photo,"
         "photo_sequence,sortie\n";
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    auto row = [&](double heading, double pitch, int photo, uint32_t seq) {
      out << i << ',' << WaypointKindName(w.kind) << ',' << w.viewpoint << ','
          << Fixed(w.local[0], 3) << ',' << Fixed(w.local[1], 3) << ',' << Fixed(w.local[2], 3)
          << ',' << (ctx.georeferenced ? Fixed(w.lat_deg, 9) : "") << ','
          << (ctx.georeferenced ? Fixed(w.lon_deg, 9) : "") << ',' << Fixed(w.height_rel_m, 3)
          << ',' << Fixed(heading, 2) << ',' << Fixed(pitch, 2) << ',' << photo << ','
          << (photo ? std::to_string(seq) : "") << ',' << (w.sortie + 1) << '\n';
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

namespace {

MissionItem Item(int frame, int command, std::initializer_list<double> p) {
  MissionItem m;
  m.frame = frame;
  m.command = command;
  int i = 0;
  for (double v : p) m.params[i++] = v;
  for (; i < 7; ++i) m.params[i] = 0;
  return m;
}

MissionItem TakeoffItem(const ExportContext& ctx, size_t sortie) {
  // Takeoff (22) above the home point up to the home viewpoint's height.
  const FlightSortie& s = ctx.flight.sorties.at(sortie);
  return Item(3, 22, {0, 0, 0, kNaN, s.takeoff_lat_deg, s.takeoff_lon_deg,
                      ctx.flight.waypoints[s.first_waypoint].height_rel_m});
}

MissionItem ReturnItem() { return Item(2, 20, {0, 0, 0, 0, 0, 0, 0}); }  // lands at home

// The items of one waypoint: its NAV_WAYPOINT, and per photo the turn (when the heading
// changes), gimbal and capture items.
std::vector<MissionItem> WaypointItems(const ExportContext& ctx, const FlightWaypoint& w) {
  std::vector<MissionItem> items;
  const double photo_time_s = ctx.options->drone.photo_time_s;
  // A new heading inside a hover: ArduPilot turns with CONDITION_YAW (115); PX4 missions do not
  // take 115, so there the hover goes on at a NAV_WAYPOINT at the same spot with the new yaw.
  const bool px4 = ctx.options->firmware != "ardupilot";
  auto same_heading = [](double a, double b) { return std::fabs(Wrap180(a - b)) < 1e-6; };
  // Photos from photo j on that share its heading (the hold of a PX4 waypoint).
  auto run_length = [&](size_t j) {
    size_t k = j;
    while (k < w.photos.size() && same_heading(w.photos[k].heading_deg, w.photos[j].heading_deg)) ++k;
    return static_cast<double>(k - j);
  };
  double yaw = w.photos.empty() ? kNaN : w.photos.front().heading_deg;
  double hold = px4 && !w.photos.empty() ? run_length(0) * photo_time_s : HoldSeconds(ctx, w);
  // NAV_WAYPOINT (16): p1 hold s, p2 acceptance radius, p3 pass radius, p4 yaw.
  items.push_back(Item(3, 16, {hold, 0, 0, yaw, w.lat_deg, w.lon_deg, w.height_rel_m}));
  double current_heading = yaw;
  for (size_t j = 0; j < w.photos.size(); ++j) {
    const auto& p = w.photos[j];
    if (!same_heading(p.heading_deg, current_heading)) {
      if (px4) {
        items.push_back(Item(3, 16, {run_length(j) * photo_time_s, 0, 0, p.heading_deg,
                                     w.lat_deg, w.lon_deg, w.height_rel_m}));
      } else {
        // CONDITION_YAW (115): p1 heading, p2 rate (0 = default), p3 direction (0 shortest),
        // p4 0 = absolute.
        items.push_back(Item(2, 115, {p.heading_deg, 0, 0, 0, 0, 0, 0}));
      }
      current_heading = p.heading_deg;
    }
    // DO_GIMBAL_MANAGER_PITCHYAW (1000): pitch (positive up), yaw 0 relative to the vehicle
    // (the camera looks along the aircraft heading), rates unset, flags 0, gimbal 0.
    items.push_back(Item(2, 1000, {p.pitch_deg, 0, kNaN, kNaN, 0, 0, 0}));
    // IMAGE_START_CAPTURE (2000): camera 0, interval 0, 1 image, sequence number.
    items.push_back(Item(2, 2000, {0, 0, 1, static_cast<double>(p.sequence), 0, 0, 0}));
  }
  return items;
}

}  // namespace

std::vector<MissionItem> BuildMissionItems(const ExportContext& ctx, const MissionPart& part) {
  std::vector<MissionItem> items;
  if (part.takes_off()) items.push_back(TakeoffItem(ctx, part.sortie));
  for (size_t i = part.first; i < part.end; ++i) {
    auto more = WaypointItems(ctx, ctx.flight.waypoints[i]);
    items.insert(items.end(), more.begin(), more.end());
  }
  if (part.lands()) items.push_back(ReturnItem());
  return items;
}

std::vector<MissionPart> QgcParts(const ExportContext& ctx, size_t sortie) {
  const MissionPart whole = WholeSortie(ctx, sortie);
  const long long limit = ctx.options->drone.max_mission_items;
  if (limit <= 0) return {whole};
  std::vector<MissionPart> parts;
  MissionPart cur = whole;
  size_t count = 1;  // the takeoff
  for (size_t i = whole.first; i < whole.end; ++i) {
    const size_t need = WaypointItems(ctx, ctx.flight.waypoints[i]).size() + (i + 1 == whole.end);
    if (count + need > static_cast<size_t>(limit)) {
      if (i > cur.first) {
        cur.end = i;
        parts.push_back(cur);
        cur.first = i;
        count = 0;
      }
      if (count + need > static_cast<size_t>(limit)) {
        const auto& w = ctx.flight.waypoints[i];
        throw UsageError("--max_mission_items " + std::to_string(limit) + ": waypoint " +
                         std::to_string(i) + " (viewpoint " + std::to_string(w.viewpoint) +
                         ", " + std::to_string(w.photos.size()) + " photos) of sortie " +
                         std::to_string(sortie + 1) + " needs " + std::to_string(count + need) +
                         " QGC mission items in one file, expected a limit of at least that");
      }
    }
    count += need;
  }
  cur.end = whole.end;
  parts.push_back(cur);
  for (size_t p = 0; p < parts.size(); ++p) {
    parts[p].part = p;
    parts[p].parts = parts.size();
  }
  return parts;
}

void WriteQgcPlan(const ExportContext& ctx, const MissionPart& part, const std::string& path) {
  using nlohmann::json;
  json items = json::array();
  int jump = 1;
  for (const auto& m : BuildMissionItems(ctx, part)) {
    json params = json::array();
    for (double v : m.params) params.push_back(std::isnan(v) ? json(nullptr) : json(v));
    items.push_back({{"type", "SimpleItem"},
                     {"frame", m.frame},
                     {"command", m.command},
                     {"autoContinue", true},
                     {"doJumpId", jump++},
                     {"params", params}});
  }
  const FlightSortie& s = SortieOf(ctx, part);
  const double speed = ctx.options->drone.cruise_speed_m_s;
  json plan = {
      {"fileType", "Plan"},
      {"version", 1},
      {"groundStation", "QGroundControl"},
      {"mission",
       {{"version", 2},
        {"firmwareType", ctx.options->firmware == "ardupilot" ? 3 : 12},
        {"vehicleType", 2},
        {"cruiseSpeed", speed},
        {"hoverSpeed", speed},
        {"plannedHomePosition", {s.takeoff_lat_deg, s.takeoff_lon_deg, s.takeoff_alt_m}},
        {"items", items}}},
      {"geoFence", {{"circles", json::array()}, {"polygons", json::array()}, {"version", 2}}},
      {"rallyPoints", {{"points", json::array()}, {"version", 2}}},
  };
  auto out = OpenOut(path);
  out << plan.dump(4) << "\n";
  CloseOut(out, path);
}

void WriteQgcWpl(const ExportContext& ctx, const MissionPart& part, const std::string& path) {
  auto out = OpenOut(path);
  const FlightSortie& s = SortieOf(ctx, part);
  auto num = [](double v, int digits) { return std::isnan(v) ? std::string("0") : Fixed(v, digits); };
  out << "QGC WPL 110\n";
  // Line 0: home, absolute (frame 0).
  out << "0\t1\t0\t16\t0\t0\t0\t0\t" << Fixed(s.takeoff_lat_deg, 9) << '\t'
      << Fixed(s.takeoff_lon_deg, 9) << '\t' << Fixed(s.takeoff_alt_m, 3) << "\t1\n";
  int index = 1;
  for (const auto& m : BuildMissionItems(ctx, part)) {
    out << index++ << "\t0\t" << m.frame << '\t' << m.command;
    bool positional = m.command == 16 || m.command == 22;
    for (int i = 0; i < 7; ++i) {
      out << '\t' << num(m.params[i], positional && (i == 4 || i == 5) ? 9 : 6);
    }
    out << "\t1\n";
  }
  CloseOut(out, path);
}

namespace {

using PartWriter = void (*)(const ExportContext&, const MissionPart&, const std::string&);

std::vector<std::vector<std::string>> WriteParts(
    const ExportContext& ctx, const std::string& folder, const std::string& stem,
    const std::string& ext, std::vector<MissionPart> (*split)(const ExportContext&, size_t),
    PartWriter write) {
  std::vector<std::vector<std::string>> names(ctx.flight.sorties.size());
  for (size_t k = 0; k < ctx.flight.sorties.size(); ++k) {
    for (const auto& part : split(ctx, k)) {
      std::string name = MissionFileName(stem, ext, part, ctx.flight.sorties.size());
      write(ctx, part, folder + "/" + name);
      names[k].push_back(name);
    }
  }
  return names;
}

}  // namespace

std::vector<std::vector<std::string>> WriteQgcPlans(const ExportContext& ctx,
                                                    const std::string& folder) {
  return WriteParts(ctx, folder, "mission", "plan", QgcParts, WriteQgcPlan);
}

std::vector<std::vector<std::string>> WriteQgcWpls(const ExportContext& ctx,
                                                   const std::string& folder) {
  return WriteParts(ctx, folder, "mission", "waypoints", QgcParts, WriteQgcWpl);
}

// ---------------------------------------------------------------------------------------------
// DJI WPML

namespace {

std::string MissionConfig(const ExportContext& ctx, const MissionPart& part) {
  std::ostringstream s;
  const auto& o = *ctx.options;
  s << "    <wpml:missionConfig>\n"
    << "      <wpml:flyToWaylineMode>safely</wpml:flyToWaylineMode>\n"
    << "      <wpml:finishAction>" << (part.lands() ? "goHome" : "noAction")
    << "</wpml:finishAction>\n"
    << "      <wpml:exitOnRCLost>executeLostAction</wpml:exitOnRCLost>\n"
    << "      <wpml:executeRCLostAction>goBack</wpml:executeRCLostAction>\n"
    << "      <wpml:takeOffSecurityHeight>" << Fixed(std::max(2.0, std::min(
           1500.0, ctx.flight.waypoints[SortieOf(ctx, part).first_waypoint].height_rel_m)), 1)
    << "</wpml:takeOffSecurityHeight>\n"
    << "      <wpml:globalTransitionalSpeed>" << Fixed(o.drone.cruise_speed_m_s, 1)
    << "</wpml:globalTransitionalSpeed>\n"
    << "      <wpml:globalRTHHeight>" << Fixed(ReturnHeight(ctx, part.sortie), 1) << "</wpml:globalRTHHeight>\n"
    << "      <wpml:droneInfo>\n"
    << "        <wpml:droneEnumValue>" << o.dji_drone << "</wpml:droneEnumValue>\n"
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

// DJI gimbal pitch range of the Mavic 3E (FORMATS.md): [-90, 35], within the drone's range.
double DjiPitch(const ExportContext& ctx, double pitch) { return ClampPitch(ctx, pitch, -90.0, 35.0); }

std::string DjiTemplate(const ExportContext& ctx, const MissionPart& part) {
  std::ostringstream s;
  long long ms = ctx.epoch_s * 1000;
  s << kXmlHead << "    <wpml:author>viewtour</wpml:author>\n"
    << "    <wpml:createTime>" << ms << "</wpml:createTime>\n"
    << "    <wpml:updateTime>" << ms << "</wpml:updateTime>\n"
    << MissionConfig(ctx, part) << "    <Folder>\n"
    << "      <wpml:templateType>waypoint</wpml:templateType>\n"
    << "      <wpml:templateId>0</wpml:templateId>\n"
    << "      <wpml:waylineCoordinateSysParam>\n"
    << "        <wpml:coordinateMode>WGS84</wpml:coordinateMode>\n"
    << "        <wpml:heightMode>relativeToStartPoint</wpml:heightMode>\n"
    << "      </wpml:waylineCoordinateSysParam>\n"
    << "      <wpml:autoFlightSpeed>" << Fixed(ctx.options->drone.cruise_speed_m_s, 1)
    << "</wpml:autoFlightSpeed>\n"
    << "      <wpml:globalHeight>" << Fixed(ctx.flight.waypoints[SortieOf(ctx, part).first_waypoint].height_rel_m, 2)
    << "</wpml:globalHeight>\n"
    << "      <wpml:caliFlightEnable>0</wpml:caliFlightEnable>\n"
    << "      <wpml:gimbalPitchMode>usePointSetting</wpml:gimbalPitchMode>\n"
    << "      <wpml:globalWaypointHeadingParam>\n"
    << "        <wpml:waypointHeadingMode>followWayline</wpml:waypointHeadingMode>\n"
    << "      </wpml:globalWaypointHeadingParam>\n"
    << "      <wpml:globalWaypointTurnMode>toPointAndStopWithDiscontinuityCurvature"
       "</wpml:globalWaypointTurnMode>\n"
    << "      <wpml:globalUseStraightLine>1</wpml:globalUseStraightLine>\n";
  for (size_t i = 0; i < part.end - part.first; ++i) {
    const auto& w = ctx.flight.waypoints[part.first + i];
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

std::string DjiWaylines(const ExportContext& ctx, const MissionPart& part) {
  std::ostringstream s;
  const double length = PartLength(ctx, part.first, part.end);
  const double photo_s =
      static_cast<double>(PartPhotos(ctx, part.first, part.end)) * ctx.options->drone.photo_time_s;
  const double duration =
      std::round((length / ctx.options->drone.cruise_speed_m_s + photo_s) * 10.0) / 10.0;
  s << kXmlHead << MissionConfig(ctx, part) << "    <Folder>\n"
    << "      <wpml:templateId>0</wpml:templateId>\n"
    << "      <wpml:executeHeightMode>relativeToStartPoint</wpml:executeHeightMode>\n"
    << "      <wpml:waylineId>0</wpml:waylineId>\n"
    << "      <wpml:distance>" << Fixed(length, 1) << "</wpml:distance>\n"
    << "      <wpml:duration>"
    << Fixed(duration, 1)
    << "</wpml:duration>\n"
    << "      <wpml:autoFlightSpeed>" << Fixed(ctx.options->drone.cruise_speed_m_s, 1)
    << "</wpml:autoFlightSpeed>\n";
  int group = 0, action = 0;
  for (size_t i = 0; i < part.end - part.first; ++i) {
    const auto& w = ctx.flight.waypoints[part.first + i];
    double heading = Wrap180(w.heading_deg);
    s << "      <Placemark>\n"
      << "        <Point><coordinates>" << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9)
      << "</coordinates></Point>\n"
      << "        <wpml:index>" << i << "</wpml:index>\n"
      << "        <wpml:executeHeight>" << Fixed(w.height_rel_m, 2) << "</wpml:executeHeight>\n"
      << "        <wpml:waypointSpeed>" << Fixed(ctx.options->drone.cruise_speed_m_s, 1)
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
          << "              <wpml:gimbalPitchRotateAngle>" << Fixed(DjiPitch(ctx, p.pitch_deg), 2)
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

void WriteDjiKmz(const ExportContext& ctx, const MissionPart& part, const std::string& path) {
  int err = 0;
  zip_t* zip = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!zip) throw Error(path + ": libzip cannot create the archive (error " +
                        std::to_string(err) + ")");
  try {
    time_t mtime = static_cast<time_t>(std::max(ctx.epoch_s, 315532800LL));  // zip epoch 1980
    zip_int64_t dir = zip_dir_add(zip, "wpmz", ZIP_FL_ENC_UTF_8);
    if (dir >= 0) zip_file_set_mtime(zip, static_cast<zip_uint64_t>(dir), mtime, 0);
    ZipAdd(zip, "wpmz/template.kml", DjiTemplate(ctx, part), mtime, path);
    ZipAdd(zip, "wpmz/waylines.wpml", DjiWaylines(ctx, part), mtime, path);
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

std::vector<MissionPart> DjiParts(const ExportContext& ctx, size_t sortie) {
  const MissionPart whole = WholeSortie(ctx, sortie);
  auto sizes = LitchiSplit(whole.end - whole.first, CapFor(ctx, 65536));
  std::vector<MissionPart> parts;
  size_t at = whole.first;
  for (size_t p = 0; p < sizes.size(); ++p) {
    MissionPart part = whole;
    part.part = p;
    part.parts = sizes.size();
    part.first = at;
    part.end = at + sizes[p];
    at = part.end;
    parts.push_back(part);
  }
  return parts;
}

std::vector<std::vector<std::string>> WriteDjiKmzs(const ExportContext& ctx,
                                                   const std::string& folder) {
  return WriteParts(ctx, folder, "mission", "kmz", DjiParts, WriteDjiKmz);
}
// ---------------------------------------------------------------------------------------------
// Litchi

std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx) {
  return BuildLitchiRows(ctx, 0, ctx.flight.waypoints.size());
}

std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx, size_t first, size_t end) {
  std::vector<LitchiRow> rows;
  double pitch = 0;
  auto litchi_pitch = [&](double p) { return ClampPitch(ctx, p, -90.0, 30.0); };
  for (size_t i = first; i < end; ++i) {
    const auto& w = ctx.flight.waypoints[i];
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

std::vector<size_t> LitchiSplit(size_t rows, size_t cap) {
  std::vector<size_t> sizes;
  if (rows == 0) return sizes;
  cap = std::max<size_t>(cap, 1);
  size_t parts = (rows + cap - 1) / cap;
  for (size_t i = 0; i < parts; ++i) sizes.push_back(rows / parts + (i < rows % parts ? 1 : 0));
  return sizes;
}

std::vector<std::vector<std::string>> WriteLitchi(const ExportContext& ctx,
                                                  const std::string& folder) {
  std::vector<std::vector<std::string>> names(ctx.flight.sorties.size());
  for (size_t k = 0; k < ctx.flight.sorties.size(); ++k) {
    const MissionPart whole = WholeSortie(ctx, k);
    auto rows = BuildLitchiRows(ctx, whole.first, whole.end);
    auto sizes = LitchiSplit(rows.size(), CapFor(ctx, 99));
    size_t at = 0;
    for (size_t p = 0; p < sizes.size(); ++p) {
      MissionPart part = whole;
      part.part = p;
      part.parts = sizes.size();
      std::string name = MissionFileName("litchi", "csv", part, ctx.flight.sorties.size(), true);
      std::string path = folder + "/" + name;
      auto out = OpenOut(path);
      out << "latitude,longitude,altitude(m),heading(deg),curvesize(m),rotationdir,gimbalmode,"
             "gimbalpitchangle";
      for (int i = 1; i <= 15; ++i) out << ",actiontype" << i << ",actionparam" << i;
      out << ",altitudemode,speed(m/s),poi_latitude,poi_longitude,poi_altitude(m),"
             "poi_altitudemode,photo_timeinterval,photo_distinterval\n";
      for (size_t i = at; i < at + sizes[p]; ++i) {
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
        out << ",0," << Fixed(ctx.options->drone.cruise_speed_m_s, 1) << ",0,0,0,0,-1,-1\n";
      }
      CloseOut(out, path);
      names[k].push_back(name);
      at += sizes[p];
    }
  }
  return names;
}

// ---------------------------------------------------------------------------------------------
// KML and GeoJSON (absolute heights: the source vertical datum, ≈ mean sea level)

void WriteKml(const ExportContext& ctx, const std::string& path) {
  auto out = OpenOut(path);
  const auto& wps = ctx.flight.waypoints;
  const size_t S = ctx.flight.sorties.size();
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n"
      << "  <name>viewtour flight</name>\n";
  for (size_t k = 0; k < S; ++k) {
    // KML colours are aabbggrr.
    auto c = SortieRgb(k);
    char colour[16];
    std::snprintf(colour, sizeof colour, "ff%02x%02x%02x", c[2], c[1], c[0]);
    out << "  <Style id=\"path" << k + 1 << "\"><LineStyle><color>" << colour
        << "</color><width>3</width></LineStyle></Style>\n";
  }
  for (size_t k = 0; k < S; ++k) {
    const FlightSortie& s = ctx.flight.sorties[k];
    out << "  <Folder>\n    <name>sortie " << k + 1 << "</name>\n    <description>home "
        << s.home_index << " (viewpoint " << s.home << "), " << s.stops << " stops, "
        << s.photos << " photos, " << Fixed(s.path_length_m, 0) << " m</description>\n"
        << "    <Placemark>\n      <name>sortie " << k + 1 << " path</name>\n"
        << "      <styleUrl>#path" << k + 1 << "</styleUrl>\n"
        << "      <LineString>\n        <altitudeMode>absolute</altitudeMode>\n"
        << "        <coordinates>";
    for (size_t i = s.first_waypoint; i < s.end_waypoint; ++i) {
      const auto& w = wps[i];
      out << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2) << ' ';
    }
    out << "</coordinates>\n      </LineString>\n    </Placemark>\n";
    out << "    <Folder>\n      <name>waypoints</name>\n";
    for (size_t i = s.first_waypoint; i < s.end_waypoint; ++i) {
      const auto& w = wps[i];
      out << "      <Placemark>\n        <name>WP" << i << "</name>\n        <description>"
          << WaypointKindName(w.kind) << ", viewpoint " << w.viewpoint << ", " << w.photos.size()
          << " photo(s), " << Fixed(w.height_rel_m, 1) << " m above takeoff</description>\n"
          << "        <Point><altitudeMode>absolute</altitudeMode><coordinates>"
          << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2)
          << "</coordinates></Point>\n      </Placemark>\n";
    }
    out << "    </Folder>\n    <Folder>\n      <name>photos</name>\n";
    for (size_t i = s.first_waypoint; i < s.end_waypoint; ++i) {
      const auto& w = wps[i];
      for (const auto& p : w.photos) {
        out << "      <Placemark>\n        <name>photo " << p.sequence << "</name>\n"
            << "        <Camera><longitude>" << Fixed(w.lon_deg, 9) << "</longitude><latitude>"
            << Fixed(w.lat_deg, 9) << "</latitude><altitude>" << Fixed(w.alt_m, 2)
            << "</altitude><heading>" << Fixed(p.heading_deg, 2) << "</heading><tilt>"
            << Fixed(90.0 + p.pitch_deg, 2)
            << "</tilt><roll>0</roll><altitudeMode>absolute</altitudeMode></Camera>\n"
            << "        <Point><altitudeMode>absolute</altitudeMode><coordinates>"
            << Fixed(w.lon_deg, 9) << ',' << Fixed(w.lat_deg, 9) << ',' << Fixed(w.alt_m, 2)
            << "</coordinates></Point>\n      </Placemark>\n";
      }
    }
    out << "    </Folder>\n  </Folder>\n";
  }
  out << "</Document>\n</kml>\n";
  CloseOut(out, path);
}

void WriteGeoJson(const ExportContext& ctx, const std::string& path) {
  using nlohmann::json;
  json features = json::array();
  auto round = [](double v, double scale) { return std::round(v * scale) / scale; };
  auto coords = [&](const FlightWaypoint& w) {
    return json::array({round(w.lon_deg, 1e9), round(w.lat_deg, 1e9), round(w.alt_m, 100)});
  };
  for (size_t k = 0; k < ctx.flight.sorties.size(); ++k) {
    const FlightSortie& s = ctx.flight.sorties[k];
    json line = json::array();
    for (size_t i = s.first_waypoint; i < s.end_waypoint; ++i) {
      line.push_back(coords(ctx.flight.waypoints[i]));
    }
    features.push_back({{"type", "Feature"},
                        {"geometry", {{"type", "LineString"}, {"coordinates", line}}},
                        {"properties",
                         {{"name", "sortie " + std::to_string(k + 1) + " path"},
                          {"sortie", k + 1},
                          {"home", s.home_index},
                          {"length_m", round(s.path_length_m, 100)},
                          {"altitude", "source vertical datum (about mean sea level)"}}}});
  }
  for (size_t i = 0; i < ctx.flight.waypoints.size(); ++i) {
    const auto& w = ctx.flight.waypoints[i];
    json photos = json::array();
    for (const auto& p : w.photos) {
      photos.push_back({{"sequence", p.sequence},
                        {"heading_deg", round(p.heading_deg, 100)},
                        {"gimbal_pitch_deg", round(p.pitch_deg, 100)}});
    }
    features.push_back({{"type", "Feature"},
                        {"geometry", {{"type", "Point"}, {"coordinates", coords(w)}}},
                        {"properties",
                         {{"waypoint", i},
                          {"sortie", w.sortie + 1},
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
