#include "stride/datagen/robot_simulation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/datagen/leg_kinematics.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultModel;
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
  const RobotSimulation sim(map, DefaultRobot(), DefaultModel());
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
  const RobotSimulation sim(map, DefaultRobot(), DefaultModel());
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

JointVector StandJoints() {
  JointVector q;
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg)
    q.segment<3>(3 * leg) = DefaultRobot().legs[leg].stand_joints;
  return q;
}

TEST(RobotSimulation, FootCollidersSitWhereKinematicsPutsThem) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  RandomStream rng(11);
  JointVector q = StandJoints();
  for (int i = 0; i < RobotDescription::kJoints; ++i) q[i] += rng.Uniform(-0.4, 0.4);
  const double yaw = 0.7;
  sim.Reset({0.1, -0.2, 2.0}, yaw, q);
  const auto colliders = sim.FootColliderPositions();
  const Eigen::Matrix3d r = sim.state().orientation.toRotationMatrix();
  EXPECT_NEAR(std::atan2(r(1, 0), r(0, 0)), yaw, 1e-6);
  EXPECT_LT((sim.state().position - Eigen::Vector3d(0.1, -0.2, 2.0)).norm(), 1e-6);
  EXPECT_LT((sim.state().q - q).norm(), 1e-6);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), DefaultModel(), leg);
    const Eigen::Vector3d fk = sim.state().position + r * k.Forward(q.segment<3>(3 * leg));
    EXPECT_LT((fk - colliders[leg]).norm(), 1e-5) << "leg " << leg;
  }
}

TEST(RobotSimulation, DroppedRobotLandsOnFeetAndResetIsExact) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  const JointVector q = StandJoints();
  const auto run = [&] {
    sim.Reset({0.0, 0.0, 0.6}, 0.0, q);
    // Stiff joint PD around the standing posture.
    for (int i = 0; i < 400; ++i)
      sim.Step(600.0 * (q - sim.state().q) - 20.0 * sim.state().qd, Eigen::Vector3d::Zero());
    return sim.state();
  };
  const RobotState a = run();
  // The robot stands on its four feet, base and legs clear of the ground.
  EXPECT_FALSE(a.base_contact);
  EXPECT_GT(a.position.z(), 0.45);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    EXPECT_TRUE(a.foot_contact[leg]) << leg;
    EXPECT_FALSE(a.leg_contact[leg]) << leg;
  }
  const RobotState b = run();
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.q, b.q);
}

