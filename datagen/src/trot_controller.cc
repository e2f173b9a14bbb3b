#include "stride/datagen/trot_controller.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "plane_fit.h"
#include "smooth_step.h"
#include "stride/core/angle.h"
#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/datagen/stance_forces.h"

namespace stride::datagen {
namespace {

// The joint angle limits keep this margin so that the PD never pushes a
// joint onto its stop (rad).
constexpr double kLimitMargin = 0.02;
// Largest horizontal distance of a Raibert foot target from its nominal spot,
// m: keeps a swing target inside the leg's workspace after a hard push.
constexpr double kMaxStepOffset = 0.22;
// s a swing foot that has not touched down by its scheduled end keeps
// reaching down, at kReachSpeed m/s.
constexpr double kLateReach = 0.1;
constexpr double kReachSpeed = 0.5;
// The base's spring-damper of the stance force distribution, in 1/s^2 and
// 1/s: times the robot's mass for position, times mass x (foot reach)^2 (a
// measure of its inertia) for posture; and the share of a foot's normal
// force its tangential force may reach (below the lowest friction).
constexpr double kBaseKpXy = 40.0, kBaseKdXy = 12.0;
constexpr double kBaseKpZ = 300.0, kBaseKdZ = 30.0;
constexpr double kAttitudeKp = 40.0, kAttitudeKd = 4.0, kYawKd = 12.0;
constexpr double kFrictionMargin = 0.4;
// m/s^2, the most upward acceleration the height spring may ask of the
// stance feet. A step up raises the ground under the footholds by up to
// 0.25 m at once; the spring's full demand (several g) saturated every
// stance drive, and the saturated torques no longer balanced the base, so it
// sank and pitched onto the step. Downward it is not bounded.
constexpr double kMaxLift = 3.0;
// Top sideways speed as a fraction of the top forward speed.
constexpr double kLateralFraction = 0.6;
// Largest distance of the stance reference position from the base, m.
constexpr double kMaxReferenceLag = 0.05;
// Largest distance of the yaw reference from the heading, rad.
constexpr double kMaxYawLag = 0.1;
// Perceptive posture: the base's z axis follows the footholds' plane normal,
// tilted at most this far (rad), with this time constant (s).
constexpr double kMaxPostureTilt = 0.6;
constexpr double kPostureTime = 0.25;
// Perceptive base height: the time constant of its ground estimate, s.
constexpr double kGroundTime = 0.25;
// Perceptive swing: the farthest a chosen foothold may lie from the hip's
// nominal spot (m), and the swing phase from which a foothold the terrain
// moved off the nominal spot is kept.
constexpr double kMaxFootholdOffset = 0.26;
constexpr double kFootholdCommit = 0.6;
// m, the farthest the swing's profile looks to the shin's side of the foot.
constexpr double kShin = 0.08;
// Hardness (TerrainPerception::Hardness) up to which ground counts as even.
constexpr double kEvenGround = 0.1;
// The gait's top speed, as a fraction of the robot's, while a leg finds no
// acceptable foothold within reach.
constexpr double kBlockedSpeedFraction = 0.15;
// m, how far from its foothold (horizontally) a perceptive swing foot's
// early contact counts as a touchdown: nearer the foot stubbed an edge.
constexpr double kTouchdownReach = 0.08;
// m/s, the fastest mean horizontal speed of a perceptive swing foot while it
// moves across (PerceptiveSwing).
constexpr double kMaxAcrossSpeed = 2.0;
// m/s: below this commanded speed the footholds know no direction of travel.
constexpr double kTravelSpeed = 0.05;
// m/s, the fastest mean upward speed of a swing foot. At a fixed 30 % of a
// 0.3 s swing, a lift onto a 0.17 m stair rose at 2.7 m/s; the foot lagged its
// path by 0.1 m and caught the nose of the step.
constexpr double kMaxRiseSpeed = 1.2;
// Perceptive climb: how far ahead of each foot (m) the ground is read for a
// step up, and the rise (m) that slows the gait to climb_speed_fraction.
constexpr double kClimbLookAhead = 0.3;
constexpr double kFullRise = 0.15;

// The swing's shape at phase u in [0, 1]. Across: the share of the
// horizontal way done, moving between phases `begin` and `end`. Height: from
// `start` up to `apex` in the first 30 % (longer for a lift of more than
// kMaxRiseSpeed x 30 % of the swing, up to 70 %), held, down to `end_z` in
// the last 30 %.
double SwingAcross(double u, double begin, double end) {
  return SmoothStep((u - begin) / (end - begin));
}
double SwingHeight(double u, double start, double apex, double end_z, double swing_time) {
  const double rise = std::clamp((apex - start) / (kMaxRiseSpeed * swing_time), 0.3, 0.7);
  return u < rise ? start + (apex - start) * SmoothStep(u / rise)
                  : end_z + (apex - end_z) * SmoothStep((1.0 - u) / 0.3);
}

// Joint speeds that give the foot velocity `v` through the leg's Jacobian;
// zero at a singular posture (a straight leg). The closed-form 3 x 3 inverse:
// a full-pivoting LU per leg and step cost a tenth of the controller's time.
Eigen::Vector3d JointSpeeds(const Eigen::Matrix3d& jac, const Eigen::Vector3d& v) {
  Eigen::Matrix3d inverse;
  bool invertible = false;
  jac.computeInverseWithCheck(inverse, invertible, 1e-9);
  return invertible ? Eigen::Vector3d(inverse * v) : Eigen::Vector3d::Zero();
}

void CheckRange(const char* name, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi))
    STRIDE_THROW_INPUT("controller." << name << ": expected a number in [" << lo << ", " << hi
                                     << "], got " << v);
}

}  // namespace

