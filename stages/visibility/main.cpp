// viewtour-visibility: the coverage matrix of SPEC §2.3 as the CSR of SPEC §3; also chunk runs
// (--range_start/--range_size) and their --merge.
#include "common/stage_main.h"
#include "stages/visibility/visibility.h"

int main(int argc, char** argv) {
  viewtour::StageInfo info{"viewtour-visibility", "0.1.0",
                           "which camera poses see which surface samples (Embree occlusion rays)"};
  viewtour::Options options("visibility");
  viewtour::DeclareVisibilityOptions(options);
  viewtour::AddCommonOptions(options);
  return viewtour::StageMain(argc, argv, info, options, [&](const viewtour::Options& o) {
    viewtour::RunVisibilityStage(o, viewtour::Producer(info));
  });
}
