# Trial settings of `stride rollout` and of the dataset's trials (issue 3,
# DESIGN.md "Labels"): simulation, controller, naive command, outcome rules,
# pushes and friction randomisation. The robot itself is configs/robots/*.yaml.
# Every key is optional (these are the defaults); unknown keys are errors.

simulation:
  time_step: 0.0025        # s, (0, 0.02]; 400 Hz: the stiff joint PD of light legs rings at 200 Hz
  solver_iterations: 10    # [1, 100]; contact solver iterations per step; more is slower, 10 converges for four feet
  margin: 0.002            # m, (0, 0.05]; collision margin of the base box (Bullet's 0.04 default would pad it)
  shank_colliders: true    # capsule on each shank so legs cannot pass through steps; off: only feet and base collide (faster)

controller:                # trot: see datagen/include/stride/datagen/trot_controller.h
  gait_period: 0.5         # s, [0.2, 2]; one full cycle; shorter reacts faster to pushes, costs energy
  duty_factor: 0.55        # [0.5, 0.8]; stance fraction; > 0.5 gives brief four-foot support
  swing_height: 0.12       # m, [0.01, 0.3]; foot clearance; 0.12 climbs 0.1 m steps blind (0.1 does not), higher costs energy
  touchdown_depth: 0.02    # m, [0, 0.1]; swing aims this far below the estimated ground so a step down still lands
  raibert_gain: 0.1        # s, [0, 0.5]; foot placement gain on the velocity error (Raibert)
  stance_kp: 200.0         # N·m/rad, (0, 2000]; stance joint stiffness
  stance_kd: 5.0           # N·m·s/rad, [0, 2000]; stance joint damping
  swing_kp: 80.0           # N·m/rad, (0, 2000]; swing joint stiffness (light leg)
  swing_kd: 2.0            # N·m·s/rad, [0, 2000]
  height_gain: 5.0         # 1/s, [0, 50]; base height error -> vertical velocity target
  attitude_gain: 5.0       # 1/s, [0, 50]; roll/pitch error -> angular velocity target

command:                   # naive, goal-directed (paper, "Learned Motion Cost")
  position_gain: 1.5       # 1/s, (0, 20]; velocity per metre of goal error, saturated at the robot's max_speed
  yaw_gain: 1.5            # 1/s, (0, 20]; yaw rate per radian of yaw error, saturated at max_yaw_rate

trial:
  position_tolerance: 0.1  # m, (0, 1]; success radius around the goal
  yaw_tolerance: 0.2       # rad, (0, pi]; success yaw band
  time_limit_base: 3.0     # s, [0, 600]; limit = base + distance/(f*max_speed) + |turn|/(f*max_yaw_rate)
  time_limit_speed_fraction: 0.4  # f, (0, 1]; the limit allows walking at this fraction of top speed
  stuck_time: 3.0          # s, (0, 600]; no progress for this long ends the trial as stuck
  stuck_progress: 0.03     # m, (0, 1]; what counts as progress (distance + turn_radius * |yaw error|)
  turn_radius: 0.3         # m, [0, 5]; weighs yaw error against distance in the progress measure
  fall_angle: 0.8          # rad, (0, pi/2]; base tilt beyond this is a fall (so is the base touching terrain)
  settle_time: 0.5         # s, [0, 10]; standing after the drop, before the clock starts
  drop_clearance: 0.03     # m, [0, 1]; spawn height of the feet above the highest ground under them
  friction_scale: [0.6, 1.25]  # [0, 10]; per-trial foot friction = robot foot_friction x a factor drawn from this
                           # range (0.48-1.0 for 0.8: wet rock to dry concrete); the terrain's is 1, Bullet multiplies

pushes:
  enabled: true
  rate: [0.5, 1.0]         # 1/s, [0, 100]; Poisson arrival-rate range, drawn per trial
  force: [100.0, 350.0]    # N, [0, 10000]; horizontal magnitude range, drawn per push (direction uniform)
  duration: [0.1, 0.3]     # s, [0, 10]; duration range, drawn per push; 10-105 N·s impulses (0.2-2.1 m/s), 85-88 % flat success
