// Internal to the exact solver: the subtour cut generator CBC calls (lazy constraints at integer
// points, cuts at fractional ones) and the MPS writer. Includes CBC/Cgl headers: keep it out of
// widely included headers.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <string>

#include <CglCutGenerator.hpp>
#include <OsiRowCut.hpp>

#include "stages/optimize/mip_model.h"

namespace viewtour {
namespace mip {

struct CutCounter {
  std::atomic<long long> calls{0}, cuts{0};
};

// A subtour cut as a CBC row: sum of x over arcs entering S - y_k >= 0, globally valid.
OsiRowCut ToRowCut(const ExactModel& model, const SubtourCut& cut);

class SubtourCutGenerator : public CglCutGenerator {
 public:
  // After `deadline` only integer points are separated (lazy rows, needed for correctness):
  // CBC checks its time limit between root cut passes only, so fractional separation there
  // would keep the root loop going past the limit.
  SubtourCutGenerator(const ExactModel* model, std::shared_ptr<CutCounter> counter,
                      std::chrono::steady_clock::time_point deadline =
                          std::chrono::steady_clock::time_point::max());
  CglCutGenerator* clone() const override;
  void generateCuts(const OsiSolverInterface& si, OsiCuts& cs,
                    const CglTreeInfo info = CglTreeInfo()) override;

 private:
  const ExactModel* model_;
  std::shared_ptr<CutCounter> counter_;
  std::chrono::steady_clock::time_point deadline_;
};

// Writes the model (with its constant as a column fixed at 1) as free MPS; temp name + rename.
void WriteModelMps(const ExactModel& model, const std::string& path);

}  // namespace mip
}  // namespace viewtour
