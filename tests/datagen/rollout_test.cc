#include "stride/datagen/rollout.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/datagen/acceptance.h"
#include "stride/datagen/leg_kinematics.h"
#include "stride/terrain/map_io.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultRobot;

RolloutOptions NoPushes() {
  RolloutOptions o;
  o.pushes.enabled = false;
  return o;
}

TEST(Rollout, WalksToAGoalHalfAMetreAheadOnFlatGround) {
  const terrain::HeightMap map = FlatTestMap();
  RolloutRunner runner(map, DefaultRobot(), NoPushes());
  const RolloutResult r = runner.Run({0, 0, 0}, {0.5, 0, 0}, 3, RandomStream(1));
  ASSERT_EQ(r.trials.size(), 3u);
  for (const TrialResult& t : r.trials) {
    EXPECT_EQ(t.outcome, TrialOutcome::kSuccess);
    EXPECT_FALSE(t.invalid_spawn);
    EXPECT_GT(t.time, 0.5);
    EXPECT_LT(t.time, 4.0);
    EXPECT_GT(t.energy, 10.0);
    // A settled arrival.
    EXPECT_LT(t.end.tilt, NoPushes().trial.arrival_tilt);
    EXPECT_LT(t.end.speed, NoPushes().trial.arrival_speed);
    EXPECT_GE(t.end.feet_in_contact, NoPushes().trial.arrival_feet);
    EXPECT_LT(t.settle_slide, 0.01);
    // The drives' 7.5 rad/s is a hard limit.
    EXPECT_LE(t.max_joint_speed, 7.5 + 1e-6);
    EXPECT_GT(t.max_joint_speed, 1.0);
    EXPECT_GE(t.friction, 0.6 * DefaultRobot().foot_friction);
    EXPECT_LE(t.friction, 1.25 * DefaultRobot().foot_friction);
    EXPECT_EQ(t.pushes, 0);
  }
  // Friction is drawn per trial.
  EXPECT_NE(r.trials[0].friction, r.trials[1].friction);
  EXPECT_NE(r.trials[1].friction, r.trials[2].friction);
  EXPECT_EQ(r.labels.n_success, 3);
  EXPECT_EQ(r.labels.risk, 0.0);
  EXPECT_GT(r.steps, 0);
  EXPECT_NEAR(r.sim_time, r.steps * runner.simulation().time_step(), 1e-9);
}

TEST(Rollout, SameSeedSameBytesOtherSeedOtherTrajectories) {
  const terrain::HeightMap map = FlatTestMap();
  RolloutOptions o;  // with pushes
  RolloutRunner a(map, DefaultRobot(), o);
  const RolloutResult r1 = a.Run({0, 0, 0}, {0.5, 0.1, 0.3}, 3, RandomStream(5));
  // Again on the same (reused) world, and on a fresh one.
  const RolloutResult r2 = a.Run({0, 0, 0}, {0.5, 0.1, 0.3}, 3, RandomStream(5));
  RolloutRunner b(map, DefaultRobot(), o);
  const RolloutResult r3 = b.Run({0, 0, 0}, {0.5, 0.1, 0.3}, 3, RandomStream(5));
  for (const RolloutResult* r : {&r2, &r3})
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(r->trials[k].outcome, r1.trials[k].outcome);
      EXPECT_EQ(r->trials[k].time, r1.trials[k].time);
      EXPECT_EQ(r->trials[k].energy, r1.trials[k].energy);
      EXPECT_EQ(r->trials[k].steps, r1.trials[k].steps);
    }
  const RolloutResult other = a.Run({0, 0, 0}, {0.5, 0.1, 0.3}, 3, RandomStream(6));
  bool differs = false;
  for (std::size_t k = 0; k < 3; ++k) differs |= other.trials[k].energy != r1.trials[k].energy;
  EXPECT_TRUE(differs);
}

