// Geo-reference of the local mesh frame (SPEC §4): local (re-centred) coordinates of surface.h5
// to WGS84 latitude/longitude through PROJ, and headings from our yaw convention (0 = +X,
// counter-clockwise, degrees) to true headings (0 = north, clockwise), corrected for the grid
// convergence of a projected CRS. Not thread-safe (one PROJ context per object).
#pragma once

#include <array>
#include <memory>
#include <string>

#include "common/geo_origin.h"

namespace viewtour {

struct Geodetic {
  double lat_deg = 0, lon_deg = 0;
  double alt_m = 0;  // height in the source's vertical datum: CRS z (e.g. NAP) or geo_origin alt + up
};

class GeoReference {
 public:
  // Mesh in a projected (or compound projected + vertical) CRS: source = local + origin.
  // Throws InputError naming `file` when PROJ does not know the CRS or it is not projected.
  static GeoReference FromCrs(const std::string& crs, const std::array<double, 3>& origin,
                              const std::string& file);
  // Local mesh: a local east-north-up frame (+proj=topocentric on WGS84) whose (0,0,0) is the
  // mesh file's own (0,0,0), at `geo`; source = local + origin.
  static GeoReference FromGeoOrigin(const GeoOrigin& geo, const std::array<double, 3>& origin);

  GeoReference(GeoReference&&) noexcept;
  GeoReference& operator=(GeoReference&&) noexcept;
  ~GeoReference();

  Geodetic ToWgs84(const std::array<double, 3>& local) const;
  std::array<double, 3> FromWgs84(const Geodetic& g) const;  // the inverse (round trips)

  // True heading (degrees, 0 = north, clockwise, [0, 360)) of the horizontal direction with our
  // yaw `yaw_deg` at `local`: the geodetic azimuth of a 1 m step along the direction, so grid
  // convergence (and any frame rotation) is included.
  double TrueHeadingDeg(const std::array<double, 3>& local, double yaw_deg) const;
  // Grid convergence at `local`: the true azimuth of grid north (+Y), degrees in (-180, 180].
  double GridConvergenceDeg(const std::array<double, 3>& local) const;

  const std::string& description() const { return description_; }  // for logs and summary
  const std::string& method() const { return method_; }            // "crs" or "geo_origin"

 private:
  GeoReference() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::array<double, 3> origin_{0, 0, 0};
  std::string description_, method_;
};

// Heading helpers: [0, 360) and (-180, 180].
double Wrap360(double deg);
double Wrap180(double deg);

}  // namespace viewtour
