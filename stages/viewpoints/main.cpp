// viewtour-viewpoints: candidate viewpoints, the start, the mandatory set and the camera
// directions (SPEC §2.2).
#include "common/stage_main.h"
#include "stages/viewpoints/viewpoints.h"

int main(int argc, char** argv) {
  viewtour::StageInfo info{"viewtour-viewpoints", "0.1.2",
                           "candidate viewpoints, start, mandatory set and camera directions"};
  viewtour::Options options("viewpoints");
  viewtour::DeclareViewpointsOptions(options);
  viewtour::AddCommonOptions(options);
  return viewtour::StageMain(argc, argv, info, options, [&](const viewtour::Options& o) {
    viewtour::RunViewpointsStage(o, viewtour::Producer(info));
  });
}
