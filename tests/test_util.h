#pragma once

// Helpers the test suites share.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>

#include "stride/core/error.h"

namespace stride::testing {

/// The message of the InputError `f` throws, or "(no error)".
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

/// True when STRIDE_TEST_REDUCED is set to anything but 0 or nothing: the
/// sanitizer runs (scripts/sanitize.sh), where the slowest tests run a reduced
/// form (README, "Tests").
inline bool Reduced() {
  const char* v = std::getenv("STRIDE_TEST_REDUCED");
  return v != nullptr && *v != '\0' && std::string(v) != "0";
}

struct CommandResult {
  int code{-1};
  std::string output;  // stdout and stderr together
};

/// Runs the stride program with `args` (shell words) and collects its output.
inline CommandResult RunStride(const std::string& args) {
  const std::string command = std::string(STRIDE_EXE) + " " + args + " 2>&1";
  CommandResult r;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace stride::testing
