#pragma once

// The robot's body read from its URDF (urdfdom), reduced to what a 4 x 3-joint
// quadruped simulation needs: a base and, per leg, three moving bodies with
// the revolute joints between them. Links hung on fixed joints are lumped
// into the moving body they hang from (masses, centres of mass and inertias
// combined, collision shapes moved into its frame), as URDF importers do.
//
// Frames: a body's frame is the frame of the joint that moves it (URDF: the
// child link frame of that joint); the base's frame is the URDF root link's.
// Poses and vectors of a body are in its own frame. SI units.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "stride/core/robot.h"

namespace stride::datagen {

/// A URDF collision primitive (meshes are not supported).
struct CollisionShape {
  enum class Type { kBox, kCylinder, kSphere };
  Type type{Type::kSphere};
  Eigen::Isometry3d pose{Eigen::Isometry3d::Identity()};  ///< in the body frame
  Eigen::Vector3d box_size{Eigen::Vector3d::Zero()};      ///< m, full edges (box)
  double radius{0.0};                                     ///< m (cylinder, sphere)
  double length{0.0};                                     ///< m, along the shape's z (cylinder)
};

struct ModelBody {
  std::string name;  ///< the URDF link that moves (with its fixed descendants)
  double mass{0.0};  ///< kg
  Eigen::Vector3d com{Eigen::Vector3d::Zero()};  ///< centre of mass, body frame
  /// kg·m², about the centre of mass, body-frame axes.
  Eigen::Matrix3d inertia{Eigen::Matrix3d::Zero()};
  std::vector<CollisionShape> shapes;
};

struct ModelJoint {
  std::string name;
  /// Parent body frame to this joint's frame at q = 0.
  Eigen::Isometry3d origin{Eigen::Isometry3d::Identity()};
  Eigen::Vector3d axis{Eigen::Vector3d::UnitX()};  ///< unit, in the joint's frame
  double lower{0.0}, upper{0.0};                   ///< rad
  double effort{0.0};                              ///< N·m
  double velocity{0.0};                            ///< rad/s
};

struct ModelLeg {
  std::string name;
  /// Hip abduction, hip flexion, knee: joint i moves body i; body 0's parent
  /// is the base, body i's is body i - 1.
  std::array<ModelJoint, RobotDescription::kJointsPerLeg> joints;
  std::array<ModelBody, RobotDescription::kJointsPerLeg> bodies;
  Eigen::Vector3d foot{Eigen::Vector3d::Zero()};  ///< foot sphere centre, in body 2's frame
  double foot_radius{0.0};                        ///< m
  int foot_shape{0};                              ///< index of the foot sphere in bodies[2].shapes
};

struct RobotModel {
  std::string name;
  std::string source;  ///< the URDF file
  ModelBody base;
  std::array<ModelLeg, RobotDescription::kLegs> legs;
  double TotalMass() const;
};

/// Reads `robot.urdf` and finds the legs `robot.legs` names (each a chain of
/// exactly three revolute or continuous joints from the root to its foot
/// link, whose one sphere collider is the foot). Joint limits are the URDF's
/// (a continuous joint has none: +-infinity). The drive's reflected rotor
/// inertia (robot.drive.rotor_inertia) is added to each moving body about its
/// joint axis.
/// @throws InputError naming the URDF file and the link or joint on an
///         unreadable file, a mesh collider, a missing or massless link, a
///         moving joint that is not revolute, a movable joint outside the
///         four legs, a leg without three joints, a foot link without one
///         sphere, or missing effort or velocity limits.
RobotModel LoadRobotModel(const RobotDescription& robot);

}  // namespace stride::datagen
