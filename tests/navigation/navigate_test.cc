#include "stride/navigation/navigate.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "stride/terrain/map_io.h"
#include "test_util.h"

namespace stride::navigation {
namespace {

namespace fs = std::filesystem;
using stride::testing::RunStride;

const std::string kWeights = STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors";
const std::string kRobot = STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml";

// A tiny course: 3.2 m x 2.4 m of flat ground at 4 cm; with `wall`, a 1 m
// high wall across the whole map for x in [1.4, 1.8].
terrain::HeightMap Course(bool wall) {
  terrain::HeightMap map(80, 60, 0.04, {0, 0}, 0.0f);
  map.AddLayer("steppable", 1.0f);
  if (wall)
    for (int i = 0; i < map.rows(); ++i)
      for (int j = 0; j < map.cols(); ++j) {
        const double x = map.CellCenter({i, j}).x();
        if (x >= 1.4 && x <= 1.8) map.elevation()(i, j) = 1.0f, map.layer("steppable")(i, j) = 0.0f;
      }
  return map;
}

class Navigate : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(STRIDE_BINARY_DIR) / "navigate_test" /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A small graph, so that the sampling ends by its vertex count, never by
    // its time budget: the plan, and with it the JSON, is the same every run.
    std::ofstream(P("planner.yaml")) << "planner:\n  sampling:\n    max_vertices: 150\n"
                                        "    max_time: 600\n  time_budget:\n    base: 600\n";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }

  NavigateQuery Query(const std::string& planner) const {
    NavigateQuery q;
    q.plan.weights = kWeights;
    q.plan.planner = planner;
    q.plan.robot = kRobot;
    q.plan.config = P("planner.yaml");
    q.plan.seed = 1;
    q.plan.start = {0.8, 1.2, 0.0};
    q.plan.goals = {{1.9, 1.2, 0.0}};
    q.runs = 2;
    q.seed = 7;
    return q;
  }
  std::string Args(const std::string& map, const std::string& extra) const {
    return "navigate --weights " + kWeights + " --robot " + kRobot + " --config " +
           P("planner.yaml") + " --map " + P(map) + " " + extra;
  }
  fs::path dir_;
};

TEST_F(Navigate, EveryPlannerGivesOneOfTheFourOutcomes) {
  const terrain::HeightMap map = Course(false);
  const std::set<std::string> outcomes{"reached", "fell", "stuck", "timeout"};
  for (const char* planner : planner::kPlannerVariants) {
    const NavigateResult r = navigation::Navigate(map, Query(planner));
    ASSERT_EQ(r.runs.size(), 2u) << planner;
    EXPECT_GE(r.path.size(), 2u) << planner;
    EXPECT_EQ(r.reached + r.fell + r.stuck + r.timeout, 2) << planner;
    for (const NavigationRun& run : r.runs) {
      EXPECT_EQ(outcomes.count(NavigationOutcomeName(run.follow.walk.outcome)), 1u) << planner;
      EXPECT_GE(run.follow.edges_walked, 1) << planner;
      EXPECT_GE(run.max_risk_walked, 0.0) << planner;
      EXPECT_LE(run.max_risk_walked, 1.0) << planner;
    }
    const nlohmann::json j = NavigateJson(r, planner);
    EXPECT_EQ(j["summary"]["runs"], 2) << planner;
    EXPECT_EQ(j["plan"]["status"], "success") << planner;
  }
}

TEST_F(Navigate, TheSameSeedGivesTheSameJson) {
  terrain::SaveHeightMap(Course(false), P("course.npz"));
  const std::string args =
      Args("course.npz", "--start 0.8,1.2,0 --goal 1.9,1.2,0 --runs 2 --seed 3 --json");
  const auto a = RunStride(args + " --png " + P("runs.png"));
  ASSERT_EQ(a.code, 0) << a.output;
  const auto b = RunStride(args);
  ASSERT_EQ(b.code, 0) << b.output;
  const auto json_line = [](const std::string& out) {
    const std::size_t at = out.rfind("\n{");
    return at == std::string::npos ? std::string() : out.substr(at + 1);
  };
  ASSERT_FALSE(json_line(a.output).empty()) << a.output;
  EXPECT_EQ(json_line(a.output), json_line(b.output));
  const nlohmann::json j = nlohmann::json::parse(json_line(a.output));
  EXPECT_EQ(j["runs"].size(), 2u);
  EXPECT_TRUE(fs::exists(P("runs.png")));
}

TEST_F(Navigate, BadInputExitsWithTwo) {
  terrain::SaveHeightMap(Course(true), P("wall.npz"));
  const auto expect_two = [&](const std::string& extra, const std::string& message) {
    const auto r = RunStride(Args("wall.npz", extra));
    EXPECT_EQ(r.code, 2) << extra << ": " << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << extra << ": " << r.output;
  };
  // The wall closes the map: no path from one side to the other.
  expect_two("--start 0.8,1.2,0 --goal 2.4,1.2,0 --runs 1", "no_path");
  expect_two("--start 1.3,1.2,0 --goal 2.4,1.2,0 --runs 1",
             "start (1.3, 1.2, 0) is inside an obstacle");
  expect_two("--start 0.8,1.2,0 --goal 1.3,1.2,0 --runs 1",
             "goal (1.3, 1.2, 0) is inside an obstacle");
  // On the wall's top the robot's body is clear, but the torso boxes are not.
  expect_two("--start 1.6,1.2,0 --goal 2.4,1.2,0 --runs 1", "invalid_start");
  expect_two("--start 0.8,1.2,0 --goal 1.2,1.2,0 --runs 0", "runs: expected at least 1");
  expect_two("--start 0.8,1.2,0 --goal 1.2,1.2,0 --planner dijkstra", "unknown planner 'dijkstra'");
  EXPECT_EQ(RunStride("navigate --help").code, 0);
}

}  // namespace
}  // namespace stride::navigation
