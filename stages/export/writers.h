// The file writers of stage export. Each writes one format from the shared context; the caller
// writes into a temporary folder and renames it, so writers need no atomicity. Ground-station
// formats hold one mission per sortie, split into parts where a sortie exceeds
// max_mission_items (docs/export.md, "Sorties and mission files").
#pragma once

#include <array>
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
  double takeoff_alt_m = 0;        // absolute height of the first sortie's takeoff point
  double takeoff_lat_deg = 0, takeoff_lon_deg = 0;
  double grid_convergence_deg = 0;  // at the start (0 for a local frame)
  std::vector<uint32_t> photo_views;  // m: solution photos that see each sample (visibility)
  nlohmann::json summary;
  long long epoch_s = 0;  // SOURCE_DATE_EPOCH or now, for timestamps inside files
};

// Number formatting shared by the text formats: fixed with `digits` decimals, no "-0".
std::string Fixed(double value, int digits);

// The colour of sortie k (0-based) wherever sorties are drawn apart (KML paths, scene.ply, the
// report): Tableau 10, in turn. RGB 0..255, and as "#rrggbb".
std::array<int, 3> SortieRgb(size_t sortie);
std::string SortieColourHex(size_t sortie);

// One ground-station file: the waypoints [first, end) of one sortie. The first part takes off,
// the last one returns to the home and lands; parts between go on from where the previous one
// ended (uploaded in flight, docs/export.md).
struct MissionPart {
  size_t sortie = 0;           // 0-based
  size_t part = 0, parts = 1;  // 0-based part of `parts`
  size_t first = 0, end = 0;   // waypoint range
  bool takes_off() const { return part == 0; }
  bool lands() const { return part + 1 == parts; }
};
// The whole sortie as one part.
MissionPart WholeSortie(const ExportContext& ctx, size_t sortie);
// File name of a part: stem_SS.ext for a sortie in one file, stem_SS_P.ext for parts (`always_part`:
// the part number even for one part, as Litchi's names). SS has at least two digits and as many as
// the largest sortie number needs, so names sort in flight order.
std::string MissionFileName(const std::string& stem, const std::string& ext, const MissionPart& part,
                            size_t sorties, bool always_part = false);

void WritePlanCsv(const ExportContext& ctx, const std::string& path);
// QGroundControl .plan and QGC WPL 110 (.waypoints): every sortie (and part) into `folder`;
// returns the file names per sortie.
std::vector<std::vector<std::string>> WriteQgcPlans(const ExportContext& ctx, const std::string& folder);
std::vector<std::vector<std::string>> WriteQgcWpls(const ExportContext& ctx, const std::string& folder);
void WriteQgcPlan(const ExportContext& ctx, const MissionPart& part, const std::string& path);
void WriteQgcWpl(const ExportContext& ctx, const MissionPart& part, const std::string& path);
// DJI WPML .kmz per sortie (and part).
std::vector<std::vector<std::string>> WriteDjiKmzs(const ExportContext& ctx, const std::string& folder);
void WriteDjiKmz(const ExportContext& ctx, const MissionPart& part, const std::string& path);
// Litchi: litchi_SS_P.csv per sortie, parts of <= min(99, max_mission_items) rows.
std::vector<std::vector<std::string>> WriteLitchi(const ExportContext& ctx, const std::string& folder);
void WriteKml(const ExportContext& ctx, const std::string& path);
void WriteGeoJson(const ExportContext& ctx, const std::string& path);
void WriteScenePly(const ExportContext& ctx, const std::string& path);
void WriteReportHtml(const ExportContext& ctx, const std::string& path);
// The samples visibility.h5 leaves unconstrained (fewer than min_views candidate poses), counted
// by the viewpoints stage's UnseenReason (/samples/unseen_reason), indexed by the enum; empty when
// --visibility is not given or viewpoints.h5 holds no reason per sample (docs/export.md).
std::vector<size_t> UnobservableByReason(const ExportContext& ctx);

// The QGC mission items (also the rows of the WPL file): one entry per item with frame,
// command and the 7 params (NaN = unset), and lat/lon/alt in p5..p7 where positional.
struct MissionItem {
  int frame = 2;
  int command = 16;
  double params[7];
};
// The items of one part: takeoff (22) at the sortie's home when it takes off, the items of its
// waypoints, return to launch (20) when it lands.
std::vector<MissionItem> BuildMissionItems(const ExportContext& ctx, const MissionPart& part);
// The parts of a sortie for QGC/WPL: as few as keep every file within max_mission_items (0 = no
// limit), cut between waypoints (a hover's items stay together). Throws UsageError when one
// waypoint's items alone exceed the limit.
std::vector<MissionPart> QgcParts(const ExportContext& ctx, size_t sortie);
// The parts of a sortie for DJI WPML: <= max_mission_items waypoints each (and <= 65536, the
// wpml:index range), balanced.
std::vector<MissionPart> DjiParts(const ExportContext& ctx, size_t sortie);

// Litchi rows (before the split): one per waypoint, plus continuation rows at the same spot
// when a hover has more actions than the 15 Litchi allows.
struct LitchiRow {
  double lat = 0, lon = 0, alt = 0, heading = 0, pitch = 0;
  std::vector<std::pair<int, double>> actions;  // (type, param), at most 15
};
std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx, size_t first, size_t end);
std::vector<LitchiRow> BuildLitchiRows(const ExportContext& ctx);  // every waypoint
// Sizes of the parts for `rows` rows: <= `cap` each, balanced so none has a single row when
// rows >= 2 (needs cap >= 2).
std::vector<size_t> LitchiSplit(size_t rows, size_t cap = 99);

}  // namespace viewtour
