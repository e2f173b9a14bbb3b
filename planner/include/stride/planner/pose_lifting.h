#pragma once

// Lifting a 2-D sample (x, y, yaw) to a 3-D base pose (paper, "Reachability
// Planning"; ArtPlanner's sampler): height from the map plus the stance
// height, roll and pitch from a plane fitted to the terrain under the
// robot's footprint.

#include <optional>
#include <utility>

#include "stride/planner/reachability.h"
#include "stride/terrain/height_map.h"

namespace stride::planner {

struct LiftOptions {
  double stance_height{0.5};  ///< m, base centre above the fitted plane
  Eigen::Vector2d footprint{0.8, 0.45};  ///< m, area the plane is fitted to (the torso box)
  double max_tilt{0.6};  ///< rad: a steeper fitted plane (roll or pitch) gives no pose
};

/// The lifted pose, or nullopt when the footprint leaves the map, covers
/// fewer than three known cells, or the fitted plane is steeper than max_tilt.
std::optional<Pose3> LiftPose(const terrain::HeightMap& map, double x, double y, double yaw, const LiftOptions& options);

/// The cells LiftPose(x, y, yaw) reads, or would read were the map
/// unbounded: its footprint's bounding rectangle, corners `first` and `last`.
std::pair<terrain::CellIndex, terrain::CellIndex> FootprintCells(const terrain::HeightMap& map,
                                                                 double x, double y, double yaw,
                                                                 const LiftOptions& options);

/// Where LiftPose was asked to lift `pose` (its footprint centre): the base
/// less the stance height along the fitted plane's normal. On a slope the
/// base stands off the footprint centre, downhill of it.
Eigen::Vector2d LiftedFrom(const Pose3& pose, double stance_height);

/// A lifted pose whose base lies at (x, y) (within kBaseTolerance): a robot's
/// position, a refined path's pose. The footprint centre is found by fixed
/// point (c = (x, y) - stance along the normal at c), a few steps. On rough
/// ground the fitted plane jumps as cells enter and leave the footprint and
/// the steps may not settle: then the pose whose base came nearest, when
/// within kBaseSettle. nullopt where LiftPose gives none at the start, or
/// no step came that near.
std::optional<Pose3> LiftPoseAtBase(const terrain::HeightMap& map, double x, double y, double yaw,
                                    const LiftOptions& options);
inline constexpr double kBaseTolerance = 1e-4;  ///< m
inline constexpr double kBaseSettle = 0.02;     ///< m, half a 4 cm cell

}  // namespace stride::planner
