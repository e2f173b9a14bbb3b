#include "stride/datagen/path_follower.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "stride/core/error.h"

namespace stride::datagen {
namespace {

void CheckRange(const char* name, double v, double lo, double hi, bool open_low) {
  if (!((open_low ? v > lo : v >= lo) && v <= hi))
    STRIDE_THROW_INPUT("path_follower." << name << ": expected a number in "
                                        << (open_low ? "(" : "[") << lo << ", " << hi << "], got "
                                        << v);
}

// Steers along a path by arc length. The arc measure of an edge is its
// planar length plus turn_radius x its |yaw change| (the weight the trial's
// progress measure gives a turn), so that turning on the spot is progress too.
class PathSteering final : public Steering {
 public:
  PathSteering(const std::vector<Pose2>& path, const RolloutOptions& rollout,
               const RobotDescription& robot, const PathFollowerOptions& options)
      : path_(path),
        gains_(rollout.command),
        turn_radius_(rollout.trial.turn_radius),
        max_speed_(robot.max_speed),
        max_yaw_rate_(robot.max_yaw_rate),
        options_(options) {
    arc_.push_back(0.0);
    for (std::size_t k = 0; k + 1 < path_.size(); ++k) {
      const double planar = Planar(k);
      const double turn = std::abs(WrapAngle(path_[k + 1].yaw - path_[k].yaw));
      length_ += planar;
      turn_ += turn;
      arc_.push_back(arc_.back() + planar + turn_radius_ * turn);
    }
  }

  Output Steer(const Eigen::Vector2d& position, double yaw) override {
    Advance(position, yaw);
    const double total = arc_.back();
    const double ahead = tracked_ + options_.lookahead;
    const Pose2 here = PoseAt(tracked_);
    const Pose2 target = ahead >= total ? path_.back() : PoseAt(ahead);
    // Curvature as the yaw the path turns over the look-ahead, per metre.
    const double curvature = std::abs(WrapAngle(target.yaw - here.yaw)) / options_.lookahead;
    const double speed = max_speed_ / (1.0 + options_.curvature_gain * curvature);
    Output out;
    out.command = GoalDirectedCommand(position, yaw, target, gains_, speed, max_yaw_rate_);
    out.progress = (total - tracked_) + (position - Eigen::Vector2d(here.x, here.y)).norm() +
                   turn_radius_ * std::abs(WrapAngle(here.yaw - yaw));
    return out;
  }

  double length() const { return length_; }
  double turn() const { return turn_; }
  int edges_walked() const { return static_cast<int>(edge_) + 1; }

 private:
  double Planar(std::size_t k) const {
    return std::hypot(path_[k + 1].x - path_[k].x, path_[k + 1].y - path_[k].y);
  }

  // Moves the tracked point forward (never back) to the path point closest
  // to the base among the edges starting within search_ahead of it; on an
  // edge that only turns, how far the base has turned along it.
  void Advance(const Eigen::Vector2d& position, double yaw) {
    double best = std::numeric_limits<double>::infinity(), best_arc = tracked_;
    std::size_t best_edge = edge_;
    for (std::size_t k = edge_; k + 1 < path_.size() && arc_[k] <= tracked_ + options_.search_ahead;
         ++k) {
      const Eigen::Vector2d a(path_[k].x, path_[k].y), b(path_[k + 1].x, path_[k + 1].y);
      double t = 0.0, distance = 0.0;
      if (Planar(k) > 1e-6) {
        t = std::clamp((position - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
        distance = (position - (a + t * (b - a))).norm();
      } else {
        const double turn = WrapAngle(path_[k + 1].yaw - path_[k].yaw);
        if (std::abs(turn) > 1e-9) t = std::clamp(WrapAngle(yaw - path_[k].yaw) / turn, 0.0, 1.0);
        distance = (position - a).norm();
      }
      // On a tie (a vertex) the later edge: it is the one ahead.
      if (distance <= best + 1e-9) {
        best = distance;
        best_arc = arc_[k] + t * (arc_[k + 1] - arc_[k]);
        best_edge = k;
      }
    }
    if (best_arc > tracked_) {
      tracked_ = best_arc;
      edge_ = best_edge;
    }
  }

  // The pose at arc measure `s` (clamped to the path), yaw interpolated the short way.
  Pose2 PoseAt(double s) const {
    if (s <= 0.0) return path_.front();
    if (s >= arc_.back()) return path_.back();
    const std::size_t k = std::min<std::size_t>(
        std::upper_bound(arc_.begin(), arc_.end(), s) - arc_.begin() - 1, path_.size() - 2);
    const double span = arc_[k + 1] - arc_[k];
    const double t = span > 0.0 ? (s - arc_[k]) / span : 1.0;
    const Pose2& a = path_[k];
    const Pose2& b = path_[k + 1];
    return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y),
            WrapAngle(a.yaw + t * WrapAngle(b.yaw - a.yaw))};
  }

  const std::vector<Pose2>& path_;
  RolloutOptions::Command gains_;
  double turn_radius_, max_speed_, max_yaw_rate_;
  PathFollowerOptions options_;
  std::vector<double> arc_;  // arc measure at each pose
  double length_{0.0}, turn_{0.0};
  double tracked_{0.0};  // arc measure of the tracked point
  std::size_t edge_{0};  // the edge it is on
};

}  // namespace

void PathFollowerOptions::Validate() const {
  CheckRange("lookahead", lookahead, 0.0, 5.0, true);
  CheckRange("curvature_gain", curvature_gain, 0.0, 10.0, false);
  CheckRange("search_ahead", search_ahead, 0.0, 10.0, true);
}

PathFollower::PathFollower(RolloutRunner& runner, const PathFollowerOptions& options)
    : runner_(runner), options_((options.Validate(), options)) {}

void PathFollower::CheckPath(const std::vector<Pose2>& path) const {
  if (path.size() < 2) STRIDE_THROW_INPUT("path: expected at least 2 poses, got " << path.size());
  for (std::size_t k = 0; k < path.size(); ++k)
    if (!std::isfinite(path[k].x) || !std::isfinite(path[k].y) || !std::isfinite(path[k].yaw))
      STRIDE_THROW_INPUT("path: pose " << k << " must be finite");
  runner_.CheckPoses(path.front(), path.back());
}

FollowResult PathFollower::Follow(const std::vector<Pose2>& path, RandomStream rng,
                                  bool record_path) {
  STRIDE_CHECK(path.size() >= 2);
  PathSteering steering(path, runner_.options(), runner_.robot(), options_);
  FollowResult r;
  r.path_length = steering.length();
  r.path_turn = steering.turn();
  r.walk = runner_.Walk(path.front(), path.back(), r.path_length, r.path_turn, steering, rng,
                        record_path);
  r.edges_walked = r.walk.outcome == TrialOutcome::kSuccess && !r.walk.invalid_spawn
                       ? static_cast<int>(path.size()) - 1
                       : steering.edges_walked();
  return r;
}

}  // namespace stride::datagen
