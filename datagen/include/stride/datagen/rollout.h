#pragma once

// Trials and labels (DESIGN.md, "Robot and labels"; paper, "Learned Motion
// Cost"): the robot is placed standing on the terrain at the start pose
// (base on the plane under its footprint, feet on the surface), settles (a
// fall or slide then is an invalid spawn, not a label), then is commanded
// naively towards the goal (velocity towards the goal in the base frame, yaw
// rate towards the goal yaw, saturated at the robot's limits) while about one
// push per trial hits its base. Success is a settled arrival; stuck is no
// progress over a trailing window. K trials with independent random streams
// give the labels: time and energy averaged over successes, risk = failures / K.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "stride/core/angle.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/datagen/leg_kinematics.h"
#include "stride/datagen/robot_model.h"
#include "stride/datagen/robot_simulation.h"
#include "stride/datagen/trot_controller.h"
#include "stride/terrain/height_map.h"

namespace stride {
class Config;
}

namespace stride::datagen {

/// A planar pose in the map frame: x, y (m), yaw (rad).
struct Pose2 {
  double x{0.0};
  double y{0.0};
  double yaw{0.0};
};

/// The dataset's outcome codes (DESIGN.md, "Dataset": outcome uint8).
enum class TrialOutcome : std::uint8_t { kSuccess = 0, kFall = 1, kTimeout = 2, kStuck = 3 };
/// "success", "fall", "timeout", "stuck".
const char* OutcomeName(TrialOutcome outcome);

struct RolloutOptions {
  RobotSimulation::Options simulation;
  TrotController::Options controller;

  /// Naive goal-directed command.
  struct Command {
    /// 1/s, velocity per metre of goal distance, then saturated. (0, 20]
    double position_gain{1.5};
    /// 1/s, yaw rate per radian of yaw error, then saturated. (0, 20]
    double yaw_gain{1.5};
  } command;

  struct Trial {
    /// m, success radius around the goal. (0, 1]
    double position_tolerance{0.1};
    /// rad, success yaw band. (0, pi]
    double yaw_tolerance{0.2};
    /// Time limit = base + distance / (f * max_speed) + |turn| / (f * max_yaw_rate)
    /// + push_allowance per push, with base in s, [0, 600], f in (0, 1] the
    /// fraction of top speed it allows, push_allowance in s, [0, 60].
    double time_limit_base{3.0};
    double time_limit_speed_fraction{0.4};
    double push_allowance{2.0};
    /// Stuck: over the trailing `stuck_time` s (0, 600], the progress measure
    /// (distance + turn_radius * |yaw error|) never fell by `stuck_progress`
    /// m, (0, 1]. Walking back after a push is progress.
    double stuck_time{3.0};
    double stuck_progress{0.05};
    /// m, weighs yaw error against distance in the progress measure. [0, 5]
    double turn_radius{0.3};
    /// rad, base tilt (from the terrain plane's normal) beyond which the
    /// robot has fallen. (0, pi/2]
    double fall_angle{0.8};
    /// A settled arrival (success): within the tolerances, tilt below
    /// `arrival_tilt` rad (0, pi/2], horizontal base speed below
    /// `arrival_speed` m/s (0, 10], at least `arrival_feet` feet in contact
    /// [1, 4], all held for `arrival_hold` s [0, 10].
    double arrival_tilt{std::numbers::pi / 9.0};  // 20 deg
    double arrival_speed{0.3};
    int arrival_feet{3};
    double arrival_hold{0.5};
    /// s standing at the start before the clock starts. [0, 10]
    double settle_time{0.5};
    /// m, feet above the ground under them at spawn. [0, 0.1]
    double spawn_clearance{0.005};
    /// m, a base that moves more than this horizontally while settling (or
    /// falls) makes the spawn invalid, not the trial a failure. (0, 1]
    double spawn_slide{0.05};
    /// Per-trial foot friction = robot foot_friction x a factor drawn from
    /// this range, [0, 10]; 0.6-1.25 of 0.8 spans wet rock to dry concrete.
    std::array<double, 2> friction_scale{0.6, 1.25};
  } trial;

  /// Pushes: disturbances, not dice. A trial gets a Poisson number of pushes
  /// with mean `mean_count` [0, 5] (at most 5), whatever its length, each at
  /// a time uniform in the expected trial duration (distance / (f max_speed)
  /// + |turn| / (f max_yaw_rate) with f = `expected_speed_fraction` (0, 1],
  /// at least 0.5 s), in a uniform horizontal direction, changing the base
  /// velocity by `delta_v` m/s (impulse / robot mass, range within [0, 1])
  /// over `duration` s (range within [0.01, 1]).
  struct Pushes {
    bool enabled{true};
    double mean_count{1.0};
    double expected_speed_fraction{0.5};
    std::array<double, 2> delta_v{0.2, 1.0};
    std::array<double, 2> duration{0.1, 0.2};
  } pushes;

