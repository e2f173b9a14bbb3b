#include "stride/datagen/stance_forces.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace stride::datagen {
namespace {

// Relative change of the edge weights at which the descent has converged.
constexpr double kTolerance = 1e-9;

}  // namespace

void DistributeStanceForces(const Eigen::Matrix<double, 6, 1>& wrench,
                            const StanceContact* contacts, int count, double lever,
                            Eigen::Vector3d* forces, int sweeps) {
  constexpr int kMaxContacts = 4, kEdges = 4;
  count = std::clamp(count, 0, kMaxContacts);
  if (count == 0) return;
  const int m = kEdges * count;
  // Columns: the wrench of a unit force along each pyramid edge.
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kEdges * kMaxContacts> a(6, m);
  for (int c = 0; c < count; ++c) {
    const StanceContact& contact = contacts[c];
    const Eigen::Vector3d n = contact.normal.normalized();
    // Tangents: the first along the ground's steepest direction (a slope's
    // downhill pull lies on an edge, not between two), any on level ground.
    Eigen::Vector3d t1 = Eigen::Vector3d(n.x(), n.y(), 0.0);
    if (t1.norm() < 1e-6) t1 = Eigen::Vector3d::UnitX();
    t1 = (t1 - t1.dot(n) * n).normalized();
    const Eigen::Vector3d t2 = n.cross(t1);
    for (int k = 0; k < kEdges; ++k) {
      const double angle = 0.5 * M_PI * k;
      const Eigen::Vector3d e =
          (n + contact.friction * (std::cos(angle) * t1 + std::sin(angle) * t2)).normalized();
      a.block<3, 1>(0, kEdges * c + k) = e;
      a.block<3, 1>(3, kEdges * c + k) = contact.offset.cross(e);
    }
  }
  Eigen::Matrix<double, 6, 1> weight;
  weight << 1.0, 1.0, 1.0, 1.0 / lever, 1.0 / lever, 1.0 / lever;
  const Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kEdges* kMaxContacts> aw =
      weight.asDiagonal() * a;
  // A small ridge makes the answer unique: of the force sets that meet the
  // wrench, the least (no internal forces squeezing the feet together), and
  // what two feet on a line cannot give (a twist about it) is left out.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kEdges * kMaxContacts,
                kEdges* kMaxContacts>
      h = aw.transpose() * aw;
  h.diagonal().array() += 1e-3;
  const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kEdges* kMaxContacts> rhs =
      aw.transpose() * (weight.asDiagonal() * wrench);
  // From the unconstrained optimum clipped at 0 (right where no edge is
  // slack, as under a robot standing still), then descent on the bounds.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kEdges* kMaxContacts> beta =
      h.ldlt().solve(rhs).cwiseMax(0.0);
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kEdges* kMaxContacts> grad = h * beta - rhs;
  // Until a sweep moves no weight by more than a nano-part of the largest
  // (standing on two or four feet with no edge at its bound, that is the
  // first sweep: most calls stop after one or two), at most `sweeps`.
  const double tolerance = kTolerance * std::max(1.0, beta.maxCoeff());
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    double largest = 0.0;
    for (int i = 0; i < m; ++i) {
      const double next = std::max(0.0, beta[i] - grad[i] / h(i, i));
      const double step = next - beta[i];
      if (step == 0.0) continue;
      largest = std::max(largest, std::abs(step));
      beta[i] = next;
      grad += step * h.col(i);
    }
    if (largest <= tolerance) break;
  }
  for (int c = 0; c < count; ++c)
    forces[c] = a.block<3, kEdges>(0, kEdges * c) * beta.segment<kEdges>(kEdges * c);
}

}  // namespace stride::datagen
