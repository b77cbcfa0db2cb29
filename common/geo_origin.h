// --geo_origin (SPEC §4): the WGS84 position of the mesh file's own (0,0,0), for a local mesh.
// Read by export (to geo-reference the plan) and by viewpoints (to place lat/lon homes).
#pragma once

#include <string>

namespace viewtour {

struct GeoOrigin {
  double lat_deg = 0, lon_deg = 0, alt_m = 0;  // WGS84 position of the mesh file's (0,0,0)
};

// Parses "LAT,LON,ALT", [lat, lon, alt] or {"lat":..,"lon":..,"alt":..} (alt optional, 0).
// Throws UsageError naming --geo_origin.
GeoOrigin ParseGeoOrigin(const std::string& json_or_text);

}  // namespace viewtour
