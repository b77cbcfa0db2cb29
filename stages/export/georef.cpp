#include "stages/export/georef.h"

#include <cmath>
#include <sstream>

#include <proj.h>
#include <nlohmann/json.hpp>

#include "common/error.h"

namespace viewtour {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
// WGS84 ellipsoid, for the local azimuth of a short step.
constexpr double kA = 6378137.0;
constexpr double kF = 1.0 / 298.257223563;
constexpr double kE2 = kF * (2 - kF);

std::string ProjError(PJ_CONTEXT* ctx) {
  int code = proj_context_errno(ctx);
  const char* s = proj_context_errno_string(ctx, code);
  return s ? s : "unknown PROJ error";
}

}  // namespace

double Wrap360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0) w += 360.0;
  if (w >= 360.0) w -= 360.0;
  return w;
}

double Wrap180(double deg) {
  double w = Wrap360(deg);
  return w > 180.0 ? w - 360.0 : w;
}

struct GeoReference::Impl {
  PJ_CONTEXT* ctx = nullptr;
  PJ* to_wgs84 = nullptr;  // forward: source (x, y, z) -> (lon deg, lat deg, h)
  ~Impl() {
    if (to_wgs84) proj_destroy(to_wgs84);
    if (ctx) proj_context_destroy(ctx);
  }
};

GeoReference::GeoReference(GeoReference&&) noexcept = default;
GeoReference& GeoReference::operator=(GeoReference&&) noexcept = default;
GeoReference::~GeoReference() = default;

GeoReference GeoReference::FromCrs(const std::string& crs, const std::array<double, 3>& origin,
                                   const std::string& file) {
  GeoReference g;
  g.impl_ = std::make_unique<Impl>();
  g.origin_ = origin;
  g.method_ = "crs";
  PJ_CONTEXT* ctx = proj_context_create();
  g.impl_->ctx = ctx;
  proj_log_level(ctx, PJ_LOG_NONE);
  // CityJSON-style URLs (https://www.opengis.net/def/crs/EPSG/0/7415) → EPSG:7415.
  std::string name = crs;
  const std::string url = "opengis.net/def/crs/EPSG/0/";
  if (auto pos = name.find(url); pos != std::string::npos) {
    name = "EPSG:" + name.substr(pos + url.size());
  }
  PJ* source = proj_create(ctx, name.c_str());
  if (!source) {
    throw InputError(file + ": crs '" + crs + "' is unknown to PROJ (" + ProjError(ctx) +
                     "), expected a projected CRS such as EPSG:28992 or EPSG:7415");
  }
  PJ* horizontal = source;
  PJ_TYPE type = proj_get_type(source);
  if (type == PJ_TYPE_COMPOUND_CRS) {
    horizontal = proj_crs_get_sub_crs(ctx, source, 0);
    type = horizontal ? proj_get_type(horizontal) : PJ_TYPE_UNKNOWN;
  }
  if (type != PJ_TYPE_PROJECTED_CRS) {
    if (horizontal && horizontal != source) proj_destroy(horizontal);
    proj_destroy(source);
    throw InputError(file + ": crs '" + crs +
                     "' is not a projected CRS (mesh coordinates must be metres), expected e.g. "
                     "EPSG:28992, EPSG:7415, EPSG:32632 or EPSG:2056");
  }
  g.description_ = std::string(proj_get_name(horizontal) ? proj_get_name(horizontal) : name);
  PJ* wgs84 = proj_create(ctx, "EPSG:4326");
  PJ* op = wgs84 ? proj_create_crs_to_crs_from_pj(ctx, horizontal, wgs84, nullptr, nullptr)
                 : nullptr;
  if (horizontal != source) proj_destroy(horizontal);
  proj_destroy(source);
  if (wgs84) proj_destroy(wgs84);
  if (!op) {
    throw InputError(file + ": PROJ finds no transformation from crs '" + crs + "' to WGS84 (" +
                     ProjError(ctx) + ")");
  }
  // Easting/northing in, longitude/latitude out, whatever the CRS axis order.
  PJ* norm = proj_normalize_for_visualization(ctx, op);
  proj_destroy(op);
  if (!norm) throw Error("PROJ could not normalise the axis order for '" + crs + "'");
  g.impl_->to_wgs84 = norm;
  g.description_ = name + " (" + g.description_ + ") to WGS84";
  return g;
}

