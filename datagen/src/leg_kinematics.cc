#include "stride/datagen/leg_kinematics.h"

#include <algorithm>
#include <cmath>

namespace stride::datagen {

LegKinematics::LegKinematics(const RobotDescription& robot, int leg)
    : hip_(robot.legs[leg].hip_position),
      offset_(robot.legs[leg].side() * robot.hip.length),
      thigh_(robot.thigh.length),
      shank_(robot.shank.length) {}

Eigen::Vector3d LegKinematics::Forward(const Eigen::Vector3d& q) const noexcept {
  // In the frame turned by HAA: the leg plane is x-z at y = offset.
  const double xp = -thigh_ * std::sin(q[1]) - shank_ * std::sin(q[1] + q[2]);
  const double zp = -thigh_ * std::cos(q[1]) - shank_ * std::cos(q[1] + q[2]);
  const double c = std::cos(q[0]), s = std::sin(q[0]);
  return hip_ + Eigen::Vector3d(xp, offset_ * c - zp * s, offset_ * s + zp * c);
}

Eigen::Matrix3d LegKinematics::Jacobian(const Eigen::Vector3d& q) const noexcept {
  const double s2 = std::sin(q[1]), c2 = std::cos(q[1]);
  const double s23 = std::sin(q[1] + q[2]), c23 = std::cos(q[1] + q[2]);
  const double zp = -thigh_ * c2 - shank_ * c23;
  // Partial derivatives of (xp, zp) by q1, q2.
  const double dxp1 = -thigh_ * c2 - shank_ * c23, dxp2 = -shank_ * c23;
  const double dzp1 = thigh_ * s2 + shank_ * s23, dzp2 = shank_ * s23;
  const double c = std::cos(q[0]), s = std::sin(q[0]);
  Eigen::Matrix3d j;
  j << 0.0, dxp1, dxp2,                             //
      -offset_ * s - zp * c, -dzp1 * s, -dzp2 * s,  //
      offset_ * c - zp * s, dzp1 * c, dzp2 * c;
  return j;
}

bool LegKinematics::Inverse(const Eigen::Vector3d& foot, Eigen::Vector3d* q) const noexcept {
  const Eigen::Vector3d p = foot - hip_;
  bool exact = true;
  // HAA: (y, z) = R(q0) (offset, zp) with zp < 0.
  double r2 = p.y() * p.y() + p.z() * p.z();
  const double min_r2 = offset_ * offset_ + 1e-6;
  if (r2 < min_r2) {
    r2 = min_r2;
    exact = false;
  }
  const double zp = -std::sqrt(r2 - offset_ * offset_);
  const double q0 = std::atan2(p.z(), p.y()) - std::atan2(zp, offset_);
  // Planar two-link in (xp, zp).
  const double xp = p.x();
  double d = std::sqrt(xp * xp + zp * zp);
  const double d_max = (thigh_ + shank_) * 0.9999;
  const double d_min = std::abs(thigh_ - shank_) + 1e-4;
  if (d > d_max || d < d_min) {
    d = std::clamp(d, d_min, d_max);
    exact = false;
  }
  const double cos_knee =
      std::clamp((d * d - thigh_ * thigh_ - shank_ * shank_) / (2 * thigh_ * shank_), -1.0, 1.0);
  const double q2 = -std::acos(cos_knee);  // knee bends backwards
  // Direction of the foot in the leg plane, measured like the joint angles
  // (0 straight down, positive towards -x).
  const double phi = std::atan2(-xp, -zp);
  const double alpha = std::atan2(shank_ * std::sin(q2), thigh_ + shank_ * std::cos(q2));
  const double q1 = phi - alpha;
  // Wrap HAA into (-pi, pi].
  double a = std::remainder(q0, 2 * M_PI);
  *q = Eigen::Vector3d(a, q1, q2);
  return exact;
}

}  // namespace stride::datagen
