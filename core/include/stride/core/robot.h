#pragma once

// The robot description (DESIGN.md, "Layout"): one YAML file read by both the
// simulation (links, joints, masses, limits, foot friction) and the planner
// (the reachability abstraction: a torso box and four foot boxes).
//
// Model: a base box and four identical 3-joint legs. Each leg hangs from its
// hip pivot (the hip abduction/adduction joint, HAA, axis +x of the base);
// a short hip link reaches sideways to the hip flexion joint (HFE, axis +y),
// the thigh hangs down to the knee (KFE, axis +y), the shank down to the
// centre of a spherical foot. All joint angles are 0 with the leg straight
// down; positive HFE swings the foot backwards; knees bend backwards (KFE < 0).
// Frames: base frame at the base box centre (= base centre of mass), x
// forward, y left, z up. SI units throughout.

#include <Eigen/Core>
#include <array>
#include <string>

namespace stride {

class Config;

/// A link approximated by a solid cylinder (inertia) of `length` and `radius`.
struct LinkDescription {
  double mass{1.0};     ///< kg, > 0
  double length{0.1};   ///< m, > 0, pivot to next pivot
  double radius{0.03};  ///< m, > 0
};

/// Limits of one revolute joint.
struct JointDescription {
  double lower{-1.0};     ///< rad, < upper
  double upper{1.0};      ///< rad
  double velocity{10.0};  ///< rad/s, > 0
  double torque{80.0};    ///< N·m, > 0
};

/// An axis-aligned box in the base frame.
struct BoxDescription {
  Eigen::Vector3d center{Eigen::Vector3d::Zero()};  ///< m, base frame
  Eigen::Vector3d size{Eigen::Vector3d::Ones()};    ///< m, full edge lengths, > 0
};

/// Where one leg is attached.
struct LegPlacement {
  std::string name;                                       ///< e.g. "LF"
  Eigen::Vector3d hip_position{Eigen::Vector3d::Zero()};  ///< HAA pivot, base frame, m
  /// +1 for a left leg (hip y > 0), -1 for a right one: the hip link points outwards.
  double side() const { return hip_position.y() > 0.0 ? 1.0 : -1.0; }
  bool front() const { return hip_position.x() > 0.0; }
};

struct RobotDescription {
  static constexpr int kLegs = 4;
  static constexpr int kJointsPerLeg = 3;
  static constexpr int kJoints = kLegs * kJointsPerLeg;

  std::string name{"robot"};
  std::string source;  ///< the file it was read from, for messages

  double base_mass{30.0};                    ///< kg
  Eigen::Vector3d base_size{0.6, 0.3, 0.2};  ///< m, box edge lengths; also the base collider

  LinkDescription hip;        ///< HAA pivot to HFE pivot, sideways
  LinkDescription thigh;      ///< HFE to KFE
  LinkDescription shank;      ///< KFE to foot centre (mass includes the foot)
  double foot_radius{0.03};   ///< m
  double foot_friction{0.8};  ///< Coulomb coefficient of the foot against terrain
  JointDescription haa, hfe, kfe;

  /// Legs in order; trot pairs are the diagonals (front-left with hind-right).
  std::array<LegPlacement, kLegs> legs;

  double standing_height{0.5};  ///< m, base centre above the ground when standing
  double max_speed{0.6};        ///< m/s, horizontal command limit
  double max_yaw_rate{0.8};     ///< rad/s, yaw-rate command limit

  // Planner's reachability abstraction (ArtPlanner, "Reachability").
  BoxDescription torso_box;
  std::array<BoxDescription, kLegs> foot_boxes;

  double TotalMass() const { return base_mass + kLegs * (hip.mass + thigh.mass + shank.mass); }
  /// The joint limits of joint `j` in 0..2 (HAA, HFE, KFE).
  const JointDescription& joint(int j) const { return j == 0 ? haa : (j == 1 ? hfe : kfe); }
};

/// Reads a robot file (configs/robots/*.yaml).
/// @throws InputError naming the file and key on a missing or unknown key, a
///         non-positive mass or length, reversed joint limits, legs that are
///         not four distinct hips in the four quadrants of the base, or a
///         standing height the legs cannot reach.
RobotDescription LoadRobot(const std::string& path);

/// Same, from an already parsed config (its source names it in messages).
RobotDescription ParseRobot(const Config& config);

}  // namespace stride