TEST(Rollout, CrossesMildRoughGround) {
  const terrain::HeightMap map = RoughTestMap();
  RolloutRunner runner(map, DefaultRobot(), NoPushes());
  const RolloutResult r = runner.Run({0, 0, 0}, {1.0, 0.2, 0.5}, 2, RandomStream(8));
  EXPECT_EQ(r.labels.n_success, 2);
}

TEST(Rollout, WalksUpAGentleSlope) {
  const terrain::HeightMap slope = SlopeTestMap(10.0);
  RolloutRunner on_slope(slope, DefaultRobot(), NoPushes());
  EXPECT_EQ(on_slope.Run({0, 0, 0}, {0.5, 0, 0}, 1, RandomStream(2)).labels.n_success, 1);
}

TEST(Rollout, HighStepFails) {
  const terrain::HeightMap wall = StepTestMap(0.35);
  RolloutRunner at_step(wall, DefaultRobot(), NoPushes());
  const RolloutResult w = at_step.Run({0, 0, 0}, {1.0, 0, 0}, 2, RandomStream(2));
  EXPECT_FALSE(w.invalid_spawn);
  EXPECT_EQ(w.labels.n_success, 0);
  EXPECT_EQ(w.labels.risk, 1.0);
  EXPECT_TRUE(std::isnan(w.labels.time));
}

TEST(Rollout, PerceptiveTrotClimbsAStepTheBlindOneCannot) {
  // 0.15 m up, 0.4 m ahead of the front feet (the terrain acceptance row).
  const terrain::HeightMap step = StepTestMap(0.15, 0.8);
  RolloutOptions perceptive = NoPushes(), blind = NoPushes();
  blind.controller.perception = false;
  RolloutRunner p(step, DefaultRobot(), perceptive), b(step, DefaultRobot(), blind);
  const RolloutResult rp = p.Run({0, 0, 0}, {1.4, 0, 0}, 3, RandomStream(4), true);
  const RolloutResult rb = b.Run({0, 0, 0}, {1.4, 0, 0}, 3, RandomStream(4));
  EXPECT_GE(rp.labels.n_success, 2);
  EXPECT_EQ(rb.labels.n_success, 0);
  // Recorded swings: each from a lift-off to a touchdown within a stride
  // (the hip's travel in a gait cycle at top speed, plus a Raibert target up
  // to 0.22 m either side of the hip at both ends: 0.36 + 0.44 m), and the
  // successful trials end with feet on the step's top.
  const double stride = DefaultRobot().max_speed * perceptive.controller.gait_period + 2 * 0.22;
  for (const TrialResult& t : rp.trials) {
    ASSERT_FALSE(t.footsteps.empty());
    for (const TrotController::Step& s : t.footsteps) {
      EXPECT_LT((s.touchdown - s.liftoff).head<2>().norm(), stride);
      EXPECT_GE(s.leg, 0);
      EXPECT_LT(s.leg, 4);
    }
    if (t.outcome != TrialOutcome::kSuccess) continue;
    int on_top = 0;
    for (std::size_t k = t.footsteps.size() - 4; k < t.footsteps.size(); ++k)
      on_top += t.footsteps[k].touchdown.z() > 0.15 ? 1 : 0;
    EXPECT_EQ(on_top, 4);
  }
  EXPECT_TRUE(rb.trials.front().footsteps.empty());  // not recorded without paths
}

// Successes of 4 trials without pushes at the robot's own friction, from the
// origin straight on to (goal_x, 0).
int StraightOnSuccesses(const terrain::HeightMap& map, double goal_x) {
  RolloutOptions o = NoPushes();
  o.trial.friction_scale = {1.0, 1.0};
  RolloutRunner runner(map, DefaultRobot(), o);
  return runner.Run({0, 0, 0}, {goal_x, 0, 0}, 4, RandomStream(7)).labels.n_success;
}

TEST(Rollout, PerceptiveTrotClimbsAQuarterMetreStep) {
  // 0.25 m up, straight on, the robot's own friction. The height spring's
  // demand once the front feet are up is bounded (kMaxLift): unbounded, it
  // saturated both stance legs' drives and the base sank onto the edge, so
  // that 0 of 10 such trials arrived.
  EXPECT_GE(StraightOnSuccesses(StepTestMap(0.25, 0.8), 1.4), 2);
}

