// Planner::Replan on a robot-centred map that scrolls as the robot walks.

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/robot.h"
#include "stride/planner/motion_cost.h"
#include "stride/planner/planner.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

RobotDescription Robot() { return LoadRobot(STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml"); }

PlannerOptions Options() {
  PlannerOptions o;
  o.sampling.max_vertices = 2500;
  o.sampling.max_time = 600.0;  // the vertex limit ends sampling, never the clock
  o.time_budget.base = 600.0;
  o.sampling.seed = 3;
  return o;
}

// 16 m along x, 8 m along y, flat, with a 1 m wall across x = 6 that has a
// door at y in [1, 2.2], and a box at (3, -1).
HeightMap World() {
  HeightMap m(400, 200, 0.04, {0.02, -3.98}, 0.0f);
  auto& s = m.AddLayer("steppable", 1.0f);
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) {
      const Eigen::Vector2d c = m.CellCenter({i, j});
      const bool wall = std::abs(c.x() - 6) < 0.12 && !(c.y() > 1.0 && c.y() < 2.2);
      const bool box = (c - Eigen::Vector2d(3, -1)).cwiseAbs().maxCoeff() < 0.4;
      if (wall || box) m.elevation()(i, j) = 1.0f, s(i, j) = 0.0f;
    }
  return m;
}

// The 8 m x 8 m window of `world` whose first row is `row0`.
HeightMap Window(const HeightMap& world, int row0) {
  HeightMap w(200, 200, world.resolution(), world.CellCenter({row0, 0}));
  w.elevation() = world.elevation().middleRows(row0, 200);
  w.SetLayer("steppable", world.layer("steppable").middleRows(row0, 200));
  return w;
}

void ExpectValid(const HeightMap& map, const PlanResult& r, const PlannerOptions& o,
                 const RobotDescription& robot) {
  ASSERT_EQ(r.status, PlanStatus::kSuccess) << r.reason;
  const HeightMap processed = ProcessMap(map, o.map);
  const FclReachabilityChecker fcl(processed, processed.layer("foothold"),
                                   ReachabilityBoxes::FromRobot(robot));
  for (const Pose3& p : r.path) EXPECT_TRUE(fcl.IsValid(p)) << p.position.transpose();
  for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
    EXPECT_LE((r.path[k + 1].position.head<2>() - r.path[k].position.head<2>()).norm(),
              o.sampling.edge_length + 1e-9)
        << "edge " << k;
  // The graph's edges too: carried ones keep their length.
  for (const auto& [a, b] : r.graph_edges)
    ASSERT_LE((r.vertices[a].head<2>() - r.vertices[b].head<2>()).norm(),
              o.sampling.edge_length + 1e-9);
}

TEST(Replan, AScrolledMapIsWarmAndItsPathsStayValid) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = Options();
  Planner planner(robot, cost, o);
  const HeightMap world = World();
  const Pose2D goal{7.5, 1.6, 0};  // behind the door
  for (int update = 0; update < 6; ++update) {
    const int row0 = 5 * update;  // 0.2 m further each update
    const HeightMap map = Window(world, row0);
    const Pose2D start{map.origin().x() + 1.0, -1.5, 0};
    const Pose2D local_goal{std::min(goal.x, map.origin().x() + 7.5), goal.y, 0};
    const PlanResult r = planner.Replan(map, start, local_goal);
    SCOPED_TRACE(update);
    ExpectValid(map, r, o, robot);
    EXPECT_EQ(r.stats.warm, update > 0);
    if (update > 0) {
      // The scrolled-in strip (5 rows) is new ground; a vertex is checked
      // again only near it, so most come over as they were.
      EXPECT_EQ(r.stats.changed_cells, 5 * 200);
      EXPECT_GT(r.stats.carried, r.stats.vertices / 2);
      EXPECT_LT(r.stats.revalidated, r.stats.carried / 4);
      EXPECT_LE(r.stats.vertices, o.sampling.max_vertices + 64);  // topped up, not regrown
    }
    // Its cost is close to a cold plan's on the same map.
    Planner cold(robot, cost, o);
    const PlanResult c = cold.Plan(map, start, local_goal);
    ASSERT_EQ(c.status, PlanStatus::kSuccess);
    EXPECT_FALSE(c.stats.warm);
    EXPECT_LT(r.cost, 1.15 * c.cost);
  }
}

TEST(Replan, NewDataInTheOverlapRemovesTheVerticesItInvalidates) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  const PlannerOptions o = Options();
  Planner planner(robot, cost, o);
  HeightMap world = World();
  const Pose2D start{1.0, -1.5, 0}, goal{5.0, 1.5, 0};
  const PlanResult first = planner.Replan(Window(world, 0), start, goal);
  ASSERT_EQ(first.status, PlanStatus::kSuccess);
  // A 1 m high block appears across the middle of the previous path.
  const Pose3& mid = first.path[first.path.size() / 2];
  auto& s = world.layer("steppable");
  for (int i = 0; i < world.rows(); ++i)
    for (int j = 0; j < world.cols(); ++j)
      if ((world.CellCenter({i, j}) - mid.position.head<2>()).cwiseAbs().maxCoeff() < 0.5)
        world.elevation()(i, j) = 1.0f, s(i, j) = 0.0f;
  const HeightMap map = Window(world, 0);  // not moved: new data only
  const PlanResult r = planner.Replan(map, start, goal);
  EXPECT_TRUE(r.stats.warm);
  EXPECT_GT(r.stats.changed_cells, 0);
  EXPECT_GT(r.stats.revalidated, 0);
  ExpectValid(map, r, o, robot);
  for (const Pose3& p : r.path)
    EXPECT_GT((p.position.head<2>() - mid.position.head<2>()).cwiseAbs().maxCoeff(), 0.5)
        << p.position.transpose();
}

TEST(Replan, WhatCannotBeReusedPlansCold) {
  const RobotDescription robot = Robot();
  ShortestPathCost cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  Planner planner(robot, cost, Options());
  const HeightMap world = World();
  const Pose2D start{1.5, -1.5, 0}, goal{4.5, 1.5, 0};
  EXPECT_FALSE(planner.Replan(Window(world, 0), start, goal).stats.warm);
  EXPECT_TRUE(planner.Replan(Window(world, 5), start, goal).stats.warm);
  // Moved by part of a cell.
  HeightMap half = Window(world, 10);
  half = HeightMap(200, 200, 0.04, half.origin() + Eigen::Vector2d(0.02, 0), 0.0f);
  half.AddLayer("steppable", 1.0f);
  EXPECT_FALSE(planner.Replan(half, start, goal).stats.warm);
  EXPECT_FALSE(planner.Replan(Window(world, 10), start, goal).stats.warm);  // half a cell back
  EXPECT_TRUE(planner.Replan(Window(world, 10), start, goal).stats.warm);   // not moved
  // Another size.
  HeightMap small(150, 200, 0.04, Window(world, 10).origin(), 0.0f);
  small.AddLayer("steppable", 1.0f);
  EXPECT_FALSE(planner.Replan(small, start, goal).stats.warm);
  // Plan in between forgets.
  EXPECT_FALSE(planner.Replan(Window(world, 10), start, goal).stats.warm);
  EXPECT_TRUE(planner.Replan(Window(world, 10), start, goal).stats.warm);
  planner.Plan(Window(world, 10), start, goal);
  EXPECT_FALSE(planner.Replan(Window(world, 10), start, goal).stats.warm);
}

}  // namespace
}  // namespace stride::planner
