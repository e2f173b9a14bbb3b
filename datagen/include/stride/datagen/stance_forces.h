#pragma once

// How a legged robot's stance feet share the wrench its base needs: each
// foot's force stays inside a friction pyramid about the ground's normal
// under it, and together they meet the wrench as well as they can (weighted
// least squares). The trot's stance legs apply the result as -Jᵀ f.

#include <Eigen/Core>

namespace stride::datagen {

/// One foot on the ground.
struct StanceContact {
  Eigen::Vector3d offset{Eigen::Vector3d::Zero()};   ///< m, foot from the base centre, world axes
  Eigen::Vector3d normal{Eigen::Vector3d::UnitZ()};  ///< the ground's unit normal there
  double friction{0.5};                              ///< pyramid half-width, tangential / normal
};

/// The feet's forces (world, N) that best produce `wrench` (force, then
/// moment about the base centre; world axes): minimise
/// |W (A f − wrench)|² with W weighing a moment like a force at `lever` m,
/// subject to each f_i being a nonnegative combination of the four edges of
/// its pyramid (normal ± friction along two tangents), so that no foot is
/// asked to pull or slip. `count` ≤ 4; `forces` receives `count` vectors.
/// Projected coordinate descent over the 4·count edge weights, until a pass
/// changes none by more than 1e-9 of the largest, at most `sweeps` passes.
void DistributeStanceForces(const Eigen::Matrix<double, 6, 1>& wrench,
                            const StanceContact* contacts, int count, double lever,
                            Eigen::Vector3d* forces, int sweeps = 60);

}  // namespace stride::datagen
