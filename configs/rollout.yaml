# Trial settings of `stride rollout` and of the dataset's trials (DESIGN.md,
# "Robot and labels"): simulation, gait, naive command, outcome rules, pushes
# and friction randomisation. The robot itself (body from its URDF, drive
# model, joint gains) is configs/robots/*.yaml.
# Every key is optional (these are the defaults); unknown keys are errors.

simulation:
  time_step: 0.0025        # s, (0, 0.02]; 400 Hz: the stiff joint PD of light legs rings at 200 Hz
  solver_iterations: 10    # [1, 100]; contact solver iterations per step; more is slower, 10 converges for four feet
  margin: 0.002            # m, (0, 0.05]; collision margin of the robot's boxes and cylinders (Bullet's 0.04 would pad them)

controller:                # trot: see datagen/include/stride/datagen/trot_controller.h
  perception: true         # perceptive trot (reads the map: footholds, swing over the terrain, posture
                           # along the footholds, slower on hard ground); false: the blind trot
  swing_clearance: 0.06    # m, [0, 0.3]; perceptive swing clears the terrain profile under its path by this
  hard_speed_fraction: 0.5 # [0.1, 1]; perceptive gait's top speed on the hardest ground ahead, as a
                           # fraction of the robot's (the naive command is unchanged)
  climb_speed_fraction: 0.4 # [0.1, 1]; perceptive gait's top speed while a foot must step up (ground
                           # within 0.3 m ahead of a foot 0.15 m or more above it), as a fraction of the robot's
  gait_period: 0.6         # s, [0.2, 2]; one full cycle (ANYmal trots at 0.6-0.8 s); 0.7 recovers from pushes less often, 0.5 needs faster joints than the drives have
  duty_factor: 0.5         # [0.5, 0.8]; stance fraction; 0.5 is a pure trot, the longest swing the 7.5 rad/s joints allow
  swing_height: 0.08       # m, [0.01, 0.3]; foot lift above the higher end of the swing (blind: its only clearance); 0.12 recovers from pushes less often (longer swings), higher costs energy
  touchdown_depth: 0.02    # m, [0, 0.1]; swing aims this far below the estimated ground so a step down still lands
  raibert_gain: 0.1        # s, [0, 0.5]; foot placement gain on the velocity error (Raibert)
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
  push_allowance: 2.0      # s, [0, 60]; added to the limit for each push: time to recover and walk back
  stuck_time: 3.0          # s, (0, 600]; stuck = no progress over this trailing window ...
  stuck_progress: 0.05     # m, (0, 1]; ... where progress is a fall of the measure (distance + turn_radius * |yaw
                           # error|) by this much between any two moments of the window: walking back after a push counts
  turn_radius: 0.3         # m, [0, 5]; weighs yaw error against distance in the progress measure
  fall_angle: 0.8          # rad, (0, pi/2]; base tilt beyond this is a fall (so is the base touching terrain)
  arrival_tilt: 0.349      # rad, (0, pi/2]; a settled arrival (success) has tilt under this (20 deg) ...
  arrival_speed: 0.3       # m/s, (0, 10]; ... horizontal base speed under this ...
  arrival_feet: 3          # [1, 4]; ... at least this many feet in contact, inside both tolerances ...
  arrival_hold: 0.5        # s, [0, 10]; ... held this long. Time and energy count to the start of the hold.
  settle_time: 0.5         # s, [0, 10]; standing at the start pose, before the clock starts
  spawn_clearance: 0.005   # m, [0, 0.1]; feet start this far above the surface (base on the terrain's plane)
  spawn_slide: 0.05        # m, (0, 1]; a base that slides further (or falls) while settling is an invalid
                           # spawn: the sample is redrawn, never labelled
  friction_scale: [0.6, 1.25]  # [0, 10]; per-trial foot friction = robot foot_friction x a factor drawn from this
                           # range (0.48-1.0 for 0.8: wet rock to dry concrete); the terrain's is 1, Bullet multiplies

pushes:                    # disturbances, not dice: about one per trial, whatever its length
  enabled: true
  mean_count: 1.0          # [0, 5]; Poisson mean of the pushes in one trial (at most 5)
  expected_speed_fraction: 0.5  # (0, 1]; push times are uniform in the expected duration,
                           # distance/(f*max_speed) + |turn|/(f*max_yaw_rate), at least 0.5 s
  delta_v: [0.2, 1.0]      # m/s, within [0, 1]; base velocity change of one push (impulse / robot mass),
                           # uniform in this range, direction uniform in the horizontal plane
  duration: [0.1, 0.2]     # s, within [0.01, 1]; the push's force is mass * delta_v / duration over this time
