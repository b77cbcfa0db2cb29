// Stage visibility (SPEC §2.3, §3): which poses (viewpoint k, direction a) see which surface
// samples, and for each (pose, sample) the hemisphere bits. The output is a CSR over poses
// p = k·|A| + a with ascending samples per pose. Work runs over viewpoints (TBB) and the result
// does not depend on the thread count.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/artifacts.h"
#include "common/options.h"

namespace viewtour {

struct VisibilityOptions {
  long long min_views = 3;             // κ: a sample is constrained iff |S_l| >= κ
  long long hemisphere_points = 16;    // K <= 32
  double hemisphere_radius_deg = 25;   // cone around each hemisphere direction
  double max_incidence_deg = 70;       // angle(n, ĉ) limit
  double min_distance = -1;            // m; < 0: the safety distance of viewpoints.h5
  double max_distance = -1;            // m; < 0: 2 · d_view of viewpoints.h5
  double frame_margin = 0.05;          // fraction of the half-FOV tangent kept as margin
  double epsilon_m = 0.01;             // ray start offset along the normal (SPEC: 1 cm)
  void Check() const;                  // throws UsageError
};

void DeclareVisibilityOptions(Options& options);
VisibilityOptions VisibilityOptionsFrom(const Options& options);

// Fibonacci hemisphere of K unit directions (local frame, z up): K by 3, and γ_h = h_z.
void FibonacciHemisphere(int k, std::vector<float>* directions, std::vector<float>* gamma);

// The result for the viewpoint range [first, first + count): CSR over those viewpoints' poses.
struct CoverageChunk {
  uint32_t first_viewpoint = 0, num_viewpoints_in_chunk = 0;
  uint32_t num_viewpoints = 0, num_directions = 0, num_samples = 0;
  std::vector<uint64_t> pose_ptr;     // count·A + 1
  std::vector<uint32_t> sample;       // ascending within a pose
  std::vector<uint32_t> hemi;
  std::vector<uint32_t> view_count;   // m: poses of this chunk seeing each sample
  double min_distance = 0, max_distance = 0;  // resolved
  uint64_t rays_cast = 0, pairs_tested = 0, visible_pairs = 0;
  double seconds = 0;  // compute time (not recorded in reproducible mode)
  // Timings only (never in the artifact's data, zero in reproducible mode): the BVH build,
  // the per-viewpoint loop (culling, frames, ray streams, lists), and the raw-Embree probe:
  // the stage's own rays of every 16th viewpoint (at most kRawProbeMaxRays) cast again one by
  // one with plain rtcOccluded1, in viewpoint order, on the same scene and threads.
  double build_seconds = 0, loop_seconds = 0;
  uint64_t probe_rays = 0;
  double probe_seconds = 0;
  // Probe rays whose single-ray answer differs from the stream's (rays through an edge or a
  // vertex, where Embree's packet and single-ray triangle tests may round differently).
  uint64_t probe_differ = 0;
};
constexpr uint64_t kRawProbeMaxRays = 500000;
constexpr uint32_t kRawProbeStride = 16;

// Resolved distance window from the options and viewpoints.h5's stats/params.
void ResolveDistances(const VisibilityOptions& options, const ViewpointsData& viewpoints,
                      const nlohmann::json& viewpoints_params, double* min_distance,
                      double* max_distance);

// Computes the chunk [first, first + count) (count is clipped to n). No file I/O.
CoverageChunk ComputeCoverage(const VisibilityOptions& options, const SurfaceData& surface,
                              const ViewpointsData& viewpoints, double min_distance,
                              double max_distance, uint32_t first, uint32_t count);

// Joins chunks that tile [0, n) (in any order) and fills view counts, constrained, hemisphere
// and stats. Throws InputError if they do not tile.
VisibilityData AssembleVisibility(const VisibilityOptions& options, const SurfaceData& surface,
                                  std::vector<CoverageChunk> chunks);

// File level: a normal run, a chunk run (--range_start/--range_size) or --merge.
void RunVisibilityStage(const Options& options, const std::string& producer);

}  // namespace viewtour
