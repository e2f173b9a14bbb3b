#include "stride/datagen/leg_kinematics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/random.h"
#include "test_robot.h"

namespace stride::datagen {
namespace {

using testing::DefaultModel;
using testing::DefaultRobot;

TEST(LegKinematics, InverseRecoversForwardOnTheStandingKneeSide) {
  RandomStream rng(7);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), DefaultModel(), leg);
    for (int n = 0; n < 200; ++n) {
      Eigen::Vector3d q = k.stand_joints();
      q += Eigen::Vector3d(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5));
      q[2] = std::clamp(q[2], k.knee_min() + 0.05, k.knee_max() - 0.05);
      // Searched from the standing posture, as a controller starts.
      Eigen::Vector3d back = k.stand_joints();
      ASSERT_TRUE(k.Inverse(k.Forward(q), &back)) << "leg " << leg << " q " << q.transpose();
      EXPECT_LT((k.Forward(back) - k.Forward(q)).norm(), 1e-6);
      EXPECT_LT((back - q).norm(), 1e-4) << "leg " << leg << " q " << q.transpose();
    }
  }
}

TEST(LegKinematics, JacobianMatchesFiniteDifferences) {
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), DefaultModel(), leg);
    const Eigen::Vector3d q = k.stand_joints() + Eigen::Vector3d(0.2, -0.1, 0.3);
    const Eigen::Matrix3d j = k.Jacobian(q);
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq[c] = 1e-6;
      const Eigen::Vector3d fd = (k.Forward(q + dq) - k.Forward(q - dq)) / 2e-6;
      EXPECT_LT((fd - j.col(c)).norm(), 1e-6) << "leg " << leg << " column " << c;
    }
    Eigen::Vector3d foot;
    Eigen::Matrix3d both;
    k.ForwardAndJacobian(q, &foot, &both);
    EXPECT_EQ(foot, k.Forward(q));
    EXPECT_EQ(both, j);
  }
}

// Figures computed independently from the URDF text (chained origin
// transforms, foot sphere 0.0225 m above the FOOT frame): ANYmal C's feet at
// its usual standing posture (HAA 0, HFE +-0.4, KFE -+0.8).
TEST(LegKinematics, AnymalFeetWhereTheUrdfPutsThem) {
  const double x = 0.4527, y = 0.3012, z = -0.5188;
  const double sx[] = {1, 1, -1, -1}, sy[] = {1, -1, 1, -1};
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics k(DefaultRobot(), DefaultModel(), leg);
    const Eigen::Vector3d foot = k.Forward(k.stand_joints());
    EXPECT_NEAR(foot.x(), sx[leg] * x, 1e-3) << leg;
    EXPECT_NEAR(foot.y(), sy[leg] * y, 1e-3) << leg;
    EXPECT_NEAR(foot.z(), z, 1e-3) << leg;
    EXPECT_NEAR(k.nominal_foot().x(), sx[leg] * x, 1e-3);
    // The knee keeps to the standing posture's side of straight.
    EXPECT_GT(k.stand_joints()[2], k.knee_min());
    EXPECT_LT(k.stand_joints()[2], k.knee_max());
  }
}

TEST(LegKinematics, UnreachableTargetGivesFiniteNearestPose) {
  const LegKinematics k(DefaultRobot(), DefaultModel(), 2);
  Eigen::Vector3d q = k.stand_joints();
  EXPECT_FALSE(k.Inverse(k.hip_position() + Eigen::Vector3d(0, 0, -5.0), &q));
  EXPECT_TRUE(q.allFinite());
  EXPECT_GE(q[2], k.knee_min() - 1e-12);
  EXPECT_LE(q[2], k.knee_max() + 1e-12);
}

}  // namespace
}  // namespace stride::datagen
