#include "stride/datagen/trot_controller.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/error.h"
#include "stride/datagen/acceptance.h"
#include "stride/datagen/rollout.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultModel;
using testing::DefaultRobot;

struct Walk {
  RobotState start;
  RobotState end;
  double max_tilt{0.0};
  double max_torque_ratio{0.0};
};

// Drops the robot on `map` at the origin, stands 0.5 s, then follows
// `command` for `seconds`.
Walk RunCommand(const terrain::HeightMap& map, const BodyCommand& command, double seconds) {
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  TrotController c(DefaultRobot(), DefaultModel(), {});
  // Placed standing on the terrain's plane, as a trial places it.
  const RolloutRunner placer(map, DefaultRobot(), {});
  Eigen::Vector3d position;
  Eigen::Quaterniond orientation;
  JointVector q;
  placer.SpawnPose({0.0, 0.0, 0.0}, &position, &orientation, &q);
  sim.Reset(position, orientation, q);
  c.Reset(sim.state());
  const double dt = sim.time_step();
  Walk w;
  for (int i = 0; i < 200; ++i)
    sim.Step(c.Compute(sim.state(), {}, dt, false), Eigen::Vector3d::Zero());
  w.start = sim.state();
  c.Reset(sim.state());
  for (int i = 0; i < static_cast<int>(seconds / dt); ++i) {
    const JointVector tau = c.Compute(sim.state(), command, dt, true);
    w.max_torque_ratio =
        std::max(w.max_torque_ratio, tau.cwiseQuotient(c.torque_limit()).cwiseAbs().maxCoeff());
    sim.Step(tau, Eigen::Vector3d::Zero());
    const double up = (sim.state().orientation * Eigen::Vector3d::UnitZ()).z();
    w.max_tilt = std::max(w.max_tilt, std::acos(std::min(1.0, up)));
  }
  w.end = sim.state();
  return w;
}

double Yaw(const RobotState& s) {
  const Eigen::Matrix3d r = s.orientation.toRotationMatrix();
  return std::atan2(r(1, 0), r(0, 0));
}

TEST(TrotController, StandingPosePutsFeetAtTheirNominalSpotsAtStandingHeight) {
  const RobotDescription& r = DefaultRobot();
  const TrotController c(r, DefaultModel(), {});
  const JointVector q = c.StandingPose();
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(r, DefaultModel(), leg);
    const Eigen::Vector3d foot = k.Forward(q.segment<3>(3 * leg));
    EXPECT_NEAR(foot.x(), k.nominal_foot().x(), 1e-6);
    EXPECT_NEAR(foot.y(), k.nominal_foot().y(), 1e-6);
    EXPECT_NEAR(foot.z(), DefaultModel().legs[leg].foot_radius - r.standing_height, 1e-6);
  }
}

TEST(TrotController, StandsStillAtStandingHeight) {
  const Walk w = RunCommand(FlatTestMap(), {}, 0.0);
  EXPECT_NEAR(w.start.position.z(), DefaultRobot().standing_height, 0.02);
  EXPECT_LT(w.start.position.head<2>().norm(), 0.05);
  EXPECT_LT(w.start.linear_velocity.norm(), 0.1);
}

TEST(TrotController, TrotsForwardAtTheCommandedSpeed) {
  const Walk w = RunCommand(FlatTestMap(), {0.4, 0.0, 0.0}, 3.0);
  const Eigen::Vector3d moved = w.end.position - w.start.position;
  // 1.2 m commanded; the first steps accelerate.
  EXPECT_GT(moved.x(), 0.8);
  EXPECT_LT(moved.x(), 1.4);
  EXPECT_LT(std::abs(moved.y()), 0.15);
  EXPECT_LT(w.max_tilt, 0.2);
  EXPECT_NEAR(w.end.position.z(), DefaultRobot().standing_height, 0.04);
  EXPECT_LE(w.max_torque_ratio, 1.0);
}

TEST(TrotController, FollowsLateralAndYawCommands) {
  const Walk side = RunCommand(FlatTestMap(), {0.0, 0.3, 0.0}, 2.0);
  EXPECT_GT(side.end.position.y() - side.start.position.y(), 0.3);
  EXPECT_LT(std::abs(side.end.position.x() - side.start.position.x()), 0.15);
  const Walk turn = RunCommand(FlatTestMap(), {0.0, 0.0, 0.6}, 2.0);
  EXPECT_GT(Yaw(turn.end) - Yaw(turn.start), 0.7);
  EXPECT_LT((turn.end.position - turn.start.position).head<2>().norm(), 0.15);
}

TEST(TrotController, WalksUpAGentleSlope) {
  const Walk w = RunCommand(SlopeTestMap(10.0), {0.4, 0.0, 0.0}, 2.0);
  EXPECT_GT(w.end.position.x() - w.start.position.x(), 0.5);
  EXPECT_GT(w.end.position.z() - w.start.position.z(), 0.08);
  EXPECT_LT(w.max_tilt, 0.35);  // it holds the slope's 10 deg (0.17 rad) and sways a little
}

TEST(TrotController, InvalidOptionsAreInputErrors) {
  TrotController::Options o;
  o.duty_factor = 0.3;
  EXPECT_THROW(TrotController(DefaultRobot(), DefaultModel(), o), InputError);
  o = {};
  o.swing_height = -0.1;
  EXPECT_THROW(TrotController(DefaultRobot(), DefaultModel(), o), InputError);
}

}  // namespace
}  // namespace stride::datagen
