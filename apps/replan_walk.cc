#include "replan_walk.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "stride/core/angle.h"
#include "stride/core/error.h"
#include "stride/core/random.h"

namespace stride::app {

terrain::HeightMap RobotCentredWindow(const terrain::HeightMap& world,
                                      const Eigen::Vector2d& centre, double side, int quantum) {
  quantum = std::max(1, quantum);
  const double res = world.resolution();
  const int n_rows = std::min(world.rows(), static_cast<int>(std::lround(side / res)));
  const int n_cols = std::min(world.cols(), static_cast<int>(std::lround(side / res)));
  const auto first = [&](double c, double origin, int n, int size) {
    const int k = static_cast<int>(std::lround((c - origin) / res)) - n / 2;
    const int last = (size - n) / quantum * quantum;
    return std::clamp(static_cast<int>(std::lround(static_cast<double>(k) / quantum)) * quantum, 0,
                      last);
  };
  const int i0 = first(centre.x(), world.origin().x(), n_rows, world.rows());
  const int j0 = first(centre.y(), world.origin().y(), n_cols, world.cols());
  terrain::HeightMap w(n_rows, n_cols, res, world.CellCenter({i0, j0}));
  w.elevation() = world.elevation().block(i0, j0, n_rows, n_cols);
  for (const auto& name : world.LayerNames())
    w.SetLayer(name, world.layer(name).block(i0, j0, n_rows, n_cols));
  return w;
}

namespace {

// The goal, or where the line from `from` to it leaves the window shrunk by `margin`.
planner::Pose2D ClipGoal(const terrain::HeightMap& w, const planner::Pose2D& from,
                         const planner::Pose2D& goal, double margin) {
  const Eigen::Vector2d lo = w.origin() + Eigen::Vector2d::Constant(margin - w.resolution() / 2);
  const Eigen::Vector2d hi =
      w.origin() +
      Eigen::Vector2d((w.rows() - 0.5) * w.resolution(), (w.cols() - 0.5) * w.resolution()) -
      Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d a(from.x, from.y), b(goal.x, goal.y);
  double t = 1.0;
  for (int k = 0; k < 2; ++k) {
    const double d = b[k] - a[k];
    if (d > 0 && b[k] > hi[k]) t = std::min(t, (hi[k] - a[k]) / d);
    if (d < 0 && b[k] < lo[k]) t = std::min(t, (lo[k] - a[k]) / d);
  }
  const Eigen::Vector2d p = a + std::max(0.0, t) * (b - a);
  return {std::clamp(p.x(), lo.x(), hi.x()), std::clamp(p.y(), lo.y(), hi.y()), goal.yaw};
}

// The first pose along `path` (planar, yaw interpolated) `progress` m closer
// to `goal` than the path's start, or its end: a path that doubles back
// near its start (the learned cost charges a short edge much as a long
// one) is walked on until the robot has made that progress.
planner::Pose2D Along(const std::vector<planner::Pose3>& path, const planner::Pose2D& goal,
                      double progress) {
  const Eigen::Vector2d g(goal.x, goal.y);
  const double target = (path.front().position.head<2>() - g).norm() - progress;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    const Eigen::Vector2d a = path[k].position.head<2>(), b = path[k + 1].position.head<2>();
    const double da = (a - g).norm(), db = (b - g).norm();
    if (db > target) continue;
    // On this edge the distance to the goal crosses the target: bisect for it.
    double lo = 0, hi = 1;
    if (da > target)
      for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        ((a + mid * (b - a) - g).norm() > target ? lo : hi) = mid;
      }
    else
      hi = 0;
    const Eigen::Vector2d p = a + hi * (b - a);
    return {p.x(), p.y(), WrapAngle(path[k].yaw + hi * WrapAngle(path[k + 1].yaw - path[k].yaw))};
  }
  const auto& last = path.back();
  return {last.position.x(), last.position.y(), last.yaw};
}

// Drops a step's foothold layers and graphs.
void Slim(ReplanStep* s) {
  for (planner::PlanResult* r : {&s->warm, &s->cold}) {
    r->foothold = {};
    r->vertices = {};
    r->graph_edges = {};
    r->graph_risk = {};
  }
}

}  // namespace

std::vector<ReplanStep> ReplanWalk(const terrain::HeightMap& world, planner::Planner& warm,
                                   planner::Planner* cold, const planner::Pose2D& start,
                                   const planner::Pose2D& goal, const ReplanWalkOptions& o) {
  if (!(o.window > 0) || !std::isfinite(o.window))
    STRIDE_THROW_INPUT("--window: expected a side > 0 m, got " << o.window);
  if (!(o.step >= 0) || !std::isfinite(o.step))
    STRIDE_THROW_INPUT("--step: expected a distance >= 0 m, got " << o.step);
  if (o.updates < 1) STRIDE_THROW_INPUT("--replan: expected at least 1 update, got " << o.updates);
  if (!(o.new_data >= 0) || !std::isfinite(o.new_data))
    STRIDE_THROW_INPUT("--new-data: expected a side >= 0 m, got " << o.new_data);
  RandomStream rng(o.seed, {0x4e9a});
  std::vector<ReplanStep> steps;
  planner::Pose2D robot = start;
  for (int update = 0; update < o.updates; ++update) {
    ReplanStep s{
        robot, goal, RobotCentredWindow(world, {robot.x, robot.y}, o.window, o.quantum), {}, {}};
    if (o.new_data > 0 && update > 0) {
      // A patch seen again by the sensor: the same ground, measured anew.
      const int half =
          std::max(1, static_cast<int>(std::lround(o.new_data / (2 * world.resolution()))));
      const double a = rng.Uniform(-std::numbers::pi, std::numbers::pi), r = rng.Uniform(0.0, 3.0);
      const auto cell = s.map.IndexAt({robot.x + r * std::cos(a), robot.y + r * std::sin(a)});
      if (cell)
        for (int i = std::max(0, cell->i - half); i < std::min(s.map.rows(), cell->i + half); ++i)
          for (int j = std::max(0, cell->j - half); j < std::min(s.map.cols(), cell->j + half); ++j)
            s.map.elevation()(i, j) += static_cast<float>(0.01 * rng.Normal());
    }
    s.goal = ClipGoal(s.map, robot, goal, 0.6);
    s.warm = warm.Replan(s.map, s.start, s.goal);
    if (cold) s.cold = cold->Plan(s.map, s.start, s.goal);
    const bool ok = s.warm.status == planner::PlanStatus::kSuccess;
    const bool arrived = std::hypot(goal.x - robot.x, goal.y - robot.y) < 1e-3;
    if (ok) robot = Along(s.warm.path, s.goal, o.step);
    // Only the last update keeps its graphs: a walk of many updates would
    // otherwise hold every one, and each update would be timed writing its
    // answer into memory never used before.
    if (!steps.empty()) Slim(&steps.back());
    steps.push_back(std::move(s));
    if (!ok || arrived) break;
  }
  return steps;
}

}  // namespace stride::app
