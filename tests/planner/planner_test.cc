#include "stride/planner/planner.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

#include "stride/core/angle.h"
#include "stride/core/error.h"
#include "stride/core/robot.h"
#include "stride/planner/motion_cost.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

RobotDescription Robot() { return LoadRobot(STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml"); }

PlannerOptions FastOptions() {
  PlannerOptions o;
  o.sampling.max_vertices = 2500;
  o.sampling.max_edges = 40000;
  // The vertex and edge limits end sampling, never the clock: under the
  // sanitizers on a busy machine 2 s of sampling may not reach them, and a
  // time limit makes the graph, and so the path, depend on the machine.
  o.sampling.max_time = 600.0;
  o.time_budget.base = 600.0;
  o.sampling.seed = 7;
  return o;
}

HeightMap FlatMap() {
  HeightMap m(200, 200, 0.04, {-3.98, -3.98}, 0.0f);
  m.AddLayer("steppable", 1.0f);
  return m;
}

// Every returned pose passes the FCL reference check on the processed map,
// and every edge is within the configured length and risk.
void ExpectSound(const HeightMap& map, const PlanResult& r, const PlannerOptions& o, const RobotDescription& robot) {
  ASSERT_EQ(r.status, PlanStatus::kSuccess);
  const HeightMap processed = ProcessMap(map, o.map);
  const FclReachabilityChecker fcl(processed, processed.layer("foothold"), ReachabilityBoxes::FromRobot(robot));
  for (const Pose3& p : r.path) EXPECT_TRUE(fcl.IsValid(p)) << p.position.transpose();
  ASSERT_EQ(r.edges.size() + 1, r.path.size());
  for (const auto& e : r.edges) EXPECT_LE(e.risk, o.cost.risk_threshold);
  for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
    EXPECT_LE((r.path[k + 1].position.head<2>() - r.path[k].position.head<2>()).norm(),
              o.sampling.edge_length + 1e-9)
        << "edge " << k;
}

// A 1 m high wall along x = 0 with a 1.2 m door at y in [1.4, 2.6].
HeightMap DoorMap() {
  HeightMap map = FlatMap();
  auto& s = map.layer("steppable");
  for (int i = 97; i < 103; ++i)
    for (int j = 0; j < 200; ++j) {
      const double y = map.CellCenter({i, j}).y();
      if (y > 1.4 && y < 2.6) continue;
      map.elevation()(i, j) = 1.0f;
      s(i, j) = 0.0f;
    }
  return map;
}

bool ThroughTheDoor(const PlanResult& r) {
  for (const auto& p : r.path)
    if (std::abs(p.position.x()) < 0.3 && p.position.y() > 1.3) return true;
  return false;
}

// A cliff: y < -1 drops by 1 m. A straight line at y = -0.35 runs 0.35 m from its edge.
HeightMap CliffMap() {
  HeightMap map = FlatMap();
  auto& s = map.layer("steppable");
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j)
      if (map.CellCenter({i, j}).y() < -1.0) map.elevation()(i, j) = -1.0f, s(i, j) = 0.0f;
  return map;
}

// No foot box may reach within the margin of the edge: foot centres are
// 0.2 m beside the base and the boxes 0.075 m wide.
void ExpectOffTheCliff(const PlanResult& r, const PlannerOptions& o) {
  for (const auto& p : r.path)
    EXPECT_GT(p.position.y() - 0.2 - 0.075, -1.0 + o.map.safety_margin - 0.1);
}

// Unknown cells (NaN elevation): every tenth cell at random, and a 0.6 m
// square centred on `block`.
void AddUnknownCells(HeightMap* map, const Eigen::Vector2d& block) {
  std::uint64_t state = 12345;
  for (int i = 0; i < map->rows(); ++i)
    for (int j = 0; j < map->cols(); ++j) {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      const bool scattered = (state >> 33) % 10 == 0;
      const Eigen::Vector2d d = map->CellCenter({i, j}) - block;
      if (scattered || d.cwiseAbs().maxCoeff() < 0.3)
        map->elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
    }
}

TEST(Planner, FindsAStraightishPathOnFlatGround) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = FastOptions();
  Planner planner(robot, cost, o);
  const HeightMap map = FlatMap();
  const PlanResult r = planner.Plan(map, {-2.5, 0, 0}, {2.5, 0, 0});
  ExpectSound(map, r, o, robot);
  double length = 0;
  for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
    length += (r.path[k + 1].position.head<2>() - r.path[k].position.head<2>()).norm();
  EXPECT_LT(length, 5.0 * 1.15);
  EXPECT_NEAR(r.path.front().position.z(), robot.standing_height, 1e-6);
  EXPECT_GT(r.stats.vertices, 100);
  EXPECT_LE(r.cost, r.cost_before_refinement + 1e-9);
}

