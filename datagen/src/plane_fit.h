#pragma once

// Least-squares plane z = c0 + c1 (x - x0) + c2 (y - y0) through points,
// accumulated one at a time: the ground under a robot's footprint (trials)
// and through its last footholds (the blind trot).

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>

namespace stride::datagen {

class PlaneFit {
 public:
  /// Coefficients are relative to `origin` (x0, y0).
  explicit PlaneFit(const Eigen::Vector2d& origin = Eigen::Vector2d::Zero()) : origin_(origin) {}

  void Add(const Eigen::Vector2d& xy, double z) {
    const Eigen::Vector3d row(1.0, xy.x() - origin_.x(), xy.y() - origin_.y());
    ata_ += row * row.transpose();
    atb_ += row * z;
  }

  /// (c0, c1, c2); `fallback` when the points do not fix a plane.
  Eigen::Vector3d Solve(const Eigen::Vector3d& fallback) const {
    if (!(std::abs(ata_.determinant()) > 1e-12)) return fallback;
    const Eigen::Vector3d c = ata_.ldlt().solve(atb_);
    return c.allFinite() ? c : fallback;
  }

 private:
  Eigen::Vector2d origin_;
  Eigen::Matrix3d ata_{Eigen::Matrix3d::Zero()};
  Eigen::Vector3d atb_{Eigen::Vector3d::Zero()};
};

}  // namespace stride::datagen
