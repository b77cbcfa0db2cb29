// The thin main() every stage executable shares (STYLE §2): parse options, handle --help,
// --version, --print_config and --describe, set up logging and threads, log the version, the
// command line and the non-default options, run, and map exceptions to exit codes.
#pragma once

#include <functional>
#include <string>

#include "common/options.h"

namespace viewtour {

struct StageInfo {
  std::string name;     // "viewtour-surface"
  std::string version;  // stage version, part of the cache key: "0.1.0"
  std::string summary;  // one line for --help
};

// "viewtour-surface 0.1.0": the producer attribute of artifacts.
inline std::string Producer(const StageInfo& info) { return info.name + " " + info.version; }

// Peak resident memory of this process so far, in MB (getrusage).
double PeakMemoryMb();

// Adds --threads and --log_level to `options` (every executable takes them).
void AddCommonOptions(Options& options);

// Runs `run` with parsed options. Returns the process exit status.
int StageMain(int argc, char** argv, const StageInfo& info, Options& options,
              const std::function<void(const Options&)>& run);

}  // namespace viewtour
