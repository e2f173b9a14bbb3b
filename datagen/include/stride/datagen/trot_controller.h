#pragma once

// A model-based trot that follows a body velocity and yaw-rate command
// (issue 3, "Locomotion controller"), blind or perceptive (issue 13): the
// same controller on every terrain, so the cost network learns what it
// costs; ArtPlanner ships costs for both kinds.
//
//  - Gait: diagonal pairs alternate with a fixed period; a lift-off waits
//    until the other pair is down. Asked to stand, legs in the air finish
//    their swing first.
//  - Command limits of the gait: translation plus the turn's speed at the
//    feet stay within the robot's top speed, side steps within 0.6 of it.
//  - Swing legs: the foot moves from lift-off to a Raibert target (hip
//    position + v·T_stance/2 + k·(v − v_cmd)) along a curve that lifts by the
//    swing height first and sets down last, with a velocity feed-forward;
//    touchdown aims a little below the ground plane fitted through the last
//    footholds (all a blind robot knows of the terrain); a foot that touches
//    in the second half of swing stands at once (step up), one that has not
//    touched at the end keeps reaching down briefly (step down).
//  - Stance legs: a base wrench (spring-damper on the reference position,
//    height, held posture and commanded yaw rate, plus the weight) met in
//    least squares by stance forces that each stay inside a friction pyramid
//    (a small QP: each force a nonnegative mix of the pyramid's edges),
//    applied as −Jᵀ f; on top, joint PD towards the inverse kinematics of the
//    desired base pose, clamped at the torque limits; a joint at its speed
//    limit gets no torque that would speed it up further.
//  - Posture: the base z axis at Reset is held as a world direction (level on
//    flat ground, the terrain's normal where the robot was placed on a
//    slope); legs stand vertically under the hips. The heading is held by a
//    yaw reference that runs at the commanded rate.
//
// Perceptive (options.perception and SetTerrain), reading the map as a
// perceptive policy reads its height samples (TerrainPerception):
//  - Footholds: an acceptable Raibert spot is kept as it is; otherwise the
//    cheapest acceptable cell nearby (away from edges, not too steep, not a
//    hole or a wall, within the leg's reach, and for a knee that points
//    forward no step face right before the shin). On hard ground, or once moved
//    off the nominal spot, the foothold is kept late in the swing. No
//    acceptable cell: the step shrinks to nothing and the gait nearly stops.
//  - Swing: the apex clears the terrain profile under the path (and on the
//    shin's side of the foot, from the leg's kinematics) by swing_clearance;
//    with an edge on the way the foot moves across only once high enough and
//    sets down only once past; touchdown
//    aims at the map's height there; an early contact counts only near that
//    height (a stubbed toe keeps swinging).
//  - Posture: the base z axis follows the plane of the footholds (stance and
//    planned), the base height their mean ground, both smoothly; friction
//    cones lie along the ground's normal under each foot.
//  - Speed: the gait's top speed falls with the hardness of the ground ahead
//    (down to hard_speed_fraction of the robot's), and while a foot must step
//    up (ground up to 0.3 m ahead of a foot rising 0.15 m or more above it)
//    to climb_speed_fraction: a hind knee that points forward meets the next
//    riser when the hips come over a step faster than the legs climb.
//  - Every swing foot rises at most 1.2 m/s on average (a higher lift takes a
//    longer share of the swing): the joints cannot follow a faster path, and
//    a foot left behind by it catches the nose of the step it climbs.

#include <array>
#include <optional>
#include <vector>

#include "stride/core/robot.h"
#include "stride/datagen/leg_kinematics.h"
#include "stride/datagen/robot_simulation.h"
#include "stride/datagen/terrain_perception.h"

namespace stride {
class Config;
}

