#pragma once

// A robot walking on a large map and replanning on a robot-centred window
// of it (Planner::Replan), as `stride plan --replan` shows it and
// `stride bench replan` times it against cold queries on the same windows.

#include <cstdint>
#include <vector>

#include "stride/planner/planner.h"

namespace stride::app {

struct ReplanWalkOptions {
  double window{8.0};  ///< m, side of the robot-centred map
  double step{0.2};    ///< m the robot walks along its path between two updates
  int updates{10};     ///< replans
  /// m, side of a square of the window re-measured at each update (its
  /// heights plus 1 cm noise), somewhere within 3 m of the robot: the new
  /// data of a sensor besides the scrolled-in ground. 0: none.
  double new_data{1.0};
  std::uint64_t seed{0};
  /// Cells: the window's first cell is a multiple of this (the cost
  /// network's feature stride: a map scrolled by a multiple of it keeps its
  /// map pass, MotionCost::UpdateMap).
  int quantum{1};
};

struct ReplanStep {
  planner::Pose2D start, goal;  ///< of the query, map frame (goal: clipped into the window)
  terrain::HeightMap map;       ///< the window
  planner::PlanResult warm;     ///< Planner::Replan's answer
  planner::PlanResult cold;     ///< a cold Plan on the same window (with `cold`), else empty
};

/// The window of `world` of `side` m (whole cells, clipped to the world)
/// centred as near `centre` as its cells allow, its first cell a multiple of
/// `quantum` cells, with every layer.
terrain::HeightMap RobotCentredWindow(const terrain::HeightMap& world,
                                      const Eigen::Vector2d& centre, double side, int quantum = 1);

/// Walks from `start` towards `goal` on `world`: at each update the window
/// is centred on the robot (scrolling by whole cells), the goal clipped into
/// it (on the line from the robot, 0.6 m inside its border), and `warm`
/// replans; `cold`, when given (a planner on another cost object: one cost
/// serves one map at a time), plans the same query from scratch. The robot
/// then walks `step` m along the warm path; the walk ends at the goal, or
/// after a failed update. Only the last step keeps its results' graphs and
/// foothold layers.
/// @throws InputError if options are out of range, or as Planner::Plan.
std::vector<ReplanStep> ReplanWalk(const terrain::HeightMap& world, planner::Planner& warm,
                                   planner::Planner* cold, const planner::Pose2D& start,
                                   const planner::Pose2D& goal, const ReplanWalkOptions& options);

}  // namespace stride::app
