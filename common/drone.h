// Drone profiles and the `drone:` options of SPEC §2.7: battery, reserve, hover power, photo
// stop time, cruise speed, gimbal pitch range and the ground station's mission-item limit.
// `--profile NAME` fills every drone option that is not given explicitly from a named profile
// (manufacturers' published figures, sources in docs/sorties.md); options given explicitly win.
#pragma once

#include <string>
#include <vector>

#include "common/options.h"

namespace viewtour {

struct DroneParams {
  std::string profile;           // the profile the unset options came from
  double battery_wh = 0;         // energy of one battery; 0 = unlimited (one sortie)
  double battery_reserve = 0.25; // share of the battery never planned
  double hover_power_w = 0;      // power while stopped for photos
  double photo_time_s = 0;       // stop time per photo
  double cruise_speed_m_s = 10;  // for flight times
  double gimbal_min_deg = -90, gimbal_max_deg = 35;  // pitch range (negative is down)
  long long max_mission_items = 0;  // per ground-station file (0 = no limit)

  // Budget per sortie B = battery_wh * 3600 * (1 - battery_reserve) J; 0 when unlimited.
  double BudgetJ() const { return battery_wh > 0 ? battery_wh * 3600.0 * (1.0 - battery_reserve) : 0.0; }
  // hover_power_w * photo_time_s: the energy one photo's stop costs, J.
  double HoverJPerPhoto() const { return hover_power_w * photo_time_s; }
};

struct DroneProfile {
  std::string name;
  std::string description;
  DroneParams params;
  std::string source;  // where the figures are published
};

// The named profiles; the first is the default ("mavic3e").
const std::vector<DroneProfile>& DroneProfiles();
// Throws UsageError (exit 2) naming the known profiles when `name` is unknown.
const DroneProfile& FindDroneProfile(const std::string& name);

// Which stage declares the options: viewpoints takes profile + gimbal_pitch_deg; optimize the
// energy options (profile, battery_wh, battery_reserve, hover_power_w, photo_time_s); export all.
enum class DroneUse { kViewpoints, kOptimize, kExport };
void AddDroneOptions(Options& options, DroneUse use);
// The drone parameters in force: the profile's figures, overridden by options given explicitly.
// Only the options the stage declares are read; the rest keep the profile's values.
// Throws UsageError for an unknown profile or an empty / inverted gimbal range.
DroneParams ResolveDrone(const Options& options);

}  // namespace viewtour
