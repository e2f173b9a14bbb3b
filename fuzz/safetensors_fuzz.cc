// Fuzz target: the safetensors reader and the model loader behind it.
// Any input must either load or throw stride::InputError; anything else (a
// crash, a sanitizer report, another exception) is a bug.
//
// libFuzzer:  clang++ -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined
//               -DSTRIDE_LIBFUZZER fuzz/*.cc inference/src/*.cc ... (see fuzz/README.md)
// Otherwise standalone_driver.cc supplies main(): a seeded random mutator
// that the test suite runs for a few seconds.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "stride/core/error.h"
#include "stride/inference/cost_model.h"
#include "stride/inference/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stride::inference;
  try {
    const SafetensorsFile file = ParseSafetensors(data, size, "fuzz");
    CostModel::Options options;
    const CostModel model = CostModel::FromFile(file, "fuzz", options);
    (void)model;
  } catch (const stride::InputError&) {
    // The expected outcome for a bad file.
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: unexpected exception: %s\n", e.what());
    std::abort();
  }
  return 0;
}
