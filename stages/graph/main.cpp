// viewtour-graph: the flight graph over the candidate viewpoints (SPEC §2.4).
#include "common/stage_main.h"
#include "stages/graph/graph.h"

int main(int argc, char** argv) {
  viewtour::StageInfo info{"viewtour-graph", "0.2.0",
                           "collision-free directed flight graph with energies and closure paths"};
  viewtour::Options options("graph");
  viewtour::DeclareGraphOptions(options);
  viewtour::AddCommonOptions(options);
  return viewtour::StageMain(argc, argv, info, options, [&](const viewtour::Options& o) {
    viewtour::RunGraphStage(o, viewtour::Producer(info));
  });
}
