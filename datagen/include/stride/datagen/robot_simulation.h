#pragma once

// A Bullet world holding one terrain (a HeightMap as a height field) and one
// quadruped (a btMultiBody built from its URDF, datagen/robot_model.h). Bullet
// stays behind this interface: nothing here includes a Bullet header.
//
// Every URDF collision shape of every body collides with the terrain; the
// robot does not collide with itself. A map with a `ceiling` layer (the
// underside of an overhang above each cell, NaN where open) adds the
// overhangs: static boxes hanging from those heights over the cell squares
// (1 m thick; their tops are not modelled). Touching them counts as touching
// the terrain (a base contact is a fall). Joints are driven by the torques the
// caller commands each step, through the drive model: hard effort and
// velocity limits from the URDF and a linear torque-speed envelope (see
// DriveModel in core/robot.h). Joint position limits are the controller's
// job (the simulated joints have none).
//
// One world per thread; a world is not thread-safe. Identical calls give
// bit-identical results (Reset clears every cached contact).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>

#include "stride/core/robot.h"
#include "stride/datagen/robot_model.h"
#include "stride/terrain/height_map.h"

namespace stride::datagen {

using JointVector = Eigen::Matrix<double, RobotDescription::kJoints, 1>;

/// What the simulation measures after a step (world frame unless stated).
struct RobotState {
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};               ///< base centre, m
  Eigen::Quaterniond orientation{Eigen::Quaterniond::Identity()};  ///< base to world
  Eigen::Vector3d linear_velocity{Eigen::Vector3d::Zero()};        ///< m/s
  Eigen::Vector3d angular_velocity{Eigen::Vector3d::Zero()};       ///< rad/s
  JointVector q{JointVector::Zero()};   ///< rad, leg-major: LF HAA, LF HFE, LF KFE, RF HAA, ...
  JointVector qd{JointVector::Zero()};  ///< rad/s
  /// N·m, the torque the drives applied over the last step (after the drive model).
  JointVector torque{JointVector::Zero()};
  std::array<bool, RobotDescription::kLegs> foot_contact{};  ///< foot sphere touches terrain
  /// Some other part of the leg (hip, thigh, shank, foot adapter) touches terrain.
  std::array<bool, RobotDescription::kLegs> leg_contact{};
  bool base_contact{false};  ///< a collision shape of the base touches terrain
};

class RobotSimulation {
 public:
  struct Options {
    /// s; 1/400 is the usual rate for legged robots with stiff joint PD; at
    /// 1/200 the explicit PD of the light shank starts to ring. Range (0, 0.02].
    double time_step{1.0 / 400.0};
    /// Constraint solver iterations; contacts of four feet converge in a few,
    /// each costs time. Range [1, 100].
    int solver_iterations{10};
    /// m, collision margin of the robot's shapes; small so a box is the box. (0, 0.05].
    double margin{0.002};
    /// Bullet's own height-field query instead of HeightFieldShape's fast one
    /// (datagen/src/height_field_shape.h): the same contacts bit for bit, only
    /// slower. Not a config key: the peer `stride bench datagen` measures
    /// against.
    bool bullet_height_field{false};
    /// @throws InputError naming the field and its bound.
    void Validate() const;
  };

  /// Builds the world. The terrain cells are the height-field vertices;
  /// unknown (NaN) cells become the lowest known height.
  /// @throws InputError if options are invalid or the map has no known cell.
  RobotSimulation(const terrain::HeightMap& map, const RobotDescription& robot,
                  const RobotModel& model, const Options& options);
  RobotSimulation(const terrain::HeightMap& map, const RobotDescription& robot,
                  const RobotModel& model)
      : RobotSimulation(map, robot, model, Options{}) {}
  ~RobotSimulation();
  RobotSimulation(const RobotSimulation&) = delete;
  RobotSimulation& operator=(const RobotSimulation&) = delete;

  /// Places the base frame at `position` with `orientation`, joints at `q`,
  /// all velocities zero, no contacts remembered.
  void Reset(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation,
             const JointVector& q);
  /// Same with yaw only (roll = pitch = 0).
  void Reset(const Eigen::Vector3d& position, double yaw, const JointVector& q);
  /// Coulomb friction coefficient of the feet (the terrain's is 1; Bullet
  /// multiplies the two). Range [0, 10].
  void SetFootFriction(double friction);
  /// Applies joint torques (N·m, commanded: the drive model limits them) and
  /// a force on the base's centre of mass (N, world) for one time step, then steps.
  void Step(const JointVector& torque, const Eigen::Vector3d& base_force) noexcept;

  const RobotState& state() const { return state_; }
  double time_step() const { return options_.time_step; }
  /// Steps taken since construction.
  std::int64_t steps() const { return steps_; }
  /// Foot sphere centres in the world frame, as Bullet places the colliders.
  std::array<Eigen::Vector3d, RobotDescription::kLegs> FootColliderPositions() const;
  /// Height of the terrain surface hit by a vertical ray at (x, y), or
  /// nullopt when the ray misses it.
  std::optional<double> CastRayDown(const Eigen::Vector2d& xy) const;

 private:
  struct Bullet;
  void ReadState() noexcept;

  Options options_;
  JointVector effort_, velocity_limit_;  // N·m, rad/s
  double no_load_speed_{0.0};
  std::unique_ptr<Bullet> bullet_;
  RobotState state_;
  std::int64_t steps_{0};
};

}  // namespace stride::datagen
