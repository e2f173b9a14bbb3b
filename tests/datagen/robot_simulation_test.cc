#include "stride/datagen/robot_simulation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/datagen/leg_kinematics.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultRobot;

// A map with smooth, non-planar relief and an odd size and origin, so a
// transposed or shifted height field cannot pass.
terrain::HeightMap BumpyMap() {
  terrain::HeightMap map(61, 47, 0.05, {-1.3, 0.7});
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      map.elevation()(i, j) =
          float(0.3 * std::sin(2.0 * p.x()) + 0.2 * std::cos(3.0 * p.y()) + 0.1 * p.x());
    }
  return map;
}

TEST(RobotSimulation, RaysHitTheMapHeightAtCellCentres) {
  const terrain::HeightMap map = BumpyMap();
  const RobotSimulation sim(map, DefaultRobot());
  double worst = 0.0;
  // Every cell but the outermost ring, whose vertices lie on the shape's edge.
  for (int i = 1; i + 1 < map.rows(); ++i)
    for (int j = 1; j + 1 < map.cols(); ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      const auto h = sim.CastRayDown(p);
      ASSERT_TRUE(h.has_value()) << i << "," << j;
      worst = std::max(worst, std::abs(*h - map.At({i, j})));
    }
  EXPECT_LE(worst, 1e-3);
}

TEST(RobotSimulation, RaysOnAPlanarSlopeMatchEverywhere) {
  terrain::HeightMap map(40, 30, 0.04, {2.0, -3.0});
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      map.elevation()(i, j) = float(0.4 * p.x() - 0.2 * p.y() + 1.0);
    }
  const RobotSimulation sim(map, DefaultRobot());
  RandomStream rng(3);
  for (int n = 0; n < 100; ++n) {
    // Anywhere between the outer cell centres, not only on vertices.
    const Eigen::Vector2d p(rng.Uniform(2.0, 2.0 + 39 * 0.04), rng.Uniform(-3.0, -3.0 + 29 * 0.04));
    const auto h = sim.CastRayDown(p);
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(*h, map.HeightAt(p), 1e-3) << p.transpose();
  }
  EXPECT_FALSE(sim.CastRayDown({-5.0, 0.0}).has_value());
}

TEST(RobotSimulation, FootCollidersSitWhereKinematicsPutsThem) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot());
  RandomStream rng(11);
  JointVector q;
  for (int i = 0; i < RobotDescription::kJoints; ++i)
    q[i] = i % 3 == 0 ? rng.Uniform(-0.4, 0.4)
                      : (i % 3 == 1 ? rng.Uniform(-1, 1) : rng.Uniform(-2, -0.3));
  const double yaw = 0.7;
  sim.Reset({0.1, -0.2, 2.0}, yaw, q);
  const auto colliders = sim.FootColliderPositions();
  const Eigen::Matrix3d r = sim.state().orientation.toRotationMatrix();
  EXPECT_NEAR(std::atan2(r(1, 0), r(0, 0)), yaw, 1e-6);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), leg);
    const Eigen::Vector3d fk = sim.state().position + r * k.Forward(q.segment<3>(3 * leg));
    EXPECT_LT((fk - colliders[leg]).norm(), 1e-5) << "leg " << leg;
  }
}

TEST(RobotSimulation, DroppedRobotLandsOnFeetAndResetIsExact) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot());
  JointVector q;
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) q.segment<3>(3 * leg) << 0.0, 0.6, -1.2;
  const auto run = [&] {
    sim.Reset({0.0, 0.0, 0.7}, 0.0, q);
    // Stiff joint PD around the bent-knee pose.
    for (int i = 0; i < 400; ++i)
      sim.Step(300.0 * (q - sim.state().q) - 10.0 * sim.state().qd, Eigen::Vector3d::Zero());
    return sim.state();
  };
  const RobotState a = run();
  // The robot stands on its four feet, base clear of the ground.
  EXPECT_FALSE(a.base_contact);
  EXPECT_GT(a.position.z(), 0.3);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) EXPECT_TRUE(a.foot_contact[leg]) << leg;
  const RobotState b = run();
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.q, b.q);
}

TEST(RobotSimulation, ShankCapsulesTouchTheGroundOnlyWhenEnabled) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  // Thighs straight down, shanks pointing forward, knees 2 cm above the
  // ground: the shank lies on the ground, the foot touches it too.
  JointVector q;
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg)
    q.segment<3>(3 * leg) << 0.0, 0.0, -M_PI / 2;
  const double base_z = DefaultRobot().thigh.length + 0.02;
  for (const bool shanks : {true, false}) {
    RobotSimulation::Options o;
    o.shank_colliders = shanks;
    RobotSimulation sim(map, DefaultRobot(), o);
    sim.Reset({0.0, 0.0, base_z}, 0.0, q);
    sim.Step(JointVector::Zero(), Eigen::Vector3d::Zero());
    for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
      EXPECT_EQ(sim.state().shank_contact[leg], shanks) << "leg " << leg;
      EXPECT_TRUE(sim.state().foot_contact[leg]) << "leg " << leg;
    }
  }
}

TEST(RobotSimulation, InvalidOptionsAreInputErrors) {
  const terrain::HeightMap map(10, 10, 0.04);
  RobotSimulation::Options o;
  o.time_step = 0.0;
  EXPECT_THROW((RobotSimulation{map, DefaultRobot(), o}), InputError);
  terrain::HeightMap unknown(5, 5, 0.04, {0, 0}, std::nanf(""));
  EXPECT_THROW((RobotSimulation{unknown, DefaultRobot()}), InputError);
}

}  // namespace
}  // namespace stride::datagen
