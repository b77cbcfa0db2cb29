// Flight energy of a graph edge (SPEC §2.4, the paper's eq. 1) and the Zeng et al. 2019
// rotary-wing power model that can supply its per-metre coefficients. Joules, metres, seconds,
// newtons, watts. docs/graph.md derives the climb and descent figures.
#pragma once

#include <Eigen/Core>

namespace viewtour {

// e_ij = c_h·d + c_up·max(Δh, 0) + c_down·max(−Δh, 0), d the 3D distance, Δh = z_j − z_i.
struct EnergyCoefficients {
  double c_h_j_per_m = 20;      // per metre flown (3D distance)
  double c_up_j_per_m = 119;    // per metre climbed
  double c_down_j_per_m = 166;  // per metre descended

  // Energy in joules of the straight flight from `from` to `to`.
  double Energy(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;
};

// Airframe and flight parameters of the Zeng, Xu & Zhang (2019) rotary-wing model, defaults
// as in ../shared/FORMATS.md.
struct ZengAirframe {
  double weight_n = 20;              // W, aircraft weight
  double air_density = 1.225;        // ρ, kg/m³
  double rotor_radius_m = 0.4;       // R
  double disc_area_m2 = 0.503;       // A, rotor disc area
  double omega_rad_s = 300;          // Ω, blade angular velocity
  double tip_speed_m_s = 120;        // U_tip
  double solidity = 0.05;            // s, rotor solidity
  double profile_drag = 0.012;       // δ, blade profile drag coefficient
  double induced_correction = 0.1;   // k, incremental correction to induced power
  double fuselage_drag_ratio = 0.6;  // d0
  double cruise_speed_m_s = 10;      // level speed the c_h figure is taken at
  double climb_speed_m_s = 3;        // vertical climb speed for c_up
  double descent_speed_m_s = 2;      // vertical descent speed for c_down

  double ProfilePowerW() const;         // P0 = δ/8 ρ s A Ω³ R³
  double InducedPowerW() const;         // Pi = (1 + k) W^{3/2} / sqrt(2 ρ A)
  double HoverInducedVelocity() const;  // v0 = sqrt(W / (2 ρ A))
  double HoverPowerW() const { return ProfilePowerW() + InducedPowerW(); }
  // Level flight at speed v (Zeng 2019 eq. 12).
  double LevelPowerW(double v_m_s) const;
  // Axial (vertical) climb at v and descent at v, momentum theory (docs/graph.md).
  double ClimbPowerW(double v_m_s) const;
  double DescentPowerW(double v_m_s) const;
};

// The linear coefficients implied by the airframe: c_h = P_level(V_h)/V_h; c_up, c_down the
// extra energy per vertical metre over c_h, so that a vertical climb of h metres costs exactly
// P_climb(V_c)·h/V_c (and likewise for descent). Clamped at 0.
EnergyCoefficients ZengCoefficients(const ZengAirframe& airframe);

}  // namespace viewtour
