#include "stride/planner/pose_lifting.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <utility>

#include "stride/terrain/footprint.h"

namespace stride::planner {

namespace {

// FootprintCells of a yaw whose cosine and sine are c and s.
std::pair<terrain::CellIndex, terrain::CellIndex> FootprintCellsAt(const terrain::HeightMap& map,
                                                                   double x, double y, double c,
                                                                   double s, const LiftOptions& o) {
  const Eigen::Vector2d half = o.footprint / 2;
  const double ex = std::abs(c) * half.x() + std::abs(s) * half.y(),
               ey = std::abs(s) * half.x() + std::abs(c) * half.y();
  return {map.CellAt({x - ex, y - ey}), map.CellAt({x + ex, y + ey})};
}

}  // namespace

std::pair<terrain::CellIndex, terrain::CellIndex> FootprintCells(const terrain::HeightMap& map,
                                                                 double x, double y, double yaw,
                                                                 const LiftOptions& o) {
  return FootprintCellsAt(map, x, y, std::cos(yaw), std::sin(yaw), o);
}

std::optional<Pose3> LiftPose(const terrain::HeightMap& map, double x, double y, double yaw, const LiftOptions& o) {
  if (!map.Contains({x, y})) return std::nullopt;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const Eigen::Vector2d half = o.footprint / 2;
  // Least squares z = a + b u + d v in the robot's heading frame (u forward,
  // v left): the sums of the normal equations.
  double su = 0, sv = 0, suu = 0, suv = 0, svv = 0, sh = 0, suh = 0, svh = 0;
  int n = 0;
  const auto [lo, hi] = FootprintCellsAt(map, x, y, c, s, o);
  for (int i = lo.i; i <= hi.i; ++i)
    for (int j = lo.j; j <= hi.j; ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      const double u = c * (p.x() - x) + s * (p.y() - y), v = -s * (p.x() - x) + c * (p.y() - y);
      if (std::abs(u) > half.x() || std::abs(v) > half.y()) continue;
      if (!map.IsInside({i, j})) return std::nullopt;
      const float h = map.elevation()(i, j);
      if (std::isnan(h)) continue;
      su += u;
      sv += v;
      suu += u * u;
      suv += u * v;
      svv += v * v;
      sh += h;
      suh += u * h;
      svh += v * h;
      ++n;
    }
  if (n < 3) return std::nullopt;
  Eigen::Matrix3d ata;
  ata << n, su, sv, su, suu, suv, sv, suv, svv;
  const Eigen::Vector3d atb(sh, suh, svh);
  const Eigen::Vector3d plane = ata.ldlt().solve(atb);
  if (!plane.allFinite()) return std::nullopt;
  Pose3 pose;
  pose.yaw = yaw;
  // Uphill along the heading raises the nose: negative pitch (R = Rz Ry Rx).
  pose.pitch = -std::atan(plane[1]);
  pose.roll = std::atan(plane[2] * std::cos(pose.pitch));
  if (std::abs(pose.pitch) > o.max_tilt || std::abs(pose.roll) > o.max_tilt) return std::nullopt;
  const Eigen::Vector3d normal = (pose.Rotation() * Eigen::Vector3d::UnitZ());
  pose.position = Eigen::Vector3d(x, y, plane[0]) + o.stance_height * normal;
  return pose;
}

Eigen::Vector2d LiftedFrom(const Pose3& pose, double stance_height) {
  return (pose.position - stance_height * (pose.Rotation() * Eigen::Vector3d::UnitZ())).head<2>();
}

std::optional<Pose3> LiftPoseAtBase(const terrain::HeightMap& map, double x, double y, double yaw,
                                    const LiftOptions& o) {
  const Eigen::Vector2d want(x, y);
  Eigen::Vector2d centre = want;
  std::optional<Pose3> best;
  double best_miss = std::numeric_limits<double>::infinity();
  for (int step = 0; step < 12; ++step) {
    const auto pose = LiftPose(map, centre.x(), centre.y(), yaw, o);
    if (!pose) break;
    const Eigen::Vector2d miss = want - pose->position.head<2>();
    if (miss.norm() <= kBaseTolerance) return pose;
    if (miss.norm() < best_miss) best = pose, best_miss = miss.norm();
    // Full steps first; then half steps, which settle where the full ones
    // would swing across a jump of the plane.
    centre += (step < 3 ? 1.0 : 0.5) * miss;
  }
  // The steps did not settle (the plane jumps as cells enter and leave the
  // footprint): the pose whose base came nearest, if near enough.
  if (best_miss <= kBaseSettle) return best;
  return std::nullopt;
}

}  // namespace stride::planner
