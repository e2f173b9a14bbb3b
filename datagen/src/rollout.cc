#include "stride/datagen/rollout.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "plane_fit.h"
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

// At most this many pushes per trial.
constexpr int kMaxPushes = 5;
// The robot stops stepping once inside this fraction of both goal
// tolerances, and walks again once outside them.
constexpr double kStandFraction = 0.6;
// Seconds between samples of the progress measure kept for the stuck rule.
constexpr double kProgressSample = 0.05;

// A Poisson draw with mean `mean`, capped at kMaxPushes (Knuth's method: the
// mean is small).
int PoissonCount(RandomStream& rng, double mean) {
  const double limit = std::exp(-mean);
  int k = 0;
  for (double p = rng.Uniform(); p > limit && k < kMaxPushes; p *= rng.Uniform()) ++k;
  return k;
}

// Axis-aligned bounds (base frame) of a body's collision shapes.
void ShapeBounds(const ModelBody& body, Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  *lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  *hi = -*lo;
  for (const CollisionShape& s : body.shapes) {
    Eigen::Vector3d half = Eigen::Vector3d::Zero();
    switch (s.type) {
      case CollisionShape::Type::kBox:
        half = 0.5 * s.box_size;
        break;
      case CollisionShape::Type::kCylinder:
        half = Eigen::Vector3d(s.radius, s.radius, 0.5 * s.length);
        break;
      case CollisionShape::Type::kSphere:
        half = Eigen::Vector3d::Constant(s.radius);
        break;
    }
    const Eigen::Vector3d extent = s.pose.linear().cwiseAbs() * half;
    *lo = lo->cwiseMin(s.pose.translation() - extent);
    *hi = hi->cwiseMax(s.pose.translation() + extent);
  }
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
  t.Read("push_allowance", &o.trial.push_allowance, 0.0, 60.0);
  t.Read("stuck_time", &o.trial.stuck_time, 1e-3, 600.0);
  t.Read("stuck_progress", &o.trial.stuck_progress, 1e-4, 1.0);
  t.Read("turn_radius", &o.trial.turn_radius, 0.0, 5.0);
  t.Read("fall_angle", &o.trial.fall_angle, 1e-3, M_PI / 2);
  t.Read("arrival_tilt", &o.trial.arrival_tilt, 1e-3, M_PI / 2);
  t.Read("arrival_speed", &o.trial.arrival_speed, 1e-3, 10.0);
  t.Read("arrival_feet", &o.trial.arrival_feet, 1, 4);
  t.Read("arrival_hold", &o.trial.arrival_hold, 0.0, 10.0);
  t.Read("settle_time", &o.trial.settle_time, 0.0, 10.0);
  t.Read("spawn_clearance", &o.trial.spawn_clearance, 0.0, 0.1);
  t.Read("spawn_slide", &o.trial.spawn_slide, 1e-3, 1.0);
  ReadInterval(t, "friction_scale", &o.trial.friction_scale, 0.0, 10.0);
  t.RejectUnknownKeys();
  const Config p = config.ChildOrEmpty("pushes");
  p.Read("enabled", &o.pushes.enabled);
  p.Read("mean_count", &o.pushes.mean_count, 0.0, 5.0);
  p.Read("expected_speed_fraction", &o.pushes.expected_speed_fraction, 1e-3, 1.0);
  ReadInterval(p, "delta_v", &o.pushes.delta_v, 0.0, 1.0);
  ReadInterval(p, "duration", &o.pushes.duration, 0.01, 1.0);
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
  CheckRange("trial.push_allowance", trial.push_allowance, 0.0, 60.0);
  CheckRange("trial.stuck_time", trial.stuck_time, 1e-3, 600.0);
  CheckRange("trial.stuck_progress", trial.stuck_progress, 1e-4, 1.0);
  CheckRange("trial.turn_radius", trial.turn_radius, 0.0, 5.0);
  CheckRange("trial.fall_angle", trial.fall_angle, 1e-3, M_PI / 2);
  CheckRange("trial.arrival_tilt", trial.arrival_tilt, 1e-3, M_PI / 2);
  CheckRange("trial.arrival_speed", trial.arrival_speed, 1e-3, 10.0);
  CheckRange("trial.arrival_feet", trial.arrival_feet, 1, 4);
  CheckRange("trial.arrival_hold", trial.arrival_hold, 0.0, 10.0);
  CheckRange("trial.settle_time", trial.settle_time, 0.0, 10.0);
  CheckRange("trial.spawn_clearance", trial.spawn_clearance, 0.0, 0.1);
  CheckRange("trial.spawn_slide", trial.spawn_slide, 1e-3, 1.0);
  CheckInterval("trial.friction_scale", trial.friction_scale, 0.0, 10.0);
  CheckRange("pushes.mean_count", pushes.mean_count, 0.0, 5.0);
  CheckRange("pushes.expected_speed_fraction", pushes.expected_speed_fraction, 1e-3, 1.0);
  CheckInterval("pushes.delta_v", pushes.delta_v, 0.0, 1.0);
  CheckInterval("pushes.duration", pushes.duration, 0.01, 1.0);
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
    : RolloutRunner(map, robot, LoadRobotModel(robot), options) {}

RolloutRunner::RolloutRunner(const terrain::HeightMap& map, const RobotDescription& robot,
                             const RobotModel& model, const RolloutOptions& options)
    : map_(map),
      robot_(robot),
      options_((options.Validate(), options)),
      model_(model),
      legs_{LegKinematics(robot, model_, 0), LegKinematics(robot, model_, 1),
            LegKinematics(robot, model_, 2), LegKinematics(robot, model_, 3)},
      simulation_(map, robot, model_, options.simulation),
      controller_(robot, model_, options.controller) {
  if (options_.controller.perception) controller_.SetTerrain(&perception_.emplace(map_));
}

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
  CheckStandingPose(start, "start");
}