namespace stride::datagen {

/// Horizontal velocity in the base's heading frame and yaw rate.
struct BodyCommand {
  double forward{0.0};   ///< m/s
  double lateral{0.0};   ///< m/s, +y (left)
  double yaw_rate{0.0};  ///< rad/s
};

class TrotController {
 public:
  struct Options {
    /// s, one full gait cycle. Shorter steps react faster to pushes but cost
    /// more energy; ANYmal trots at 0.6-0.8 s cycles. Range [0.2, 2].
    double gait_period{0.6};
    /// Fraction of a cycle each foot is on the ground. 0.5 is a pure trot;
    /// a little more gives a moment of four-foot support. Range [0.5, 0.8].
    double duty_factor{0.5};
    /// m, apex of the swing foot above its straight path; clears small
    /// obstacles, larger costs time and energy. Range [0.01, 0.3].
    double swing_height{0.08};
    /// m, how far below the estimated ground the swing aims at touchdown, so
    /// a foot stepping down keeps reaching. Range [0, 0.1].
    double touchdown_depth{0.02};
    /// s, Raibert velocity-error gain of the foot target. Range [0, 0.5].
    double raibert_gain{0.1};
    /// 1/s, how fast a base height error is corrected by the stance legs'
    /// velocity targets (on top of their position targets). Range [0, 50].
    double height_gain{5.0};
    /// 1/s, same for roll and pitch. Range [0, 50].
    double attitude_gain{5.0};
    /// Perceptive (true) or blind (false). Perceptive, given the terrain
    /// (SetTerrain): footholds chosen on the map, swings over its profile,
    /// posture along the footholds' plane, friction cones along the ground's
    /// normal, slower on hard ground. Blind: the Raibert foothold, a fixed
    /// swing height, the posture held from Reset.
    bool perception{true};
    /// m, perceptive swing: the foot's lowest point clears the terrain
    /// profile between lift-off and touchdown by this. Range [0, 0.3].
    double swing_clearance{0.06};
    /// Perceptive speed: on the hardest ground ahead the gait's top speed
    /// falls to this fraction of the robot's (linearly with hardness; the
    /// naive command is unchanged). Range [0.1, 1].
    double hard_speed_fraction{0.5};
    /// Perceptive speed: while a foot must step up (the ground within 0.3 m
    /// ahead of a foot rises 0.15 m or more above it; linearly below that)
    /// the gait's top speed falls to this fraction of the robot's. Range
    /// [0.1, 1].
    double climb_speed_fraction{0.4};
    /// Reads the keys of `config` over the defaults, rejects unknown ones.
    /// @throws InputError naming the key.
    void Read(const Config& config);
    /// @throws InputError naming the field and its bound.
    void Validate() const;
  };

  /// Joint PD gains come from the robot file (robot.gains).
  TrotController(const RobotDescription& robot, const RobotModel& model, const Options& options);

  /// Starts a new gait at phase 0 from the current state (all feet stance);
  /// the base's current roll and pitch become the posture it holds (blind;
  /// the perceptive trot moves it along the footholds' plane from there).
  void Reset(const RobotState& state) noexcept;
  /// Joint torques for the next step. With `walk` false all four feet stay
  /// in stance (standing, settling) and the gait clock does not run.
  JointVector Compute(const RobotState& state, const BodyCommand& command, double dt,
                      bool walk) noexcept;

  /// The terrain a perceptive controller reads (nullptr: blind whatever
  /// options.perception says). Must outlive the controller's use of it.
  void SetTerrain(const TerrainPerception* terrain) noexcept { terrain_ = terrain; }
  bool perceptive() const { return terrain_ != nullptr && options_.perception; }

  /// One swing, from lift-off to touchdown (for pictures).
  struct Step {
    int leg{0};
    Eigen::Vector3d liftoff{Eigen::Vector3d::Zero()};    ///< world foot centre at lift-off
    Eigen::Vector3d touchdown{Eigen::Vector3d::Zero()};  ///< world foot centre at touchdown
    bool acceptable{true};  ///< perceptive: an acceptable foothold was found for it
  };
  /// Swings ended since Reset, when recording (set_record_steps).
  const std::vector<Step>& steps() const { return steps_; }
  void set_record_steps(bool record) noexcept { record_steps_ = record; }