TEST(RobotSimulation, EveryLegColliderTouchesTerrainNotOnlyTheFeet) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  // Base 0.3 m up with stretched legs: shanks and foot adapters are in the ground.
  sim.Reset({0.0, 0.0, 0.3}, 0.0, JointVector::Zero());
  sim.Step(JointVector::Zero(), Eigen::Vector3d::Zero());
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg)
    EXPECT_TRUE(sim.state().leg_contact[leg]) << "leg " << leg;
  // Lying on the ground, the base's shapes touch it.
  sim.Reset({0.0, 0.0, 0.05}, Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())),
            StandJoints());
  sim.Step(JointVector::Zero(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(sim.state().base_contact);
}

TEST(RobotSimulation, DrivesKeepToEffortVelocityAndTheTorqueSpeedEnvelope) {
  const terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  sim.Reset({0.0, 0.0, 3.0}, 0.0, StandJoints());
  const RobotModel& m = DefaultModel();
  const double effort = m.legs[0].joints[2].effort, limit = m.legs[0].joints[2].velocity;
  EXPECT_EQ(effort, 80.0);  // the URDF's
  EXPECT_EQ(limit, 7.5);
  double fastest = 0.0;
  for (int i = 0; i < 200; ++i) {
    JointVector tau = JointVector::Zero();
    tau[2] = 1000.0;  // far beyond the effort limit, one way
    const double qd = sim.state().qd[2];
    sim.Step(tau, Eigen::Vector3d::Zero());
    const double applied = sim.state().torque[2];
    EXPECT_LE(std::abs(applied), effort + 1e-9);
    if (std::abs(qd) > limit) {
      EXPECT_LE(applied * qd, 0.0);  // past the limit it only brakes
    }
    if (qd > 0.0 && qd < limit) {  // the envelope: less torque the faster it turns
      EXPECT_NEAR(applied, effort * (1.0 - qd / DefaultRobot().drive.no_load_speed), 1e-6);
    }
    fastest = std::max(fastest, std::abs(sim.state().qd[2]));
  }
  EXPECT_GT(fastest, 0.9 * limit);
  // The velocity limit is hard, whatever the commanded torque.
  EXPECT_LE(fastest, limit + 1e-6);
}

TEST(RobotSimulation, InvalidOptionsAreInputErrors) {
  const terrain::HeightMap map(10, 10, 0.04);
  RobotSimulation::Options o;
  o.time_step = 0.0;
  EXPECT_THROW((RobotSimulation{map, DefaultRobot(), DefaultModel(), o}), InputError);
  terrain::HeightMap unknown(5, 5, 0.04, {0, 0}, std::nanf(""));
  EXPECT_THROW((RobotSimulation{unknown, DefaultRobot(), DefaultModel()}), InputError);
}

// A flat floor with a ceiling at `under` over the whole map but a one-cell border.
terrain::HeightMap MapWithCeiling(float under) {
  terrain::HeightMap map(50, 50, 0.04, {-1.0, -1.0});
  auto& c = map.AddLayer("ceiling", std::numeric_limits<float>::quiet_NaN());
  c.block(1, 1, 48, 48).setConstant(under);
  return map;
}

TEST(RobotSimulation, ACeilingIsSolidAndOnlyWhereItIs) {
  const JointVector q = StandJoints();
  const auto stand = [&](const terrain::HeightMap& map) {
    RobotSimulation sim(map, DefaultRobot(), DefaultModel());
    sim.Reset({0.0, 0.0, 0.6}, 0.0, q);
    for (int i = 0; i < 400; ++i)
      sim.Step(600.0 * (q - sim.state().q) - 20.0 * sim.state().qd, Eigen::Vector3d::Zero());
    return sim.state();
  };
  // A ceiling the standing robot does not reach changes nothing, bit for bit.
  const RobotState open = stand(terrain::HeightMap(50, 50, 0.04, {-1.0, -1.0}));
  const RobotState high = stand(MapWithCeiling(1.2f));
  EXPECT_EQ(open.position, high.position);
  EXPECT_EQ(open.q, high.q);
  EXPECT_FALSE(high.base_contact);
  // Lifted by a force of twice its weight, the robot stops under the ceiling.
  const terrain::HeightMap map = MapWithCeiling(1.2f);
  RobotSimulation sim(map, DefaultRobot(), DefaultModel());
  sim.Reset({0.0, 0.0, 0.6}, 0.0, q);
  bool touched = false;
  double highest = 0;
  for (int i = 0; i < 800; ++i) {
    sim.Step(600.0 * (q - sim.state().q) - 20.0 * sim.state().qd, {0, 0, 2 * 9.81 * 50.0});
    touched = touched || sim.state().base_contact;
    highest = std::max(highest, sim.state().position.z());
  }
  EXPECT_TRUE(touched);
  EXPECT_LT(highest, 1.2);
  EXPECT_GT(highest, 0.9);
  // Rays down see the ground, not the ceiling.
  ASSERT_TRUE(sim.CastRayDown({0.1, 0.1}).has_value());
  EXPECT_NEAR(*sim.CastRayDown({0.1, 0.1}), 0.0, 1e-5);

  terrain::HeightMap bad = MapWithCeiling(1.0f);
  bad.layer("ceiling")(5, 5) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(RobotSimulation(bad, DefaultRobot(), DefaultModel()), InputError);
}

}  // namespace
}  // namespace stride::datagen
