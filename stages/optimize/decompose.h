// City-scale decomposition of the optimize stage (docs/decomposition.md): the usable viewpoints
// are split into regions by recursive coordinate bisection, each region is solved as its own
// instance by the GA (in parallel, or as Slurm array tasks), and the region plans are stitched
// into one plan: tours joined (patching cycles by a 2-exchange, or concatenated into the giant
// tour that the sortie split cuts), samples of the seams repaired so that every constrained
// sample keeps >= kappa photos, then a global improvement pass.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/instance.h"
#include "stages/optimize/ga.h"

namespace viewtour {

// Regions for `regions` (0: auto, about `region_viewpoints` usable viewpoints per region;
// 1: monolithic; N: exactly N, at most one per usable viewpoint). 1 means no decomposition.
int RegionCount(const Instance& instance, int regions, int region_viewpoints);

// One region's plan in the instance's (global) indices: its tour from its anchor (the start, a
// home's first stop is not included with a limited battery) and its photos.
struct RegionPlan {
  int region = -1;
  std::vector<uint32_t> tour;
  std::vector<std::pair<uint32_t, uint16_t>> photos;
  double fitness = 0;  // F of the region's own instance
  double generations = 0;
  std::string status;
};

class Decomposition {
 public:
  Decomposition(const Instance& instance, int num_regions);

  int num_regions() const { return num_regions_; }
  // Viewpoints of region r (usable in the region's own instance), ascending.
  const std::vector<uint32_t>& members(int r) const { return members_[r]; }
  // Region owning sample l (-1: none sees it), and whether it is a seam sample: constrained, but
  // no single region has kappa poses for it, so only the stitch's repair covers it.
  int32_t sample_region(uint32_t l) const { return sample_region_[l]; }
  size_t seam_samples() const { return seam_samples_; }

  // The region's own instance (local indices, the global normalizers E_norm, C_max, P_norm so
  // that region F adds up to the plan's), and local -> global viewpoint indices.
  Instance RegionInstance(int r, std::vector<uint32_t>* local_to_global) const;
  // Solves region r with the GA (seed derived from options.seed and r).
  RegionPlan SolveRegion(int r, const GaOptions& options) const;
  // Joins the region plans (one per region, in any order) into one plan of the whole instance
  // and improves it over the seams until `time_limit_s` (0: a fixed number of rounds).
  SolveResult Stitch(std::vector<RegionPlan> plans, const GaOptions& options, double time_limit_s) const;

 private:
  const Instance& in_;
  int num_regions_ = 1;
  std::vector<int32_t> region_of_;                  // n: -1 for homes / unusable / dropped
  std::vector<uint32_t> anchor_;                    // per region: local 0 (unlimited battery)
  std::vector<std::vector<uint32_t>> members_;      // per region, ascending (anchor included)
  std::vector<int32_t> sample_region_;              // m
  std::vector<uint8_t> sample_constrained_;         // m: constrained in its region's instance
  size_t seam_samples_ = 0;
};

// With a time limit T, the regions share kRegionShare of it, the stitch the rest.
constexpr double kRegionShare = 0.7;

// The GA time limit of each of `regions` regions solved in parallel within kRegionShare of
// `time_limit_s` (0: none).
double RegionTimeLimit(double time_limit_s, int regions);
// Solves the listed regions in parallel (TBB; isolated, each region's GA with its own threads)
// within kRegionShare of options.time_limit_s.
std::vector<RegionPlan> SolveRegions(const Decomposition& d, const std::vector<int>& regions,
                                     const GaOptions& options);

// The whole decomposed solve in one process: regions in parallel (TBB), then the stitch.
// With a time limit, the regions share kRegionShare of it and the stitch takes the rest.
SolveResult RunDecomposed(const Instance& instance, const GaOptions& options, int num_regions);

}  // namespace viewtour
