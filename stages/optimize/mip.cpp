// The exact model with CBC; see mip.h and docs/exact.md.
#include "stages/optimize/mip.h"

#include <cstdio>

namespace viewtour {

MipResult SolveMip(const Instance& instance, const MipOptions& options) {
  (void)instance;
  (void)options;
  MipResult result;
  result.status = "no_solution";
  return result;
}

MipResult ComputeLowerBound(const Instance& instance, const MipOptions& options) {
  (void)instance;
  (void)options;
  MipResult result;
  result.status = "bound";
  return result;
}

std::string MipStatusLine(const MipResult& result) {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, "mip: status=%s F=%.9g bound=%.9g gap=%.4f%% nodes=%lld seconds=%.2f",
                result.status.c_str(), result.objective, result.bound, 100 * result.gap,
                result.nodes, result.seconds);
  return buffer;
}

}  // namespace viewtour
