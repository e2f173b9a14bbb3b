#include "stride/navigation/course_bench.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "stride/core/error.h"
#include "stride/core/statistics.h"
#include "stride/datagen/dataset_files.h"
#include "test_util.h"

namespace stride::navigation {
namespace {

namespace fs = std::filesystem;
using stride::testing::RunStride;

const std::string kWeights = STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors";
const std::string kRobot = STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml";

TEST(Statistics, WilsonIntervalAndAurocOnKnownCases) {
  // Wilson, 95%: 5 of 10 is 0.237-0.763; 0 of 10 is 0-0.278; no trials, all of [0, 1].
  const auto half = WilsonInterval(5, 10);
  EXPECT_NEAR(half[0], 0.2366, 1e-3);
  EXPECT_NEAR(half[1], 0.7634, 1e-3);
  const auto none = WilsonInterval(0, 10);
  EXPECT_DOUBLE_EQ(none[0], 0.0);
  EXPECT_NEAR(none[1], 0.2775, 1e-3);
  EXPECT_EQ(WilsonInterval(0, 0), (std::array<double, 2>{0.0, 1.0}));
  // AUROC: separated 1, reversed 0, all tied 0.5, one of four pairs out of order 0.75.
  EXPECT_DOUBLE_EQ(Auroc({{0.1, false}, {0.2, false}, {0.8, true}, {0.9, true}}), 1.0);
  EXPECT_DOUBLE_EQ(Auroc({{0.9, false}, {0.8, false}, {0.2, true}, {0.1, true}}), 0.0);
  EXPECT_DOUBLE_EQ(Auroc({{0.5, false}, {0.5, true}, {0.5, true}}), 0.5);
  EXPECT_DOUBLE_EQ(Auroc({{0.1, false}, {0.3, true}, {0.2, false}, {0.25, true}}), 1.0);
  EXPECT_DOUBLE_EQ(Auroc({{0.1, false}, {0.3, false}, {0.2, true}, {0.4, true}}), 0.75);
  EXPECT_TRUE(std::isnan(Auroc({{0.1, true}, {0.2, true}})));
}

class CourseBench : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(STRIDE_BINARY_DIR) / "course_bench_test" /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A small graph: a course's plan is made in well under a second.
    std::ofstream(P("planner.yaml")) << "planner:\n  sampling:\n    max_vertices: 400\n";
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }

  // Two 8 m courses, one run of two planners each.
  CourseBenchOptions Options() const {
    CourseBenchOptions o;
    o.weights = kWeights;
    o.robot = kRobot;
    o.planner_config = P("planner.yaml");
    o.types = {terrain::TerrainType::kRough, terrain::TerrainType::kSteps};
    o.difficulty = {0.0, 0.3};
    o.size = 8.0;
    o.courses = 2;
    o.runs = 1;
    o.planners = {"no_motion_cost", "no_pruning"};
    return o;
  }
  static nlohmann::json WithoutTimes(std::vector<nlohmann::json> records) {
    for (auto& r : records)
      for (auto& [name, p] : r["planners"].items()) p.erase("plan_time");
    return records;
  }
  fs::path dir_;
};