GeoReference GeoReference::FromGeoOrigin(const GeoOrigin& geo,
                                         const std::array<double, 3>& origin) {
  GeoReference g;
  g.impl_ = std::make_unique<Impl>();
  g.origin_ = origin;
  g.method_ = "geo_origin";
  PJ_CONTEXT* ctx = proj_context_create();
  g.impl_->ctx = ctx;
  proj_log_level(ctx, PJ_LOG_NONE);
  char pipeline[512];
  // ENU (topocentric) -> geocentric -> geodetic (radians) -> degrees; heights stay metres.
  std::snprintf(pipeline, sizeof pipeline,
                "+proj=pipeline +step +inv +proj=topocentric +ellps=WGS84 +lat_0=%.12f "
                "+lon_0=%.12f +h_0=%.6f +step +inv +proj=cart +ellps=WGS84 "
                "+step +proj=unitconvert +xy_in=rad +xy_out=deg",
                geo.lat_deg, geo.lon_deg, geo.alt_m);
  g.impl_->to_wgs84 = proj_create(ctx, pipeline);
  if (!g.impl_->to_wgs84) {
    throw Error(std::string("PROJ refused the local ENU pipeline: ") + ProjError(ctx));
  }
  char desc[200];
  std::snprintf(desc, sizeof desc, "local ENU at lat %.8f, lon %.8f, alt %.3f m (WGS84)",
                geo.lat_deg, geo.lon_deg, geo.alt_m);
  g.description_ = desc;
  return g;
}

Geodetic GeoReference::ToWgs84(const std::array<double, 3>& local) const {
  PJ_COORD c = proj_coord(local[0] + origin_[0], local[1] + origin_[1], local[2] + origin_[2], 0);
  PJ_COORD r = proj_trans(impl_->to_wgs84, PJ_FWD, c);
  if (!std::isfinite(r.xyz.x) || !std::isfinite(r.xyz.y)) {
    throw InputError("geo-reference: PROJ cannot transform local point (" +
                     std::to_string(local[0]) + ", " + std::to_string(local[1]) + ", " +
                     std::to_string(local[2]) + ") with " + description_);
  }
  Geodetic g;
  g.lon_deg = r.xyz.x;
  g.lat_deg = r.xyz.y;
  // A projected CRS keeps the source height (its vertical datum, e.g. NAP): PROJ has no geoid
  // grid here, so heights are passed through rather than made ellipsoidal.
  g.alt_m = method_ == "crs" ? local[2] + origin_[2] : r.xyz.z;
  return g;
}

std::array<double, 3> GeoReference::FromWgs84(const Geodetic& g) const {
  PJ_COORD c = proj_coord(g.lon_deg, g.lat_deg, g.alt_m, 0);
  PJ_COORD r = proj_trans(impl_->to_wgs84, PJ_INV, c);
  double z = method_ == "crs" ? g.alt_m : r.xyz.z;
  return {r.xyz.x - origin_[0], r.xyz.y - origin_[1], z - origin_[2]};
}

double GeoReference::TrueHeadingDeg(const std::array<double, 3>& local, double yaw_deg) const {
  const double step_m = 1.0;
  std::array<double, 3> b = {local[0] + step_m * std::cos(yaw_deg * kDeg),
                             local[1] + step_m * std::sin(yaw_deg * kDeg), local[2]};
  Geodetic p = ToWgs84(local), q = ToWgs84(b);
  double phi = p.lat_deg * kDeg;
  double w = std::sqrt(1 - kE2 * std::sin(phi) * std::sin(phi));
  double radius_n = kA / w;                    // prime vertical
  double radius_m = kA * (1 - kE2) / (w * w * w);  // meridian
  double north = (q.lat_deg - p.lat_deg) * kDeg * radius_m;
  double east = Wrap180(q.lon_deg - p.lon_deg) * kDeg * radius_n * std::cos(phi);
  return Wrap360(std::atan2(east, north) / kDeg);
}

double GeoReference::GridConvergenceDeg(const std::array<double, 3>& local) const {
  return Wrap180(TrueHeadingDeg(local, 90.0));
}

}  // namespace viewtour