  /// Joint angles that put every foot under its hip at standing height.
  JointVector StandingPose() const noexcept;
  /// Torque limits per joint, N·m.
  const JointVector& torque_limit() const { return torque_limit_; }
  /// Whether each leg is in stance now.
  const std::array<bool, RobotDescription::kLegs>& stance() const { return stance_; }

 private:
  static constexpr int kLegs = RobotDescription::kLegs;

  // Perceptive swing of `leg` at swing phase `s`: the foothold near
  // `nominal` within reach of `hip_spot` (kept once the swing is late), the
  // touchdown height, and an apex and horizontal window (the swing phases
  // the foot moves across in) that clear the terrain's profile.
  void PerceptiveSwing(int leg, double s, const Eigen::Vector2d& nominal,
                       const Eigen::Vector2d& hip_spot, Eigen::Vector2d* target, double* z_end,
                       double* z_apex, double* h_begin, double* h_end);

  RobotDescription robot_;
  Options options_;
  std::array<double, kLegs> foot_radius_{};  // m
  std::array<LegKinematics, kLegs> legs_;
  std::array<double, kLegs> phase_offset_{};
  JointVector torque_limit_, velocity_limit_, lower_, upper_;
  double mass_{0.0};              // kg
  double foot_reach_{0.0};        // m, the farthest nominal foothold from the base centre
  double attitude_inertia_{0.0};  // kg·m², mass x foot_reach², scales the posture gains

  double clock_{0.0};                                   // s since Reset, gait time
  Eigen::Vector2d reference_{Eigen::Vector2d::Zero()};  // stance reference base position, world
  double yaw_reference_{0.0};                           // rad, stance reference heading
  // The base's z axis (world) held since Reset: up on flat ground, the
  // terrain's normal where the robot was placed on a slope.
  Eigen::Vector3d up_reference_{Eigen::Vector3d::UnitZ()};
  std::array<bool, kLegs> stance_{};
  std::array<Eigen::Vector3d, kLegs> liftoff_{};    // world foot centre at lift-off
  std::array<Eigen::Vector3d, kLegs> touchdown_{};  // world foot centre at last touchdown
  std::array<double, kLegs> late_{};                // s a swing foot has reached past its end

  // Perception.
  const TerrainPerception* terrain_{nullptr};
  TerrainPerception::FootholdRule rule_;
  std::array<std::optional<Eigen::Vector2d>, kLegs> foothold_{};  // the swing's chosen foothold
  std::array<bool, kLegs> foothold_ok_{};
  std::array<bool, kLegs> displaced_{};              // the foothold is not the nominal spot
  std::array<bool, kLegs> across_hole_{};            // this swing steps over a hole (Compute)
  Eigen::Vector2d travel_{Eigen::Vector2d::Zero()};  // commanded direction (world, unit) or 0
  std::array<double, kLegs> foothold_ground_{};      // m, the ground height there
  std::array<double, kLegs> shin_lead_{};  // m along base x from the foot to its knee (clamped)
  double yaw_{0.0};                        // rad, the heading of this step
  // The swing path's cached shape: apex height and the horizontal motion's
  // window, for the target it was computed for.
  struct SwingShape {
    Eigen::Vector3d target{Eigen::Vector3d::Constant(1e9)};
    double apex{0.0}, begin{0.05}, end{0.9};
  };
  std::array<SwingShape, kLegs> shape_{};
  std::vector<double> profile_;  // scratch: the terrain profile under a swing
  double hardness_{0.0};         // of the ground ahead, TerrainPerception::Hardness
  double speed_scale_{1.0};      // gait top speed / robot's, from the hardness ahead
  double last_ground_{0.0};      // m, mean foothold ground of the last step
  double ground_filtered_{0.0};  // m, its low-passed value the base height follows
  int hardness_countdown_{0};
  bool record_steps_{false};
  std::vector<Step> steps_;
};

}  // namespace stride::datagen