void TrotController::Options::Read(const Config& c) {
  c.Read("gait_period", &gait_period, 0.2, 2.0);
  c.Read("duty_factor", &duty_factor, 0.5, 0.8);
  c.Read("swing_height", &swing_height, 0.01, 0.3);
  c.Read("touchdown_depth", &touchdown_depth, 0.0, 0.1);
  c.Read("raibert_gain", &raibert_gain, 0.0, 0.5);
  c.Read("height_gain", &height_gain, 0.0, 50.0);
  c.Read("attitude_gain", &attitude_gain, 0.0, 50.0);
  c.Read("perception", &perception);
  c.Read("swing_clearance", &swing_clearance, 0.0, 0.3);
  c.Read("hard_speed_fraction", &hard_speed_fraction, 0.1, 1.0);
  c.Read("climb_speed_fraction", &climb_speed_fraction, 0.1, 1.0);
  c.RejectUnknownKeys();
}

void TrotController::Options::Validate() const {
  CheckRange("gait_period", gait_period, 0.2, 2.0);
  CheckRange("duty_factor", duty_factor, 0.5, 0.8);
  CheckRange("swing_height", swing_height, 0.01, 0.3);
  CheckRange("touchdown_depth", touchdown_depth, 0.0, 0.1);
  CheckRange("raibert_gain", raibert_gain, 0.0, 0.5);
  CheckRange("height_gain", height_gain, 0.0, 50.0);
  CheckRange("attitude_gain", attitude_gain, 0.0, 50.0);
  CheckRange("swing_clearance", swing_clearance, 0.0, 0.3);
  CheckRange("hard_speed_fraction", hard_speed_fraction, 0.1, 1.0);
  CheckRange("climb_speed_fraction", climb_speed_fraction, 0.1, 1.0);
}

TrotController::TrotController(const RobotDescription& robot, const RobotModel& model,
                               const Options& options)
    : robot_(robot),
      options_(options),
      legs_{LegKinematics(robot, model, 0), LegKinematics(robot, model, 1),
            LegKinematics(robot, model, 2), LegKinematics(robot, model, 3)} {
  options_.Validate();
  for (int leg = 0; leg < kLegs; ++leg) {
    // Diagonal pairs: front-left with hind-right, front-right with hind-left.
    const Eigen::Vector3d& hip = legs_[leg].hip_position();
    phase_offset_[leg] = ((hip.x() > 0) == (hip.y() > 0)) ? 0.0 : 0.5;
    foot_radius_[leg] = model.legs[leg].foot_radius;
    for (int j = 0; j < 3; ++j) {
      const ModelJoint& d = model.legs[leg].joints[j];
      torque_limit_[3 * leg + j] = d.effort;
      velocity_limit_[3 * leg + j] = d.velocity;
      lower_[3 * leg + j] = j == 2 ? legs_[leg].knee_min() : d.lower + kLimitMargin;
      upper_[3 * leg + j] = j == 2 ? legs_[leg].knee_max() : d.upper - kLimitMargin;
    }
  }
  // The shin's side of each foot: the knee's offset along the base x axis
  // from the foot at the standing posture (the second difference of the
  // foot in the knee angle points from the foot to the knee), at most kShin.
  for (int leg = 0; leg < kLegs; ++leg) {
    const LegKinematics& k = legs_[leg];
    const Eigen::Vector3d q = k.stand_joints(), dq(0.0, 0.0, 0.1);
    const Eigen::Vector3d to_knee =
        (k.Forward(q + dq) + k.Forward(q - dq) - 2.0 * k.Forward(q)) / (dq.z() * dq.z());
    shin_lead_[leg] = std::clamp(to_knee.x(), -kShin, kShin);
  }
  mass_ = model.TotalMass();
  for (const LegKinematics& k : legs_) foot_reach_ = std::max(foot_reach_, k.nominal_foot().norm());
  attitude_inertia_ = mass_ * foot_reach_ * foot_reach_;
  stance_.fill(true);
}

