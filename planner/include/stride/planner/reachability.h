#pragma once

// Reachability validity of a robot pose (paper, "Reachability Planning"):
// the torso box must be free of all terrain, and every foot box must touch
// steppable terrain. The terrain is a solid: everything at or below the
// surface through the cell centres (two triangles per cell quad, split along
// the (i, j)-(i+1, j+1) diagonal); for the feet, only the part under
// triangles whose three corners are steppable. Two checkers answer the same
// question:
//  - FclReachabilityChecker, the reference: the solid's boundary (the surface
//    plus vertical walls where the steppable surface ends) as an FCL mesh,
//    and a centre-inside test for a box wholly within the solid;
//  - GridReachabilityChecker, the fast one the planner uses: the box's lowest
//    point over every cell centre under it, then an exact separating-axis
//    test against the few triangles that could still reach it. It agrees
//    with FCL (tested on 100 000 random poses) at about 6x the speed.
// Both keep a reference to the map: it must outlive them.
//
// Overhangs: a map with a `ceiling` layer (the underside of an overhang above
// each cell, NaN where open; solid from there upward over the whole cell
// square) also has the torso checked against those columns: exactly, as an
// oriented box against axis-aligned boxes in the grid checker, and as a mesh
// of the columns' faces in FCL. Feet are not checked against the ceiling.

#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

#include "stride/core/robot.h"
#include "stride/terrain/height_map.h"

namespace stride::planner {

/// A base pose in the map frame. Rotation: yaw about z, then pitch about y,
/// then roll about x (R = Rz(yaw) Ry(pitch) Rx(roll)).
struct Pose3 {
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< base centre, m
  double roll{0.0}, pitch{0.0}, yaw{0.0};             ///< rad
  Eigen::Matrix3d Rotation() const;
};

/// The robot's reachability abstraction, in the base frame (configs/robots/*.yaml).
struct ReachabilityBoxes {
  BoxDescription torso;
  std::array<BoxDescription, RobotDescription::kLegs> feet;
  static ReachabilityBoxes FromRobot(const RobotDescription& robot);
};

/// What a check found, part by part.
struct ReachabilityResult {
  bool torso_clear{false};
  std::array<bool, RobotDescription::kLegs> foot_contact{};
  bool valid() const {
    bool ok = torso_clear;
    for (bool f : foot_contact) ok = ok && f;
    return ok;
  }
};

/// The narrow interface the planner sees (it never calls FCL itself).
class ReachabilityChecker {
 public:
  virtual ~ReachabilityChecker() = default;
  virtual ReachabilityResult Check(const Pose3& pose) const = 0;
  /// Check(pose).valid(); a checker may stop at the first part that fails.
  virtual bool IsValid(const Pose3& pose) const { return Check(pose).valid(); }
};

/// The reference checker (FCL 0.7). Thread-safe for concurrent Check calls.
class FclReachabilityChecker : public ReachabilityChecker {
 public:
  /// @param foothold  same shape as the map: non-zero where feet may stand.
  /// @throws InputError if shapes differ or the map has unknown (NaN) cells.
  FclReachabilityChecker(const terrain::HeightMap& map, const terrain::HeightMap::Layer& foothold,
                         const ReachabilityBoxes& boxes);
  ~FclReachabilityChecker() override;
  ReachabilityResult Check(const Pose3& pose) const override;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The fast checker: each box against the heights of the cell centres under
/// it. Allocation-free; thread-safe.
class GridReachabilityChecker : public ReachabilityChecker {
 public:
  /// @throws InputError if shapes differ or the map has unknown (NaN) cells.
  GridReachabilityChecker(const terrain::HeightMap& map, const terrain::HeightMap::Layer& foothold,
                          const ReachabilityBoxes& boxes);
  ReachabilityResult Check(const Pose3& pose) const override;
  /// The feet first (small boxes), then the torso; stops at the first that fails.
  bool IsValid(const Pose3& pose) const override;
  /// Rows i0..i1, columns j0..j1 of a map, unclipped (they may lie off it).
  struct CellRange {
    int i0, i1, j0, j1;
  };
  /// The cells a check of `pose` reads, or would read were the map
  /// unbounded, one range per box (torso first): the check's answer depends
  /// on these cells' heights, footholds and ceilings and on nothing else,
  /// not even on where the map ends when they all lie on it.
  std::vector<CellRange> ReadRanges(const Pose3& pose) const;

 private:
  /// The cells whose centres lie in the xy bounding rectangle of `box`
  /// (base frame) at this pose, unclipped.
  CellRange BoxCells(const BoxDescription& box, const Eigen::Vector3d& position,
                     const Eigen::Matrix3d& rotation) const;
  /// True when the solid under the surface (restricted to steppable
  /// triangles when `mask` is given) reaches into `box` (base frame): first
  /// the box's lowest point on the vertical line through each cell centre
  /// under it against the cell's height, then, only for triangles high enough
  /// to matter, an exact separating-axis test.
  bool Touches(const BoxDescription& box, const Eigen::Vector3d& position,
               const Eigen::Matrix3d& rotation, const terrain::HeightMap::Layer* mask) const;

  /// True when `box` (base frame) reaches into a ceiling column (map_ has a
  /// `ceiling` layer): for each cell whose square the box's footprint meets and
  /// whose ceiling is not above the box's highest point, a separating-axis test
  /// of the oriented box against the column.
  bool HitsCeiling(const BoxDescription& box, const Eigen::Vector3d& position,
                   const Eigen::Matrix3d& rotation) const;

  const terrain::HeightMap& map_;
  const terrain::HeightMap::Layer* ceiling_{nullptr};  ///< map_'s `ceiling`, when it has one
  terrain::HeightMap::Layer foothold_;      ///< cell centres the steppable surface reaches
  terrain::HeightMap::Layer raw_foothold_;  ///< the caller's layer: triangle corners
  ReachabilityBoxes boxes_;
  /// The highest elevation in each kTile x kTile block of cells: a box above
  /// every block it spans touches nothing (Touches' first, exact, test).
  static constexpr int kTile = 8;
  int tile_cols_{0};
  std::vector<float> tile_max_;
};

}  // namespace stride::planner
