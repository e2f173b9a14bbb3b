// Planning on what the robot sees (issue: height maps from point clouds):
// `stride bench mapping`'s fixed cases and a few random terrains, judged as
// its summary reports them, through the built program.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "test_util.h"

namespace stride {
namespace {

using testing::RunStride;

// The JSON line of `stride bench mapping ... --json` (the table goes to stderr).
nlohmann::json BenchJson(const std::string& args) {
  const std::string s = STRIDE_SOURCE_DIR;
  const auto r =
      RunStride("bench mapping --weights " + s + "/weights/motion_cost.safetensors --robot " + s +
                "/configs/robots/anymal_c.yaml --sensor " + s + "/configs/sensors/anymal_c.yaml " +
                args + " --json");
  EXPECT_EQ(r.code, 0) << r.output;
  std::istringstream lines(r.output);
  std::string line, last;
  while (std::getline(lines, line))
    if (!line.empty() && line[0] == '{') last = line;
  return nlohmann::json::parse(last);
}

TEST(SensedMaps, TunnelInclineCliffAndNoFalseFreePaths) {
  const nlohmann::json j = BenchJson("--terrains 6 --seed 3");
  const auto& cases = j["cases"];
  // A tunnel 0.8 m high: its roof is a wall of spikes without the ceiling
  // filter and the overhang rule, and gone with them.
  EXPECT_GT(cases["tunnel_spikes"]["inpainting_only"].get<int>(), 20) << cases.dump();
  EXPECT_EQ(cases["tunnel_spikes"]["default"].get<int>(), 0) << cases.dump();
  // A 20 degree incline sensed from its foot: virtual surfaces let the
  // planner go at least 30% farther up.
  EXPECT_GE(cases["incline_reach"]["gain"].get<double>(), 0.3) << cases.dump();
  // A 1 m cliff: no path from any sensed map ends within the safety margin.
  EXPECT_FALSE(cases["cliff_ends_unsafe"]["inpainting_only"].get<bool>());
  EXPECT_FALSE(cases["cliff_ends_unsafe"]["default"].get<bool>());
  // Paths planned on the default pipeline's maps are valid on the ground truth.
  const auto& d = j["summary"]["default"];
  EXPECT_GE(d["planned"].get<int>(), 4) << j["summary"].dump();
  EXPECT_LE(d["false_free"].get<int>(), d["planned"].get<int>() / 100) << j["summary"].dump();
}

TEST(SensedMaps, BadBenchArgumentsAreExitTwo) {
  EXPECT_EQ(RunStride("bench mapping --terrains -1").code, 2);
  EXPECT_EQ(RunStride("bench mapping --sensor /nonexistent.yaml").code, 2);
}

}  // namespace
}  // namespace stride