TEST(Planner, GoesAroundAWallThroughItsDoor) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = FastOptions();
  Planner planner(robot, cost, o);
  const HeightMap map = DoorMap();
  const PlanResult r = planner.Plan(map, {-2.0, -1.0, 0}, {2.0, -1.0, 0});
  ExpectSound(map, r, o, robot);
  EXPECT_TRUE(ThroughTheDoor(r));
}

TEST(Planner, NoPathAcrossAnUnbridgeableGap) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, FastOptions());
  HeightMap map = FlatMap();
  auto& s = map.layer("steppable");
  for (int i = 90; i < 110; ++i)  // 0.8 m wide, 1 m deep, across the map
    for (int j = 0; j < 200; ++j) map.elevation()(i, j) = -1.0f, s(i, j) = 0.0f;
  const PlanResult r = planner.Plan(map, {-2.0, 0, 0}, {2.0, 0, 0});
  EXPECT_EQ(r.status, PlanStatus::kNoPath);
  EXPECT_EQ(r.reason, "disconnected");
}

// Every edge at risk 1, above any threshold below it.
class EveryEdgeRisky : public MotionCost {
 public:
  void SetMap(const terrain::HeightMap&) override {}
  void Query(const float*, std::int64_t count, float* out) const override {
    for (std::int64_t e = 0; e < count; ++e) out[3 * e] = 1.0f, out[3 * e + 1] = 0.0f, out[3 * e + 2] = 1.0f;
  }
};

TEST(Planner, NoPathSaysWhy) {
  const RobotDescription robot = Robot();
  const HeightMap map = FlatMap();
  {
    // Connected, but the risk threshold removed every edge.
    EveryEdgeRisky risky;
    PlannerOptions o = FastOptions();
    o.cost.risk_threshold = 0.5;
    const PlanResult r = Planner(robot, risky, o).Plan(map, {-2.5, 0, 0}, {2.5, 0, 0});
    EXPECT_EQ(r.status, PlanStatus::kNoPath);
    EXPECT_EQ(r.reason, "pruned by risk");
    EXPECT_GT(r.stats.pruned, 0);
  }
  {
    // Nothing sampled besides the start and the goal, 5 m apart.
    ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
    PlannerOptions o = FastOptions();
    o.sampling.max_vertices = 2;
    const PlanResult r = Planner(robot, cost, o).Plan(map, {-2.5, 0, 0}, {2.5, 0, 0});
    EXPECT_EQ(r.status, PlanStatus::kNoPath);
    EXPECT_EQ(r.reason, "isolated start");
    EXPECT_EQ(r.stats.sampling_stop, "vertices");
  }
}

