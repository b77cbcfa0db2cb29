// Running child processes: the stage executables, sbatch, squeue.
#pragma once

#include <string>
#include <vector>

namespace viewtour::runner {

struct ProcessResult {
  int exit_code = -1;  // the exit status, or 128 + signal when killed by a signal
  int signal = 0;      // the signal that killed it, 0 if it exited
  std::string output;  // captured stdout (RunCapture only)
};

// Runs argv[0] (a path, or a name looked up in PATH) with stdout captured; stderr goes to
// `stderr_path` when given, else it is inherited. Throws Error if it cannot be started.
ProcessResult RunCapture(const std::vector<std::string>& argv,
                         const std::string& stderr_path = "");

// Runs argv with stdout and stderr appended to `log_path`, in `cwd` when given.
ProcessResult RunToLog(const std::vector<std::string>& argv, const std::string& log_path,
                       const std::string& cwd = "");

// The absolute path of the running executable (/proc/self/exe).
std::string SelfExe();

// A shell-quoted word: abc stays abc, 'a b' for anything else.
std::string ShellQuote(const std::string& word);

}  // namespace viewtour::runner
