// Poisson-disk sampling of a triangle mesh (SPEC §2.1).
#pragma once

#include <cstdint>
#include <vector>

namespace viewtour {

struct PoissonOptions {
  double spacing_m = 1.0;   // r: no two samples closer than this
  uint64_t seed = 1;
  // Oversampling: candidates per r² of area (area-weighted uniform points, CGAL's
  // Random_points_in_triangle_3 with a per-triangle seed).
  double candidates_per_r2 = 5.0;
  bool fill = true;  // also offer each face's centroid and points every r/2 along its edges
};

struct PoissonResult {
  std::vector<double> points;   // m by 3, on the surface
  std::vector<uint32_t> face;   // m, the face each sample lies on (sorted by face)
  uint64_t candidates = 0;      // random candidates generated
  uint64_t fill_candidates = 0; // centroid/edge candidates generated
  double area_m2 = 0;           // area of the eligible faces
};

// Samples the faces with eligible[f] != 0 (`eligible` empty: all faces). vertices: V by 3,
// faces: F by 3. Candidates are processed cell by cell (cells of size r, grouped in blocks of
// 8×8×8 cells and 8 block colours so that blocks of one colour run in parallel) and a
// candidate is kept iff no kept sample is within r. The result is the same for any thread
// count. Expected density on a large plane: kPoissonDensity / r² samples per m².
PoissonResult PoissonDiskSample(const std::vector<double>& vertices,
                                const std::vector<uint32_t>& faces,
                                const std::vector<uint8_t>& eligible,
                                const PoissonOptions& options);

// Samples per r² on a large flat surface with the default options (measured, see
// docs/surface.md; the random-sequential-adsorption jamming limit is 0.697).
constexpr double kPoissonDensity = 0.67;

}  // namespace viewtour