TEST(Planner, StatsSayWhichLimitEndedSampling) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const HeightMap map = FlatMap();
  const auto stop = [&](auto&& set) {
    PlannerOptions o = FastOptions();
    set(&o.sampling);
    const PlanResult r = Planner(robot, cost, o).Plan(map, {-2.5, 0, 0}, {2.5, 0, 0});
    return r.stats.sampling_stop;
  };
  EXPECT_EQ(stop([](PlannerOptions::Sampling* s) { s->max_vertices = 50; }), "vertices");
  EXPECT_EQ(stop([](PlannerOptions::Sampling* s) { s->max_edges = 100; }), "edges");
  EXPECT_EQ(stop([](PlannerOptions::Sampling* s) { s->max_samples = 40; }), "samples");
  EXPECT_EQ(stop([](PlannerOptions::Sampling* s) { s->max_time = 1e-6; }), "time");
  // draws_per_vertex: on a floor with 0.6 m pegs 1 m apart, about half the
  // torsos meet a peg, so 1.5 draws per vertex of a 300-vertex target run out
  // first, after exactly 450 draws (not a multiple of the batch).
  HeightMap pegs = FlatMap();
  for (int i = 12; i < pegs.rows(); i += 25)
    for (int j = 12; j < pegs.cols(); j += 25) pegs.elevation()(i, j) = 0.6f;
  PlannerOptions o = FastOptions();
  o.sampling.max_vertices = 300;
  o.sampling.draws_per_vertex = 1.5;
  const PlanResult few = Planner(robot, cost, o).Plan(pegs, {-2.3, -2.3, 0}, {2.3, 2.3, 0});
  EXPECT_EQ(few.stats.sampling_stop, "samples");
  EXPECT_EQ(few.stats.samples, 450);
  EXPECT_LT(few.stats.vertices, 300);
  o.sampling.draws_per_vertex = 0.5;
  EXPECT_THROW(o.Validate(), InputError);
  // The straight-line planner does not sample.
  o = FastOptions();
  o.search.graph = false;
  EXPECT_EQ(Planner(robot, cost, o).Plan(map, {-2.5, 0, 0}, {2.5, 0, 0}).stats.sampling_stop, "");
}

TEST(Planner, VertexLimitFollowsTheAreaSamplesComeFrom) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  PlannerOptions o = FastOptions();
  o.sampling.max_vertices = 1'000'000;
  o.sampling.max_edges = 100'000'000;
  o.sampling.vertex_density = 8;
  const auto plan = [&](const HeightMap& map) {
    return Planner(robot, cost, o).Plan(map, {-2.5, 0, 0}, {2.5, 0, 0});
  };
  HeightMap small = FlatMap();
  HeightMap large(400, 400, 0.04, {-3.98, -3.98}, 0.0f);  // 16 m x 16 m: four times the area
  large.AddLayer("steppable", 1.0f);
  const PlanResult a = plan(small), b = plan(large);
  ASSERT_EQ(a.status, PlanStatus::kSuccess);
  ASSERT_EQ(b.status, PlanStatus::kSuccess);
  EXPECT_NEAR(a.stats.sampling_area, 64.0, 1e-6);
  EXPECT_NEAR(b.stats.sampling_area, 256.0, 1e-6);
  EXPECT_EQ(a.stats.vertex_target, 512);
  EXPECT_EQ(b.stats.vertex_target, 2048);
  EXPECT_EQ(a.stats.sampling_stop, "vertices");
  EXPECT_EQ(b.stats.vertices, 2048);
  // Half the map unsteppable: half the area, half the vertices.
  auto& steppable = large.layer("steppable");
  steppable.bottomRows(150).setZero();
  const PlanResult c = plan(large);
  EXPECT_LT(c.stats.sampling_area, 0.7 * 256.0);
  EXPECT_EQ(c.stats.vertex_target, static_cast<int>(std::ceil(8 * c.stats.sampling_area)));
  // max_vertices still caps it.
  o.sampling.max_vertices = 300;
  EXPECT_EQ(plan(large).stats.vertices, 300);
}

