# An ANYmal-C-sized quadruped (total mass 30 + 4 x 4.8 = 49.2 kg). Read by the
# simulation (datagen) and by the planner (reachability boxes), so both describe
# one robot. Frames: base frame at the base box centre, x forward, y left, z up.
# Joint angles are 0 with the leg straight down; +HFE swings the foot back;
# knees bend backwards (KFE < 0). All values SI.
name: anymal_c

base:
  mass: 30.0              # kg, (0, 1000]; ANYmal C's trunk with battery and electronics
  size: [0.6, 0.3, 0.2]   # m, box edge lengths x, y, z, each (0, 10]; also the base collider

leg:                      # the four legs are identical; left/right mirror the hip link
  links:
    hip:   {mass: 2.0, length: 0.08, radius: 0.05}   # kg, m, m (each > 0): HAA pivot to HFE pivot, sideways; the HAA drive
    thigh: {mass: 2.0, length: 0.30, radius: 0.04}   # HFE to KFE; carries the knee drive
    shank: {mass: 0.8, length: 0.32, radius: 0.025}  # KFE to foot centre, foot included
  foot_radius: 0.03       # m, (0, 1]; the only leg collider (see datagen), contact point = centre - radius
  foot_friction: 0.8      # Coulomb coefficient, [0, 10]; rubber on rock/concrete; randomised per trial (configs/rollout.yaml)
  joints:                 # rad, rad, rad/s, N·m: position range (lower < upper), speed and torque limits of the drives
    haa: {lower: -0.6, upper: 0.6, velocity: 12.0, torque: 80.0}  # abduction; ANYdrive-class drive: 80 N·m peak, ~12 rad/s
    hfe: {lower: -1.6, upper: 1.6, velocity: 12.0, torque: 80.0}  # hip flexion
    kfe: {lower: -2.6, upper: -0.05, velocity: 12.0, torque: 80.0} # knee; never fully straight (IK singularity)

legs:                     # HAA pivots in the base frame, m; one per quadrant; trot pairs are the diagonals
  - {name: LF, hip_position: [0.28, 0.12, 0.0]}
  - {name: RF, hip_position: [0.28, -0.12, 0.0]}
  - {name: LH, hip_position: [-0.28, 0.12, 0.0]}
  - {name: RH, hip_position: [-0.28, -0.12, 0.0]}

limits:
  standing_height: 0.5    # m, base centre above flat ground when standing; the foot must be 20-98 % of the leg reach below the hip
  max_speed: 0.6          # m/s, (0, 10]; saturation of the goal-directed velocity command
  max_yaw_rate: 0.8       # rad/s, (0, 20]; saturation of the yaw-rate command

reachability:             # the planner's abstraction (ArtPlanner, "Reachability"), base frame, m
  torso:                  # must be free of all geometry: base plus a margin for the legs' upper parts
    center: [0.0, 0.0, 0.0]
    size: [0.8, 0.45, 0.25]
  feet:                   # must touch steppable geometry: where each foot can be at nominal stance, same order as legs
    - {center: [0.28, 0.20, -0.5], size: [0.25, 0.15, 0.2]}
    - {center: [0.28, -0.20, -0.5], size: [0.25, 0.15, 0.2]}
    - {center: [-0.28, 0.20, -0.5], size: [0.25, 0.15, 0.2]}
    - {center: [-0.28, -0.20, -0.5], size: [0.25, 0.15, 0.2]}
