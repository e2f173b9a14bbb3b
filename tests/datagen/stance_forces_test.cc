#include "stride/datagen/stance_forces.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace stride::datagen {
namespace {

constexpr double kMass = 50.0, kG = 9.81;

// How far `f` is outside the pyramid about `normal` with half-width `mu`
// (along the tangents `t1`, `t2`): 0 inside, else the largest excess in N.
double PyramidExcess(const Eigen::Vector3d& f, const Eigen::Vector3d& normal,
                     const Eigen::Vector3d& t1, double mu) {
  const Eigen::Vector3d t2 = normal.cross(t1);
  const double fn = f.dot(normal);
  return std::max({0.0, -fn, std::abs(f.dot(t1)) - mu * fn, std::abs(f.dot(t2)) - mu * fn});
}

Eigen::Matrix<double, 6, 1> WrenchOf(const StanceContact* c, const Eigen::Vector3d* f, int n) {
  Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < n; ++i) {
    w.head<3>() += f[i];
    w.tail<3>() += c[i].offset.cross(f[i]);
  }
  return w;
}

std::array<StanceContact, 4> FourFeet(const Eigen::Vector3d& normal, double mu) {
  std::array<StanceContact, 4> c;
  const double x[4] = {0.4, 0.4, -0.4, -0.4}, y[4] = {0.25, -0.25, 0.25, -0.25};
  for (int i = 0; i < 4; ++i) c[i] = {Eigen::Vector3d(x[i], y[i], -0.5), normal, mu};
  return c;
}

TEST(StanceForces, FourFeetOnLevelGroundCarryTheWeightEqually) {
  const auto contacts = FourFeet(Eigen::Vector3d::UnitZ(), 0.5);
  Eigen::Matrix<double, 6, 1> wrench;
  wrench << 0.0, 0.0, kMass * kG, 0.0, 0.0, 0.0;
  std::array<Eigen::Vector3d, 4> f;
  DistributeStanceForces(wrench, contacts.data(), 4, 0.5, f.data());
  for (const Eigen::Vector3d& fi : f) {
    EXPECT_NEAR(fi.z(), kMass * kG / 4, 0.5);
    EXPECT_NEAR(fi.head<2>().norm(), 0.0, 0.5);
  }
  EXPECT_LT((WrenchOf(contacts.data(), f.data(), 4) - wrench).norm(), 1.0);
}

TEST(StanceForces, AFeasibleWrenchOnASlopeIsMetInsideThePyramids) {
  // 20 degrees, pyramid half-width 0.5 > tan 20 = 0.36: standing still needs
  // a vertical total force, which the feet can give without slipping.
  const double slope = 20.0 * M_PI / 180.0;
  const Eigen::Vector3d n(-std::sin(slope), 0.0, std::cos(slope));
  const auto contacts = FourFeet(n, 0.5);
  Eigen::Matrix<double, 6, 1> wrench;
  wrench << 30.0, -20.0, kMass * kG, 5.0, -8.0, 3.0;
  std::array<Eigen::Vector3d, 4> f;
  DistributeStanceForces(wrench, contacts.data(), 4, 0.5, f.data(), 200);
  const Eigen::Vector3d t1 = Eigen::Vector3d(n.x(), n.y(), 0.0).normalized();
  const Eigen::Vector3d t1_on_plane = (t1 - t1.dot(n) * n).normalized();
  for (const Eigen::Vector3d& fi : f) EXPECT_LT(PyramidExcess(fi, n, t1_on_plane, 0.5), 1e-6);
  EXPECT_LT((WrenchOf(contacts.data(), f.data(), 4) - wrench).norm(), 2.0);
}

TEST(StanceForces, AnInfeasibleSidewaysPushIsNotBoughtWithSlippingFeet) {
  // Asked for a sideways force larger than friction allows: every foot stays
  // inside its pyramid and none pulls, yet they give all friction allows.
  const double mu = 0.4;
  const auto contacts = FourFeet(Eigen::Vector3d::UnitZ(), mu);
  Eigen::Matrix<double, 6, 1> wrench;
  wrench << 0.0, 0.9 * kMass * kG, kMass * kG, 0.0, 0.0, 0.0;
  std::array<Eigen::Vector3d, 4> f;
  DistributeStanceForces(wrench, contacts.data(), 4, 0.5, f.data(), 200);
  double sideways = 0.0;
  for (const Eigen::Vector3d& fi : f) {
    EXPECT_GE(fi.z(), -1e-9);
    EXPECT_LT(PyramidExcess(fi, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), mu), 1e-6);
    sideways += fi.y();
  }
  // As much as the pyramids allow, not less: near mu times the weight.
  EXPECT_GT(sideways, 0.9 * mu * kMass * kG);
}

TEST(StanceForces, TwoDiagonalFeetBalanceWhatTheyCan) {
  // A trot's support: two diagonal feet. Vertical weight through the centre
  // lies on their line: met exactly, half each.
  std::array<StanceContact, 2> c{
      StanceContact{Eigen::Vector3d(0.4, 0.25, -0.5), Eigen::Vector3d::UnitZ(), 0.5},
      StanceContact{Eigen::Vector3d(-0.4, -0.25, -0.5), Eigen::Vector3d::UnitZ(), 0.5}};
  Eigen::Matrix<double, 6, 1> wrench;
  wrench << 0.0, 0.0, kMass * kG, 0.0, 0.0, 0.0;
  std::array<Eigen::Vector3d, 2> f;
  DistributeStanceForces(wrench, c.data(), 2, 0.5, f.data(), 200);
  EXPECT_NEAR(f[0].z(), kMass * kG / 2, 1.0);
  EXPECT_NEAR(f[1].z(), kMass * kG / 2, 1.0);
  EXPECT_LT((WrenchOf(c.data(), f.data(), 2) - wrench).norm(), 2.0);
}

TEST(StanceForces, NoContactsLeaveTheOutputAlone) {
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Ones();
  Eigen::Vector3d f = Eigen::Vector3d::Constant(7.0);
  DistributeStanceForces(wrench, nullptr, 0, 0.5, &f);
  EXPECT_EQ(f, Eigen::Vector3d::Constant(7.0));
}

}  // namespace
}  // namespace stride::datagen
