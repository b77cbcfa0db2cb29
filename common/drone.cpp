#include "common/drone.h"

#include "common/error.h"

namespace viewtour {

namespace {

DroneProfile Make(std::string name, std::string description, double battery_wh,
                  double hover_power_w, double photo_time_s, double cruise, double gmin,
                  double gmax, long long items, std::string source) {
  DroneProfile p;
  p.name = name;
  p.description = std::move(description);
  p.params.profile = std::move(name);
  p.params.battery_wh = battery_wh;
  p.params.battery_reserve = 0.25;
  p.params.hover_power_w = hover_power_w;
  p.params.photo_time_s = photo_time_s;
  p.params.cruise_speed_m_s = cruise;
  p.params.gimbal_min_deg = gmin;
  p.params.gimbal_max_deg = gmax;
  p.params.max_mission_items = items;
  p.source = std::move(source);
  return p;
}

}  // namespace

const std::vector<DroneProfile>& DroneProfiles() {
  // Hover power = battery energy / published maximum hover time (no wind, no payload beyond the
  // built-in camera). Photo stop 2 s: gimbal/yaw settle plus capture at a hover.
  static const std::vector<DroneProfile> profiles = {
      Make("mavic3e", "DJI Mavic 3 Enterprise class: 77 Wh (5000 mAh, 15.4 V), 38 min hover",
           77.0, 77.0 * 60.0 / 38.0, 2.0, 10.0, -90, 35, 65535,
           "DJI Mavic 3 Enterprise specs (enterprise.dji.com/mavic-3-enterprise/specs): "
           "battery 5000 mAh 15.4 V 77 Wh, max hover time 38 min, gimbal tilt -90 to +35 deg; "
           "WPML wpml:index 0..65535"),
      Make("m350", "DJI Matrice 350 RTK class: 2 x TB65 (263.2 Wh each), 53 min hover",
           2 * 263.2, 2 * 263.2 * 60.0 / 53.0, 2.0, 12.0, -90, 30, 65535,
           "DJI Matrice 350 RTK specs (enterprise.dji.com/matrice-350-rtk/specs): TB65 "
           "5880 mAh 44.76 V 263.2 Wh, two per flight, max hover time 53 min (no payload); "
           "Zenmuse P1 gimbal tilt -125 to +40 deg (planned within -90..+30)"),
      Make("px4_x500", "Generic PX4 quadrotor (Holybro X500 V2 class): 4S 5000 mAh (74 Wh), 18 min hover",
           74.0, 74.0 * 60.0 / 18.0, 2.0, 8.0, -90, 0, 500,
           "Holybro X500 V2 kit docs (4S 5000 mAh 14.8 V recommended, about 18 min hover); "
           "PX4 on NuttX accepts about 500 mission items per upload (PX4-Autopilot PR #18827)"),
  };
  return profiles;
}

const DroneProfile& FindDroneProfile(const std::string& name) {
  std::string known;
  for (const auto& p : DroneProfiles()) {
    if (p.name == name) return p;
    known += (known.empty() ? "" : ", ") + p.name;
  }
  throw UsageError("--profile: unknown drone profile '" + name + "', expected one of " + known);
}

void AddDroneOptions(Options& o, DroneUse use) {
  const DroneParams& d = DroneProfiles().front().params;
  std::vector<std::string> names;
  for (const auto& p : DroneProfiles()) names.push_back(p.name);
  o.AddString("profile", d.profile, names,
              "drone profile (figures of the options not given; docs/sorties.md)");
  if (use == DroneUse::kViewpoints || use == DroneUse::kExport) {
    o.AddDoubleList("gimbal_pitch_deg", {d.gimbal_min_deg, d.gimbal_max_deg}, -180, 90,
                    "drone: gimbal pitch range [min, max], degrees (negative is down); no direction outside it");
  }
  if (use == DroneUse::kOptimize || use == DroneUse::kExport) {
    o.AddDouble("battery_wh", d.battery_wh, 0, 1e6,
                "drone: energy of one battery, Wh (0 = unlimited: one sortie, SPEC 2.5)");
    o.AddDouble("battery_reserve", d.battery_reserve, 0, 0.95,
                "drone: share of each battery never planned");
    o.AddDouble("hover_power_w", d.hover_power_w, 0, 1e5, "drone: power while stopped for photos, W");
    o.AddDouble("photo_time_s", d.photo_time_s, 0, 3600, "drone: stop time per photo, s");
  }
  if (use == DroneUse::kExport) {
    o.AddDouble("cruise_speed_m_s", d.cruise_speed_m_s, 0.1, 100, "drone: cruise speed, m/s (flight times)");
    o.AddInt("max_mission_items", d.max_mission_items, 0, 1e9,
             "drone: most mission items per ground-station file (0 = no limit)");
  }
}

DroneParams ResolveDrone(const Options& o) {
  DroneParams d = FindDroneProfile(o.GetString("profile")).params;
  auto num = [&](const char* name, double& field) {
    if (o.Has(name) && o.IsSet(name)) field = o.GetDouble(name);
  };
  num("battery_wh", d.battery_wh);
  num("battery_reserve", d.battery_reserve);
  num("hover_power_w", d.hover_power_w);
  num("photo_time_s", d.photo_time_s);
  num("cruise_speed_m_s", d.cruise_speed_m_s);
  if (o.Has("max_mission_items") && o.IsSet("max_mission_items"))
    d.max_mission_items = o.GetInt("max_mission_items");
  if (o.Has("gimbal_pitch_deg") && o.IsSet("gimbal_pitch_deg")) {
    auto g = o.GetDoubleList("gimbal_pitch_deg");
    if (g.size() != 2)
      throw UsageError("--gimbal_pitch_deg: expected [min, max], got " + std::to_string(g.size()) + " values");
    d.gimbal_min_deg = g[0];
    d.gimbal_max_deg = g[1];
  }
  if (!(d.gimbal_min_deg <= d.gimbal_max_deg))
    throw UsageError("--gimbal_pitch_deg: min " + std::to_string(d.gimbal_min_deg) + " is above max " +
                     std::to_string(d.gimbal_max_deg));
  return d;
}

}  // namespace viewtour
