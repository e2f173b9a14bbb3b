#pragma once

// What every fuzz target of fuzz/ defines besides libFuzzer's entry point:
//
//   LLVMFuzzerTestOneInput  one input; every input must be accepted or
//                           rejected with stride::InputError; anything else (a
//                           crash, a sanitizer report, another exception) is a
//                           bug and aborts, so libFuzzer keeps the input
//   StrideFuzzBuiltinSeeds  inputs the target makes itself (may be none), for
//                           the standalone driver when it is given no corpus
//
// libFuzzer (Clang, scripts/fuzz.sh) uses only the first; the standalone
// driver (standalone_driver.cc: any compiler, the test suite) uses both.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <vector>

#include "stride/core/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds();

/// Runs `body()`: an InputError is the expected outcome of a bad input; any
/// other exception is a bug, reported, and aborts.
template <typename Body>
void StrideFuzzRun(const char* target, Body&& body) {
  try {
    body();
  } catch (const stride::InputError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: unexpected exception: %s\n", target, e.what());
    std::abort();
  }
}
