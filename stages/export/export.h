// Stage export (SPEC §4): reads surface.h5, viewpoints.h5, graph.h5, solution.h5 (and
// optionally visibility.h5), checks through inputs_json that they belong together, builds the
// flight path, geo-references it through PROJ and writes the flight plans, the 3D scene, the
// summary and the HTML report into one folder, atomically (built in a temporary sibling folder,
// then renamed over the destination).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/drone.h"
#include "common/options.h"
#include "stages/export/georef.h"

namespace viewtour {

// The file formats, by their `formats` names (docs/export.md).
extern const std::vector<std::string> kExportFormats;
// Formats that need latitude/longitude (a CRS or a geo_origin).
bool FormatIsGeographic(const std::string& format);

struct ExportOptions {
  std::optional<GeoOrigin> geo_origin;  // WGS84 of the mesh file's (0,0,0), for a local mesh
  // The drone options of SPEC 2.7 (common/drone.h): cruise speed, photo stop time, hover power,
  // battery, reserve, gimbal range, max_mission_items. Default: the default profile.
  DroneParams drone = DroneProfiles().front().params;
  std::string firmware = "px4";         // px4 | ardupilot (QGC firmwareType 12 | 3)
  long long dji_drone = 77;             // option `drone`: DJI droneEnumValue (77 Mavic 3E, 60 M300, 89 M350)
  long long drone_sub = 0;              // DJI droneSubEnumValue
  long long payload = 66;               // DJI payloadEnumValue (66 Mavic 3E camera)
  double rth_height_m = 0;              // DJI/Litchi return height; 0 = highest waypoint + 10 m
  double frustum_m = 4.0;               // depth of camera frusta in scene.ply
  long long max_map_points = 20000;     // coverage map: above this, samples are binned
  std::vector<std::string> formats = kExportFormats;
};

struct ExportInputs {
  std::string surface, viewpoints, graph, solution;
  std::string visibility;  // optional, "" = none
  std::string output;      // the destination folder
};

struct ExportResult {
  std::vector<std::string> files;  // names written into the folder
  nlohmann::json summary;          // the summary.json content
};

// Declares the stage's options (names = pipeline.yaml keys) and their defaults.
void AddExportOptions(Options& options);
// Reads the options registry into ExportOptions (throws UsageError on bad values).
ExportOptions ExportOptionsFrom(const Options& options);
// Parses the `formats` option: "all" or a comma-separated list of kExportFormats names.
std::vector<std::string> ParseFormats(const std::string& text);

ExportResult RunExport(const ExportOptions& options, const ExportInputs& inputs,
                       const nlohmann::json& params = nlohmann::json::object());

}  // namespace viewtour
