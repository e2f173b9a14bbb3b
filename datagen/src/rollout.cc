#include "stride/datagen/rollout.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride::datagen {
namespace {

void CheckRange(const char* name, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi))
    STRIDE_THROW_INPUT(name << ": expected a number in [" << lo << ", " << hi << "], got " << v);
}

void CheckInterval(const char* name, const std::array<double, 2>& v, double lo, double hi) {
  CheckRange(name, v[0], lo, hi);
  CheckRange(name, v[1], lo, hi);
  if (v[0] > v[1]) STRIDE_THROW_INPUT(name << ": range reversed, [" << v[0] << ", " << v[1] << "]");
}

void ReadInterval(const Config& c, std::string_view key, std::array<double, 2>* v, double lo,
                  double hi) {
  c.Read(key, v, lo, hi);
  if ((*v)[0] > (*v)[1])
    STRIDE_THROW_INPUT(c.Where(key) << ": range reversed, [" << (*v)[0] << ", " << (*v)[1] << "]");
}

// Exponential waiting time with the given rate (1/s); infinite for rate 0.
double NextArrival(RandomStream& rng, double rate) {
  if (rate <= 0.0) return std::numeric_limits<double>::infinity();
  return -std::log(1.0 - rng.Uniform()) / rate;
}

}  // namespace

const char* OutcomeName(TrialOutcome outcome) {
  switch (outcome) {
    case TrialOutcome::kSuccess:
      return "success";
    case TrialOutcome::kFall:
      return "fall";
    case TrialOutcome::kTimeout:
      return "timeout";
    case TrialOutcome::kStuck:
      return "stuck";
  }
  return "unknown";
}

RolloutOptions RolloutOptions::FromConfig(const Config& config) {
  RolloutOptions o;
  const Config sim = config.ChildOrEmpty("simulation");
  sim.Read("time_step", &o.simulation.time_step, 1e-5, 0.02);
  sim.Read("solver_iterations", &o.simulation.solver_iterations, 1, 100);
  sim.Read("margin", &o.simulation.margin, 1e-5, 0.05);
  sim.Read("shank_colliders", &o.simulation.shank_colliders);
  sim.RejectUnknownKeys();
  o.controller.Read(config.ChildOrEmpty("controller"));
  const Config cmd = config.ChildOrEmpty("command");
  cmd.Read("position_gain", &o.command.position_gain, 1e-3, 20.0);
  cmd.Read("yaw_gain", &o.command.yaw_gain, 1e-3, 20.0);
  cmd.RejectUnknownKeys();
  const Config t = config.ChildOrEmpty("trial");
  t.Read("position_tolerance", &o.trial.position_tolerance, 1e-3, 1.0);
  t.Read("yaw_tolerance", &o.trial.yaw_tolerance, 1e-3, M_PI);
  t.Read("time_limit_base", &o.trial.time_limit_base, 0.0, 600.0);
  t.Read("time_limit_speed_fraction", &o.trial.time_limit_speed_fraction, 1e-3, 1.0);
  t.Read("stuck_time", &o.trial.stuck_time, 1e-3, 600.0);
  t.Read("stuck_progress", &o.trial.stuck_progress, 1e-4, 1.0);
  t.Read("turn_radius", &o.trial.turn_radius, 0.0, 5.0);
  t.Read("fall_angle", &o.trial.fall_angle, 1e-3, M_PI / 2);
  t.Read("settle_time", &o.trial.settle_time, 0.0, 10.0);
  t.Read("drop_clearance", &o.trial.drop_clearance, 0.0, 1.0);
  ReadInterval(t, "friction_scale", &o.trial.friction_scale, 0.0, 10.0);
  t.RejectUnknownKeys();
  const Config p = config.ChildOrEmpty("pushes");
  p.Read("enabled", &o.pushes.enabled);
  ReadInterval(p, "rate", &o.pushes.rate, 0.0, 100.0);
  ReadInterval(p, "force", &o.pushes.force, 0.0, 10000.0);
  ReadInterval(p, "duration", &o.pushes.duration, 0.0, 10.0);
  p.RejectUnknownKeys();
  config.RejectUnknownKeys();
  o.Validate();
  return o;
}

RolloutOptions RolloutOptions::LoadFile(const std::string& path) {
  return FromConfig(Config::LoadFile(path));
}