void RolloutRunner::CheckStandingPose(const Pose2& pose, const char* what) const {
  // The whole standing footprint of the base must be on known map cells, and
  // no cell under it may reach into the standing base.
  const Eigen::Rotation2Dd turn(pose.yaw);
  const Eigen::Vector2d centre(pose.x, pose.y);
  const double ground = map_.HeightAt(centre);
  Eigen::Vector3d lo, hi;
  ShapeBounds(model_.base, &lo, &hi);
  if (model_.base.shapes.empty()) lo = hi = Eigen::Vector3d::Zero();
  const double base_bottom = ground + robot_.standing_height + lo.z();
  const double step = 0.5 * map_.resolution();
  for (double u = lo.x(); u <= hi.x() + 1e-9; u += step)
    for (double v = lo.y(); v <= hi.y() + 1e-9; v += step) {
      const Eigen::Vector2d p = centre + turn * Eigen::Vector2d(u, v);
      const double h = map_.HeightAt(p);
      if (std::isnan(h))
        STRIDE_THROW_INPUT(what << " ("
                           << pose.x << ", " << pose.y << ", " << pose.yaw
                           << "): the robot's base hangs over the map border or unknown cells");
      if (h > base_bottom)
        STRIDE_THROW_INPUT(what << " (" << pose.x << ", " << pose.y << ", " << pose.yaw
                                     << ") is inside an obstacle: terrain at (" << p.x() << ", "
                                     << p.y() << ") is " << h - ground
                                     << " m above the " << what << ", into the standing base");
    }
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg)
    if (std::isnan(map_.HeightAt(centre + turn * legs_[leg].nominal_foot())))
      STRIDE_THROW_INPUT(what << " (" << pose.x << ", " << pose.y << ", " << pose.yaw
                                   << "): foot of leg " << robot_.legs[leg].name
                                   << " is off the map or on unknown cells");
}

double RolloutRunner::TimeLimit(const Pose2& start, const Pose2& goal, int pushes) const {
  return TimeLimit(std::hypot(goal.x - start.x, goal.y - start.y),
                   std::abs(WrapAngle(goal.yaw - start.yaw)), pushes);
}

