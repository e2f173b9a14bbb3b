#include "stride/datagen/leg_kinematics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/random.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultRobot;

TEST(LegKinematics, InverseRecoversForwardWithinLimits) {
  RandomStream rng(7);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), leg);
    for (int n = 0; n < 200; ++n) {
      const Eigen::Vector3d q(rng.Uniform(-0.5, 0.5), rng.Uniform(-1.2, 1.2),
                              rng.Uniform(-2.4, -0.2));
      // The closed form covers feet below the HAA axis (every walking pose).
      const RobotDescription& r = DefaultRobot();
      if (-r.thigh.length * std::cos(q[1]) - r.shank.length * std::cos(q[1] + q[2]) > -0.05)
        continue;
      Eigen::Vector3d back;
      ASSERT_TRUE(k.Inverse(k.Forward(q), &back));
      EXPECT_LT((back - q).norm(), 1e-9) << "leg " << leg << " q " << q.transpose();
    }
  }
}

TEST(LegKinematics, JacobianMatchesFiniteDifferences) {
  const LegKinematics k(DefaultRobot(), 1);
  const Eigen::Vector3d q(0.2, 0.6, -1.3);
  const Eigen::Matrix3d j = k.Jacobian(q);
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d dq = Eigen::Vector3d::Zero();
    dq[c] = 1e-6;
    const Eigen::Vector3d fd = (k.Forward(q + dq) - k.Forward(q - dq)) / 2e-6;
    EXPECT_LT((fd - j.col(c)).norm(), 1e-6) << "column " << c;
  }
}

TEST(LegKinematics, ConventionsOfTheRobotFile) {
  const RobotDescription& r = DefaultRobot();
  const LegKinematics left(r, 0), right(r, 1);
  // Straight leg hangs below the HFE pivot, offset outwards.
  const Eigen::Vector3d straight = left.Forward(Eigen::Vector3d::Zero());
  EXPECT_NEAR(straight.z(), -(r.thigh.length + r.shank.length), 1e-12);
  EXPECT_NEAR(straight.y(), r.legs[0].hip_position.y() + r.hip.length, 1e-12);
  EXPECT_LT(right.Forward(Eigen::Vector3d::Zero()).y(), r.legs[1].hip_position.y());
  // Positive HFE swings the foot backwards; the knee solution bends backwards.
  EXPECT_LT(left.Forward(Eigen::Vector3d(0, 0.3, 0)).x(), straight.x());
  Eigen::Vector3d q;
  left.Inverse(straight + Eigen::Vector3d(0, 0, 0.15), &q);
  EXPECT_LT(q[2], 0.0);
}

TEST(LegKinematics, UnreachableTargetGivesFiniteNearestPose) {
  const LegKinematics k(DefaultRobot(), 2);
  Eigen::Vector3d q;
  EXPECT_FALSE(k.Inverse(k.hip_position() + Eigen::Vector3d(0, 0, -5.0), &q));
  EXPECT_TRUE(q.allFinite());
  // Fully stretched in the leg plane, straight down.
  const double reach = DefaultRobot().thigh.length + DefaultRobot().shank.length;
  const Eigen::Vector3d p = k.Forward(q) - k.hip_position();
  EXPECT_NEAR(std::sqrt(p.squaredNorm() - k.hip_offset() * k.hip_offset()), reach, 1e-3);
  EXPECT_NEAR(p.x(), 0.0, 1e-9);
}

}  // namespace
}  // namespace stride::datagen