void RolloutOptions::Validate() const {
  simulation.Validate();
  controller.Validate();
  CheckRange("command.position_gain", command.position_gain, 1e-3, 20.0);
  CheckRange("command.yaw_gain", command.yaw_gain, 1e-3, 20.0);
  CheckRange("trial.position_tolerance", trial.position_tolerance, 1e-3, 1.0);
  CheckRange("trial.yaw_tolerance", trial.yaw_tolerance, 1e-3, M_PI);
  CheckRange("trial.time_limit_base", trial.time_limit_base, 0.0, 600.0);
  CheckRange("trial.time_limit_speed_fraction", trial.time_limit_speed_fraction, 1e-3, 1.0);
  CheckRange("trial.stuck_time", trial.stuck_time, 1e-3, 600.0);
  CheckRange("trial.stuck_progress", trial.stuck_progress, 1e-4, 1.0);
  CheckRange("trial.turn_radius", trial.turn_radius, 0.0, 5.0);
  CheckRange("trial.fall_angle", trial.fall_angle, 1e-3, M_PI / 2);
  CheckRange("trial.settle_time", trial.settle_time, 0.0, 10.0);
  CheckRange("trial.drop_clearance", trial.drop_clearance, 0.0, 1.0);
  CheckInterval("trial.friction_scale", trial.friction_scale, 0.0, 10.0);
  CheckInterval("pushes.rate", pushes.rate, 0.0, 100.0);
  CheckInterval("pushes.force", pushes.force, 0.0, 10000.0);
  CheckInterval("pushes.duration", pushes.duration, 0.0, 10.0);
}

Labels ComputeLabels(const std::vector<TrialResult>& trials) {
  STRIDE_CHECK(!trials.empty());
  Labels l;
  double time = 0.0, energy = 0.0;
  for (const TrialResult& t : trials) {
    if (t.outcome != TrialOutcome::kSuccess) continue;
    ++l.n_success;
    time += t.time;
    energy += t.energy;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  l.time = l.n_success > 0 ? time / l.n_success : nan;
  l.energy = l.n_success > 0 ? energy / l.n_success : nan;
  l.risk = static_cast<double>(trials.size() - l.n_success) / static_cast<double>(trials.size());
  return l;
}

RolloutRunner::RolloutRunner(const terrain::HeightMap& map, const RobotDescription& robot,
                             const RolloutOptions& options)
    : map_(map),
      robot_(robot),
      options_((options.Validate(), options)),
      simulation_(map, robot, options.simulation),
      controller_(robot, options.controller) {}

void RolloutRunner::CheckPoses(const Pose2& start, const Pose2& goal) const {
  const auto check_on_map = [&](const Pose2& p, const char* what) {
    const Eigen::Vector2d xy(p.x, p.y);
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.yaw))
      STRIDE_THROW_INPUT(what << " pose must be finite");
    if (!map_.Contains(xy) || std::isnan(map_.HeightAt(xy)))
      STRIDE_THROW_INPUT(
          what << " (" << p.x << ", " << p.y << ") is off the map or on unknown cells; "
               << "the map covers x in [" << map_.origin().x() - 0.5 * map_.resolution() << ", "
               << map_.origin().x() + (map_.rows() - 0.5) * map_.resolution() << "), y in ["
               << map_.origin().y() - 0.5 * map_.resolution() << ", "
               << map_.origin().y() + (map_.cols() - 0.5) * map_.resolution() << ")");
  };
  check_on_map(start, "start");
  check_on_map(goal, "goal");
  // The whole standing footprint of the robot must be on known map cells, and
  // no cell under the base may reach into the standing base.
  const Eigen::Rotation2Dd turn(start.yaw);
  const Eigen::Vector2d centre(start.x, start.y);
  const double ground = map_.HeightAt(centre);
  const double base_bottom = ground + robot_.standing_height - 0.5 * robot_.base_size.z();
  const double hx = 0.5 * robot_.base_size.x(), hy = 0.5 * robot_.base_size.y();
  const double step = 0.5 * map_.resolution();
  for (double u = -hx; u <= hx + 1e-9; u += step)
    for (double v = -hy; v <= hy + 1e-9; v += step) {
      const Eigen::Vector2d p = centre + turn * Eigen::Vector2d(u, v);
      const double h = map_.HeightAt(p);
      if (std::isnan(h))
        STRIDE_THROW_INPUT("start ("
                           << start.x << ", " << start.y << ", " << start.yaw
                           << "): the robot's base hangs over the map border or unknown cells");
      if (h > base_bottom)
        STRIDE_THROW_INPUT("start (" << start.x << ", " << start.y << ", " << start.yaw
                                     << ") is inside an obstacle: terrain at (" << p.x() << ", "
                                     << p.y() << ") is " << h - ground
                                     << " m above the start, into the standing base");
    }
  for (const LegPlacement& leg : robot_.legs) {
    const Eigen::Vector2d nominal(leg.hip_position.x(),
                                  leg.hip_position.y() + leg.side() * robot_.hip.length);
    if (std::isnan(map_.HeightAt(centre + turn * nominal)))
      STRIDE_THROW_INPUT("start (" << start.x << ", " << start.y << ", " << start.yaw
                                   << "): foot of leg " << leg.name
                                   << " is off the map or on unknown cells");
  }
}

