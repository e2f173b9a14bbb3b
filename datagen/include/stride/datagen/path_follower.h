#pragma once

// A path follower (DESIGN.md, "Closed loop"): walks a planned path of SE(2)
// poses with the locomotion controller, in the physics of a trial (spawn and
// settle, pushes, friction, the fall, stuck and settled-arrival rules of
// RolloutRunner::Walk). It tracks the path by arc length, aims at the pose a
// look-ahead distance further along it, slows down where the path turns, and
// on the last stretch commands as a trial does towards the final pose.

#include <vector>

#include "stride/core/random.h"
#include "stride/datagen/rollout.h"

namespace stride::datagen {

struct PathFollowerOptions {
  /// m along the path between the tracked point and the pose aimed at.
  /// Shorter follows corners more tightly, longer cuts them and walks
  /// smoother. (0, 5]
  double lookahead{0.4};
  /// m/rad: the speed limit is max_speed / (1 + curvature_gain * k), with k
  /// (rad/m) the yaw the path turns over the look-ahead divided by its
  /// length; 0.3 halves the speed through a 90 deg turn over 0.4 m. [0, 10]
  double curvature_gain{0.3};
  /// m, how far ahead of the tracked point along the path the closest point
  /// is searched each step: a path that loops back near itself is not
  /// short-cut. (0, 10]
  double search_ahead{1.0};
  /// @throws InputError naming the bad field.
  void Validate() const;
};

struct FollowResult {
  /// The walk: outcome (success = a settled arrival at the last pose), time,
  /// energy, distance, body contacts, pushes, friction, trajectory.
  TrialResult walk;
  /// Path edges the robot walked onto (edge k joins poses k and k + 1): the
  /// edge of the tracked point and all before it. All of them on a success.
  int edges_walked{0};
  double path_length{0.0};  ///< m, planar length of the path
  double path_turn{0.0};    ///< rad, summed |yaw change| along the path
};

/// Follows paths on the runner's map; not thread-safe (the runner's world is not).
class PathFollower {
 public:
  /// @throws InputError on invalid options. The runner must outlive the follower.
  PathFollower(RolloutRunner& runner, const PathFollowerOptions& options = {});

  /// Checks a path: at least two poses, all finite, the first and last as
  /// RolloutRunner::CheckPoses wants them (on the map; the start not inside an obstacle).
  /// @throws InputError naming the bad pose.
  void CheckPath(const std::vector<Pose2>& path) const;

  /// One run from path.front() to path.back(); all its randomness from `rng`.
  /// @pre CheckPath(path) passed.
  FollowResult Follow(const std::vector<Pose2>& path, RandomStream rng, bool record_path = false);

 private:
  RolloutRunner& runner_;
  PathFollowerOptions options_;
};

}  // namespace stride::datagen
