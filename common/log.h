// Logging (spdlog) and progress reporting.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

#include <spdlog/spdlog.h>

namespace viewtour {

// Sets up the default spdlog logger for one executable: "[stage] level message" on stderr.
// level: trace, debug, info, warn, error, off. Throws UsageError on an unknown level.
void InitLogging(const std::string& program, const std::string& level);

// Progress of a long loop. On an interactive terminal it redraws a bar; when stderr is a file
// (HPC logs) it prints a milestone line every ~10%: "visibility 40% 4.1M rays 12.3 s".
// Add() is thread-safe and cheap (one atomic add; printing only when a milestone is crossed).
class Progress {
 public:
  Progress(std::string label, uint64_t total, std::string unit = "items");
  ~Progress();
  void Add(uint64_t n = 1);
  void Finish();

 private:
  void Report(uint64_t done);

  std::string label_;
  std::string unit_;
  uint64_t total_;
  std::atomic<uint64_t> done_{0};
  std::atomic<int> last_step_{-1};
  bool interactive_;
  bool finished_ = false;
  std::mutex print_mutex_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace viewtour
