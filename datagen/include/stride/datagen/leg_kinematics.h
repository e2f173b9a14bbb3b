#pragma once

// Kinematics of one 3-joint leg of a RobotModel: forward kinematics of the
// foot centre, its Jacobian and a numerical inverse that keeps the knee bent
// the way the robot file's standing posture bends it. Positions are of the
// foot centre, in the base frame, m.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

#include "stride/core/robot.h"
#include "stride/datagen/robot_model.h"

namespace stride::datagen {

class LegKinematics {
 public:
  LegKinematics(const RobotDescription& robot, const RobotModel& model, int leg);

  /// Foot centre in the base frame for joint angles q = (HAA, HFE, KFE).
  Eigen::Vector3d Forward(const Eigen::Vector3d& q) const noexcept;
  /// d Forward / d q (3 x 3).
  Eigen::Matrix3d Jacobian(const Eigen::Vector3d& q) const noexcept;
  /// Both at once (one pass over the joint frames).
  void ForwardAndJacobian(const Eigen::Vector3d& q, Eigen::Vector3d* foot,
                          Eigen::Matrix3d* jacobian) const noexcept;
  /// Joint angles putting the foot centre at `foot` (base frame). `q` holds
  /// the start of the search (the current angles) and receives the result.
  /// The knee stays on the side of straight that the standing posture bends
  /// it to. A target out of reach gives the nearest reachable foot, so the
  /// result is always finite; returns false when the target was missed by
  /// more than 1 mm.
  bool Inverse(const Eigen::Vector3d& foot, Eigen::Vector3d* q) const noexcept;

  /// HAA joint position in the base frame.
  const Eigen::Vector3d& hip_position() const { return hip_; }
  /// The foot's horizontal position (base frame) at the standing posture.
  const Eigen::Vector2d& nominal_foot() const { return nominal_; }
  /// The robot file's standing posture of this leg.
  const Eigen::Vector3d& stand_joints() const { return stand_; }
  /// Knee angles the inverse keeps to: bent at least a little, never through straight.
  double knee_min() const { return knee_lo_; }
  double knee_max() const { return knee_hi_; }

 private:
  // Joint i's frame in the base frame at q, for i = 0..2, and the foot.
  void Frames(const Eigen::Vector3d& q, std::array<Eigen::Isometry3d, 3>* frames,
              Eigen::Vector3d* foot) const noexcept;
  // d foot / d q from those frames.
  Eigen::Matrix3d Jacobian(const std::array<Eigen::Isometry3d, 3>& frames,
                           const Eigen::Vector3d& foot) const noexcept;

  std::array<Eigen::Isometry3d, 3> origin_;
  std::array<Eigen::Vector3d, 3> axis_;
  std::array<double, 3> lower_{}, upper_{};
  Eigen::Vector3d foot_;
  Eigen::Vector3d hip_;
  Eigen::Vector2d nominal_;
  Eigen::Vector3d stand_;
  double knee_lo_{0.0}, knee_hi_{0.0};
};

}  // namespace stride::datagen
