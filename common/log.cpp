#include "common/log.h"

#include <unistd.h>

#include <cstdio>

#include <spdlog/sinks/stdout_color_sinks.h>

#include "common/error.h"

namespace viewtour {

void InitLogging(const std::string& program, const std::string& level) {
  auto parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") {
    throw UsageError("--log_level: unknown level '" + level +
                     "', expected trace, debug, info, warn, error or off");
  }
  auto logger = spdlog::stderr_color_mt(program);
  logger->set_pattern("[%n] %^%l%$ %v");
  logger->set_level(parsed);
  spdlog::set_default_logger(logger);
}

namespace {
std::string HumanCount(uint64_t n) {
  char buf[32];
  if (n >= 10'000'000) {
    std::snprintf(buf, sizeof buf, "%.1fM", n / 1e6);
  } else if (n >= 10'000) {
    std::snprintf(buf, sizeof buf, "%.1fk", n / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%llu", static_cast<unsigned long long>(n));
  }
  return buf;
}
}  // namespace

Progress::Progress(std::string label, uint64_t total, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      interactive_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { Finish(); }

void Progress::Add(uint64_t n) {
  uint64_t done = done_.fetch_add(n, std::memory_order_relaxed) + n;
  if (total_ == 0 || spdlog::default_logger()->level() > spdlog::level::info) return;
  int steps = interactive_ ? 100 : 10;
  int step = static_cast<int>(std::min<uint64_t>(done, total_) * steps / total_);
  int last = last_step_.load(std::memory_order_relaxed);
  if (step > last && last_step_.compare_exchange_strong(last, step)) Report(done);
}

void Progress::Report(uint64_t done) {
  std::lock_guard<std::mutex> lock(print_mutex_);
  double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  int percent = total_ ? static_cast<int>(std::min<uint64_t>(done, total_) * 100 / total_) : 100;
  if (interactive_) {
    int width = 30, filled = percent * width / 100;
    std::fprintf(stderr, "\r%s [%s%s] %3d%% %s %s %.1f s", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 percent, HumanCount(done).c_str(), unit_.c_str(), seconds);
    if (percent >= 100) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s %d%% %s %s %.1f s\n", label_.c_str(), percent,
                 HumanCount(done).c_str(), unit_.c_str(), seconds);
  }
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (interactive_ && last_step_.load() >= 0 && last_step_.load() < 100) {
    std::fputc('\n', stderr);
  }
}

}  // namespace viewtour
