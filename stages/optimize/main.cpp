// viewtour-optimize: chooses the tour and the photos (SPEC §2.5, §2.6).
#include "common/stage_main.h"
#include "stages/optimize/optimize.h"

int main(int argc, char** argv) {
  viewtour::Options options("optimize");
  viewtour::AddOptimizeOptions(options);
  viewtour::StageInfo info{"viewtour-optimize", viewtour::kOptimizeVersion,
                           "choose the tour and the photos: the dual-layer GA, greedy, or CBC"};
  return viewtour::StageMain(argc, argv, info, options, viewtour::RunOptimize);
}
