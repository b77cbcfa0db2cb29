// viewtour-export: flight plans, 3D scene and report from a solution (SPEC §4).
#include "common/stage_main.h"
#include "stages/export/export.h"

int main(int argc, char** argv) {
  using namespace viewtour;
  Options options("export");
  AddExportOptions(options);
  AddCommonOptions(options);
  StageInfo info{"viewtour-export", "0.2.0",
                 "flight plans (QGC, DJI WPML, Litchi, KML, GeoJSON), scene.ply and report.html "
                 "from solution.h5"};
  return StageMain(argc, argv, info, options, [](const Options& o) {
    ExportInputs in;
    in.surface = o.GetString("surface");
    in.viewpoints = o.GetString("viewpoints");
    in.graph = o.GetString("graph");
    in.solution = o.GetString("solution");
    if (o.IsSet("visibility")) in.visibility = o.GetString("visibility");
    in.output = o.GetString("output");
    RunExport(ExportOptionsFrom(o), in, o.OutputParams());
  });
}
