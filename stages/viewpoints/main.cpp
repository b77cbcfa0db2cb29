// viewtour-viewpoints: candidate viewpoints, the start, the mandatory set, the homes and the camera
// directions (SPEC §2.2, §2.7).
#include "common/stage_main.h"
#include "stages/viewpoints/viewpoints.h"

int main(int argc, char** argv) {
  viewtour::StageInfo info{"viewtour-viewpoints", "0.3.0",
                           "candidate viewpoints, start, mandatory set, homes and camera directions"};
  viewtour::Options options("viewpoints");
  viewtour::DeclareViewpointsOptions(options);
  viewtour::AddCommonOptions(options);
  return viewtour::StageMain(argc, argv, info, options, [&](const viewtour::Options& o) {
    viewtour::RunViewpointsStage(o, viewtour::Producer(info));
  });
}