TEST(Rollout, PerceptiveTrotStepsOverATrench) {
  // 0.25 m wide and 1 m deep, straight on. The foot stepping over it picks
  // its far-side foothold where the hip will be at touchdown and moves
  // across at most kMaxAcrossSpeed: chosen where the hip was, it switched
  // sides a third of the way into the swing, lagged its path by a decimetre
  // and fell in at the far edge (30 of 100 such trials arrived).
  EXPECT_GE(StraightOnSuccesses(GapTestMap(0.25, 1.0, 0.8), 1.65), 3);
}

TEST(Rollout, PerceptiveTrotClimbsStairs) {
  // The terrain table's row (three 0.17 m risers, 0.29 m treads; starts
  // jittered sideways and in yaw), 12 trials: 11 arrive. None arrived
  // until a foot below a riser stepped up rather than back
  // (TerrainPerception::FootholdRule::travel) and the swing's profile
  // stopped reaching to the shin's side; 5 until the swing's rise was
  // bounded (kMaxRiseSpeed) and the gait slowed to climb
  // (climb_speed_fraction): hind knees that point forward met the next
  // riser. Straight-on trials alone are nearly copies of each other: all
  // arrive or none.
  const std::vector<AcceptanceRow> rows =
      RunAcceptance(DefaultRobot(), {}, 12, 0, {}, 1, AcceptanceSuite::kTerrain, false,
                    {"stairs_up"});
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_GE(rows[0].labels.n_success, 9) << rows[0].labels.n_success << " of 12";
}

TEST(Rollout, SpawnFollowsTheTerrainPlaneWithFeetOnTheSurface) {
  const terrain::HeightMap slope = SlopeTestMap(15.0);
  const RolloutRunner runner(slope, DefaultRobot(), NoPushes());
  Eigen::Vector3d p;
  Eigen::Quaterniond r;
  JointVector q;
  runner.SpawnPose({0, 0, 0.3}, &p, &r, &q);
  const double tilt = std::acos((r * Eigen::Vector3d::UnitZ()).z());
  EXPECT_NEAR(tilt, 15.0 * M_PI / 180.0, 1e-3);
  const Eigen::Matrix3d m = r.toRotationMatrix();
  EXPECT_NEAR(std::atan2(m(1, 0), m(0, 0)), 0.3, 0.05);  // heading kept
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), runner.model(), leg);
    const Eigen::Vector3d foot = p + m * k.Forward(q.segment<3>(3 * leg));
    const double sole = foot.z() - runner.model().legs[leg].foot_radius;
    EXPECT_NEAR(sole, slope.HeightAt(foot.head<2>()) + NoPushes().trial.spawn_clearance, 0.01)
        << "leg " << leg;
  }
}

TEST(Rollout, ASpawnThatSlidesIsInvalidNotAFailure) {
  // 30 deg with almost no friction: the robot cannot stand where it is put.
  const terrain::HeightMap steep = SlopeTestMap(30.0);
  RolloutOptions o = NoPushes();
  o.trial.friction_scale = {0.05, 0.05};
  RolloutRunner runner(steep, DefaultRobot(), o);
  const RolloutResult r = runner.Run({0, 0, 0}, {0.5, 0, 0}, 5, RandomStream(2));
  EXPECT_TRUE(r.invalid_spawn);
  ASSERT_EQ(r.trials.size(), 1u);  // the run stops at the first invalid spawn
  EXPECT_TRUE(r.trials[0].invalid_spawn);
  EXPECT_GT(r.trials[0].settle_slide, o.trial.spawn_slide);
}

