// The file writers of stage export. Each writes one format into `path` from the shared context;
// the caller writes into a temporary folder and renames it, so writers need no atomicity.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/artifacts.h"
#include "stages/export/export.h"
#include "stages/export/flight.h"

namespace viewtour {

struct ExportContext {
  const ExportOptions* options = nullptr;
  const ExportInputs* inputs = nullptr;  // the input paths (the report reads their headers)
  const SurfaceData* surface = nullptr;
  const ViewpointsData* viewpoints = nullptr;
  const GraphData* graph = nullptr;
  const SolutionData* solution = nullptr;
  const VisibilityData* visibility = nullptr;  // null when --visibility was not given
  Flight flight;                               // geo-referenced when `georeferenced`
  bool georeferenced = false;
  std::string georef_description;
  double takeoff_alt_m = 0;        // absolute height of the takeoff point
  double takeoff_lat_deg = 0, takeoff_lon_deg = 0;
  double grid_convergence_deg = 0;  // at the start (0 for a local frame)
  std::vector<uint32_t> photo_views;  // m: solution photos that see each sample (visibility)
  nlohmann::json summary;
  long long epoch_s = 0;  // SOURCE_DATE_EPOCH or now, for timestamps inside files
};

// Number formatting shared by the text formats: fixed with `digits` decimals, no "-0".
std::string Fixed(double value, int digits);

void WritePlanCsv(const ExportContext& ctx, const std::string& path);
void WriteQgcPlan(const ExportContext& ctx, const std::string& path);
void WriteQgcWpl(const ExportContext& ctx, const std::string& path);
void WriteDjiKmz(const ExportContext& ctx, const std::string& path);
// Writes litchi_01.csv, litchi_02.csv ... into `folder`; returns the file names.
std::vector<std::string> WriteLitchi(const ExportContext& ctx, const std::string& folder);
void WriteKml(const ExportContext& ctx, const std::string& path);
void WriteGeoJson(const ExportContext& ctx, const std::string& path);
void WriteScenePly(const ExportContext& ctx, const std::string& path);
void WriteReportHtml(const ExportContext& ctx, const std::string& path);

// The QGC mission items (also the rows of the WPL file): one entry per item with frame,
// command and the 7 params (NaN = unset), and lat/lon/alt in p5..p7 where positional.
struct MissionItem {
  int frame = 2;
  int command = 16;
  double params[7];
};
std::vector<MissionItem> BuildMissionItems(const ExportContext& ctx);

// Litchi rows (before the split): one per waypoint, plus continuation rows at the same spot
// when a hover has more actions than the 15 Litchi allows.
struct LitchiRow {
  double lat = 0, lon = 0, alt = 0, heading = 0, pitch = 0;
  std::vector<std::pair<int, double>> actions;  // (type, param), at most 15
};
std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx);
// Sizes of the Litchi missions for `rows` rows: ≤ 99 each, balanced so none has a single row.
std::vector<size_t> LitchiSplit(size_t rows);

}  // namespace viewtour
