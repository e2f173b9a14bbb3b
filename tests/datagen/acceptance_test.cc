// Issue 12's acceptance table (datagen/acceptance.h) judged on hand-made rows,
// and the `stride rollout` command line: deterministic JSON with every trial's
// end state, exit code 2 with the file and key on bad input.

#include "stride/datagen/acceptance.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/terrain/map_io.h"
#include "test_robot.h"
#include "test_util.h"

namespace stride::datagen {
namespace {

// A row of `trials` valid trials, `successes` of them successes, each
// arriving after `time` s with `energy` J, settled well inside the default rule.
AcceptanceRow MakeRow(const std::string& name, int trials, int successes, double time = 2.0,
                      double energy = 100.0) {
  AcceptanceRow r;
  r.name = name;
  r.trials = trials;
  r.labels.n_success = successes;
  r.labels.risk = 1.0 - static_cast<double>(successes) / trials;
  r.labels.time = successes > 0 ? time : NAN;
  r.labels.energy = successes > 0 ? energy : NAN;
  r.success_rate = static_cast<double>(successes) / trials;
  r.success_times.assign(successes, time);
  r.success_ends.assign(successes, EndState{0.05, 0.02, 4});
  return r;
}

// Rows on which every check passes.
std::vector<AcceptanceRow> PassingRows() {
  std::vector<AcceptanceRow> rows;
  for (const AcceptanceCase& c : AcceptanceCases()) rows.push_back(MakeRow(c.name, 100, 100));
  for (AcceptanceRow& r : rows) {
    if (r.name == "edge_0.6_pushes" || r.name == "turn_180_pushes") r = MakeRow(r.name, 100, 95);
    if (r.name == "flat_0.25_pushes") r = MakeRow(r.name, 100, 99);
    if (r.name == "flat_0.5_pushes") r = MakeRow(r.name, 100, 96);  // risks 0.01 and 0.04
    if (r.name == "flat_0.5") r = MakeRow(r.name, 100, 100, 2.0, 100.0);
    if (r.name == "slope_10_up") r = MakeRow(r.name, 100, 90, 2.5, 140.0);
    if (r.name == "slope_37_down") r = MakeRow(r.name, 100, 30, 1.8, 90.0);  // 1.8 = 0.9 x 2.0
  }
  return rows;
}

AcceptanceRow& Row(std::vector<AcceptanceRow>& rows, const std::string& name) {
  for (AcceptanceRow& r : rows)
    if (r.name == name) return r;
  ADD_FAILURE() << "no row " << name;
  return rows.front();
}

// The requirements of the checks that fail.
std::set<std::string> Failed(const std::vector<AcceptanceRow>& rows,
                             const RolloutOptions& options = {}) {
  std::set<std::string> failed;
  for (const AcceptanceCheck& c : CheckAcceptance(rows, options))
    if (!c.passed) failed.insert(c.requirement.substr(0, c.requirement.find(':')));
  return failed;
}

const std::string kEdgePushes =
    "flat, default pushes, 0.6 m edge in a random direction with a random yaw change";
const std::string kTurnPushes = "flat, default pushes, turn in place by 180 deg";
const std::string kEdge =
    "flat, no pushes, 0.6 m edge in a random direction with a random yaw change";
const std::string kTurn = "flat, no pushes, turn in place by 180 deg";
const std::string kRisks = "flat, default pushes, straight 0.25 m and 0.5 m edges";
const std::string kSlope10 = "10 deg slope, uphill 0.5 m, no pushes";
const std::string kSlope37 = "37 deg slope, downhill 0.5 m";
const std::string kSettled = "every successful trial";

TEST(Acceptance, TableHasTheIssuesRows) {
  std::map<std::string, AcceptanceCase> cases;
  for (AcceptanceCase& c : AcceptanceCases()) cases.emplace(c.name, std::move(c));
  ASSERT_EQ(cases.size(), 9u);
  EXPECT_EQ(cases.at("edge_0.6_pushes").random_edge, 0.6);
  EXPECT_TRUE(cases.at("edge_0.6_pushes").pushes);
  EXPECT_EQ(cases.at("edge_0.6").random_edge, 0.6);
  EXPECT_FALSE(cases.at("edge_0.6").pushes);
  EXPECT_NEAR(std::abs(cases.at("turn_180").goal.yaw), M_PI, 1e-12);
  EXPECT_EQ(cases.at("turn_180").goal.x, 0.0);
  EXPECT_TRUE(cases.at("turn_180_pushes").pushes);
  EXPECT_EQ(cases.at("flat_0.25_pushes").goal.x, 0.25);
  EXPECT_EQ(cases.at("flat_0.5_pushes").goal.x, 0.5);
  EXPECT_FALSE(cases.at("flat_0.5").pushes);
  EXPECT_FALSE(cases.at("slope_10_up").pushes);
  // Up and down the slopes: the goal is 0.5 m along x, higher for 10 deg, lower for 37 deg.
  for (const auto& [name, sign] :
       {std::pair<std::string, double>{"slope_10_up", 1.0}, {"slope_37_down", -1.0}}) {
    const AcceptanceCase& c = cases.at(name);
    EXPECT_EQ(c.goal.x, 0.5);
    EXPECT_GT(sign * (c.map.HeightAt({0.5, 0.0}) - c.map.HeightAt({0.0, 0.0})), 0.08) << name;
  }
  EXPECT_NEAR(cases.at("slope_37_down").map.HeightAt({0.5, 0.0}),
              -0.5 * std::tan(37.0 * M_PI / 180.0), 0.03);
}

TEST(Acceptance, EachTrialOfARandomEdgeCaseDrawsItsOwnGoal) {
  AcceptanceCase edge{"edge", FlatTestMap(), {}, {}, 0.0, false};
  edge.start = {0.2, -0.1, 0.5};
  edge.random_edge = 0.6;
  double min_yaw_change = 10.0, max_yaw_change = -10.0;
  int left = 0;
  for (std::uint64_t k = 0; k < 200; ++k) {
    const Pose2 g = AcceptanceGoal(edge, RandomStream(3, {0, k}));
    EXPECT_NEAR(std::hypot(g.x - edge.start.x, g.y - edge.start.y), 0.6, 1e-12);
    const double change = WrapAngle(g.yaw - edge.start.yaw);
    min_yaw_change = std::min(min_yaw_change, change);
    max_yaw_change = std::max(max_yaw_change, change);
    left += g.y > edge.start.y;
    // The same stream gives the same goal.
    const Pose2 again = AcceptanceGoal(edge, RandomStream(3, {0, k}));
    EXPECT_EQ(g.x, again.x);
    EXPECT_EQ(g.yaw, again.yaw);
  }
  EXPECT_LT(min_yaw_change, -2.8);
  EXPECT_GT(max_yaw_change, 2.8);
  EXPECT_GT(left, 60);
  EXPECT_LT(left, 140);
  const Pose2 a = AcceptanceGoal(edge, RandomStream(3, {0, 0}));
  const Pose2 b = AcceptanceGoal(edge, RandomStream(3, {0, 1}));
  EXPECT_NE(a.x, b.x);
  // A fixed-goal case keeps its goal.
  AcceptanceCase fixed{"fixed", FlatTestMap(), {}, {}, 0.0, false};
  fixed.goal = {0.5, 0.0, 0.0};
  const Pose2 f = AcceptanceGoal(fixed, RandomStream(3));
  EXPECT_EQ(f.x, 0.5);
  EXPECT_EQ(f.yaw, 0.0);
}

TEST(Acceptance, TerrainSuiteJudgesEachFeatureAndItsUpperBounds) {
  const auto terrain = AcceptanceSuite::kTerrain;
  EXPECT_EQ(ParseAcceptanceSuite("terrain"), terrain);
  EXPECT_EQ(ParseAcceptanceSuite(AcceptanceSuiteName(AcceptanceSuite::kTrialRules)),
            AcceptanceSuite::kTrialRules);
  EXPECT_THROW(ParseAcceptanceSuite("stairs"), InputError);
  const std::vector<AcceptanceCase> cases = AcceptanceCases(terrain);
  ASSERT_EQ(cases.size(), 11u);
  std::vector<AcceptanceRow> rows;
  for (const AcceptanceCase& c : cases) {
    // No pushes; the feature 0.8 m ahead, the goal 0.6 m past its end.
    EXPECT_FALSE(c.pushes) << c.name;
    EXPECT_GT(c.goal.x, 0.8 + 0.6 - 1e-9) << c.name;
    EXPECT_GT(c.lateral_jitter, 0.0) << c.name;
    // Judged at the robot's own friction: the table is about geometry.
    EXPECT_TRUE(c.nominal_friction) << c.name;
    const bool impossible = c.name == "step_up_0.45" || c.name == "slope_45_up";
    rows.push_back(MakeRow(c.name, 40, impossible ? 4 : 38));
  }
  const auto failed = [&](const std::vector<AcceptanceRow>& r) {
    std::set<std::string> f;
    for (const AcceptanceCheck& c : CheckAcceptance(r, {}, terrain))
      if (!c.passed) f.insert(c.requirement.substr(0, c.requirement.find(':')));
    return f;
  };
  EXPECT_TRUE(failed(rows).empty());
  for (AcceptanceRow& r : rows) {
    if (r.name == "gap_0.25") r = MakeRow(r.name, 40, 33);        // 82.5% < 85%
    if (r.name == "step_up_0.45") r = MakeRow(r.name, 40, 5);     // 12.5% > 10%
  }
  EXPECT_EQ(failed(rows), (std::set<std::string>{"gap 0.25 m wide, 1 m deep",
                                                 "step up 0.45 m"}));
  // The jitter moves start and goal sideways together and turns the start.
  const AcceptanceCase& c = cases.front();
  const auto [start, goal] = AcceptanceTrial(c, RandomStream(3, {0, 1}));
  EXPECT_NEAR(start.y, goal.y, 1e-12);
  EXPECT_LE(std::abs(start.y), c.lateral_jitter);
  EXPECT_LE(std::abs(start.yaw), c.yaw_jitter);
  EXPECT_NE(start.y, AcceptanceTrial(c, RandomStream(3, {0, 2})).first.y);
}

TEST(Acceptance, MedianOfOddAndEvenCounts) {
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_EQ(Median({3.0}), 3.0);
  EXPECT_EQ(Median({5.0, 1.0, 3.0}), 3.0);
  EXPECT_EQ(Median({4.0, 1.0, 3.0, 2.0}), 2.5);
}

TEST(Acceptance, HandMadeRowsPassEveryCheck) {
  const std::vector<AcceptanceCheck> checks = CheckAcceptance(PassingRows(), {});
  EXPECT_EQ(checks.size(), 8u);
  for (const AcceptanceCheck& c : checks)
    EXPECT_TRUE(c.passed) << c.requirement << ": " << c.measured;
  EXPECT_TRUE(Failed(PassingRows()).empty());
}

TEST(Acceptance, SuccessRatesBelowTheirBoundsFail) {
  for (const auto& [name, requirement, successes] :
       {std::tuple<std::string, std::string, int>{"edge_0.6_pushes", kEdgePushes, 94},
        {"turn_180_pushes", kTurnPushes, 94},
        {"edge_0.6", kEdge, 98},
        {"turn_180", kTurn, 98}}) {
    std::vector<AcceptanceRow> rows = PassingRows();
    Row(rows, name) = MakeRow(name, 100, successes);
    EXPECT_EQ(Failed(rows), std::set<std::string>{requirement}) << name;
  }
}

TEST(Acceptance, InvalidSpawnsAreNeitherSuccessesNorFailures) {
  std::vector<AcceptanceRow> rows = PassingRows();
  // 99 of 99 valid trials, one invalid spawn: 100%.
  AcceptanceRow& turn = Row(rows, "turn_180");
  turn = MakeRow("turn_180", 99, 99);
  turn.trials = 100;
  turn.invalid_spawns = 1;
  EXPECT_TRUE(Failed(rows).empty());
  const auto checks = CheckAcceptance(rows, {});
  EXPECT_NE(checks[3].measured.find("1 invalid spawn"), std::string::npos) << checks[3].measured;
  // A row whose every spawn failed measured nothing: its check fails.
  turn = MakeRow("turn_180", 1, 1);
  turn.trials = turn.invalid_spawns = 100;
  turn.success_rate = 1.0;
  EXPECT_EQ(Failed(rows), std::set<std::string>{kTurn});
}

TEST(Acceptance, RisksOfTheStraightEdgesMustBeWithinThreeHundredths) {
  std::vector<AcceptanceRow> rows = PassingRows();
  Row(rows, "flat_0.25_pushes") = MakeRow("flat_0.25_pushes", 100, 100);
  Row(rows, "flat_0.5_pushes") = MakeRow("flat_0.5_pushes", 100, 97);  // 0.00 vs 0.03
  EXPECT_TRUE(Failed(rows).empty());
  Row(rows, "flat_0.5_pushes") = MakeRow("flat_0.5_pushes", 100, 96);  // 0.00 vs 0.04
  EXPECT_EQ(Failed(rows), std::set<std::string>{kRisks});
  // Either way round.
  Row(rows, "flat_0.25_pushes") = MakeRow("flat_0.25_pushes", 100, 92);
  Row(rows, "flat_0.5_pushes") = MakeRow("flat_0.5_pushes", 100, 96);
  EXPECT_EQ(Failed(rows), std::set<std::string>{kRisks});
}

TEST(Acceptance, UphillMustCostMoreTimeAndEnergyThanFlat) {
  for (const auto& [time, energy] : {std::pair{1.9, 140.0}, {2.5, 99.0}, {2.0, 140.0}}) {
    std::vector<AcceptanceRow> rows = PassingRows();
    Row(rows, "slope_10_up") = MakeRow("slope_10_up", 100, 90, time, energy);
    EXPECT_EQ(Failed(rows), std::set<std::string>{kSlope10}) << time << " s, " << energy << " J";
  }
  std::vector<AcceptanceRow> rows = PassingRows();
  Row(rows, "slope_10_up") = MakeRow("slope_10_up", 100, 0);  // no success: nothing to compare
  EXPECT_EQ(Failed(rows), std::set<std::string>{kSlope10});
}

TEST(Acceptance, SteepDownhillIsJudgedOnTheMedianOfItsSuccesses) {
  std::vector<AcceptanceRow> rows = PassingRows();
  AcceptanceRow& down = Row(rows, "slope_37_down");
  // Three tumbling arrivals in 0.5 s and two slow ones: the mean (2.5 s) is
  // above 0.9 x 2 s, the median (0.5 s) is not.
  down = MakeRow("slope_37_down", 100, 5);
  down.success_times = {0.5, 0.5, 5.0, 6.0, 0.5};
  down.labels.time = 2.5;
  EXPECT_EQ(Failed(rows), std::set<std::string>{kSlope37});
  // Mostly slow arrivals: the median passes though the mean is lower.
  down.success_times = {1.9, 2.0, 0.1, 1.8};
  down.labels.time = 1.45;
  EXPECT_TRUE(Failed(rows).empty());
  // The median of flat ground's successes is the reference.
  Row(rows, "flat_0.5").success_times = {2.0, 2.0, 3.0, 3.0, 3.0};
  EXPECT_EQ(Failed(rows), std::set<std::string>{kSlope37});
  // No success on the slope: fails.
  Row(rows, "flat_0.5") = MakeRow("flat_0.5", 100, 100);
  down = MakeRow("slope_37_down", 100, 0);
  EXPECT_EQ(Failed(rows), std::set<std::string>{kSlope37});
}

TEST(Acceptance, EverySuccessMustEndInASettledArrival) {
  const RolloutOptions options;
  const RolloutOptions::Trial& rule = options.trial;
  for (const EndState& end :
       {EndState{rule.arrival_tilt, 0.0, 4}, EndState{0.0, rule.arrival_speed, 4},
        EndState{0.0, 0.0, rule.arrival_feet - 1}}) {
    std::vector<AcceptanceRow> rows = PassingRows();
    Row(rows, "turn_180_pushes").success_ends[17] = end;
    EXPECT_EQ(Failed(rows, options), std::set<std::string>{kSettled})
        << end.tilt << " rad, " << end.speed << " m/s, " << end.feet_in_contact << " feet";
    const auto checks = CheckAcceptance(rows, options);
    EXPECT_NE(checks.back().measured.find("turn_180_pushes success 17"), std::string::npos)
        << checks.back().measured;
  }
  // Just inside the rule passes; the rule is the options' one.
  std::vector<AcceptanceRow> rows = PassingRows();
  Row(rows, "flat_0.5").success_ends[0] = {rule.arrival_tilt - 1e-6, rule.arrival_speed - 1e-6,
                                           rule.arrival_feet};
  EXPECT_TRUE(Failed(rows, options).empty());
  RolloutOptions four_feet;
  four_feet.trial.arrival_feet = 4;
  Row(rows, "flat_0.5").success_ends[0].feet_in_contact = 3;
  EXPECT_EQ(Failed(rows, four_feet), std::set<std::string>{kSettled});
}

TEST(Acceptance, RunIsDeterministicWhateverTheThreads) {
  const RobotDescription& robot = testing::DefaultRobot();
  int calls = 0;
  const std::vector<AcceptanceRow> one = RunAcceptance(
      robot, {}, 1, 5, [&](const AcceptanceRow&) { ++calls; }, 1);
  const std::vector<AcceptanceRow> two = RunAcceptance(robot, {}, 1, 5, {}, 2);
  EXPECT_EQ(calls, static_cast<int>(AcceptanceCases().size()));
  ASSERT_EQ(one.size(), AcceptanceCases().size());
  ASSERT_EQ(two.size(), one.size());
  for (std::size_t c = 0; c < one.size(); ++c) {
    EXPECT_EQ(one[c].name, AcceptanceCases()[c].name);
    EXPECT_EQ(one[c].name, two[c].name);
    EXPECT_EQ(one[c].trials, 1);
    EXPECT_EQ(one[c].invalid_spawns, two[c].invalid_spawns);
    EXPECT_EQ(one[c].labels.n_success, two[c].labels.n_success);
    EXPECT_EQ(one[c].success_times, two[c].success_times);
    EXPECT_EQ(one[c].sim_time, two[c].sim_time);
    EXPECT_EQ(static_cast<int>(one[c].success_times.size()), one[c].labels.n_success);
    EXPECT_EQ(one[c].success_ends.size(), one[c].success_times.size());
    EXPECT_LE(one[c].invalid_spawns + one[c].labels.n_success, one[c].trials);
    EXPECT_GT(one[c].sim_time, 0.0);
  }
  EXPECT_THROW(RunAcceptance(robot, {}, 0, 5), InputError);
  EXPECT_THROW(RunAcceptance(robot, {}, 1, 5, {}, 0), InputError);

  // Some cases alone (bench rollout --case), in the order asked, a repeat
  // once: their trials are the ones the whole table runs.
  const std::vector<AcceptanceRow> some =
      RunAcceptance(robot, {}, 1, 5, {}, 1, AcceptanceSuite::kTrialRules, false,
                    {"slope_10_up", "turn_180", "slope_10_up"});
  ASSERT_EQ(some.size(), 2u);
  for (const AcceptanceRow& r : some) {
    const auto whole_it = std::find_if(one.begin(), one.end(),
                                       [&](const AcceptanceRow& w) { return w.name == r.name; });
    ASSERT_NE(whole_it, one.end());
    const AcceptanceRow& whole = *whole_it;
    EXPECT_EQ(r.labels.n_success, whole.labels.n_success) << r.name;
    EXPECT_EQ(r.success_times, whole.success_times) << r.name;
    EXPECT_EQ(r.sim_time, whole.sim_time) << r.name;
  }
  EXPECT_EQ(some[0].name, "slope_10_up");
  EXPECT_EQ(some[1].name, "turn_180");
  // Only the checks their rows can answer.
  const std::vector<AcceptanceCheck> checks = CheckAcceptance(some, {});
  ASSERT_EQ(checks.size(), 2u);  // turn_180's rate and the settled rule
  EXPECT_NE(checks[0].requirement.find("turn in place"), std::string::npos);
  const std::string error = stride::testing::ErrorOf([&] {
    RunAcceptance(robot, {}, 1, 5, {}, 1, AcceptanceSuite::kTerrain, false, {"stairs_sideways"});
  });
  EXPECT_NE(error.find("'stairs_sideways' is not in the terrain suite"), std::string::npos)
      << error;
  EXPECT_NE(error.find("gap_0.25"), std::string::npos) << error;
}

// A file in the build folder of the running test's own (ctest -j runs tests side by side).
std::string TestFile(const std::string& suffix) {
  return std::string(STRIDE_BINARY_DIR) + "/acceptance_" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + suffix;
}

// The command line: --json output, determinism and exit codes.
std::string RunStride(const std::string& args, int* code) {
  const std::string out = TestFile("stride.out");
  *code = std::system((std::string(STRIDE_EXE) + " " + args + " > " + out + " 2>&1").c_str());
  std::ifstream in(out);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int ExitCode(int status) { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }

// The output's JSON line (stderr may hold the URDF parser's warnings).
nlohmann::json JsonOf(const std::string& output) {
  std::istringstream lines(output);
  for (std::string line; std::getline(lines, line);)
    if (!line.empty() && line.front() == '{') return nlohmann::json::parse(line);
  ADD_FAILURE() << "no JSON in: " << output;
  return {};
}

std::string TestMap() {
  const std::string map = TestFile("map.npz");
  terrain::SaveHeightMap(FlatTestMap(), map);
  return map;
}

TEST(RolloutCommand, JsonIsDeterministicAndReportsEndStates) {
  const std::string map = TestMap();
  const std::string base = "rollout --robot " + testing::DefaultRobotPath() + " --map " + map +
                           " --start 0,0,0 --goal 0.4,0,0 --trials 2";
  int code = -1;
  const std::string a_text = RunStride(base + " --json --seed 3", &code);
  ASSERT_EQ(ExitCode(code), 0) << a_text;
  nlohmann::json a = JsonOf(a_text);
  ASSERT_TRUE(a.contains("invalid_spawn")) << a_text;
  EXPECT_TRUE(a["invalid_spawn"].is_boolean());
  ASSERT_TRUE(a["trials"].is_array());
  ASSERT_FALSE(a["trials"].empty());
  for (const nlohmann::json& t : a["trials"]) {
    EXPECT_TRUE(t["invalid_spawn"].is_boolean()) << t;
    EXPECT_TRUE(t["outcome"].is_string()) << t;
    EXPECT_TRUE(t["end"]["tilt"].is_number()) << t;
    EXPECT_TRUE(t["end"]["speed"].is_number()) << t;
    EXPECT_TRUE(t["end"]["feet_in_contact"].is_number_integer()) << t;
    EXPECT_GE(t["end"]["feet_in_contact"].get<int>(), 0);
    EXPECT_LE(t["end"]["feet_in_contact"].get<int>(), 4);
    EXPECT_GE(t["end"]["tilt"].get<double>(), 0.0);
    EXPECT_GT(t["max_joint_speed"].get<double>(), 0.0) << t;
    EXPECT_GE(t["settle_slide"].get<double>(), 0.0) << t;
    for (const char* key : {"time", "energy", "friction", "pushes", "steps"})
      EXPECT_TRUE(t.contains(key)) << key;
  }
  EXPECT_TRUE(a["labels"].contains("risk"));
  EXPECT_TRUE(a["sim"].contains("real_time_factor"));
  // Identical apart from the wall-clock fields.
  const auto without_wall_clock = [](nlohmann::json j) {
    j["sim"].erase("wall_s");
    j["sim"].erase("real_time_factor");
    return j;
  };
  const nlohmann::json b = JsonOf(RunStride(base + " --json --seed 3", &code));
  EXPECT_EQ(without_wall_clock(a), without_wall_clock(b));
  const nlohmann::json other = JsonOf(RunStride(base + " --json --seed 4", &code));
  EXPECT_NE(without_wall_clock(a)["trials"], without_wall_clock(other)["trials"]);

  // Text output has the end state too, and --png still draws the paths.
  const std::string png = TestFile("paths.png");
  std::remove(png.c_str());
  const std::string text = RunStride(base + " --seed 3 --no-pushes --png " + png, &code);
  EXPECT_EQ(ExitCode(code), 0) << text;
  EXPECT_NE(text.find("end: tilt"), std::string::npos) << text;
  EXPECT_NE(text.find("max joint speed"), std::string::npos) << text;
  std::ifstream picture(png, std::ios::binary);
  char magic[4] = {};
  picture.read(magic, 4);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

// A copy of the default robot file with `from` replaced by `to`, its URDF
// path made absolute (the copy is elsewhere) unless `from` is that line.
std::string BadRobot(const std::string& name, const std::string& from, const std::string& to) {
  std::ifstream in(testing::DefaultRobotPath());
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  const std::string urdf_line = "urdf: anymal_c/urdf/anymal.urdf";
  const std::size_t u = yaml.find(urdf_line);
  EXPECT_NE(u, std::string::npos);
  if (from != urdf_line)
    yaml.replace(
        u, urdf_line.size(),
        "urdf: " + std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c/urdf/anymal.urdf");
  const std::size_t at = yaml.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) yaml.replace(at, from.size(), to);
  const std::string path = std::string(STRIDE_BINARY_DIR) + "/" + name;
  std::ofstream(path) << yaml;
  return path;
}

TEST(RolloutCommand, BadInputExitsWithTwoNamingTheFileAndKey) {
  const std::string map = TestMap();
  const std::string robot = testing::DefaultRobotPath();
  const auto run = [&](const std::string& robot_file, const std::string& extra, int* code) {
    return RunStride("rollout --robot " + robot_file + " --map " + map + " " + extra, code);
  };
  int code = -1;
  std::string msg = run(robot, "--start 9,0,0 --goal 0.4,0,0", &code);
  EXPECT_EQ(ExitCode(code), 2) << msg;
  EXPECT_NE(msg.find("start"), std::string::npos) << msg;
  msg = run(robot, "--start 0,0,0 --goal 0.4,9,0", &code);
  EXPECT_EQ(ExitCode(code), 2) << msg;
  EXPECT_NE(msg.find("goal"), std::string::npos) << msg;

  const std::string poses = "--start 0,0,0 --goal 0.4,0,0 --trials 1";
  struct Case {
    std::string file, from, to, key;
  };
  for (const Case& c : {
           // A URDF path that names no file.
           Case{"acceptance_bad_urdf.yaml", "urdf: anymal_c/urdf/anymal.urdf",
                "urdf: anymal_c/urdf/no_such.urdf", "urdf"},
           // An unknown key, at the top and inside a section.
           Case{"acceptance_unknown_key.yaml", "foot_friction: 0.8",
                "foot_frictoin: 0.9\nfoot_friction: 0.8", "foot_frictoin"},
           Case{"acceptance_unknown_limit.yaml", "  max_speed: 0.6",
                "  max_sped: 0.6\n  max_speed: 0.6", "limits.max_sped"},
           // A limit out of its range.
           Case{"acceptance_bad_limit.yaml", "  max_speed: 0.6", "  max_speed: 50",
                "limits.max_speed"},
           // A foot link the URDF does not have.
           Case{"acceptance_bad_foot.yaml", "foot_link: LF_FOOT", "foot_link: LF_TOE", "foot_link"},
       }) {
    msg = run(BadRobot(c.file, c.from, c.to), poses, &code);
    EXPECT_EQ(ExitCode(code), 2) << c.file << ": " << msg;
    EXPECT_NE(msg.find(c.file), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.key), std::string::npos) << msg;
  }

  // A URDF that does not parse: the message names the URDF.
  const std::string broken = std::string(STRIDE_BINARY_DIR) + "/acceptance_broken.urdf";
  std::ofstream(broken) << "<robot name=\"x\"><link name=\"base\"";
  msg = run(
      BadRobot("acceptance_broken_urdf.yaml", "urdf: anymal_c/urdf/anymal.urdf", "urdf: " + broken),
      poses, &code);
  EXPECT_EQ(ExitCode(code), 2) << msg;
  EXPECT_NE(msg.find("acceptance_broken.urdf"), std::string::npos) << msg;

  // The trial settings: an unknown key and an out-of-range limit.
  for (const auto& [text, key] :
       {std::pair<std::string, std::string>{"trial: {stuck_tme: 2}\n", "trial.stuck_tme"},
        {"pushes: {delta_v: [0.2, 2.0]}\n", "pushes.delta_v"}}) {
    const std::string config = std::string(STRIDE_BINARY_DIR) + "/acceptance_bad_rollout.yaml";
    std::ofstream(config) << text;
    msg = run(robot, poses + " --config " + config, &code);
    EXPECT_EQ(ExitCode(code), 2) << msg;
    EXPECT_NE(msg.find("acceptance_bad_rollout.yaml"), std::string::npos) << msg;
    EXPECT_NE(msg.find(key), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace stride::datagen