  /// Reads configs/rollout.yaml-style keys over the defaults; unknown keys are errors.
  /// @throws InputError naming the file and key.
  static RolloutOptions FromConfig(const Config& config);
  static RolloutOptions LoadFile(const std::string& path);
  /// @throws InputError naming the bad field.
  void Validate() const;
};

/// The robot's state when a trial ended (what the settled-arrival rule judged).
struct EndState {
  double tilt{0.0};   ///< rad, base z axis from the vertical or the terrain plane's normal
                      ///< (RolloutRunner::Tilt)
  double speed{0.0};  ///< m/s, horizontal base speed
  int feet_in_contact{0};
};

struct TrialResult {
  /// The robot fell or slid while settling at the start, before the clock
  /// started: the start pose is unusable, not the motion. Such a trial has no
  /// outcome; a dataset redraws the sample.
  bool invalid_spawn{false};
  TrialOutcome outcome{TrialOutcome::kTimeout};
  EndState end;
  double time{0.0};             ///< s of walking until the trial ended (to the goal for a success)
  double energy{0.0};           ///< J, ∫ Σ_joints |τ·q̇| dt over the walk
  double friction{0.0};         ///< foot friction coefficient drawn for this trial
  int pushes{0};                ///< pushes that started
  double max_joint_speed{0.0};  ///< rad/s, the fastest any joint turned
  double settle_slide{0.0};     ///< m, horizontal base motion while settling
  /// m, horizontal distance the base travelled over the walk (to the goal for a success)
  double distance{0.0};
  /// Physics steps of the walk in which a link other than a foot (base, hip,
  /// thigh, shank) touched the terrain: collisions the feet did not make.
  std::int64_t body_contact_steps{0};
  std::int64_t steps{0};        ///< physics steps, settling included
  double controller_time{0.0};  ///< s of wall time the controller took over the walk
  double physics_time{0.0};     ///< s of wall time in physics steps, settling included
  /// Base x, y, yaw every 0.05 s (only when recording paths).
  std::vector<std::array<float, 3>> path;
  /// Every swing of the walk: lift-off and touchdown (only when recording paths).
  std::vector<TrotController::Step> footsteps;
};

struct Labels {
  double time{0.0};    ///< s, mean over successes; NaN without success
  double energy{0.0};  ///< J, mean over successes; NaN without success
  double risk{1.0};    ///< failures / trials
  int n_success{0};
};
/// @pre !trials.empty()
Labels ComputeLabels(const std::vector<TrialResult>& trials);

struct RolloutResult {
  /// A trial's spawn was invalid (TrialResult::invalid_spawn). Unless asked
  /// to go on, the run stopped there: `trials` ends with that trial and
  /// `labels` mean nothing. Gone on, invalid spawns are falls in `labels`.
  bool invalid_spawn{false};
  std::vector<TrialResult> trials;
  Labels labels;
  std::int64_t steps{0};
  double sim_time{0.0};   ///< s simulated, settling included
  double wall_time{0.0};  ///< s
};

/// Steers a walk (RolloutRunner::Walk): the command each control step while
/// the robot walks, and the progress measure the stuck rule watches. A trial
/// steers naively towards its goal (GoalSteering); a path follower steers
/// along a path (path_follower.h). Standing at the goal is the runner's.
class Steering {
 public:
  struct Output {
    BodyCommand command;  ///< heading frame, saturated at the robot's limits
    /// m, what must keep falling for the walk not to be stuck: the distance
    /// left plus turn_radius times the yaw error left.
    double progress{0.0};
  };
  virtual ~Steering() = default;
  /// Called once per control step with the base's planar position and yaw
  /// (map frame).
  virtual Output Steer(const Eigen::Vector2d& position, double yaw) = 0;
};

/// The naive goal-directed command (paper): velocity towards `target` in the
/// heading frame (gain x error), yaw rate towards its yaw, saturated at
/// `max_speed` and the robot's yaw rate.
BodyCommand GoalDirectedCommand(const Eigen::Vector2d& position, double yaw, const Pose2& target,
                                const RolloutOptions::Command& gains, double max_speed,
                                double max_yaw_rate);

/// What a trial steers by: GoalDirectedCommand to the goal; progress is the
/// distance to the goal plus turn_radius x |yaw error|.
class GoalSteering final : public Steering {
 public:
  GoalSteering(const Pose2& goal, const RolloutOptions& options, const RobotDescription& robot);
  Output Steer(const Eigen::Vector2d& position, double yaw) override;

