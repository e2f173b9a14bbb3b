# stride datagen: the training-data job (DESIGN.md, "Dataset" and "Labels").
# Paths are relative to this file. Any key may be left out (it keeps the
# value below); an unknown key is an error. `--samples`, `--seed` and
# `--chunk-size` override the values here; the resolved configuration is
# stored in the dataset's manifest, and a resume with another one is refused.
datagen:
  seed: 1                # every random draw comes from (seed, terrain or sample index)
  samples: 96            # [1, 1e12] planned samples; 96 is the few-minute demo on 2 cores.
                         # The paper's network was trained on hundreds of thousands.
  chunk_size: 16         # [1, 1e6] samples per chunk file: the unit of resume and of sharding
                         # (a killed job loses at most the chunks in flight).
  trials: 12             # [1, 255] K disturbed trials per sample; risk is a multiple of 1/K.
  robot: robots/anymal_c.yaml   # the robot (simulation model and reachability boxes)
  rollout: rollout.yaml          # trials: controller, command, pushes, friction, outcomes

  terrain:
    config: terrain.yaml         # the terrain randomizer's parameters
    samples_per_terrain: 8       # [1, 1e6] samples drawn on each random terrain: one
                                 # terrain (and Bullet world) serves several samples.
    difficulty: [0.0, 1.0]       # [low, high] in [0, 1]: d is uniform in this range
    mix:                         # relative weight of each terrain type, >= 0
      flat: 1
      slope: 1
      rough: 2                   # the commonest field terrain
      steps: 1
      stairs: 1
      obstacles: 1
      rails: 1
      gaps: 1
      pits: 1
      walls: 1
      stepping_stones: 1
      mixed: 2                   # overhangs (a roof, the `ceiling` layer) are left out: the
                                 # network's patch holds heights alone and cannot see a roof

  sampling:
    goal_radius: 0.6             # m, [0, 10]: goals uniform in this disc around the start, any
                                 # yaw, where the torso fits; a little over the planner's 0.5 m
                                 # edges.
    start_attempts: 1000         # [1, 1e6] start draws that must have the robot standing (torso
                                 # clear, every foot box on steppable ground) before falling
                                 # back to torso-clear starts (maps with no foothold, e.g. 37 deg).
                                 # A crossing of a 0.35 m step starts in a band 0.2 m wide: 200
                                 # draws found one for a quarter of such samples.
    spawn_redraws: 20            # [0, 1000] new start and goal draws for a sample whose robot fell
                                 # or slid while settling at the start (an invalid spawn, never a
                                 # label). If none settles, the last draw is labelled, those
                                 # trials as falls (a slope too steep for their friction).
                                 # The count per sample is the chunk array `spawn_redraws`.
    across_features: 0.5         # [0, 1] share of samples whose straight start-goal segment crosses
                                 # terrain (ground departing 5 cm from the start's: a step, a rim, a
                                 # wall, a slope) where start_attempts draws find one; the rest are
                                 # uniform. Uniform starts rarely meet a map's feature.

  patch:                         # the cost network's map window (recorded in the manifest)
    size: 50                     # [1, 4096] cells: the receptive field (ArtPlanner: 50 = 2 m at 4 cm)
    feature_stride: 2            # [1, 64]: the map pass's output stride (ArtPlanner: 2)
