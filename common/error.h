// Typed errors. Library code throws these; only a stage's main() turns them into exit codes
// (SPEC §6): 2 usage/options, 3 bad or incompatible input file, 1 any other failure.
#pragma once

#include <stdexcept>
#include <string>

namespace viewtour {

constexpr int kExitOk = 0;
constexpr int kExitOther = 1;
constexpr int kExitUsage = 2;
constexpr int kExitBadInput = 3;

// Any failure that is not the user's fault (I/O trouble, a library failing, a bug).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  virtual int exit_code() const { return kExitOther; }
};

// Bad command line or option value: "--sample_spacing: -1 is below the minimum 0.001".
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& message) : Error(message) {}
  int exit_code() const override { return kExitUsage; }
};

// A bad or incompatible input file. The message names the file, what is wrong and what was
// expected: "surface.h5: /samples/normals has 2 columns, expected 3".
class InputError : public Error {
 public:
  explicit InputError(const std::string& message) : Error(message) {}
  int exit_code() const override { return kExitBadInput; }
};

}  // namespace viewtour