TEST(Rollout, PushesAreAboutOnePerTrialWithBoundedVelocityChange) {
  const terrain::HeightMap map = FlatTestMap();
  RolloutOptions o;
  o.pushes.delta_v = {1.0, 1.0};
  RolloutRunner runner(map, DefaultRobot(), o);
  const RolloutResult r = runner.Run({0, 0, 0}, {0.3, 0, 0}, 24, RandomStream(3));
  int pushes = 0;
  for (const TrialResult& t : r.trials) {
    pushes += t.pushes;
    EXPECT_LE(t.pushes, 5);
  }
  EXPECT_GT(pushes, 12);
  EXPECT_LT(pushes, 40);
  RolloutOptions bad;
  bad.pushes.delta_v = {0.5, 1.5};  // over 1 m/s
  EXPECT_THROW(bad.Validate(), InputError);
}

TEST(Rollout, TimeAndEnergyGrowWithDistance) {
  const terrain::HeightMap map = FlatTestMap();
  RolloutRunner runner(map, DefaultRobot(), NoPushes());
  const Labels near = runner.Run({0, 0, 0}, {0.2, 0, 0}, 1, RandomStream(4)).labels;
  const Labels far = runner.Run({0, 0, 0}, {0.8, 0, 0}, 1, RandomStream(4)).labels;
  EXPECT_LT(near.time, far.time);
  EXPECT_LT(near.energy, far.energy);
}

TEST(Rollout, TimeLimitGrowsWithDistanceAndTurn) {
  const terrain::HeightMap map = FlatTestMap();
  const RolloutRunner runner(map, DefaultRobot(), {});
  const RobotDescription& r = DefaultRobot();
  const RolloutOptions::Trial t;
  EXPECT_NEAR(runner.TimeLimit({0, 0, 0}, {1.0, 0, M_PI / 2}),
              t.time_limit_base + 1.0 / (t.time_limit_speed_fraction * r.max_speed) +
                  (M_PI / 2) / (t.time_limit_speed_fraction * r.max_yaw_rate) + t.arrival_hold,
              1e-9);
  // Each push buys time to recover.
  EXPECT_NEAR(runner.TimeLimit({0, 0, 0}, {1.0, 0, 0}, 2) - runner.TimeLimit({0, 0, 0}, {1.0, 0, 0}),
              2 * t.push_allowance, 1e-9);
  // The turn is the short way round.
  EXPECT_NEAR(runner.TimeLimit({0, 0, 3.0}, {0, 0, -3.0}),
              runner.TimeLimit({0, 0, 0}, {0, 0, 2 * M_PI - 6.0}), 1e-9);
}

TEST(Rollout, LabelsAverageOverSuccesses) {
  std::vector<TrialResult> trials(4);
  trials[0].outcome = TrialOutcome::kSuccess, trials[0].time = 1.0, trials[0].energy = 10.0;
  trials[1].outcome = TrialOutcome::kFall, trials[1].time = 0.2, trials[1].energy = 99.0;
  trials[2].outcome = TrialOutcome::kSuccess, trials[2].time = 2.0, trials[2].energy = 30.0;
  trials[3].outcome = TrialOutcome::kStuck;
  const Labels l = ComputeLabels(trials);
  EXPECT_EQ(l.n_success, 2);
  EXPECT_DOUBLE_EQ(l.time, 1.5);
  EXPECT_DOUBLE_EQ(l.energy, 20.0);
  EXPECT_DOUBLE_EQ(l.risk, 0.5);
  trials[0].outcome = trials[2].outcome = TrialOutcome::kTimeout;
  const Labels none = ComputeLabels(trials);
  EXPECT_TRUE(std::isnan(none.time));
  EXPECT_TRUE(std::isnan(none.energy));
  EXPECT_EQ(none.risk, 1.0);
  EXPECT_STREQ(OutcomeName(TrialOutcome::kStuck), "stuck");
}

