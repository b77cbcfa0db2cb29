#include "common/stage_main.h"

#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>

#include <sys/resource.h>

#include <tbb/global_control.h>

#include "common/error.h"
#include "common/log.h"

namespace viewtour {

double PeakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // ru_maxrss is in KiB on Linux
}

void AddCommonOptions(Options& options) {
  options.AddInt("threads", 0, 0, 4096, "worker threads (0 = all cores)", false);
  options.AddString("log_level", "info", {"trace", "debug", "info", "warn", "error", "off"},
                    "log verbosity", false);
}

int StageMain(int argc, char** argv, const StageInfo& info, Options& options,
              const std::function<void(const Options&)>& run) {
  std::vector<std::string> args(argv + 1, argv + argc);
  bool help = false, version = false, print_config = false, describe = false;
  std::vector<std::string> rest;
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") help = true;
    else if (a == "--version") version = true;
    else if (a == "--print_config") print_config = true;
    else if (a == "--describe") describe = true;
    else rest.push_back(a);
  }
  try {
    if (help) {
      std::cout << options.HelpText(info.summary);
      return kExitOk;
    }
    if (version) {
      std::cout << Producer(info) << "\n";
      return kExitOk;
    }
    if (describe) {
      nlohmann::json d = {{"stage", info.name}, {"version", info.version},
                          {"options", options.Describe()}};
      std::cout << d.dump(2) << "\n";
      return kExitOk;
    }
    options.Parse(rest);
    if (print_config) {
      std::cout << options.AllValues().dump(2) << "\n";
      return kExitOk;
    }
    options.CheckRequired();
    InitLogging(info.name, options.GetString("log_level"));
    std::unique_ptr<tbb::global_control> threads;
    if (options.GetInt("threads") > 0) {
      threads = std::make_unique<tbb::global_control>(
          tbb::global_control::max_allowed_parallelism,
          static_cast<size_t>(options.GetInt("threads")));
    }
    std::string cmdline;
    for (int i = 0; i < argc; ++i) cmdline += (i ? " " : "") + std::string(argv[i]);
    spdlog::info("{} ({})", Producer(info), cmdline);
    spdlog::info("non-default options: {}", options.NonDefault().dump());
    auto start = std::chrono::steady_clock::now();
    run(options);
    double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    spdlog::info("done in {:.2f} s, peak memory {:.1f} MB", seconds, PeakMemoryMb());
    return kExitOk;
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", info.name.c_str(), e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", info.name.c_str(), e.what());
    return kExitOther;
  }
}

}  // namespace viewtour
