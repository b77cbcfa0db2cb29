#include "stages/viewpoints/home_geo.h"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#ifdef VIEWTOUR_HAVE_PROJ
#include <proj.h>
#endif

#include "common/error.h"

namespace viewtour {

std::optional<HomeGeoOrigin> ParseHomeGeoOrigin(const nlohmann::json& value) {
  if (value.is_null()) return std::nullopt;
  return ParseGeoOrigin(value.is_string() ? value.get<std::string>() : value.dump());
}

#ifdef VIEWTOUR_HAVE_PROJ

namespace {

std::string ProjError(PJ_CONTEXT* ctx) {
  const char* s = proj_context_errno_string(ctx, proj_context_errno(ctx));
  return s ? s : "unknown PROJ error";
}

// Owns a context and one operation whose forward direction is source -> (lon, lat).
struct ProjOp {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* op = nullptr;
  ProjOp() { proj_log_level(ctx, PJ_LOG_NONE); }
  ~ProjOp() {
    if (op) proj_destroy(op);
    proj_context_destroy(ctx);
  }
};

}  // namespace

bool HomeGeoAvailable() { return true; }

std::array<double, 2> LocalFromLatLon(double lat_deg, double lon_deg, const std::string& crs,
                                      const std::array<double, 3>& origin,
                                      const std::optional<HomeGeoOrigin>& geo,
                                      const std::string& what) {
  ProjOp p;
  double h = 0;
  if (!crs.empty()) {
    std::string name = crs;
    const std::string url = "opengis.net/def/crs/EPSG/0/";
    if (auto pos = name.find(url); pos != std::string::npos) name = "EPSG:" + name.substr(pos + url.size());
    PJ* source = proj_create(p.ctx, name.c_str());
    if (!source) {
      throw InputError(what + ": surface.h5's crs '" + crs + "' is unknown to PROJ (" +
                       ProjError(p.ctx) + "), expected a projected CRS such as EPSG:28992");
    }
    PJ* horizontal = source;
    PJ_TYPE type = proj_get_type(source);
    if (type == PJ_TYPE_COMPOUND_CRS) {
      horizontal = proj_crs_get_sub_crs(p.ctx, source, 0);
      type = horizontal ? proj_get_type(horizontal) : PJ_TYPE_UNKNOWN;
    }
    PJ* op = nullptr;
    if (type == PJ_TYPE_PROJECTED_CRS) {
      PJ* wgs84 = proj_create(p.ctx, "EPSG:4326");
      op = wgs84 ? proj_create_crs_to_crs_from_pj(p.ctx, horizontal, wgs84, nullptr, nullptr) : nullptr;
      if (wgs84) proj_destroy(wgs84);
    }
    if (horizontal && horizontal != source) proj_destroy(horizontal);
    proj_destroy(source);
    if (type != PJ_TYPE_PROJECTED_CRS) {
      throw InputError(what + ": surface.h5's crs '" + crs +
                       "' is not a projected CRS, expected one in metres (e.g. EPSG:28992)");
    }
    if (!op) {
      throw InputError(what + ": PROJ finds no transformation from WGS84 to crs '" + crs + "' (" +
                       ProjError(p.ctx) + ")");
    }
    p.op = proj_normalize_for_visualization(p.ctx, op);  // easting/northing, lon/lat order
    proj_destroy(op);
  } else if (geo) {
    char pipeline[512];
    std::snprintf(pipeline, sizeof pipeline,
                  "+proj=pipeline +step +inv +proj=topocentric +ellps=WGS84 +lat_0=%.12f "
                  "+lon_0=%.12f +h_0=%.6f +step +inv +proj=cart +ellps=WGS84 "
                  "+step +proj=unitconvert +xy_in=rad +xy_out=deg",
                  geo->lat_deg, geo->lon_deg, geo->alt_m);
    p.op = proj_create(p.ctx, pipeline);
    h = geo->alt_m;
  } else {
    throw InputError(what + ": surface.h5 has no crs, expected --geo_origin LAT,LON,ALT (the WGS84 "
                     "position of the mesh file's (0,0,0), as export takes it) or a local [x, y, z]");
  }
  if (!p.op) throw InputError(what + ": PROJ could not set up the transformation (" + ProjError(p.ctx) + ")");
  PJ_COORD r = proj_trans(p.op, PJ_INV, proj_coord(lon_deg, lat_deg, h, 0));
  if (!std::isfinite(r.xyz.x) || !std::isfinite(r.xyz.y) || std::abs(r.xyz.x) > 1e9 ||
      std::abs(r.xyz.y) > 1e9) {
    throw InputError(what + ": PROJ cannot transform it to the mesh frame (" + ProjError(p.ctx) + ")");
  }
  return {r.xyz.x - origin[0], r.xyz.y - origin[1]};
}

#else

bool HomeGeoAvailable() { return false; }

std::array<double, 2> LocalFromLatLon(double, double, const std::string&, const std::array<double, 3>&,
                                      const std::optional<HomeGeoOrigin>&, const std::string& what) {
  throw InputError(what + ": this viewtour-viewpoints was built without PROJ, expected a local "
                   "[x, y, z] (run tools/install-deps and rebuild for lat/lon)");
}

#endif

}  // namespace viewtour
