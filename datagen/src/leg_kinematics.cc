#include "stride/datagen/leg_kinematics.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "stride/core/error.h"

namespace stride::datagen {
namespace {

// The knee keeps at least this angle from straight, where the leg is singular (rad).
constexpr double kKneeMargin = 0.05;
// Newton iterations of the inverse; warm-started from the current angles, a
// controller's target moves little per step and converges in two or three.
constexpr int kIterations = 30;

}  // namespace

LegKinematics::LegKinematics(const RobotDescription& robot, const RobotModel& model, int leg) {
  STRIDE_CHECK(leg >= 0 && leg < RobotDescription::kLegs);
  const ModelLeg& l = model.legs[leg];
  for (int i = 0; i < 3; ++i) {
    origin_[i] = l.joints[i].origin;
    axis_[i] = l.joints[i].axis;
    lower_[i] = l.joints[i].lower;
    upper_[i] = l.joints[i].upper;
  }
  foot_ = l.foot;
  hip_ = origin_[0].translation();
  stand_ = robot.legs[leg].stand_joints;
  nominal_ = Forward(stand_).head<2>();
  // Straight knee: the knee angle that puts the foot farthest from the HFE
  // joint. The knee stays on the standing posture's side of it.
  std::array<Eigen::Isometry3d, 3> f;
  Eigen::Vector3d foot;
  double best = -1.0, straight = 0.0;
  for (int n = -1800; n < 1800; ++n) {
    Eigen::Vector3d q = stand_;
    q[2] = n * M_PI / 1800.0;
    Frames(q, &f, &foot);
    const double d = (foot - f[1].translation()).norm();
    if (d > best) best = d, straight = q[2];
  }
  double bend = stand_[2] - straight;
  bend = std::atan2(std::sin(bend), std::cos(bend));
  if (std::abs(bend) < kKneeMargin)
    STRIDE_THROW_INPUT(robot.source << ": legs[" << leg << "].stand_joints: the knee (" << stand_[2]
                                    << " rad) is straight; bend it");
  if (bend > 0) {
    knee_lo_ = straight + kKneeMargin;
    knee_hi_ = straight + M_PI - kKneeMargin;
  } else {
    knee_lo_ = straight - M_PI + kKneeMargin;
    knee_hi_ = straight - kKneeMargin;
  }
  // Unwrap into the side that holds the standing posture.
  const double shift =
      2 * M_PI * std::round((stand_[2] - 0.5 * (knee_lo_ + knee_hi_)) / (2 * M_PI));
  knee_lo_ += shift;
  knee_hi_ += shift;
  knee_lo_ = std::max(knee_lo_, lower_[2]);
  knee_hi_ = std::min(knee_hi_, upper_[2]);
}

void LegKinematics::Frames(const Eigen::Vector3d& q, std::array<Eigen::Isometry3d, 3>* frames,
                           Eigen::Vector3d* foot) const noexcept {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    t = t * origin_[i] * Eigen::AngleAxisd(q[i], axis_[i]);
    (*frames)[i] = t;
  }
  *foot = t * foot_;
}

Eigen::Vector3d LegKinematics::Forward(const Eigen::Vector3d& q) const noexcept {
  std::array<Eigen::Isometry3d, 3> f;
  Eigen::Vector3d foot;
  Frames(q, &f, &foot);
  return foot;
}

Eigen::Matrix3d LegKinematics::Jacobian(const std::array<Eigen::Isometry3d, 3>& frames,
                                        const Eigen::Vector3d& foot) const noexcept {
  Eigen::Matrix3d j;
  for (int i = 0; i < 3; ++i)
    j.col(i) = (frames[i].linear() * axis_[i]).cross(foot - frames[i].translation());
  return j;
}

Eigen::Matrix3d LegKinematics::Jacobian(const Eigen::Vector3d& q) const noexcept {
  std::array<Eigen::Isometry3d, 3> f;
  Eigen::Vector3d foot;
  Frames(q, &f, &foot);
  return Jacobian(f, foot);
}

void LegKinematics::ForwardAndJacobian(const Eigen::Vector3d& q, Eigen::Vector3d* foot,
                                       Eigen::Matrix3d* jacobian) const noexcept {
  std::array<Eigen::Isometry3d, 3> f;
  Frames(q, &f, foot);
  *jacobian = Jacobian(f, *foot);
}

bool LegKinematics::Inverse(const Eigen::Vector3d& target, Eigen::Vector3d* q) const noexcept {
  Eigen::Vector3d x = *q;
  if (!x.allFinite()) x = stand_;
  const auto clamp = [&](Eigen::Vector3d* v) {
    for (int i = 0; i < 2; ++i) (*v)[i] = std::clamp((*v)[i], lower_[i], upper_[i]);
    (*v)[2] = std::clamp((*v)[2], knee_lo_, knee_hi_);
  };
  clamp(&x);
  std::array<Eigen::Isometry3d, 3> f;
  Eigen::Vector3d foot;
  double error = 0.0;
  for (int it = 0; it < kIterations; ++it) {
    Frames(x, &f, &foot);
    const Eigen::Vector3d e = target - foot;
    error = e.norm();
    if (error < 1e-7) break;
    const Eigen::Matrix3d j = Jacobian(f, foot);
    // Damped least squares: well-behaved at the edge of the workspace.
    const double lambda2 = 1e-4;
    // J J^T + lambda^2 I is symmetric positive definite: its closed-form
    // 3 x 3 inverse rather than an LU solve.
    const Eigen::Vector3d dx =
        j.transpose() * ((j * j.transpose() + lambda2 * Eigen::Matrix3d::Identity()).inverse() * e);
    // Steps of at most 0.3 rad keep the iteration on its branch.
    const double n = dx.cwiseAbs().maxCoeff();
    x += n > 0.3 ? dx * (0.3 / n) : dx;
    clamp(&x);
  }
  Frames(x, &f, &foot);
  *q = x;
  return (target - foot).norm() < 1e-3;
}

}  // namespace stride::datagen
