# The training set of the shipped cost network: the shipped defaults
# (datagen.yaml) at scale. A long job: run it in the background, it resumes
# (same command, same directory), and it shards (scripts/slurm/datagen.sbatch).
#   stride datagen --config configs/datagen_train.yaml --out data/train
# Held-out data for evaluation: the same file with another seed (other terrains):
#   stride datagen --config configs/datagen_train.yaml --seed 2002 --samples 2048 --out data/heldout
# More data: raise `samples` (or pass --samples) and run the same command on the
# same directory; the chunks already there are kept.
datagen:
  seed: 1001
  samples: 40960         # 160 chunks; ~19 h at ~0.6 samples/s on 2 cores, minutes on a cluster
  chunk_size: 256        # ~7 min per chunk on 2 cores: a kill loses little
  trials: 12
  robot: robots/anymal_c.yaml
  rollout: rollout.yaml
  terrain:
    config: terrain.yaml
    samples_per_terrain: 8
    difficulty: [0.0, 1.0]
    mix: {flat: 1, slope: 1, rough: 2, steps: 1, stairs: 1, obstacles: 1, rails: 1, gaps: 1, pits: 1,
          walls: 1, stepping_stones: 1, mixed: 2}
  sampling:
    goal_radius: 0.6
    start_attempts: 1000
    spawn_redraws: 20    # redraws of a sample whose spawn did not settle, then label the last
    across_features: 0.5 # share of samples whose start-goal segment crosses terrain (datagen.yaml)
  patch:
    size: 50
    feature_stride: 2