void TrotController::PerceptiveSwing(int leg, double s, const Eigen::Vector2d& nominal,
                                     const Eigen::Vector2d& hip_spot, Eigen::Vector2d* target,
                                     double* z_end, double* z_apex, double* h_begin,
                                     double* h_end) {
  const double radius = foot_radius_[leg];
  const double ground = liftoff_[leg].z() - radius;
  // On even ground the foothold follows the nominal (Raibert) spot all
  // through the swing (late corrections catch a push). On hard ground, or
  // once the terrain moved it off the nominal spot, it is kept from
  // kFootholdCommit on: a foot does not switch sides of a trench, or chase
  // the body down a slope, late in its swing.
  const bool committed =
      foothold_[leg] && s >= kFootholdCommit && (displaced_[leg] || hardness_ > kEvenGround);
  if (!committed) {
    TerrainPerception::FootholdRule rule = rule_;
    rule.shin = shin_lead_[leg] * Eigen::Vector2d(std::cos(yaw_), std::sin(yaw_));
    rule.travel = travel_;
    const TerrainPerception::Foothold f = terrain_->SelectFoothold(
        nominal, ground, hip_spot, kMaxFootholdOffset, rule, foothold_[leg]);
    displaced_[leg] = (f.xy - nominal).norm() > 1e-9;
    if (f.acceptable) {
      foothold_[leg] = f.xy;
      foothold_ground_[leg] = f.z;
      foothold_ok_[leg] = true;
    } else if (!foothold_[leg] || !foothold_ok_[leg]) {
      // Nothing acceptable within reach: shorten the step to nothing (the
      // foot sets down where it lifted off) and slow down (Compute).
      foothold_[leg] = liftoff_[leg].head<2>();
      foothold_ground_[leg] = ground;
      foothold_ok_[leg] = false;
    }
  }
  *target = *foothold_[leg];
  *z_end = foothold_ground_[leg] + radius - 0.5 * options_.touchdown_depth;
  SwingShape& shape = shape_[leg];
  const Eigen::Vector3d key(target->x(), target->y(), *z_end);
  if ((key - shape.target).norm() > 0.01) {
    shape.target = key;
    // The terrain's profile under the straight path, widened by the foot's
    // radius and a margin; the apex clears it by swing_clearance.
    const Eigen::Vector2d from = liftoff_[leg].head<2>();
    const double length = (*target - from).norm();
    const double res = terrain_->map().resolution();
    const int n = 1 + static_cast<int>(std::ceil(length / (0.5 * res)));
    // The profile is the ground under the foot alone, not on the shin's
    // side too: with it, a hind foot stepping along a stair's tread saw the
    // next riser and swung 0.24 m high for a 6 cm step, which folds the leg
    // and brings a knee that points forward down onto the riser. An edge on
    // the shin's side still makes the swing lift before it moves across.
    const Eigen::Vector2d lead = shin_lead_[leg] * Eigen::Vector2d(std::cos(yaw_), std::sin(yaw_));
    std::vector<double>& profile = profile_;  // reused: no allocation per step
    profile.assign(n + 1, 0.0);
    double highest = -std::numeric_limits<double>::infinity();
    bool edge = false;  // an edge under the path: lift before moving across
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector2d p = from + (*target - from) * (double(k) / n);
      const double h = terrain_->MaxHeight(p, radius + 0.02);
      edge |= terrain_->Clearance(p) < rule_.good_clearance ||
              terrain_->Clearance(p + lead) < rule_.good_clearance;
      profile[k] = std::isnan(h) ? -std::numeric_limits<double>::infinity() : h;
      highest = std::max(highest, profile[k]);
    }
    shape.apex = std::max(liftoff_[leg].z(), *z_end) + options_.swing_height;
    if (std::isfinite(highest))
      shape.apex = std::max(shape.apex, highest + radius + options_.swing_clearance);
    // Move across only once high enough, set down only once past: the
    // horizontal window shrinks until the path clears the profile (the
    // terrain under the foot's centre plus its radius) all along.
    // An edge higher than the lift-off ground on the way: lift before moving.
    shape.begin = edge && highest > liftoff_[leg].z() - radius + 0.03 ? 0.2 : 0.05;
    shape.end = 0.9;
    // The window is never so short that the foot would have to move across
    // faster than kMaxAcrossSpeed on average: the legs lag a faster path by
    // a decimetre and sag (a long step over a trench then lands on its far
    // corner). A step over an edge keeps its lift-then-move shape.
    const double swing_time = options_.gait_period * (1.0 - options_.duty_factor);
    const double min_width = length / (kMaxAcrossSpeed * swing_time);
    for (int iteration = 0; iteration < 8; ++iteration) {
      bool early = false, late = false;
      for (int k = 1; k < 20; ++k) {
        const double u = k / 20.0;
        const double s_h = SwingAcross(u, shape.begin, shape.end);
        const double z = SwingHeight(u, liftoff_[leg].z(), shape.apex, *z_end, swing_time);
        const double floor = profile[std::clamp(static_cast<int>(std::lround(s_h * n)), 0, n)];
        if (z < floor + radius + 0.03) (u < 0.5 ? early : late) = true;
      }
      if (!early && !late) break;
      const auto room = [&] { return shape.end - shape.begin - 0.05 >= min_width; };
      if (early && room()) shape.begin = std::min(0.3, shape.begin + 0.05);
      if (late && room()) shape.end = std::max(0.7, shape.end - 0.05);
    }
  }
  *z_apex = shape.apex;
  *h_begin = shape.begin;
  *h_end = shape.end;
}

