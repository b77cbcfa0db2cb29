// reconstruct-like: a seeded reconstruction-like copy of a mesh (split, jitter along the normal,
// holes, one soup, centimetres, Y up) for tests and benchmarks (issue 13, docs/surface.md).
//   reconstruct-like --mesh IN --output OUT.obj [--levels 3] [--jitter_m 0.03]
//                    [--missing 0.003] [--seed 1] [--unit_scale 100] [--up_axis y]
#include <spdlog/spdlog.h>

#include "common/stage_main.h"
#include "stages/surface/reconstruct_like.h"

int main(int argc, char** argv) {
  using namespace viewtour;
  Options o("reconstruct-like");
  o.AddInput("mesh", "input mesh (any format viewtour-surface reads)");
  o.AddOutput("output OBJ");
  o.AddInt("levels", 3, 0, 6, "midpoint subdivisions: each triangle becomes 4^levels");
  o.AddDouble("jitter_m", 0.03, 0, 10, "standard deviation of the jitter along the normal, m");
  o.AddDouble("missing", 0.003, 0, 0.99, "fraction of the triangles removed");
  o.AddInt("seed", 1, 0, 4294967295.0, "random seed");
  o.AddDouble("unit_scale", 100, 1e-6, 1e6, "output units per metre (100 = centimetres)");
  o.AddString("up_axis", "y", {"y", "z"}, "up axis of the output");
  AddCommonOptions(o);
  StageInfo info{"reconstruct-like", "0.1.0",
                 "mesh -> reconstruction-like OBJ soup (split, jitter, holes, cm, Y up)"};
  return StageMain(argc, argv, info, o, [](const Options& opt) {
    ReconstructLikeOptions r;
    r.levels = static_cast<int>(opt.GetInt("levels"));
    r.jitter_m = opt.GetDouble("jitter_m");
    r.missing = opt.GetDouble("missing");
    r.seed = static_cast<uint64_t>(opt.GetInt("seed"));
    r.unit_scale = opt.GetDouble("unit_scale");
    r.y_up = opt.GetString("up_axis") == "y";
    ReconstructLikeStats st = MakeReconstructionLike(opt.GetString("mesh"), opt.GetString("output"), r);
    spdlog::info("{}: {} faces in, {} faces and {} vertices out ({} removed)",
                 opt.GetString("output"), st.faces_in, st.faces_out, st.vertices_out,
                 st.faces_removed);
  });
}