 private:
  Pose2 goal_;
  RolloutOptions::Command gains_;
  double turn_radius_, max_speed_, max_yaw_rate_;
};

/// Runs trials on one map with one robot; owns one Bullet world (not thread-safe;
/// one runner per thread). The map must outlive the runner.
class RolloutRunner {
 public:
  /// Reads the robot's URDF (LoadRobotModel).
  /// @throws InputError on invalid options or a map without known cells.
  RolloutRunner(const terrain::HeightMap& map, const RobotDescription& robot,
                const RolloutOptions& options);
  /// With the robot's body already read (a job making many runners reads it once).
  RolloutRunner(const terrain::HeightMap& map, const RobotDescription& robot,
                const RobotModel& model, const RolloutOptions& options);

  /// @throws InputError if start or goal is off the map or on unknown cells,
  ///         or the start puts the robot's body inside the terrain.
  void CheckPoses(const Pose2& start, const Pose2& goal) const;
  /// The standing part of CheckPoses for any pose, named `what` in the
  /// message: the base's footprint on known cells and clear of the terrain,
  /// every nominal foot on a known cell.
  /// @throws InputError naming `what` and the pose.
  void CheckStandingPose(const Pose2& pose, const char* what) const;

  /// One trial; all its randomness (friction, pushes) comes from `rng`.
  /// @pre CheckPoses(start, goal) passed.
  TrialResult RunTrial(const Pose2& start, const Pose2& goal, RandomStream rng,
                       bool record_path = false);

  /// What a trial is, steered by `steering`: spawn and settle at `start`,
  /// friction and pushes drawn from `rng` as in a trial (pushes spread over
  /// ExpectedDuration(distance, turn)), then walk until a settled arrival at
  /// `goal`, a fall, stuck (by the steering's progress) or
  /// TimeLimit(distance, turn, pushes). `distance` (m) and `turn` (rad) are
  /// what the motion covers: for a trial the straight line and the yaw change.
  /// @pre CheckPoses(start, goal) passed.
  TrialResult Walk(const Pose2& start, const Pose2& goal, double distance, double turn,
                   Steering& steering, RandomStream rng, bool record_path = false);

  /// `trials` trials, trial k drawing from base.Fork(k); checks the poses first.
  /// `progress` (may be empty) is called after each trial with the number done.
  /// The run stops at the first invalid spawn unless `through_invalid_spawns`.
  RolloutResult Run(const Pose2& start, const Pose2& goal, int trials, const RandomStream& base,
                    bool record_paths = false, const std::function<void(int)>& progress = {},
                    bool through_invalid_spawns = false);

  /// The time limit for a motion from start to goal with `pushes` pushes, s.
  double TimeLimit(const Pose2& start, const Pose2& goal, int pushes = 0) const;
  /// The same for a motion of `distance` m and `turn` rad.
  double TimeLimit(double distance, double turn, int pushes = 0) const;
  /// The duration pushes are spread over, s.
  double ExpectedDuration(const Pose2& start, const Pose2& goal) const;
  double ExpectedDuration(double distance, double turn) const;
  /// The ground plane z = c0 + c1 (x - cx) + c2 (y - cy) fitted to the map
  /// under the base centre (cx, cy) and the four nominal feet at heading `yaw`.
  Eigen::Vector3d TerrainPlane(const Eigen::Vector2d& centre, double yaw) const;
  /// rad, the smaller of the base z axis's angles to the vertical and to the
  /// normal of the terrain plane under it: what the fall and settled-arrival
  /// rules judge, so that standing square on a 37 deg slope is upright, and
  /// so is standing level over a trench or a step (where the plane through
  /// the ground under the nominal feet leans into the hole).
  double Tilt(const RobotState& state) const;
  /// The standing pose at `start`: base frame on the plane fitted under the
  /// footprint, at standing height along its normal, feet on the surface.
  void SpawnPose(const Pose2& start, Eigen::Vector3d* position, Eigen::Quaterniond* orientation,
                 JointVector* q) const;

  const RobotSimulation& simulation() const { return simulation_; }
  const RobotModel& model() const { return model_; }
  const RobotDescription& robot() const { return robot_; }
  const RolloutOptions& options() const { return options_; }

 private:
  const terrain::HeightMap& map_;
  RobotDescription robot_;
  RolloutOptions options_;
  RobotModel model_;
  std::array<LegKinematics, RobotDescription::kLegs> legs_;
  RobotSimulation simulation_;
  // What a perceptive controller reads of map_; built only for one.
  std::optional<TerrainPerception> perception_;
  TrotController controller_;
};

using ::stride::WrapAngle;

}  // namespace stride::datagen