double RolloutRunner::TimeLimit(double distance, double turn, int pushes) const {
  const double f = options_.trial.time_limit_speed_fraction;
  return options_.trial.time_limit_base + distance / (f * robot_.max_speed) +
         turn / (f * robot_.max_yaw_rate) + pushes * options_.trial.push_allowance +
         options_.trial.arrival_hold;
}

double RolloutRunner::ExpectedDuration(const Pose2& start, const Pose2& goal) const {
  return ExpectedDuration(std::hypot(goal.x - start.x, goal.y - start.y),
                          std::abs(WrapAngle(goal.yaw - start.yaw)));
}

double RolloutRunner::ExpectedDuration(double distance, double turn) const {
  const double f = options_.pushes.expected_speed_fraction;
  return std::max(0.5, distance / (f * robot_.max_speed) + turn / (f * robot_.max_yaw_rate));
}

Eigen::Vector3d RolloutRunner::TerrainPlane(const Eigen::Vector2d& centre, double yaw) const {
  // Least squares over the ground under the four nominal feet and the base centre.
  const Eigen::Rotation2Dd turn(yaw);
  PlaneFit fit(centre);
  const auto add = [&](const Eigen::Vector2d& xy) {
    const double h = map_.HeightAt(xy);
    if (!std::isnan(h)) fit.Add(xy, h);
  };
  add(centre);
  for (const LegKinematics& k : legs_) add(centre + turn * k.nominal_foot());
  const Eigen::Vector3d plane = fit.Solve({map_.HeightAt(centre), 0.0, 0.0});
  return plane.allFinite() ? plane : Eigen::Vector3d::Zero();
}

double RolloutRunner::Tilt(const RobotState& state) const {
  const Eigen::Matrix3d r = state.orientation.toRotationMatrix();
  const Eigen::Vector3d plane =
      TerrainPlane(state.position.head<2>(), std::atan2(r(1, 0), r(0, 0)));
  const Eigen::Vector3d normal = Eigen::Vector3d(-plane[1], -plane[2], 1.0).normalized();
  return std::min(std::acos(std::clamp(normal.dot(r.col(2)), -1.0, 1.0)),
                  std::acos(std::clamp(r(2, 2), -1.0, 1.0)));
}

void RolloutRunner::SpawnPose(const Pose2& start, Eigen::Vector3d* position,
                              Eigen::Quaterniond* orientation, JointVector* q) const {
  const Eigen::Vector2d centre(start.x, start.y);
  const Eigen::Vector3d plane = TerrainPlane(centre, start.yaw);
  // Tilt the base to the plane (at most to 45 deg), keeping the heading.
  Eigen::Vector3d normal(-plane[1], -plane[2], 1.0);
  normal.normalize();
  const double max_tilt = 45.0 * M_PI / 180.0;
  const double tilt = std::acos(std::clamp(normal.z(), -1.0, 1.0));
  if (tilt > max_tilt) {
    const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(normal).normalized();
    normal = Eigen::AngleAxisd(max_tilt, axis) * Eigen::Vector3d::UnitZ();
  }
  const Eigen::Vector3d heading(std::cos(start.yaw), std::sin(start.yaw), 0.0);
  const Eigen::Vector3d y_axis = normal.cross(heading).normalized();
  const Eigen::Vector3d x_axis = y_axis.cross(normal);
  Eigen::Matrix3d r;
  r << x_axis, y_axis, normal;
  *orientation = Eigen::Quaterniond(r);
  // Standing height above the plane, feet straight below their nominal
  // spots (vertically: the centre of mass over the middle of the support).
  *position = Eigen::Vector3d(centre.x(), centre.y(), plane[0] + robot_.standing_height);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const LegKinematics& k = legs_[leg];
    const Eigen::Vector3d nominal_world =
        *position + r * Eigen::Vector3d(k.nominal_foot().x(), k.nominal_foot().y(), 0.0) -
        Eigen::Vector3d(0.0, 0.0, robot_.standing_height);
    double h = map_.HeightAt(nominal_world.head<2>());
    if (std::isnan(h)) h = nominal_world.z();
    const Eigen::Vector3d foot(nominal_world.x(), nominal_world.y(),
                               h + model_.legs[leg].foot_radius + options_.trial.spawn_clearance);
    Eigen::Vector3d ql = k.stand_joints();
    k.Inverse(r.transpose() * (foot - *position), &ql);
    q->segment<3>(3 * leg) = ql;
  }
}