TEST(Planner, SampledHeadingsFaceTheWaySoPathsDoNotSpin) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const HeightMap map = FlatMap();
  const auto turning = [&](double bias) {
    double sum = 0;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      PlannerOptions o = FastOptions();
      o.refinement.enabled = false;  // the graph's own headings
      o.sampling.heading_bias = bias;
      o.sampling.seed = seed;
      const PlanResult r = Planner(robot, cost, o).Plan(map, {-3, -1, 0.5}, {3, 1.5, 0.5});
      EXPECT_EQ(r.status, PlanStatus::kSuccess);
      double change = 0;
      for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
        change += std::abs(WrapAngle(r.path[k + 1].yaw - r.path[k].yaw));
      EXPECT_NEAR(r.heading_change, change, 1e-9);
      sum += r.heading_change;
    }
    return sum / 3;
  };
  const double uniform = turning(0.0), facing = turning(0.75);
  EXPECT_LT(facing, 0.6 * uniform)
      << "uniform headings " << uniform << " rad, facing the goal " << facing << " rad";
}

TEST(Planner, OneTimeBudgetEndsSamplingAndScalesWithTheMap) {
  PlannerOptions::TimeBudget budget;
  EXPECT_DOUBLE_EQ(budget.For(64.0), 1.0);
  EXPECT_DOUBLE_EQ(budget.For(16.0), 1.0);
  EXPECT_NEAR(budget.For(400.0), 1.4368, 1e-9);   // 20 m
  EXPECT_NEAR(budget.For(1600.0), 2.9968, 1e-9);  // 40 m
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  PlannerOptions o = FastOptions();
  o.sampling.max_vertices = 10'000'000;
  o.sampling.max_edges = 100'000'000;
  o.sampling.vertex_density = 0;
  o.time_budget = {0.2, 0.0};
  const PlanResult r = Planner(robot, cost, o).Plan(FlatMap(), {-2.5, 0, 0}, {2.5, 0, 0});
  EXPECT_EQ(r.stats.sampling_stop, "time");
  EXPECT_DOUBLE_EQ(r.stats.budget_s, 0.2);
  // Sampling ended at kSamplingShare of the budget, counted from the query's
  // start (at once if processing took longer, as under a sanitizer), give or
  // take a batch of draws between two looks at the clock (kSampleBatch).
  EXPECT_LT(r.stats.processing_s + r.stats.sampling_s,
            std::max(kSamplingShare * 0.2, r.stats.processing_s) + 0.05);
  EXPECT_THROW(([&] {
                 PlannerOptions bad = FastOptions();
                 bad.time_budget.base = 0;
                 bad.Validate();
               }()),
               InputError);
}

TEST(Planner, AStartOrGoalCutOffInASmallPieceIsIsolated) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  // A 2 m square island around (-2, 0), a 1 m deep moat 0.8 m wide round it.
  HeightMap map = FlatMap();
  auto& s = map.layer("steppable");
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j) {
      const Eigen::Vector2d d = (map.CellCenter({i, j}) - Eigen::Vector2d(-2, 0)).cwiseAbs();
      const double ring = d.maxCoeff();
      if (ring > 1.0 && ring < 1.8) map.elevation()(i, j) = -1.0f, s(i, j) = 0.0f;
    }
  const PlannerOptions o = FastOptions();
  const PlanResult from_island = Planner(robot, cost, o).Plan(map, {-2, 0, 0}, {2.5, 0, 0});
  EXPECT_EQ(from_island.status, PlanStatus::kNoPath);
  EXPECT_EQ(from_island.reason, "isolated start");
  const PlanResult to_island = Planner(robot, cost, o).Plan(map, {2.5, 0, 0}, {-2, 0, 0});
  EXPECT_EQ(to_island.status, PlanStatus::kNoPath);
  EXPECT_EQ(to_island.reason, "isolated goal");
}

TEST(Planner, KeepsTheSafetyMarginFromACliff) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = FastOptions();
  Planner planner(robot, cost, o);
  const HeightMap map = CliffMap();
  const PlanResult r = planner.Plan(map, {-2.5, -0.35 + 0.0, 0}, {2.5, -0.35, 0});
  ExpectSound(map, r, o, robot);
  ExpectOffTheCliff(r, o);
}