double RolloutRunner::TimeLimit(const Pose2& start, const Pose2& goal) const {
  const double distance = std::hypot(goal.x - start.x, goal.y - start.y);
  const double turn = std::abs(WrapAngle(goal.yaw - start.yaw));
  const double f = options_.trial.time_limit_speed_fraction;
  return options_.trial.time_limit_base + distance / (f * robot_.max_speed) +
         turn / (f * robot_.max_yaw_rate);
}

TrialResult RolloutRunner::RunTrial(const Pose2& start, const Pose2& goal, RandomStream rng,
                                    bool record_path) {
  const RolloutOptions::Trial& to = options_.trial;
  const RolloutOptions::Pushes& po = options_.pushes;
  TrialResult result;
  // Every draw in a fixed order, whatever is enabled, so that switching
  // pushes off leaves friction the same.
  result.friction = std::min(
      10.0, robot_.foot_friction * rng.Uniform(to.friction_scale[0], to.friction_scale[1]));
  const double push_rate = rng.Uniform(po.rate[0], po.rate[1]);
  RandomStream push_rng = rng.Fork(1);

  // Spawn: feet at drop clearance above the highest ground under them.
  const JointVector q0 = controller_.StandingPose();
  const Eigen::Rotation2Dd turn(start.yaw);
  double ground = map_.HeightAt({start.x, start.y});
  for (const LegPlacement& leg : robot_.legs) {
    const Eigen::Vector2d nominal(leg.hip_position.x(),
                                  leg.hip_position.y() + leg.side() * robot_.hip.length);
    const double h = map_.HeightAt(Eigen::Vector2d(start.x, start.y) + turn * nominal);
    if (std::isfinite(h)) ground = std::max(ground, h);
  }
  simulation_.SetFootFriction(result.friction);
  simulation_.Reset({start.x, start.y, ground + robot_.standing_height + to.drop_clearance},
                    start.yaw, q0);
  controller_.Reset(simulation_.state());

  const double dt = simulation_.time_step();
  const std::int64_t steps_before = simulation_.steps();
  const double time_limit = TimeLimit(start, goal);
  const double cos_fall = std::cos(to.fall_angle);
  const auto fallen = [&](const RobotState& s) {
    const double up = (s.orientation * Eigen::Vector3d::UnitZ()).z();
    return s.base_contact || up < cos_fall;
  };

  // Settle: stand, the clock has not started.
  const int settle_steps = static_cast<int>(std::lround(to.settle_time / dt));
  for (int i = 0; i < settle_steps; ++i) {
    const JointVector tau = controller_.Compute(simulation_.state(), {}, dt, false);
    simulation_.Step(tau, Eigen::Vector3d::Zero());
    if (fallen(simulation_.state())) {
      result.invalid_spawn = true;
      result.outcome = TrialOutcome::kFall;
      result.steps = simulation_.steps() - steps_before;
      return result;
    }
  }
  controller_.Reset(simulation_.state());

  double next_push =
      po.enabled ? NextArrival(push_rng, push_rate) : std::numeric_limits<double>::infinity();
  double push_end = -1.0;
  Eigen::Vector3d push_force = Eigen::Vector3d::Zero();
  double best_progress = std::numeric_limits<double>::infinity();
  double last_progress_time = 0.0;
  const int path_every = std::max(1, static_cast<int>(std::lround(0.05 / dt)));
  double t = 0.0;
  for (std::int64_t i = 0;; ++i) {
    t = static_cast<double>(i) * dt;  // no drift from summing dt
    const RobotState& s = simulation_.state();
    const Eigen::Matrix3d r = s.orientation.toRotationMatrix();
    const double yaw = std::atan2(r(1, 0), r(0, 0));
    if (record_path && i % path_every == 0)
      result.path.push_back({float(s.position.x()), float(s.position.y()), float(yaw)});
    // Goal error and outcome checks.
    const Eigen::Vector2d error(goal.x - s.position.x(), goal.y - s.position.y());
    const double yaw_error = WrapAngle(goal.yaw - yaw);
    if (error.norm() <= to.position_tolerance && std::abs(yaw_error) <= to.yaw_tolerance) {
      result.outcome = TrialOutcome::kSuccess;
      break;
    }
    if (fallen(s)) {
      result.outcome = TrialOutcome::kFall;
      break;
    }
    if (t >= time_limit) {
      result.outcome = TrialOutcome::kTimeout;
      break;
    }
    const double progress = error.norm() + to.turn_radius * std::abs(yaw_error);
    if (progress < best_progress - to.stuck_progress) {
      best_progress = progress;
      last_progress_time = t;
    } else if (t - last_progress_time > to.stuck_time) {
      result.outcome = TrialOutcome::kStuck;
      break;
    }

    // Naive command (paper): velocity towards the goal in the heading frame,
    // yaw rate towards the goal yaw, both saturated at the robot's limits.
    const double c = std::cos(yaw), sn = std::sin(yaw);
    Eigen::Vector2d v(c * error.x() + sn * error.y(), -sn * error.x() + c * error.y());
    v *= options_.command.position_gain;
    if (v.norm() > robot_.max_speed) v *= robot_.max_speed / v.norm();
    const double w = std::clamp(options_.command.yaw_gain * yaw_error, -robot_.max_yaw_rate,
                                robot_.max_yaw_rate);
    const JointVector tau = controller_.Compute(s, {v.x(), v.y(), w}, dt, true);

    // Pushes: Poisson arrivals, one at a time.
    if (t >= next_push) {
      const double magnitude = push_rng.Uniform(po.force[0], po.force[1]);
      const double duration = push_rng.Uniform(po.duration[0], po.duration[1]);
      const double direction = push_rng.Uniform(-M_PI, M_PI);
      push_force = {magnitude * std::cos(direction), magnitude * std::sin(direction), 0.0};
      push_end = t + duration;
      next_push = push_end + NextArrival(push_rng, push_rate);
      ++result.pushes;
    }
    const Eigen::Vector3d force = t < push_end ? push_force : Eigen::Vector3d::Zero();

    simulation_.Step(tau, force);
    // Mechanical power of the drives: the torque held over the step times
    // the joint speed at its end.
    result.energy += (tau.cwiseProduct(simulation_.state().qd)).cwiseAbs().sum() * dt;
  }
  result.time = t;
  result.steps = simulation_.steps() - steps_before;
  return result;
}

RolloutResult RolloutRunner::Run(const Pose2& start, const Pose2& goal, int trials,
                                 const RandomStream& base, bool record_paths,
                                 const std::function<void(int)>& progress) {
  if (trials < 1) STRIDE_THROW_INPUT("trials: expected at least 1, got " << trials);
  CheckPoses(start, goal);
  RolloutResult out;
  const auto begin = std::chrono::steady_clock::now();
  for (int k = 0; k < trials; ++k) {
    out.trials.push_back(
        RunTrial(start, goal, base.Fork(static_cast<std::uint64_t>(k)), record_paths));
    out.steps += out.trials.back().steps;
    if (progress) progress(k + 1);
    if (out.trials.back().invalid_spawn) {
      out.invalid_spawn = true;
      break;
    }
  }
  out.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  out.sim_time = static_cast<double>(out.steps) * simulation_.time_step();
  out.labels = ComputeLabels(out.trials);
  return out;
}

}  // namespace stride::datagen
