#pragma once

// The robot description (DESIGN.md, "Robot and labels"): one YAML file read by
// both the simulation and the planner. The robot's body (links, masses,
// inertias, joint axes, limits and collision geometry) is a URDF the YAML
// points at; datagen parses it (datagen/robot_model.h). The YAML adds only
// what a URDF lacks: which links are the four feet, a standing pose, foot
// friction, the drive model, the joint PD gains, command limits and the
// planner's reachability boxes (ArtPlanner, "Reachability").
// Frames: the base frame is the URDF's root link frame, x forward, y left,
// z up. SI units throughout.

#include <Eigen/Core>
#include <array>
#include <string>

namespace stride {

class Config;

/// An axis-aligned box in the base frame.
struct BoxDescription {
  Eigen::Vector3d center{Eigen::Vector3d::Zero()};  ///< m, base frame
  Eigen::Vector3d size{Eigen::Vector3d::Ones()};    ///< m, full edge lengths, > 0
};

/// One leg: a chain of three revolute joints from the base to `foot_link`.
struct LegDescription {
  std::string name;       ///< e.g. "LF"
  std::string foot_link;  ///< URDF link whose sphere collider is the foot
  /// rad, the leg's joints (hip abduction, hip flexion, knee) in a standing
  /// posture: it picks the knee's bending direction and the nominal foothold
  /// (the foot's horizontal position there).
  Eigen::Vector3d stand_joints{Eigen::Vector3d::Zero()};
};

/// What turns a commanded joint torque into the torque the joint gets.
struct DriveModel {
  /// rad/s: the torque available in the direction of motion falls linearly
  /// from the URDF's effort limit at rest to zero at this speed. Braking
  /// always has the full effort limit.
  double no_load_speed{15.0};
  /// kg·m², the motor rotor's inertia seen through the gearbox (rotor
  /// inertia × ratio²), added to the moving link's inertia about the joint
  /// axis. An approximation: Bullet's multibody has no armature term.
  double rotor_inertia{0.01};
};

/// Joint PD gains of the locomotion controller.
struct JointGains {
  double stance_kp{600.0};  ///< N·m/rad
  double stance_kd{20.0};   ///< N·m·s/rad
  double swing_kp{300.0};   ///< N·m/rad
  double swing_kd{8.0};     ///< N·m·s/rad
};

struct RobotDescription {
  static constexpr int kLegs = 4;
  static constexpr int kJointsPerLeg = 3;
  static constexpr int kJoints = kLegs * kJointsPerLeg;

  std::string name{"robot"};
  std::string source;  ///< the file it was read from, for messages
  std::string urdf;    ///< path of the URDF (resolved against the YAML's folder)

  /// Legs in URDF joint order of the simulation; trot pairs are the diagonals.
  std::array<LegDescription, kLegs> legs;
  double foot_friction{0.8};  ///< Coulomb coefficient of the feet against terrain
  DriveModel drive;
  JointGains gains;

  double standing_height{0.52};  ///< m, base frame origin above flat ground when standing
  double max_speed{0.6};         ///< m/s, horizontal command limit
  double max_yaw_rate{0.8};      ///< rad/s, yaw-rate command limit

  // Planner's reachability abstraction (ArtPlanner, "Reachability").
  BoxDescription torso_box;
  std::array<BoxDescription, kLegs> foot_boxes;
};

/// Reads a robot file (configs/robots/*.yaml). Checks the YAML only; the
/// URDF is read where the body is needed (datagen::LoadRobotModel).
/// @throws InputError naming the file and key on a missing or unknown key,
///         a value out of range, duplicate leg names or a missing URDF file.
RobotDescription LoadRobot(const std::string& path);

/// Same, from an already parsed config (its source names it in messages;
/// a relative `urdf` is resolved against the source's folder).
RobotDescription ParseRobot(const Config& config);

}  // namespace stride