// The door and the cliff again, with the shipped network's cost and its risk
// pruning active, on maps with unknown cells (10% scattered, and a 0.6 m
// block on the way), as a robot's map has them.
TEST(Planner, ShippedWeightsWithPruningGoThroughTheDoorOfAMapWithUnknownCells) {
  const RobotDescription robot = Robot();
  LearnedMotionCost cost(STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors", 1);
  const PlannerOptions o = FastOptions();
  ASSERT_LT(o.cost.risk_threshold, 1.0);  // pruning is on
  Planner planner(robot, cost, o);
  HeightMap map = DoorMap();
  AddUnknownCells(&map, {-1.2, 1.0});
  const PlanResult r = planner.Plan(map, {-2.0, -1.0, 0}, {2.0, -1.0, 0});
  ExpectSound(map, r, o, robot);
  EXPECT_TRUE(ThroughTheDoor(r));
  EXPECT_GT(r.stats.pruned, 0) << "no edge was pruned: the threshold was never tested";
}

TEST(Planner, ShippedWeightsWithPruningKeepOffTheCliffOfAMapWithUnknownCells) {
  const RobotDescription robot = Robot();
  LearnedMotionCost cost(STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors", 1);
  const PlannerOptions o = FastOptions();
  Planner planner(robot, cost, o);
  HeightMap map = CliffMap();
  AddUnknownCells(&map, {0.0, 0.5});
  const PlanResult r = planner.Plan(map, {-2.5, -0.35, 0}, {2.5, -0.35, 0});
  ExpectSound(map, r, o, robot);
  ExpectOffTheCliff(r, o);
  EXPECT_GT(r.stats.pruned, 0) << "no edge was pruned: the threshold was never tested";
}

// A map at another resolution than the network's is resampled to it: the
// same door is found on 2 cm and 8 cm maps, and the foothold layer comes
// back on the input's cells.
TEST(Planner, MapsAtAnotherResolutionAreResampledToTheNetworks) {
  const RobotDescription robot = Robot();
  LearnedMotionCost cost(STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors", 1);
  const PlannerOptions o = FastOptions();
  const HeightMap door = DoorMap();
  for (const double resolution : {0.02, 0.08}) {
    SCOPED_TRACE(resolution);
    const HeightMap map = ResampleMap(door, resolution);
    ASSERT_NE(map.rows(), door.rows());
    const PlanResult r = Planner(robot, cost, o).Plan(map, {-2.0, -1.0, 0}, {2.0, -1.0, 0});
    ASSERT_EQ(r.status, PlanStatus::kSuccess) << r.reason;
    EXPECT_TRUE(ThroughTheDoor(r));
    EXPECT_EQ(r.foothold.rows(), map.rows());
    EXPECT_EQ(r.foothold.cols(), map.cols());
    ExpectSound(door, r, o, robot);  // valid on the network's own map too
    EXPECT_EQ(Planner(robot, cost, o).EvaluatePath(map, r.path).size(), r.path.size() - 1);
  }
}

// The shipped network's cost, refined with Ceres: the optimum may stretch an
// edge beyond the length the network was trained on; the refinement keeps
// every edge within edge_length, and still lowers the cost.
TEST(Planner, RefinementOnTheLearnedCostKeepsEdgesWithinEdgeLength) {
  const RobotDescription robot = Robot();
  LearnedMotionCost cost(STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors", 1);
  const PlannerOptions o = FastOptions();
  Planner planner(robot, cost, o);
  const HeightMap map = FlatMap();
  bool refined = false;
  for (const Pose2D& goal : {Pose2D{3.0, 3.0, 0.0}, Pose2D{3.0, -2.0, 1.5}}) {
    const PlanResult r = planner.Plan(map, {-3.0, -3.0, 0.0}, goal);
    ExpectSound(map, r, o, robot);
    EXPECT_LE(r.cost, r.cost_before_refinement + 1e-9);
    refined |= r.cost < r.cost_before_refinement - 1e-6;
  }
  EXPECT_TRUE(refined) << "the refinement never lowered the cost: the test checks nothing";
}

TEST(Planner, SameSeedSamePath) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = FastOptions();
  Planner a(robot, cost, o), b(robot, cost, o);
  const HeightMap map = FlatMap();
  const PlanResult ra = a.Plan(map, {-2.0, 1.0, 0.3}, {2.0, -1.0, -1.0});
  const PlanResult rb = b.Plan(map, {-2.0, 1.0, 0.3}, {2.0, -1.0, -1.0});
  ASSERT_EQ(ra.path.size(), rb.path.size());
  for (std::size_t k = 0; k < ra.path.size(); ++k) EXPECT_EQ(ra.path[k].position, rb.path[k].position);
}

// Candidates are checked on sampling.threads in batches whose size does not
// depend on it: one, two or three threads give the same graph and path, on a
// map where most draws fail (the wall) and batches end at the vertex limit.
TEST(PlannerThreads, CheckThreadsDoNotChangeTheGraphOrThePath) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const HeightMap map = DoorMap();
  std::vector<PlanResult> runs;
  for (const int threads : {1, 2, 3}) {
    PlannerOptions o = FastOptions();
    o.sampling.max_vertices = 1001;  // not a multiple of the batch
    o.sampling.threads = threads;
    runs.push_back(Planner(robot, cost, o).Plan(map, {-2.0, -1.0, 0.0}, {2.0, -1.0, 0.0}));
  }
  ASSERT_EQ(runs[0].status, PlanStatus::kSuccess);
  EXPECT_TRUE(ThroughTheDoor(runs[0]));
  EXPECT_EQ(runs[0].stats.sampling_stop, "vertices");
  EXPECT_EQ(runs[0].stats.vertices, 1001);
  EXPECT_GT(runs[0].stats.samples, runs[0].stats.vertices);  // some draws failed
  for (std::size_t k = 1; k < runs.size(); ++k) {
    EXPECT_EQ(runs[k].stats.samples, runs[0].stats.samples);
    EXPECT_EQ(runs[k].stats.vertices, runs[0].stats.vertices);
    EXPECT_EQ(runs[k].stats.edges, runs[0].stats.edges);
    ASSERT_EQ(runs[k].path.size(), runs[0].path.size());
    for (std::size_t p = 0; p < runs[0].path.size(); ++p)
      EXPECT_EQ(runs[k].path[p].position, runs[0].path[p].position);
  }
  PlannerOptions bad = FastOptions();
  bad.sampling.threads = 0;
  EXPECT_THROW(bad.Validate(), InputError);
}

TEST(Planner, BadQueriesAreInputErrorsOrStatuses) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, FastOptions());
  HeightMap map = FlatMap();
  EXPECT_THROW(planner.Plan(map, {-20, 0, 0}, {0, 0, 0}), InputError);
  EXPECT_THROW(planner.Plan(map, {0, 0, 0}, {0, 20, 0}), InputError);
  EXPECT_THROW(planner.Plan(map, {std::nan(""), 0, 0}, {0, 0, 0}), InputError);
  for (int i = 40; i < 80; ++i)
    for (int j = 80; j < 120; ++j) map.elevation()(i, j) = 1.5f, map.layer("steppable")(i, j) = 0.0f;
  // Inside a 1.6 m block of 1.5 m: no valid pose within the snapping radii.
  EXPECT_EQ(planner.Plan(map, {-1.6, 0, 0}, {2, 0, 0}).status, PlanStatus::kInvalidStart);
  EXPECT_EQ(planner.Plan(map, {2, 0, 0}, {-1.6, 0, 0}).status, PlanStatus::kInvalidGoal);
  // Issue 16: the status says why. On top of the block the feet are off
  // the footholds; beside its wall the torso hits it; in a hole of unknown
  // cells there is no height at all.
  EXPECT_EQ(planner.Plan(map, {-1.6, 0, 0}, {2, 0, 0}).reason, "not steppable");
  EXPECT_EQ(planner.Plan(map, {2, 0, 0}, {-1.6, 0, 0}).reason, "not steppable");
  EXPECT_EQ(planner.Plan(map, {2, 0, 0}, {2, 0, 0}).reason, "");
  HeightMap holed = FlatMap();
  for (int i = 130; i < 160; ++i)
    for (int j = 80; j < 120; ++j) holed.elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
  const PlanResult in_hole = planner.Plan(holed, {-2, 0, 0}, {2.0, 0, 0});
  EXPECT_EQ(in_hole.status, PlanStatus::kInvalidGoal);
  EXPECT_EQ(in_hole.reason, "unknown cell");
  HeightMap unknown(200, 200, 0.04, {0, 0}, std::numeric_limits<float>::quiet_NaN());
  EXPECT_THROW(planner.Plan(unknown, {4, 4, 0}, {5, 5, 0}), InputError);
}

