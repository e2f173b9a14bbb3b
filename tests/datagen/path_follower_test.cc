#include "stride/datagen/path_follower.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "stride/datagen/acceptance.h"
#include "test_robot.h"
#include "test_util.h"

namespace stride::datagen {
namespace {

using testing::DefaultRobot;

// Flat ground with a 1 m high wall across the whole map for x in [0.8, 1.0].
terrain::HeightMap WallMap() {
  terrain::HeightMap map = FlatTestMap();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const double x = map.CellCenter({i, j}).x();
      if (x >= 0.8 && x <= 1.0) map.elevation()(i, j) = 1.0f;
    }
  return map;
}

TEST(PathFollower, FollowsACurvedPathOnFlatGround) {
  const terrain::HeightMap map = FlatTestMap();
  RolloutOptions options;
  options.pushes.enabled = false;
  RolloutRunner runner(map, DefaultRobot(), options);
  PathFollower follower(runner);
  const std::vector<Pose2> path{{0, 0, 0}, {0.4, 0, 0}, {0.8, 0.1, 0.5}, {1.0, 0.4, 1.0}};
  follower.CheckPath(path);
  for (int r = 0; r < 2; ++r) {
    const FollowResult f = follower.Follow(path, RandomStream(3).Fork(r), true);
    EXPECT_EQ(f.walk.outcome, TrialOutcome::kSuccess) << OutcomeName(f.walk.outcome);
    EXPECT_EQ(f.edges_walked, 3);
    EXPECT_NEAR(f.path_length, 0.4 + std::hypot(0.4, 0.1) + std::hypot(0.2, 0.3), 1e-9);
    EXPECT_NEAR(f.path_turn, 1.0, 1e-9);
    EXPECT_GT(f.walk.distance, 0.8 * f.path_length);
    EXPECT_LT(f.walk.distance, 2.0 * f.path_length);
    EXPECT_GT(f.walk.energy, 10.0);
    // A shank may graze the ground for a step or two at a touchdown, no more.
    EXPECT_LT(f.walk.body_contact_steps, f.walk.steps / 100);
    ASSERT_FALSE(f.walk.path.empty());
    // The trajectory passed near the middle pose, not straight to the goal.
    double closest = std::numeric_limits<double>::infinity();
    for (const auto& p : f.walk.path)
      closest = std::min(closest, std::hypot(p[0] - 0.8, p[1] - 0.1));
    EXPECT_LT(closest, 0.15);
  }
}

// Issue 15: a path straight through a wall is never "reached".
TEST(PathFollower, APathThroughAWallIsNeverReached) {
  const terrain::HeightMap map = WallMap();
  RolloutRunner runner(map, DefaultRobot(), RolloutOptions{});
  PathFollower follower(runner);
  const std::vector<Pose2> path{{0, 0, 0}, {0.6, 0, 0}, {1.2, 0, 0}, {1.8, 0, 0}};
  follower.CheckPath(path);
  for (int r = 0; r < 2; ++r) {
    const FollowResult f = follower.Follow(path, RandomStream(5).Fork(r));
    EXPECT_NE(f.walk.outcome, TrialOutcome::kSuccess) << OutcomeName(f.walk.outcome);
    EXPECT_GT(f.walk.body_contact_steps, 0);  // it met the wall with more than its feet
    EXPECT_FALSE(f.walk.invalid_spawn);
    EXPECT_LT(f.edges_walked, 3);
  }
}

TEST(PathFollower, RejectsBadPathsAndOptions) {
  const terrain::HeightMap map = WallMap();
  RolloutRunner runner(map, DefaultRobot(), RolloutOptions{});
  PathFollower follower(runner);
  using stride::testing::ErrorOf;
  EXPECT_NE(ErrorOf([&] {
              follower.CheckPath({{0, 0, 0}});
            }).find("at least 2 poses"),
            std::string::npos);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(ErrorOf([&] {
              follower.CheckPath({{0, 0, 0}, {nan, 0, 0}, {1.8, 0, 0}});
            }).find("pose 1 must be finite"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              follower.CheckPath({{0.6, 0, 0}, {1.8, 0, 0}});
            }).find("inside an obstacle"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              follower.CheckPath({{0, 0, 0}, {9, 0, 0}});
            }).find("off the map"),
            std::string::npos);
  PathFollowerOptions bad;
  bad.lookahead = 0.0;
  EXPECT_NE(ErrorOf([&] { PathFollower f(runner, bad); }).find("path_follower.lookahead"),
            std::string::npos);
  EXPECT_NO_THROW(PathFollowerOptions{}.Validate());
}

}  // namespace
}  // namespace stride::datagen
