#pragma once

// Kinematics of one 3-joint leg of a RobotDescription (see core/robot.h for
// the joint conventions): forward kinematics, Jacobian and a closed-form
// inverse. Positions are of the foot centre, in the base frame, m.

#include <Eigen/Core>

#include "stride/core/robot.h"

namespace stride::datagen {

class LegKinematics {
 public:
  LegKinematics(const RobotDescription& robot, int leg);

  /// Foot centre in the base frame for joint angles q = (HAA, HFE, KFE).
  Eigen::Vector3d Forward(const Eigen::Vector3d& q) const noexcept;
  /// d Forward / d q (3 x 3).
  Eigen::Matrix3d Jacobian(const Eigen::Vector3d& q) const noexcept;
  /// Joint angles putting the foot centre at `foot` (base frame), knee bent
  /// backwards. A target out of reach is pulled onto the reachable shell, so
  /// the result is always finite; returns false when that happened.
  bool Inverse(const Eigen::Vector3d& foot, Eigen::Vector3d* q) const noexcept;

  const Eigen::Vector3d& hip_position() const { return hip_; }
  /// Signed sideways offset of the HFE pivot from the HAA pivot, m.
  double hip_offset() const { return offset_; }

 private:
  Eigen::Vector3d hip_;
  double offset_;
  double thigh_;
  double shank_;
};

}  // namespace stride::datagen