TEST(Planner, ExplorationModeReachesTheFarthestReachablePose) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, FastOptions());
  HeightMap map = FlatMap();
  auto& s = map.layer("steppable");
  for (int i = 150; i < 170; ++i)  // a gap beyond x = 2
    for (int j = 0; j < 200; ++j) map.elevation()(i, j) = -1.0f, s(i, j) = 0.0f;
  int reached = -1;
  const PlanResult r = planner.PlanToFarthest(map, {-2.5, 0, 0}, {{-1, 0, 0}, {0.5, 0, 0}, {1.8, 0, 0}, {3.0, 0, 0}}, &reached);
  ASSERT_EQ(r.status, PlanStatus::kSuccess);
  EXPECT_EQ(reached, 2);
}

// Issue 16: yaw is wrapped before planning, so whole turns change nothing.
TEST(Planner, StartAndGoalYawAreWrapped) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  PlannerOptions o = FastOptions();
  o.sampling.max_vertices = 600;
  Planner planner(robot, cost, o);
  const HeightMap map = FlatMap();
  const PlanResult base = planner.Plan(map, {-1.5, 0, 0}, {1.5, 0.5, 0});
  const PlanResult turned = planner.Plan(map, {-1.5, 0, 16 * std::numbers::pi}, {1.5, 0.5, 2 * std::numbers::pi});
  ASSERT_EQ(base.status, PlanStatus::kSuccess);
  ASSERT_EQ(turned.status, PlanStatus::kSuccess);
  ASSERT_EQ(base.path.size(), turned.path.size());
  for (std::size_t k = 0; k < base.path.size(); ++k) {
    EXPECT_EQ(base.path[k].position, turned.path[k].position) << k;
    EXPECT_EQ(base.path[k].yaw, turned.path[k].yaw) << k;
  }
  EXPECT_EQ(base.cost, turned.cost);
}

