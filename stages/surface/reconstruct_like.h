// Turns a clean mesh into a reconstruction-like one (issue 13, docs/surface.md "Reconstruction-
// like test meshes"): every triangle split into 4^levels, each vertex jittered along its normal,
// a fraction of the triangles removed, written as one unnamed OBJ soup in centimetres with Y up
// (what photogrammetry software exports). Seeded; the same input and options give the same file.
#pragma once

#include <cstdint>
#include <string>

namespace viewtour {

struct ReconstructLikeOptions {
  int levels = 3;             // each triangle becomes 4^levels (midpoint subdivision)
  double jitter_m = 0.03;     // standard deviation of the jitter along the vertex normal
  double missing = 0.003;     // fraction of the final triangles removed (holes)
  uint64_t seed = 1;
  double unit_scale = 100;    // output units per metre (100: centimetres)
  bool y_up = true;           // write Y up ((x, y, z) -> (x, z, -y))
};

struct ReconstructLikeStats {
  uint64_t faces_in = 0, faces_out = 0, vertices_out = 0, faces_removed = 0;
};

// Reads `input` (any format viewtour-surface reads, brought Z-up the same way), writes `output`
// atomically. Throws InputError for unreadable input, UsageError for bad options.
ReconstructLikeStats MakeReconstructionLike(const std::string& input, const std::string& output,
                                            const ReconstructLikeOptions& options);

}  // namespace viewtour