JointVector TrotController::StandingPose() const noexcept {
  JointVector q;
  for (int leg = 0; leg < kLegs; ++leg) {
    const LegKinematics& k = legs_[leg];
    const Eigen::Vector3d foot(k.nominal_foot().x(), k.nominal_foot().y(),
                               foot_radius_[leg] - robot_.standing_height);
    Eigen::Vector3d ql = k.stand_joints();
    k.Inverse(foot, &ql);
    q.segment<3>(3 * leg) = ql;
  }
  return q.cwiseMax(lower_).cwiseMin(upper_);
}

void TrotController::Reset(const RobotState& state) noexcept {
  clock_ = 0.0;
  stance_.fill(true);
  late_.fill(0.0);
  travel_.setZero();
  for (auto& f : foothold_) f.reset();
  foothold_ok_.fill(true);
  across_hole_.fill(false);
  shape_.fill(SwingShape{});
  speed_scale_ = 1.0;
  hardness_ = 0.0;
  hardness_countdown_ = 0;
  steps_.clear();
  reference_ = state.position.head<2>();
  const Eigen::Matrix3d r = state.orientation.toRotationMatrix();
  yaw_reference_ = std::atan2(r(1, 0), r(0, 0));
  up_reference_ = r.col(2);
  for (int leg = 0; leg < kLegs; ++leg) {
    const Eigen::Vector3d foot =
        state.position + r * legs_[leg].Forward(state.q.segment<3>(3 * leg));
    liftoff_[leg] = touchdown_[leg] = foot;
  }
  last_ground_ = 0.0;
  for (int leg = 0; leg < kLegs; ++leg)
    last_ground_ += (touchdown_[leg].z() - foot_radius_[leg]) / kLegs;
  ground_filtered_ = last_ground_;
}