// Issue 16: start equal to goal is a trivial success, not an out-and-back.
TEST(Planner, StartEqualToGoalIsOnePosePath) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, FastOptions());
  const HeightMap map = FlatMap();
  for (const Pose2D goal : {Pose2D{0.5, 0.2, 0.3}, Pose2D{0.5 + 1e-4, 0.2, 0.3 + 2 * std::numbers::pi}}) {
    const PlanResult r = planner.Plan(map, {0.5, 0.2, 0.3}, goal);
    ASSERT_EQ(r.status, PlanStatus::kSuccess);
    ASSERT_EQ(r.path.size(), 1u);
    EXPECT_TRUE(r.edges.empty());
    EXPECT_EQ(r.cost, 0.0);
    EXPECT_NEAR(r.path[0].position.x(), 0.5, 1e-9);
  }
}

// Issue 16: a UTM-frame map (origin far from 0) plans as the same map at the
// origin: edges reach the cost relative to the map origin, not as float32
// absolute coordinates.
TEST(Planner, ShiftedOriginGivesTheSameEdgesAndPath) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const HeightMap map = FlatMap();
  const Eigen::Vector2d shift(5e5, 5e6);
  HeightMap shifted(map.rows(), map.cols(), map.resolution(), map.origin() + shift, 0.0f);
  shifted.AddLayer("steppable", 1.0f);
  // The graph path and its edge times must agree to rounding; the refined
  // positions to the noise of numeric differentiation through a float32 cost
  // (the shifted queries differ by 1e-10 m), far below the 0.5 m float32
  // step at 5e6 m.
  for (const bool refine : {false, true}) {
    PlannerOptions o = FastOptions();
    o.sampling.max_vertices = 600;
    o.refinement.enabled = refine;
    const double tolerance = refine ? 2e-3 : 1e-6;
    Planner planner(robot, cost, o);
    const PlanResult a = planner.Plan(map, {-1.5, 0, 0.2}, {1.5, 0.5, -0.4});
    const PlanResult b =
        planner.Plan(shifted, {-1.5 + shift.x(), shift.y(), 0.2}, {1.5 + shift.x(), 0.5 + shift.y(), -0.4});
    ASSERT_EQ(a.status, PlanStatus::kSuccess);
    ASSERT_EQ(b.status, PlanStatus::kSuccess);
    ASSERT_EQ(a.path.size(), b.path.size());
    for (std::size_t k = 0; k < a.path.size(); ++k)
      EXPECT_LT((a.path[k].position.head<2>() + shift - b.path[k].position.head<2>()).norm(), tolerance) << k;
    ASSERT_EQ(a.edges.size(), b.edges.size());
    if (!refine) {
      for (std::size_t k = 0; k < a.edges.size(); ++k) EXPECT_NEAR(a.edges[k].time, b.edges[k].time, 1e-6) << k;
    }
    EXPECT_NEAR(a.cost_before_refinement, b.cost_before_refinement, 1e-6);
    // 30 Ceres iterations through a float32 cost amplify the 1e-10 m
    // difference to ~1e-2 rad in yaw: the refined costs agree to ~1% (here
    // 0.604 and 0.609 after 1.46 before), a broken frame would be far off.
    EXPECT_NEAR(a.cost, b.cost, (refine ? 2e-2 : 1e-6) * a.cost);
  }
}

