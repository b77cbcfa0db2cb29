#include "stages/graph/energy.h"

#include <algorithm>
#include <cmath>

namespace viewtour {

double EnergyCoefficients::Energy(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  double d = (to - from).norm();
  double dh = to.z() - from.z();
  return c_h_j_per_m * d + c_up_j_per_m * std::max(dh, 0.0) + c_down_j_per_m * std::max(-dh, 0.0);
}

double ZengAirframe::ProfilePowerW() const {
  return profile_drag / 8.0 * air_density * solidity * disc_area_m2 * std::pow(omega_rad_s, 3) *
         std::pow(rotor_radius_m, 3);
}

double ZengAirframe::InducedPowerW() const {
  return (1 + induced_correction) * std::pow(weight_n, 1.5) /
         std::sqrt(2 * air_density * disc_area_m2);
}

double ZengAirframe::HoverInducedVelocity() const {
  return std::sqrt(weight_n / (2 * air_density * disc_area_m2));
}

namespace {
// Fuselage drag power ½ d0 ρ s A v³.
double ParasitePowerW(const ZengAirframe& a, double v) {
  return 0.5 * a.fuselage_drag_ratio * a.air_density * a.solidity * a.disc_area_m2 * v * v * v;
}
}  // namespace

double ZengAirframe::LevelPowerW(double v) const {
  double v0 = HoverInducedVelocity();
  double blade = ProfilePowerW() * (1 + 3 * v * v / (tip_speed_m_s * tip_speed_m_s));
  double v4 = v * v * v * v, v04 = v0 * v0 * v0 * v0;
  double induced =
      InducedPowerW() * std::sqrt(std::sqrt(1 + v4 / (4 * v04)) - v * v / (2 * v0 * v0));
  return blade + induced + ParasitePowerW(*this, v);
}

double ZengAirframe::ClimbPowerW(double v) const {
  // Axial climb: induced velocity v_i = sqrt(v²/4 + v0²) − v/2; rotor power W·(v + v_i), with
  // the (1 + k) correction on the induced part and the blade profile power of hover.
  double v0 = HoverInducedVelocity();
  double vi = std::sqrt(v * v / 4 + v0 * v0) - v / 2;
  return ProfilePowerW() + weight_n * v + (1 + induced_correction) * weight_n * vi +
         ParasitePowerW(*this, v);
}

double ZengAirframe::DescentPowerW(double v) const {
  // Slow axial descent: the climb solution with −v (v_i = sqrt(v²/4 + v0²) + v/2, above the
  // hover value as in the vortex-ring region), the weight returning W·v.
  double v0 = HoverInducedVelocity();
  double vi = std::sqrt(v * v / 4 + v0 * v0) + v / 2;
  return std::max(0.0, ProfilePowerW() - weight_n * v + (1 + induced_correction) * weight_n * vi +
                           ParasitePowerW(*this, v));
}

EnergyCoefficients ZengCoefficients(const ZengAirframe& a) {
  EnergyCoefficients c;
  c.c_h_j_per_m = a.LevelPowerW(a.cruise_speed_m_s) / a.cruise_speed_m_s;
  c.c_up_j_per_m =
      std::max(0.0, a.ClimbPowerW(a.climb_speed_m_s) / a.climb_speed_m_s - c.c_h_j_per_m);
  c.c_down_j_per_m =
      std::max(0.0, a.DescentPowerW(a.descent_speed_m_s) / a.descent_speed_m_s - c.c_h_j_per_m);
  return c;
}

}  // namespace viewtour