BodyCommand GoalDirectedCommand(const Eigen::Vector2d& position, double yaw, const Pose2& target,
                                const RolloutOptions::Command& gains, double max_speed,
                                double max_yaw_rate) {
  const Eigen::Vector2d error(target.x - position.x(), target.y - position.y());
  const double yaw_error = WrapAngle(target.yaw - yaw);
  const double c = std::cos(yaw), sn = std::sin(yaw);
  Eigen::Vector2d v(c * error.x() + sn * error.y(), -sn * error.x() + c * error.y());
  v *= gains.position_gain;
  if (v.norm() > max_speed) v *= max_speed / v.norm();
  const double w = std::clamp(gains.yaw_gain * yaw_error, -max_yaw_rate, max_yaw_rate);
  return {v.x(), v.y(), w};
}

GoalSteering::GoalSteering(const Pose2& goal, const RolloutOptions& options,
                           const RobotDescription& robot)
    : goal_(goal),
      gains_(options.command),
      turn_radius_(options.trial.turn_radius),
      max_speed_(robot.max_speed),
      max_yaw_rate_(robot.max_yaw_rate) {}

Steering::Output GoalSteering::Steer(const Eigen::Vector2d& position, double yaw) {
  const Eigen::Vector2d error(goal_.x - position.x(), goal_.y - position.y());
  const double yaw_error = WrapAngle(goal_.yaw - yaw);
  return {GoalDirectedCommand(position, yaw, goal_, gains_, max_speed_, max_yaw_rate_),
          error.norm() + turn_radius_ * std::abs(yaw_error)};
}

TrialResult RolloutRunner::RunTrial(const Pose2& start, const Pose2& goal, RandomStream rng,
                                    bool record_path) {
  GoalSteering steering(goal, options_, robot_);
  return Walk(start, goal, std::hypot(goal.x - start.x, goal.y - start.y),
              std::abs(WrapAngle(goal.yaw - start.yaw)), steering, rng, record_path);
}