// Issue 16: a map far finer than the planner takes fails at once, before the
// map processing (which would run for minutes at 0.1 mm).
TEST(Planner, TooFineAMapFailsBeforeProcessing) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, FastOptions());
  HeightMap map(2000, 2000, 1e-4, {0, 0}, 0.0f);
  map.AddLayer("steppable", 1.0f);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    planner.Plan(map, {0.05, 0.05, 0}, {0.15, 0.15, 0});
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("resolution"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.5);
}

// Issue 15: without a graph the path is the straight line to the goal, a
// pose every edge_length, and nothing is sampled; EvaluatePath judges any
// path with the planner's cost.
TEST(Planner, WithoutAGraphPlansTheStraightLine) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  PlannerOptions o = FastOptions();
  o.search.graph = false;
  o.refinement.enabled = false;  // the line itself
  Planner planner(robot, cost, o);
  const HeightMap map = FlatMap();
  const PlanResult r = planner.Plan(map, {-1.0, 0.5, 0}, {1.0, 0.5, 1.0});
  ASSERT_EQ(r.status, PlanStatus::kSuccess);
  ASSERT_EQ(r.path.size(), 5u);
  ASSERT_EQ(r.edges.size(), 4u);
  EXPECT_EQ(r.stats.vertices, 0);
  for (const Pose3& p : r.path) EXPECT_NEAR(p.position.y(), 0.5, 1e-6);
  EXPECT_NEAR(r.path[2].yaw, 0.5, 1e-6);
  const std::vector<PlannedEdge> judged = planner.EvaluatePath(map, r.path);
  ASSERT_EQ(judged.size(), r.edges.size());
  for (std::size_t k = 0; k < judged.size(); ++k) EXPECT_NEAR(judged[k].cost, r.edges[k].cost, 1e-6);
  EXPECT_TRUE(planner.EvaluatePath(map, {r.path.front()}).empty());
}

}  // namespace
}  // namespace stride::planner
