// Fuzz target: the safetensors reader, the `stride.arch` graph behind it and
// the model's load-time self-check (the stored reference map recomputed),
// with the library's default options, so under the engine's work caps (see
// ModelLimitsTest in tests/inference/model_limits_test.cc): a hostile file
// can not make one load take minutes.

#include "fuzz_target.h"
#include "stride/inference/cost_model.h"
#include "stride/inference/safetensors.h"
#include "tiny_model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stride::inference;
  StrideFuzzRun("safetensors_fuzz", [&] {
    const SafetensorsFile file = ParseSafetensors(data, size, "fuzz");
    const CostModel model = CostModel::FromFile(file, "fuzz", CostModel::Options{});
    (void)model;
  });
  return 0;
}

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds() {
  std::vector<std::vector<std::uint8_t>> seeds;
  for (const SeedModel& spec : SeedModels()) {
    seeds.push_back(BuildSeedModel(spec, 1));
    // A seed must load, or its mutations test only the reader: a throw here
    // ends the driver.
    const auto& bytes = seeds.back();
    (void)stride::inference::CostModel::FromFile(
        stride::inference::ParseSafetensors(bytes.data(), bytes.size(), "seed"), "seed", {});
  }
  return seeds;
}
