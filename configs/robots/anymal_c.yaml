# ANYmal C. The body (links, masses, inertias, joint axes, position, effort
# and velocity limits, collision geometry) comes from its URDF; this file adds
# only what a URDF lacks. Read by the simulation (datagen) and by the planner
# (reachability boxes). Frames: the base frame is the URDF's `base` link,
# x forward, y left, z up. All values SI. Unknown keys are errors.
name: anymal_c
urdf: anymal_c/urdf/anymal.urdf   # relative to this file; ANYbotics' public description, BSD-3-Clause

legs:                     # four chains of three revolute joints (hip abduction, hip flexion, knee)
  # foot_link: the URDF link whose sphere collider is the foot (contact point = centre - radius).
  # stand_joints: rad, a standing posture of the leg (ANYmal's usual 0, +-0.4, -+0.8): it picks
  # the knee's bending direction and the nominal foothold under the hip.
  # Trot pairs are the diagonals (LF with RH, RF with LH).
  - {name: LF, foot_link: LF_FOOT, stand_joints: [0.0, 0.4, -0.8]}
  - {name: RF, foot_link: RF_FOOT, stand_joints: [0.0, 0.4, -0.8]}
  - {name: LH, foot_link: LH_FOOT, stand_joints: [0.0, -0.4, 0.8]}
  - {name: RH, foot_link: RH_FOOT, stand_joints: [0.0, -0.4, 0.8]}

foot_friction: 0.8        # Coulomb coefficient, [0, 10]; rubber on rock/concrete; randomised per trial (configs/rollout.yaml)

drive:                    # ANYdrive-class series-elastic drives; effort (80 N m) and velocity (7.5 rad/s) limits are the URDF's
  no_load_speed: 15.0     # rad/s, (0, 1000]; torque available in the direction of motion falls linearly from the
                          # effort limit at rest to 0 here (motor back-EMF); at the 7.5 rad/s limit half the peak is left.
                          # Braking always has the full effort limit. An assumed value for a 48 V drive of this class.
  rotor_inertia: 0.01     # kg m^2, [0, 10]; rotor inertia x gear ratio^2 seen at the joint, added to the moving
                          # link's inertia about the joint axis (Bullet's multibody has no armature term). An assumed
                          # order of magnitude for a ~50:1 drive; it also keeps the light shank's explicit PD stable at 400 Hz.

gains:                    # joint PD of the locomotion controller (the gait itself is in configs/rollout.yaml)
  stance_kp: 300.0        # N m/rad, (0, 2000]; stance joint stiffness on top of the stance forces; 600 fights them (feet slip at low friction on gentle slopes)
  stance_kd: 20.0         # N m s/rad, [0, 2000]
  swing_kp: 300.0         # N m/rad, (0, 2000]; the swing foot follows its path, with a velocity feed-forward
  swing_kd: 8.0           # N m s/rad, [0, 2000]

limits:
  standing_height: 0.52   # m, (0, 10]; base frame origin above flat ground when standing (0.55 at stand_joints)
  max_speed: 0.6          # m/s, (0, 10]; saturation of the goal-directed velocity command
  max_yaw_rate: 0.8       # rad/s, (0, 20]; saturation of the yaw-rate command

reachability:             # the planner's abstraction (ArtPlanner, "Reachability"), base frame, m
  torso:                  # must be free of all geometry: the base plus a margin for the legs' upper parts
    center: [0.0, 0.0, 0.0]
    size: [0.8, 0.45, 0.25]
  feet:                   # must touch steppable geometry: where each foot can be at nominal stance, same order as legs
    - {center: [0.45, 0.30, -0.52], size: [0.25, 0.15, 0.2]}
    - {center: [0.45, -0.30, -0.52], size: [0.25, 0.15, 0.2]}
    - {center: [-0.45, 0.30, -0.52], size: [0.25, 0.15, 0.2]}
    - {center: [-0.45, -0.30, -0.52], size: [0.25, 0.15, 0.2]}
