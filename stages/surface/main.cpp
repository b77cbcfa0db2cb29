#include "common/stage_main.h"
#include "stages/surface/surface_stage.h"

int main(int argc, char** argv) {
  viewtour::Options options("surface");
  viewtour::DeclareSurfaceOptions(options);
  return viewtour::StageMain(argc, argv, viewtour::SurfaceStageInfo(), options,
                             viewtour::RunSurfaceStage);
}