TrialResult RolloutRunner::Walk(const Pose2& start, const Pose2& goal, double distance,
                                double turn, Steering& steering, RandomStream rng,
                                bool record_path) {
  const RolloutOptions::Trial& to = options_.trial;
  const RolloutOptions::Pushes& po = options_.pushes;
  TrialResult result;
  // Every draw in a fixed order, whatever is enabled, so that switching
  // pushes off leaves friction the same.
  result.friction = std::min(
      10.0, robot_.foot_friction * rng.Uniform(to.friction_scale[0], to.friction_scale[1]));
  RandomStream push_rng = rng.Fork(1);
  struct Push {
    double time, duration;
    Eigen::Vector3d force;
  };
  std::vector<Push> pushes;
  {
    const int count = PoissonCount(push_rng, po.mean_count);
    const double window = ExpectedDuration(distance, turn);
    const double mass = model_.TotalMass();
    for (int i = 0; i < count; ++i) {
      Push p;
      p.time = push_rng.Uniform(0.0, window);
      p.duration = push_rng.Uniform(po.duration[0], po.duration[1]);
      const double dv = push_rng.Uniform(po.delta_v[0], po.delta_v[1]);
      const double direction = push_rng.Uniform(-M_PI, M_PI);
      const double magnitude = mass * dv / p.duration;
      p.force = {magnitude * std::cos(direction), magnitude * std::sin(direction), 0.0};
      if (po.enabled) pushes.push_back(p);
    }
    std::sort(pushes.begin(), pushes.end(),
              [](const Push& a, const Push& b) { return a.time < b.time; });
  }

  // Spawn standing on the terrain.
  Eigen::Vector3d spawn_position;
  Eigen::Quaterniond spawn_orientation;
  JointVector q0;
  SpawnPose(start, &spawn_position, &spawn_orientation, &q0);
  simulation_.SetFootFriction(result.friction);
  simulation_.Reset(spawn_position, spawn_orientation, q0);
  controller_.Reset(simulation_.state());

  const double dt = simulation_.time_step();
  const std::int64_t steps_before = simulation_.steps();
  const double time_limit = TimeLimit(distance, turn, static_cast<int>(pushes.size()));
  // Fallen: tilted beyond fall_angle from the terrain's normal, or upside
  // down whatever the terrain.
  const double cos_fall_vertical = std::cos(std::min(M_PI / 2, to.fall_angle + 0.8));
  const auto up_z = [](const RobotState& s) {
    return (s.orientation * Eigen::Vector3d::UnitZ()).z();
  };
  // `tilt`: Tilt(s), computed once per step by end_state.
  const auto fallen = [&](const RobotState& s, double tilt) {
    return s.base_contact || up_z(s) < cos_fall_vertical || tilt > to.fall_angle;
  };
  const auto end_state = [&](const RobotState& s) {
    EndState e;
    e.tilt = Tilt(s);
    e.speed = s.linear_velocity.head<2>().norm();
    for (bool c : s.foot_contact) e.feet_in_contact += c ? 1 : 0;
    return e;
  };

  // Settle: stand, the clock has not started. A fall or a slide here is an
  // invalid spawn: the start pose is unusable, which says nothing about the motion.
  const int settle_steps = static_cast<int>(std::lround(to.settle_time / dt));
  for (int i = 0; i < settle_steps; ++i) {
    const JointVector tau = controller_.Compute(simulation_.state(), {}, dt, false);
    const auto physics_begin = std::chrono::steady_clock::now();
    simulation_.Step(tau, Eigen::Vector3d::Zero());
    result.physics_time +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - physics_begin).count();
    const RobotState& s = simulation_.state();
    result.settle_slide = (s.position.head<2>() - spawn_position.head<2>()).norm();
    const EndState now = end_state(s);
    if (fallen(s, now.tilt) || result.settle_slide > to.spawn_slide) {
      result.invalid_spawn = true;
      result.outcome = TrialOutcome::kFall;
      result.end = now;
      result.steps = simulation_.steps() - steps_before;
      return result;
    }
  }
  controller_.Reset(simulation_.state());
  controller_.set_record_steps(record_path);

  // The stuck rule's trailing window of the progress measure.
  const int window = std::max(1, static_cast<int>(std::lround(to.stuck_time / kProgressSample)));
  const int sample_every = std::max(1, static_cast<int>(std::lround(kProgressSample / dt)));
  std::vector<double> progress_window;
  progress_window.reserve(window + 1);
  const int path_every = std::max(1, static_cast<int>(std::lround(0.05 / dt)));
  std::size_t next_push = 0;
  double push_end = -1.0;
  Eigen::Vector3d push_force = Eigen::Vector3d::Zero();
  double arrival_time = -1.0, arrival_energy = 0.0, arrival_distance = 0.0;
  Eigen::Vector2d last_xy = simulation_.state().position.head<2>();
  bool standing = false;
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
    const bool at_goal =
        error.norm() <= to.position_tolerance && std::abs(yaw_error) <= to.yaw_tolerance;
    const EndState now = end_state(s);
    const bool settled = at_goal && now.tilt < to.arrival_tilt && now.speed < to.arrival_speed &&
                         now.feet_in_contact >= to.arrival_feet;
    if (settled) {
      if (arrival_time < 0.0) {
        arrival_time = t;
        arrival_energy = result.energy;
        arrival_distance = result.distance;
      }
      if (t - arrival_time >= to.arrival_hold - 1e-9) {
        result.outcome = TrialOutcome::kSuccess;
        result.end = now;
        break;
      }
    } else {
      arrival_time = -1.0;
    }
    if (fallen(s, now.tilt)) {
      result.outcome = TrialOutcome::kFall;
      result.end = now;
      break;
    }
    if (t >= time_limit) {
      result.outcome = TrialOutcome::kTimeout;
      result.end = now;
      break;
    }
    const Steering::Output steer = steering.Steer(s.position.head<2>(), yaw);
    if (i % sample_every == 0) {
      progress_window.push_back(steer.progress);
      if (static_cast<int>(progress_window.size()) > window + 1)
        progress_window.erase(progress_window.begin());
      // Stuck: over the whole window, no later sample is below an earlier
      // one by the progress margin. Never while at the goal (then it is
      // settling or will time out).
      if (!at_goal && static_cast<int>(progress_window.size()) == window + 1) {
        double best_drop = 0.0, highest = progress_window.front();
        for (double p : progress_window) {
          highest = std::max(highest, p);
          best_drop = std::max(best_drop, highest - p);
        }
        if (best_drop < to.stuck_progress) {
          result.outcome = TrialOutcome::kStuck;
          result.end = now;
          break;
        }
      }
    }

    // The steering's command (a trial's: naive, towards the goal). At the
    // goal the robot stands (a trot keeps only two feet down).
    // Stand once well inside the tolerances and slow; step again once
    // outside them or moving (a robot stops a push by stepping, not standing).
    const bool inside = error.norm() <= kStandFraction * to.position_tolerance &&
                        std::abs(yaw_error) <= kStandFraction * to.yaw_tolerance;
    if (inside && now.speed < 0.5 * to.arrival_speed) standing = true;
    if (!at_goal || now.speed > to.arrival_speed) standing = false;
    const BodyCommand command = standing ? BodyCommand{} : steer.command;
    const auto controller_begin = std::chrono::steady_clock::now();
    const JointVector tau = controller_.Compute(s, command, dt, !standing);
    result.controller_time +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - controller_begin).count();

    // Pushes at their drawn times, one at a time.
    if (next_push < pushes.size() && t >= pushes[next_push].time && t >= push_end) {
      push_force = pushes[next_push].force;
      push_end = t + pushes[next_push].duration;
      ++next_push;
      ++result.pushes;
    }
    const Eigen::Vector3d force = t < push_end ? push_force : Eigen::Vector3d::Zero();

    const auto physics_begin = std::chrono::steady_clock::now();
    simulation_.Step(tau, force);
    result.physics_time +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - physics_begin).count();
    const RobotState& after = simulation_.state();
    result.distance += (after.position.head<2>() - last_xy).norm();
    last_xy = after.position.head<2>();
    if (after.base_contact ||
        std::any_of(after.leg_contact.begin(), after.leg_contact.end(), [](bool c) { return c; }))
      ++result.body_contact_steps;
    // Mechanical power of the drives: the torque they applied over the step
    // times the joint speed at its end.
    result.energy += (after.torque.cwiseProduct(after.qd)).cwiseAbs().sum() * dt;
    result.max_joint_speed = std::max(result.max_joint_speed, after.qd.cwiseAbs().maxCoeff());
  }
  if (result.outcome == TrialOutcome::kSuccess) {
    // Time and energy to the arrival, not to the end of the hold.
    t = arrival_time;
    result.energy = arrival_energy;
    result.distance = arrival_distance;
  }
  result.time = t;
  result.steps = simulation_.steps() - steps_before;
  if (record_path) result.footsteps = controller_.steps();
  controller_.set_record_steps(false);
  return result;
}

RolloutResult RolloutRunner::Run(const Pose2& start, const Pose2& goal, int trials,
                                 const RandomStream& base, bool record_paths,
                                 const std::function<void(int)>& progress,
                                 bool through_invalid_spawns) {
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
      if (!through_invalid_spawns) break;
    }
  }
  out.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  out.sim_time = static_cast<double>(out.steps) * simulation_.time_step();
  out.labels = ComputeLabels(out.trials);
  return out;
}

}  // namespace stride::datagen
