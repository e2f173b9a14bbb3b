#include "stride/datagen/trot_controller.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "plane_fit.h"
#include "stride/core/config.h"
#include "stride/core/error.h"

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
// Top sideways speed as a fraction of the top forward speed.
constexpr double kLateralFraction = 0.6;
// Largest distance of the stance reference position from the base, m.
constexpr double kMaxReferenceLag = 0.05;

double SmoothStep(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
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
  mass_ = model.TotalMass();
  for (const LegKinematics& k : legs_) foot_reach_ = std::max(foot_reach_, k.nominal_foot().norm());
  attitude_inertia_ = mass_ * foot_reach_ * foot_reach_;
  stance_.fill(true);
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
  reference_ = state.position.head<2>();
  const Eigen::Matrix3d r = state.orientation.toRotationMatrix();
  up_reference_ = r.col(2);
  for (int leg = 0; leg < kLegs; ++leg) {
    const Eigen::Vector3d foot =
        state.position + r * legs_[leg].Forward(state.q.segment<3>(3 * leg));
    liftoff_[leg] = touchdown_[leg] = foot;
  }
}

JointVector TrotController::Compute(const RobotState& state, const BodyCommand& command_in,
                                    double dt, bool walk) noexcept {
  // What the legs can do: the stance feet move against the base at the
  // commanded velocity plus the turn's speed at the feet; beyond the robot's
  // top speed both are scaled down together (the gait's speed limit, not the
  // command's).
  BodyCommand command = command_in;
  {
    // Side steps are slower than forward ones (legs swing inwards): the
    // velocity stays inside an ellipse of max_speed forward and
    // kLateralFraction of it sideways.
    const double ellipse = std::hypot(command.forward / robot_.max_speed,
                                      command.lateral / (kLateralFraction * robot_.max_speed));
    if (ellipse > 1.0) {
      command.forward /= ellipse;
      command.lateral /= ellipse;
    }
    const double foot_speed =
        std::hypot(command.forward, command.lateral) + std::abs(command.yaw_rate) * foot_reach_;
    if (foot_speed > robot_.max_speed) {
      const double scale = robot_.max_speed / foot_speed;
      command.forward *= scale;
      command.lateral *= scale;
      command.yaw_rate *= scale;
    }
  }
  const Eigen::Matrix3d r = state.orientation.toRotationMatrix();
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  const Eigen::Matrix3d heading =
      Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // The desired base orientation: its z axis the one held since Reset (a
  // direction in the world, so turning on a slope keeps square to it), its
  // x axis the current heading. rot_err: the rotation (world, small-angle)
  // that takes the base's z axis there.
  Eigen::Matrix3d r_des;
  {
    const Eigen::Vector3d& z = up_reference_;
    const Eigen::Vector3d x = (heading.col(0) - heading.col(0).dot(z) * z).normalized();
    r_des << x, z.cross(x), z;
  }
  const Eigen::Vector3d rot_err = r.col(2).cross(up_reference_);

  std::array<Eigen::Vector3d, kLegs> foot;
  for (int leg = 0; leg < kLegs; ++leg)
    foot[leg] = state.position + r * legs_[leg].Forward(state.q.segment<3>(3 * leg));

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
    } else if (!stance_[leg] && swing_phase[leg] >= 0.5 && state.foot_contact[leg]) {
      stance_[leg] = true;  // early touchdown
    }
    if (stance_[leg]) touchdown_[leg] = foot[leg];
  }
  if (clock_runs) clock_ += dt;

  int stance_count = 0;
  double ground_feet = 0.0;  // mean foot-centre height of the last footholds
  for (int leg = 0; leg < kLegs; ++leg) {
    stance_count += stance_[leg] ? 1 : 0;
    ground_feet += (touchdown_[leg].z() - foot_radius_[leg]) / kLegs;
  }
  // The ground as the plane through the last footholds (what a blind robot
  // knows of the terrain): z = plane[0] + plane[1] x + plane[2] y.
  PlaneFit footholds;
  for (int leg = 0; leg < kLegs; ++leg)
    footholds.Add(touchdown_[leg].head<2>(), touchdown_[leg].z() - foot_radius_[leg]);
  const Eigen::Vector3d plane = footholds.Solve({ground_feet, 0.0, 0.0});
  const auto ground_at = [&](const Eigen::Vector2d& xy) {
    return plane[0] + plane[1] * xy.x() + plane[2] * xy.y();
  };
  // ground_feet: mean ground height under the last footholds; the base
  // stands at standing height above it, legs vertical.
  const double base_z_des = ground_feet + robot_.standing_height;

  // Desired base motion in the world frame.
  const Eigen::Vector3d v_cmd_world =
      heading * Eigen::Vector3d(command.forward, command.lateral, 0.0);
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
  // by the stance feet in the least-squares sense, each kept inside a
  // friction cone so that it does not ask a foot to slip.
  std::array<Eigen::Vector3d, kLegs> f_foot{};
  if (stance_count > 0) {
    const double g = 9.81;
    Eigen::Matrix<double, 6, 1> wrench;
    const Eigen::Vector3d p_err = base_des - state.position;
    const Eigen::Vector3d v_err(v_cmd_world.x() - state.linear_velocity.x(),
                                v_cmd_world.y() - state.linear_velocity.y(),
                                -state.linear_velocity.z());
    wrench.head<3>() = mass_ * Eigen::Vector3d(kBaseKpXy * p_err.x() + kBaseKdXy * v_err.x(),
                                               kBaseKpXy * p_err.y() + kBaseKdXy * v_err.y(),
                                               kBaseKpZ * p_err.z() + kBaseKdZ * v_err.z() + g);
    const Eigen::Vector3d w_err =
        Eigen::Vector3d(0.0, 0.0, command.yaw_rate) - state.angular_velocity;
    wrench.tail<3>() = attitude_inertia_ * (kAttitudeKp * rot_err + kAttitudeKd * w_err);
    // Yaw: the commanded rate, tracked more firmly than the posture damps.
    wrench[5] += attitude_inertia_ * (kYawKd - kAttitudeKd) * w_err.z();
    Eigen::Matrix<double, 6, Eigen::Dynamic> a(6, 3 * stance_count);
    int c = 0;
    for (int leg = 0; leg < kLegs; ++leg) {
      if (!stance_[leg]) continue;
      const Eigen::Vector3d rel = foot[leg] - state.position;
      Eigen::Matrix3d cross;
      cross << 0, -rel.z(), rel.y(), rel.z(), 0, -rel.x(), -rel.y(), rel.x(), 0;
      a.block<3, 3>(0, 3 * c) = Eigen::Matrix3d::Identity();
      a.block<3, 3>(3, 3 * c) = cross;
      ++c;
    }
    const Eigen::Matrix<double, 6, 6> aat =
        a * a.transpose() + 1e-4 * Eigen::Matrix<double, 6, 6>::Identity();
    const Eigen::VectorXd f = a.transpose() * aat.ldlt().solve(wrench);
    c = 0;
    for (int leg = 0; leg < kLegs; ++leg) {
      if (!stance_[leg]) continue;
      Eigen::Vector3d fi = f.segment<3>(3 * c++);
      fi.z() = std::max(fi.z(), 0.0);
      const double tangential = fi.head<2>().norm(), cap = kFrictionMargin * fi.z();
      if (tangential > cap) fi.head<2>() *= cap / tangential;
      f_foot[leg] = fi;
    }
  }

  JointVector torque;
  for (int leg = 0; leg < kLegs; ++leg) {
    const LegKinematics& k = legs_[leg];
    const Eigen::Vector3d q = state.q.segment<3>(3 * leg);
    const Eigen::Vector3d qd = state.qd.segment<3>(3 * leg);
    const Eigen::Matrix3d jac = k.Jacobian(q);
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
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(jac);
      if (lu.isInvertible()) qd_des = lu.solve(v_foot);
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
      const Eigen::Vector2d target_xy = state.position.head<2>() + posture_shift +
                                        (heading.topLeftCorner<2, 2>() * (nominal + offset));
      // Lift first, move across high, set down last: a foot crossing an edge
      // does so near the apex. Vertically: rise to liftoff + swing height in
      // the first 30 %, hold, descend to touchdown in the last 30 %.
      // Aim a little below the mean foothold: a step up is found early
      // (contact), a small step down is still reached.
      const double z_end = ground_at(target_xy) + foot_radius_[leg] - options_.touchdown_depth;
      const double z_apex = std::max(liftoff_[leg].z(), z_end) + options_.swing_height;
      const auto path = [&](double u) {
        const double s_h = SmoothStep((u - 0.05) / 0.85);
        Eigen::Vector3d p;
        p.head<2>() = (1.0 - s_h) * liftoff_[leg].head<2>() + s_h * target_xy;
        p.z() = u < 0.5 ? liftoff_[leg].z() + (z_apex - liftoff_[leg].z()) * SmoothStep(u / 0.3)
                        : z_end + (z_apex - z_end) * SmoothStep((1.0 - u) / 0.3);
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
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(jac);
      if (lu.isInvertible()) qd_des = lu.solve(v_rel);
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