TEST(Rollout, BadPosesAreInputErrors) {
  terrain::HeightMap map = FlatTestMap();
  // A 0.45 m block at (1, 1): under the standing base (bottom at 0.4 m).
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      if ((map.CellCenter({i, j}) - Eigen::Vector2d(1.0, 1.0)).norm() < 0.1)
        map.elevation()(i, j) = 0.45f;
  const RolloutRunner runner(map, DefaultRobot(), {});
  EXPECT_NO_THROW(runner.CheckPoses({0, 0, 0}, {0.5, 0, 0}));
  EXPECT_THROW(runner.CheckPoses({9, 0, 0}, {0.5, 0, 0}), InputError);    // start off the map
  EXPECT_THROW(runner.CheckPoses({0, 0, 0}, {0.5, -9, 0}), InputError);   // goal off the map
  EXPECT_THROW(runner.CheckPoses({-1.45, 0, 0}, {0, 0, 0}), InputError);  // body over the border
  try {
    runner.CheckPoses({1.1, 1.0, 0.0}, {0, 0, 0});
    FAIL() << "start inside an obstacle accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("obstacle"), std::string::npos) << e.what();
  }
  map.elevation()(50, 40) = std::nanf("");
  const RolloutRunner unknown(map, DefaultRobot(), {});
  EXPECT_THROW(unknown.CheckPoses({0, 0, 0}, map.CellCenter({50, 40}).x() > 0
                                                 ? Pose2{map.CellCenter({50, 40}).x(),
                                                         map.CellCenter({50, 40}).y(), 0}
                                                 : Pose2{}),
               InputError);
}

TEST(Rollout, ConfigFileHoldsTheDefaultsAndRejectsTypos) {
  const RolloutOptions file =
      RolloutOptions::LoadFile(std::string(STRIDE_SOURCE_DIR) + "/configs/rollout.yaml");
  const RolloutOptions defaults;
  EXPECT_EQ(file.simulation.time_step, defaults.simulation.time_step);
  EXPECT_EQ(file.controller.gait_period, defaults.controller.gait_period);
  EXPECT_EQ(file.controller.swing_height, defaults.controller.swing_height);
  EXPECT_EQ(file.controller.perception, defaults.controller.perception);
  EXPECT_TRUE(file.controller.perception);
  EXPECT_EQ(file.controller.swing_clearance, defaults.controller.swing_clearance);
  EXPECT_EQ(file.controller.hard_speed_fraction, defaults.controller.hard_speed_fraction);
  EXPECT_EQ(file.controller.climb_speed_fraction, defaults.controller.climb_speed_fraction);
  EXPECT_FALSE(
      RolloutOptions::FromConfig(Config::FromString("controller: {perception: false}", "r.yaml"))
          .controller.perception);
  for (const char* bad :
       {"controller: {swing_clearance: 0.5}", "controller: {hard_speed_fraction: 0}",
        "controller: {climb_speed_fraction: 1.5}", "controller: {perception: 3}"}) {
    try {
      RolloutOptions::FromConfig(Config::FromString(bad, "r.yaml"));
      ADD_FAILURE() << bad << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("controller."), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(file.command.position_gain, defaults.command.position_gain);
  EXPECT_EQ(file.trial.position_tolerance, defaults.trial.position_tolerance);
  EXPECT_EQ(file.trial.friction_scale, defaults.trial.friction_scale);
  EXPECT_EQ(file.trial.stuck_progress, defaults.trial.stuck_progress);
  EXPECT_NEAR(file.trial.arrival_tilt, defaults.trial.arrival_tilt, 1e-3);
  EXPECT_EQ(file.trial.arrival_hold, defaults.trial.arrival_hold);
  EXPECT_EQ(file.pushes.mean_count, defaults.pushes.mean_count);
  EXPECT_EQ(file.pushes.delta_v, defaults.pushes.delta_v);
  EXPECT_EQ(file.pushes.duration, defaults.pushes.duration);
  EXPECT_NO_THROW(defaults.Validate());
  EXPECT_THROW(RolloutOptions::FromConfig(Config::FromString("trial: {stuck_tme: 2}", "r.yaml")),
               InputError);
  try {
    RolloutOptions::FromConfig(Config::FromString("pushes: {delta_v: [0.9, 0.1]}", "r.yaml"));
    FAIL() << "reversed range accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pushes.delta_v"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stride::datagen