JointVector TrotController::Compute(const RobotState& state, const BodyCommand& command_in,
                                    double dt, bool walk) noexcept {
  // What the legs can do: the stance feet move against the base at the
  // commanded velocity plus the turn's speed at the feet; beyond the robot's
  // top speed both are scaled down together (the gait's speed limit, not the
  // command's).
  BodyCommand command = command_in;
  const bool perceptive = this->perceptive();
  const Eigen::Matrix3d r = state.orientation.toRotationMatrix();
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  // Perceptive: slower on hard ground, and slower still while a foot must
  // step up. The ground ahead (in the direction of travel) sets the gait's
  // top speed, 20 times a second.
  if (perceptive && walk && --hardness_countdown_ <= 0) {
    hardness_countdown_ = std::max(1, static_cast<int>(std::lround(0.05 / dt)));
    const double direction = yaw + (std::hypot(command.forward, command.lateral) > 1e-3
                                        ? std::atan2(command.lateral, command.forward)
                                        : 0.0);
    const double hard =
        terrain_->Hardness(state.position.head<2>(), direction, last_ground_, 0.7, 0.3);
    hardness_ = hard;
    speed_scale_ = 1.0 - (1.0 - options_.hard_speed_fraction) * hard;
    // The climb: the most the ground rises ahead of a foot, over the ground
    // it stands on (a swing foot: the one it lifted off).
    const Eigen::Vector2d forward(std::cos(direction), std::sin(direction));
    double rise = 0.0;
    for (int leg = 0; leg < kLegs; ++leg) {
      const Eigen::Vector3d& at = stance_[leg] ? touchdown_[leg] : liftoff_[leg];
      rise = std::max(rise, terrain_->RiseAhead(at.head<2>(), at.z() - foot_radius_[leg], forward,
                                                kClimbLookAhead));
    }
    speed_scale_ = std::min(speed_scale_, 1.0 - (1.0 - options_.climb_speed_fraction) *
                                                    std::min(1.0, rise / kFullRise));
  }
  // A leg without an acceptable foothold within reach nearly stops the gait.
  bool blocked = false;
  for (int leg = 0; leg < kLegs; ++leg) blocked |= perceptive && !foothold_ok_[leg];
  const double max_speed =
      robot_.max_speed * (perceptive ? (blocked ? kBlockedSpeedFraction : speed_scale_) : 1.0);
  {
    // Side steps are slower than forward ones (legs swing inwards): the
    // velocity stays inside an ellipse of max_speed forward and
    // kLateralFraction of it sideways.
    const double ellipse =
        std::hypot(command.forward / max_speed, command.lateral / (kLateralFraction * max_speed));
    if (ellipse > 1.0) {
      command.forward /= ellipse;
      command.lateral /= ellipse;
    }
    const double foot_speed =
        std::hypot(command.forward, command.lateral) + std::abs(command.yaw_rate) * foot_reach_;
    if (foot_speed > max_speed) {
      const double scale = max_speed / foot_speed;
      command.forward *= scale;
      command.lateral *= scale;
      command.yaw_rate *= scale;
    }
  }
  yaw_ = yaw;
  const Eigen::Matrix3d heading =
      Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The yaw reference runs at the commanded rate and stays within
  // kMaxYawLag of the heading: standing still (or on a slope, where the
  // weight twists the base) the heading is held, not only its rate damped.
  yaw_reference_ = WrapAngle(yaw_reference_ + dt * command.yaw_rate);
  double yaw_lag = WrapAngle(yaw_reference_ - yaw);
  if (std::abs(yaw_lag) > kMaxYawLag) {
    yaw_lag = std::copysign(kMaxYawLag, yaw_lag);
    yaw_reference_ = WrapAngle(yaw + yaw_lag);
  }
  std::array<Eigen::Vector3d, kLegs> foot;
  std::array<Eigen::Matrix3d, kLegs> jacobian;  // of each foot in the base frame
  for (int leg = 0; leg < kLegs; ++leg) {
    Eigen::Vector3d in_base;
    legs_[leg].ForwardAndJacobian(state.q.segment<3>(3 * leg), &in_base, &jacobian[leg]);
    foot[leg] = state.position + r * in_base;
  }

  // --- Gait schedule.
  const double period = options_.gait_period, duty = options_.duty_factor;
  const double stance_time = duty * period;
  const double swing_time = period - stance_time;
  std::array<double, kLegs> swing_phase{};
  // Asked to stand mid-stride, the legs in the air finish their swing first
  // (the clock runs on, nothing lifts off); then the clock stops.
  bool airborne = false;
  for (bool st : stance_) airborne |= !st;
  const bool clock_runs = walk || airborne;
  std::array<bool, kLegs> was_swinging;
  for (int leg = 0; leg < kLegs; ++leg) was_swinging[leg] = !stance_[leg];
  for (int leg = 0; leg < kLegs; ++leg) {
    bool scheduled_stance = true;
    if (clock_runs) {
      const double phi = std::fmod(clock_ / period + phase_offset_[leg], 1.0);
      scheduled_stance = phi < duty;
      swing_phase[leg] = scheduled_stance ? 0.0 : (phi - duty) / (1.0 - duty);
    }
    // The other pair must be down before this one lifts off.
    bool others_down = true;
    for (int o = 0; o < kLegs; ++o)
      if (phase_offset_[o] != phase_offset_[leg]) others_down &= stance_[o];
    if (scheduled_stance) {
      // Late touchdown: a swing foot that has not found the ground keeps
      // reaching down for a while before it counts as standing.
      if (!stance_[leg] && !state.foot_contact[leg] && late_[leg] < kLateReach) {
        late_[leg] += dt;
        swing_phase[leg] = 1.0;
      } else {
        stance_[leg] = true;
      }
    } else if (walk && stance_[leg] && swing_phase[leg] < 0.5 && others_down) {
      // Lift-off (a leg still in stance past mid-swing touched down early).
      stance_[leg] = false;
      late_[leg] = 0.0;
      liftoff_[leg] = foot[leg];
      foothold_[leg].reset();
      across_hole_[leg] = false;
      shape_[leg] = SwingShape{};
    } else if (!stance_[leg] && swing_phase[leg] >= 0.5 && state.foot_contact[leg]) {
      // Early touchdown. Perceptive: only near the planned foothold's height
      // (a toe stubbed on an edge on the way keeps swinging) or late in the swing.
      const bool near_target =
          foot[leg].z() <= shape_[leg].target.z() + 0.05 &&
          (foot[leg].head<2>() - shape_[leg].target.head<2>()).norm() <= kTouchdownReach;
      if (!perceptive || !foothold_[leg] || near_target || swing_phase[leg] >= 0.85)
        stance_[leg] = true;
    }
    if (stance_[leg]) {
      if (was_swinging[leg] && record_steps_)
        steps_.push_back(
            {leg, liftoff_[leg], foot[leg], !perceptive || !foothold_[leg] || foothold_ok_[leg]});
      touchdown_[leg] = foot[leg];
    }
  }
  if (clock_runs) clock_ += dt;

  int stance_count = 0;
  // Each leg's ground: where it stands, or (perceptive) where its swing
  // will land, so that the posture anticipates a step.
  std::array<Eigen::Vector3d, kLegs> ground_point;
  double ground_feet = 0.0;  // mean ground height under them
  for (int leg = 0; leg < kLegs; ++leg) {
    stance_count += stance_[leg] ? 1 : 0;
    ground_point[leg] = touchdown_[leg] - Eigen::Vector3d(0.0, 0.0, foot_radius_[leg]);
    if (perceptive && !stance_[leg] && foothold_[leg] && foothold_ok_[leg])
      ground_point[leg] << *foothold_[leg], foothold_ground_[leg];
    ground_feet += ground_point[leg].z() / kLegs;
  }
  last_ground_ = ground_feet;
  // The ground as the plane through the footholds (all a blind robot knows
  // of the terrain): z = plane[0] + plane[1] x + plane[2] y.
  PlaneFit footholds;
  for (int leg = 0; leg < kLegs; ++leg)
    footholds.Add(ground_point[leg].head<2>(), ground_point[leg].z());
  const Eigen::Vector3d plane = footholds.Solve({ground_feet, 0.0, 0.0});
  if (perceptive && plane.allFinite()) {
    // Posture along the footholds' plane (at most kMaxPostureTilt), reached
    // with a time constant of kPostureTime: pitch up stairs and slopes.
    Eigen::Vector3d n = Eigen::Vector3d(-plane[1], -plane[2], 1.0).normalized();
    const double tilt = std::acos(std::clamp(n.z(), -1.0, 1.0));
    if (tilt > kMaxPostureTilt) {
      const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(n).normalized();
      n = Eigen::AngleAxisd(kMaxPostureTilt, axis) * Eigen::Vector3d::UnitZ();
    }
    up_reference_ =
        (up_reference_ + std::min(1.0, dt / kPostureTime) * (n - up_reference_)).normalized();
  }
  const auto ground_at = [&](const Eigen::Vector2d& xy) {
    return plane[0] + plane[1] * xy.x() + plane[2] * xy.y();
  };
  // The desired base orientation: its z axis the one held since Reset (a
  // direction in the world, so turning on a slope keeps square to it), its
  // x axis the current heading. rot_err: the rotation (world, small-angle)
  // that takes the base's z axis there.
  Eigen::Matrix3d r_des;
  {
    const Eigen::Vector3d& z = up_reference_;
    const Eigen::Vector3d forward(std::cos(yaw_reference_), std::sin(yaw_reference_), 0.0);
    const Eigen::Vector3d x = (forward - forward.dot(z) * z).normalized();
    r_des << x, z.cross(x), z;
  }
  const Eigen::Vector3d rot_err =
      r.col(2).cross(up_reference_) + Eigen::Vector3d(0.0, 0.0, yaw_lag);
  // ground_feet: mean ground height under the last footholds; the base
  // stands at standing height above it, legs vertical.
  // Perceptive: the ground under the planned footholds changes at once when
  // a step down is chosen; the base follows it smoothly (a jump of the
  // target would pull the stance feet off the ground).
  if (perceptive) {
    ground_filtered_ += std::min(1.0, dt / kGroundTime) * (ground_feet - ground_filtered_);
    ground_feet = ground_filtered_;
  }
  // Perceptive: the standing height is kept normal to the footholds' plane
  // (the posture's), so on a slope the base sits lower by its cosine. Held
  // vertically, the legs would be stretched to full length on the way down
  // (the downhill swing lands further below the hip than the stance feet
  // stand), and the front feet would not reach the ground.
  const double base_z_des =
      ground_feet + robot_.standing_height * (perceptive ? up_reference_.z() : 1.0);

  // Desired base motion in the world frame.
  const Eigen::Vector3d v_cmd_world =
      heading * Eigen::Vector3d(command.forward, command.lateral, 0.0);
  // The direction of travel, for the footholds (none while nearly standing).
  const double speed = v_cmd_world.head<2>().norm();
  travel_ = speed > kTravelSpeed ? Eigen::Vector2d(v_cmd_world.head<2>() / speed)
                                 : Eigen::Vector2d::Zero();
  const Eigen::Vector3d v_des(v_cmd_world.x(), v_cmd_world.y(),
                              options_.height_gain * (base_z_des - state.position.z()));
  const Eigen::Vector3d w_des =
      options_.attitude_gain * rot_err + Eigen::Vector3d(0.0, 0.0, command.yaw_rate);
  // The reference position runs at the commanded velocity and stays within
  // kMaxReferenceLag of the base, so a push does not wind it up.
  reference_ += dt * v_cmd_world.head<2>();
  const Eigen::Vector2d lag = reference_ - state.position.head<2>();
  if (lag.norm() > kMaxReferenceLag)
    reference_ = state.position.head<2>() + lag * (kMaxReferenceLag / lag.norm());
  const Eigen::Vector3d base_des(reference_.x(), reference_.y(), base_z_des);
  const Eigen::Vector3d v_heading = heading.transpose() * state.linear_velocity;

  // Stance forces: the wrench that drives the base to its reference (a
  // spring-damper on position, height and posture, plus its weight), shared
  // by the stance feet so that none is asked to slip.
  std::array<Eigen::Vector3d, kLegs> f_foot{};
  if (stance_count > 0) {
    const double g = 9.81;
    Eigen::Matrix<double, 6, 1> wrench;
    const Eigen::Vector3d p_err = base_des - state.position;
    const Eigen::Vector3d v_err(v_cmd_world.x() - state.linear_velocity.x(),
                                v_cmd_world.y() - state.linear_velocity.y(),
                                -state.linear_velocity.z());
    wrench.head<3>() =
        mass_ *
        Eigen::Vector3d(kBaseKpXy * p_err.x() + kBaseKdXy * v_err.x(),
                        kBaseKpXy * p_err.y() + kBaseKdXy * v_err.y(),
                        std::min(kBaseKpZ * p_err.z() + kBaseKdZ * v_err.z(), kMaxLift) + g);
    const Eigen::Vector3d w_err =
        Eigen::Vector3d(0.0, 0.0, command.yaw_rate) - state.angular_velocity;
    wrench.tail<3>() = attitude_inertia_ * (kAttitudeKp * rot_err + kAttitudeKd * w_err);
    // Yaw: the commanded rate, tracked more firmly than the posture damps.
    wrench[5] += attitude_inertia_ * (kYawKd - kAttitudeKd) * w_err.z();
    // The stance feet share it inside friction pyramids about the ground's
    // normal under each (perceptive; blind: the vertical), wide enough for
    // the slope's own share of the weight.
    std::array<StanceContact, kLegs> contacts;
    std::array<Eigen::Vector3d, kLegs> forces;
    int c = 0;
    for (int leg = 0; leg < kLegs; ++leg) {
      if (!stance_[leg]) continue;
      StanceContact& contact = contacts[c++];
      contact.offset = foot[leg] - state.position;
      contact.normal = Eigen::Vector3d::UnitZ();
      if (perceptive && terrain_->Clearance(foot[leg].head<2>()) >= rule_.min_clearance)
        contact.normal = terrain_->Normal(foot[leg].head<2>());
      const Eigen::Vector3d& n = contact.normal;
      const double slope_ratio = std::sqrt(std::max(0.0, 1.0 - n.z() * n.z())) / n.z();
      contact.friction = std::max(kFrictionMargin, std::min(0.9, slope_ratio + 0.1));
    }
    DistributeStanceForces(wrench, contacts.data(), c, foot_reach_, forces.data());
    c = 0;
    for (int leg = 0; leg < kLegs; ++leg)
      if (stance_[leg]) f_foot[leg] = forces[c++];
  }

  JointVector torque;
  for (int leg = 0; leg < kLegs; ++leg) {
    const LegKinematics& k = legs_[leg];
    const Eigen::Vector3d q = state.q.segment<3>(3 * leg);
    const Eigen::Vector3d qd = state.qd.segment<3>(3 * leg);
    const Eigen::Matrix3d& jac = jacobian[leg];
    Eigen::Vector3d q_des, qd_des = Eigen::Vector3d::Zero(), tau_ff = Eigen::Vector3d::Zero();
    double kp, kd;
    if (stance_[leg]) {
      // The foot's target is where it would be, in the base frame, under a
      // base in the desired orientation at standing height and at the
      // reference position: a tilt lengthens the legs on the low side and
      // shortens them on the high side; a drift from the reference pushes back.
      const Eigen::Vector3d d = foot[leg] - base_des;
      const Eigen::Vector3d target = r_des.transpose() * d;
      q_des = q;
      k.Inverse(target, &q_des);
      const Eigen::Vector3d rel = foot[leg] - state.position;
      const Eigen::Vector3d v_foot_world = -(v_des + w_des.cross(rel));
      const Eigen::Vector3d v_foot = r.transpose() * v_foot_world;
      qd_des = JointSpeeds(jac, v_foot);
      tau_ff = -jac.transpose() * (r.transpose() * f_foot[leg]);
      kp = robot_.gains.stance_kp;
      kd = robot_.gains.stance_kd;
    } else {
      const double s = swing_phase[leg];
      // Raibert target relative to the base, in the heading frame.
      const Eigen::Vector2d& nominal = k.nominal_foot();
      const double turn = 0.5 * command.yaw_rate * stance_time;
      const Eigen::Vector2d turned = Eigen::Rotation2Dd(turn) * nominal;
      const Eigen::Vector2d v_cmd(command.forward, command.lateral);
      Eigen::Vector2d offset = (turned - nominal) + 0.5 * stance_time * v_cmd +
                               options_.raibert_gain * (v_heading.head<2>() - v_cmd);
      if (offset.norm() > kMaxStepOffset) offset *= kMaxStepOffset / offset.norm();
      // Feet go straight below the hips, also under a tilted posture: the
      // centre of mass stays over the middle of the support on a slope.
      const Eigen::Vector3d nominal_3d(nominal.x(), nominal.y(), 0.0);
      const Eigen::Vector2d posture_shift = ((r_des - heading) * nominal_3d).head<2>();
      const Eigen::Vector2d hip_spot =
          state.position.head<2>() + posture_shift + heading.topLeftCorner<2, 2>() * nominal;
      Eigen::Vector2d target_xy = hip_spot + heading.topLeftCorner<2, 2>() * offset;
      // Lift first, move across high, set down last: a foot crossing an edge
      // does so near the apex. Vertically: rise to liftoff + swing height in
      // the first 30 %, hold, descend to touchdown in the last 30 %.
      // Blind: aim a little below the mean foothold: a step up is found early
      // (contact), a small step down is still reached.
      double z_end = ground_at(target_xy) + foot_radius_[leg] - options_.touchdown_depth;
      double z_apex = std::max(liftoff_[leg].z(), z_end) + options_.swing_height;
      double h_begin = 0.05, h_end = 0.9;
      if (perceptive) {
        // Across a hole (ground more than max_drop below the lift-off, or
        // none, where the nominal spot will be at touchdown), the foothold is
        // chosen there from the start of the swing: chosen where the spot is
        // now (the hip moves on at the commanded velocity), the foot would
        // switch to the far side of a trench halfway across and lag behind.
        // Elsewhere the foothold follows the spot (shorter steps down stairs).
        const Eigen::Vector2d ahead = v_cmd_world.head<2>() * ((1.0 - s) * swing_time);
        if (!across_hole_[leg]) {
          const double h = terrain_->Height(target_xy + ahead);
          across_hole_[leg] =
              std::isnan(h) || h < liftoff_[leg].z() - foot_radius_[leg] - rule_.max_drop;
        }
        const Eigen::Vector2d shift = across_hole_[leg] ? ahead : Eigen::Vector2d::Zero();
        PerceptiveSwing(leg, s, target_xy + shift, hip_spot + shift, &target_xy, &z_end, &z_apex,
                        &h_begin, &h_end);
      }
      const auto path = [&](double u) {
        const double s_h = SwingAcross(u, h_begin, h_end);
        Eigen::Vector3d p;
        p.head<2>() = (1.0 - s_h) * liftoff_[leg].head<2>() + s_h * target_xy;
        p.z() = SwingHeight(u, liftoff_[leg].z(), z_apex, z_end, swing_time);
        return p;
      };
      Eigen::Vector3d p = path(s);
      // Along the path at the swing's pace; a late foot keeps reaching down.
      constexpr double kDu = 1e-3;
      Eigen::Vector3d p_dot =
          s < 1.0 ? Eigen::Vector3d((path(std::min(1.0, s + kDu)) - p) / (kDu * swing_time))
                  : Eigen::Vector3d(0.0, 0.0, -kReachSpeed);
      if (s >= 1.0) p.z() -= kReachSpeed * late_[leg];
      q_des = q;
      k.Inverse(r.transpose() * (p - state.position), &q_des);
      // Joint speeds that carry the foot along the path, the base's motion removed.
      const Eigen::Vector3d rel = p - state.position;
      const Eigen::Vector3d v_rel =
          r.transpose() * (p_dot - state.linear_velocity - state.angular_velocity.cross(rel));
      qd_des = JointSpeeds(jac, v_rel);
      kp = robot_.gains.swing_kp;
      kd = robot_.gains.swing_kd;
    }
    for (int j = 0; j < 3; ++j) {
      const int i = 3 * leg + j;
      const double qt = std::clamp(q_des[j], lower_[i], upper_[i]);
      double t = kp * (qt - q[j]) + kd * (qd_des[j] - qd[j]) + tau_ff[j];
      // A drive at its speed limit cannot drive faster, only brake.
      if (std::abs(qd[j]) >= velocity_limit_[i] && t * qd[j] > 0.0) t = 0.0;
      torque[i] = std::clamp(t, -torque_limit_[i], torque_limit_[i]);
    }
  }
  return torque;
}

}  // namespace stride::datagen