TEST_F(CourseBench, CoursesAreDeterministicWhateverThreadsResumeAndShards) {
  const CourseBenchOptions o = Options();
  CourseBenchJob job;
  job.quiet = true;
  job.threads = 1;
  const auto one = RunCourseBench(o, job);
  ASSERT_EQ(one.size(), 2u);
  const std::set<std::string> outcomes{"reached", "fell", "stuck", "timeout"};
  for (const auto& rec : one) {
    const double d = rec["difficulty"].get<double>();
    EXPECT_GE(d, 0.0);
    EXPECT_LE(d, 0.3);
    const auto s = rec["start"], g = rec["goal"];
    EXPECT_GE(std::hypot(g[0].get<double>() - s[0].get<double>(),
                         g[1].get<double>() - s[1].get<double>()),
              o.min_distance);
    for (const auto& [name, p] : rec["planners"].items()) {
      if (p["status"] != "success") {
        EXPECT_TRUE(p["runs"].empty()) << name;
        continue;
      }
      EXPECT_EQ(p["runs"].size(), 1u) << name;
      for (const auto& r : p["runs"]) EXPECT_EQ(outcomes.count(r["outcome"]), 1u) << r.dump();
      EXPECT_GE(p["path_risk"].get<double>(), 0.0);
      EXPECT_LE(p["path_risk"].get<double>(), 1.0);
    }
  }
  EXPECT_EQ(one[0]["type"], "rough");
  EXPECT_EQ(one[1]["type"], "steps");

  // Two threads, then shards into a directory, then a resume of it: the same records.
  job.threads = 2;
  EXPECT_EQ(WithoutTimes(RunCourseBench(o, job)), WithoutTimes(one));
  job.directory = P("records");
  job.shard = 1;
  job.num_shards = 2;
  const auto shard1 = RunCourseBench(o, job);
  ASSERT_EQ(shard1.size(), 1u);
  EXPECT_EQ(shard1[0]["course"], 1);
  job.shard = 0;
  job.num_shards = 1;
  const auto whole = RunCourseBench(o, job);
  EXPECT_EQ(WithoutTimes(whole), WithoutTimes(one));
  const auto written = fs::last_write_time(P("records/course-00000.json"));
  EXPECT_EQ(RunCourseBench(o, job), whole);  // resumed: nothing run again
  EXPECT_EQ(fs::last_write_time(P("records/course-00000.json")), written);

  // Records of other options are refused, naming the file.
  CourseBenchOptions other = o;
  other.seed = 2;
  try {
    RunCourseBench(other, job);
    ADD_FAILURE() << "records of seed 1 were taken for seed 2";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("course-00000.json"), std::string::npos) << e.what();
  }

  // The summary counts what the records hold.
  const nlohmann::json s = SummarizeCourses(one, o);
  EXPECT_EQ(s["courses"], 2);
  for (const std::string& name : o.planners) {
    const nlohmann::json& all = s["planners"][name]["all"];
    EXPECT_EQ(all["runs"], 2) << name;  // a course without a path counts its runs
    EXPECT_EQ(all["reached"].get<int>() + all["fell"].get<int>() + all["stuck"].get<int>() +
                  all["timeout"].get<int>() + all["no_path"].get<int>() * o.runs,
              2)
        << name;
    EXPECT_EQ(s["planners"][name]["by_type"].size(), 2u) << name;
  }
}

TEST_F(CourseBench, BadOptionsAreRefusedNamingThem) {
  const auto refused = [](CourseBenchOptions o, const std::string& what) {
    try {
      o.Validate();
      ADD_FAILURE() << what << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  CourseBenchOptions o = Options();
  o.runs = 0;
  refused(o, "runs");
  o = Options();
  o.courses = 0;
  refused(o, "courses");
  o = Options();
  o.types.clear();
  refused(o, "types");
  o = Options();
  o.planners = {"dijkstra"};
  refused(o, "dijkstra");
  o = Options();
  o.min_distance = 7.0;  // more than an 8 m map allows
  refused(o, "min_distance");
  o = Options();
  o.difficulty = {0.8, 0.2};
  refused(o, "difficulty");

  const std::string bench = "bench navigate --weights " + kWeights + " --robot " + kRobot;
  for (const auto& [args, message] : std::vector<std::pair<std::string, std::string>>{
           {" --runs 0", "--runs"},
           {" --types lava", "unknown terrain type 'lava'"},
           {" --planners dijkstra", "dijkstra"},
           {" --lookahead 0", "lookahead"},
           {" --shard 3 --num-shards 2", "shard"}}) {
    const auto r = RunStride(bench + " --courses 1" + args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.output;
    EXPECT_NE(r.output.find(message), std::string::npos) << args << ": " << r.output;
  }
  EXPECT_EQ(RunStride("bench navigate --help").code, 0);
}

}  // namespace
}  // namespace stride::navigation
