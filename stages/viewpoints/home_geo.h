// Latitude/longitude of a home point (SPEC 2.7) to surface.h5's local frame through PROJ: the
// inverse of what export does (stages/export/georef.cpp; stages link no other stage's code, so
// the few PROJ calls are repeated here with the same pipelines, and round-trip with export's).
#pragma once

#include <array>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "common/geo_origin.h"

namespace viewtour {

using HomeGeoOrigin = GeoOrigin;

// --geo_origin through common/geo_origin.h (the parser export uses): "LAT,LON,ALT", [lat, lon, alt] or {lat, lon, alt} (alt
// optional, 0); null = none. Throws UsageError naming --geo_origin.
std::optional<HomeGeoOrigin> ParseHomeGeoOrigin(const nlohmann::json& value);

// Local (x, y) of WGS84 (lat, lon): with a projected `crs` (EPSG code or CityJSON URL):
// easting/northing - origin; else with `geo`: the local east-north-up frame at geo (PROJ
// topocentric) - origin. Throws InputError starting with `what` when the mesh has neither, PROJ
// does not know the CRS, it is not projected, or the point cannot be transformed.
std::array<double, 2> LocalFromLatLon(double lat_deg, double lon_deg, const std::string& crs,
                                      const std::array<double, 3>& origin,
                                      const std::optional<HomeGeoOrigin>& geo,
                                      const std::string& what);

// True when the stage was built with PROJ (lat/lon homes need it).
bool HomeGeoAvailable();

}  // namespace viewtour
