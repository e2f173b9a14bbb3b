#pragma once

// The dataset generation job (DESIGN.md, "Dataset" and "Labels"): random
// terrains, start and goal poses on them, K disturbed trials per sample,
// written as chunks of samples with a manifest. Resumable, sharded and
// deterministic: chunk c holds samples [c*C, (c+1)*C) and its bytes depend
// only on the configuration and those sample indices, never on the thread
// count, the shard split or interruptions.

#include <array>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/datagen/rollout.h"
#include "stride/terrain/terrain_generator.h"

namespace stride {
class Config;
}

namespace stride::datagen {

/// The physics version of a dataset's labels (manifest and chunk records:
/// `physics_version`). Bump when the robot, controller or trial rules change
/// labels: a resume into a directory made with another version is refused, so
/// one dataset never mixes labels of two physics. 1 is what datasets written
/// before the field existed hold (they do not record it); 2: a spawn that does
/// not settle is redrawn, not labelled (RolloutResult::invalid_spawn); 3: the
/// perceptive trot, the held heading, tilt from the vertical or the terrain;
/// 4: stance forces from a QP inside friction pyramids, softer stance joints;
/// 5: the perceptive base stands lower on slopes (height normal to the plane),
/// an early contact away from the foothold is a stubbed toe, not a touchdown,
/// the height spring asks at most kMaxLift (3 m/s^2) of upward acceleration;
/// 6: a perceptive swing moves across at most 2 m/s on average, a swing over
/// a hole picks its foothold where the hip will be at touchdown; 7: below a
/// step up a foot steps up rather than back, the swing clears the ground
/// under the foot (not on the shin's side); 8: a swing foot rises at most
/// 1.2 m/s on average, the perceptive gait slows to climb_speed_fraction
/// where a foot must step up (and sampling.across_features appeared).
inline constexpr int kPhysicsVersion = 8;

struct DatagenOptions {
  std::uint64_t seed{1};     ///< every random draw comes from (seed, index)
  std::int64_t samples{96};  ///< planned samples
  int chunk_size{32};        ///< samples per chunk file
  int trials{12};            ///< K trials per sample

  struct TerrainMix {
    /// Relative weight of each type (by name); types absent have weight 0.
    std::map<std::string, double> weights;
    std::array<double, 2> difficulty{0.0, 1.0};  ///< uniform range of d
    int samples_per_terrain{8};
  } terrain;

  struct Sampling {
    double goal_radius{0.6};  ///< m, goals uniform in the disc of this radius around the start
    int start_attempts{1000};  ///< start draws before falling back to torso-clear-only starts
    /// New start and goal draws for a sample whose spawn was invalid (the robot
    /// fell or slid while settling). A sample none of whose draws settles
    /// (LabelledSample::unsettled) is labelled at its last draw, the trials
    /// that did not settle as falls. [0, 1000]
    int spawn_redraws{20};
    /// Share of samples whose straight start-goal segment must cross terrain
    /// (the ground along it departs from the start's by more than 5 cm: a
    /// step, a riser, a rim, a slope, a wall) where such a pair is found in
    /// start_attempts draws; the rest are drawn uniformly. Uniform starts
    /// alone rarely meet a terrain's feature (a single step across an 8 m
    /// map is within a 0.6 m goal radius of 15 % of it), so the labels of
    /// the hard types barely depend on their difficulty. [0, 1]
    double across_features{0.5};
  } sampling;

  struct Patch {
    int size{50};           ///< P cells: the cost network's receptive field
    int feature_stride{2};  ///< s: the map pass's output stride
  } patch;

  // Resolved sub-configurations (paths are relative to the datagen config file).
  std::string terrain_config;  ///< path of the terrain YAML ("" = built-in defaults)
  std::string robot_config;    ///< path of the robot YAML
  std::string rollout_config;  ///< path of the rollout YAML ("" = built-in defaults)
  terrain::TerrainOptions terrain_options;
  RobotDescription robot;
  RolloutOptions rollout;

  /// The resolved configuration as JSON: this section with every value
  /// explicit, plus the terrain, robot and rollout files' contents. Stored in
  /// the manifest; a resume with a different one is refused.
  nlohmann::json resolved;

  /// Loads configs/datagen.yaml-style files (a `datagen` section) and the
  /// files it names. @throws InputError naming the file and key.
  static DatagenOptions LoadFile(const std::string& path);
  /// Recomputes `resolved` after fields were overridden (e.g. --samples).
  void Resolve();
  /// @throws InputError naming the bad field.
  void Validate() const;

  std::int64_t num_chunks() const { return (samples + chunk_size - 1) / chunk_size; }
};

struct JobOptions {
  int threads{0};  ///< 0: all cores
  int shard{0};    ///< this process takes chunks with c % num_shards == shard
  int num_shards{1};
  bool quiet{false};  ///< no progress output
};

/// Where a run's time went, in thread-seconds summed over the worker threads.
struct TimeUse {
  double setup{0.0};       ///< building worlds (height field, robot) and drawing poses
  double physics{0.0};     ///< Bullet steps (collision and contact solver)
  double controller{0.0};  ///< the trot controller (perception included)
  double labelling{0.0};   ///< whole samples: the three above, trial rules, patches
};

struct JobSummary {
  std::int64_t samples_generated{0};  ///< by this run
  std::int64_t chunks_generated{0};
  std::int64_t chunks_reused{0};  ///< verified and kept from an earlier run
  std::int64_t chunks_owned{0};
  std::int64_t trials{0};
  std::array<std::int64_t, 4> outcomes{};  ///< by TrialOutcome, this run
  double wall_time{0.0};
  TimeUse time_use;         ///< of the samples this run generated
  nlohmann::json manifest;  ///< the manifest after this run
};

/// Runs (or resumes) the job into `directory`.
/// @throws InputError on a config that differs from the directory's
///         manifest (naming the keys), a manifest of another physics version
///         (kPhysicsVersion), an unwritable directory, a full disk, a shard
///         index out of range.
JobSummary RunDatagen(const DatagenOptions& options, const std::string& directory,
                      const JobOptions& job);

/// The stream of sample `index`'s start and goal draws. Redraw 0 is
/// (seed, {sample tag, index}), the stream samples had before invalid spawns
/// were redrawn, so a sample that needs no redraw keeps its bytes; redraw
/// r > 0 (after r invalid spawns) is (seed, {sample tag, index, r}).
RandomStream PoseStream(std::uint64_t seed, std::uint64_t index, int redraw);

/// Whether the ground along the straight segment from `start` to `goal`
/// (every half cell) departs from the start's by more than 5 cm or is
/// unknown: the test a sample drawn across_features passes.
bool CrossesTerrain(const terrain::HeightMap& map, const Pose2& start, const Pose2& goal);

/// One labelled sample, as it is stored (DESIGN.md, "Dataset").
struct LabelledSample {
  std::vector<float> patch;  ///< P*P heights relative to the start
  std::array<float, 3> start{};
  std::array<float, 3> goal{};
  float time{0}, energy{0}, risk{0};
  std::uint8_t n_success{0};
  std::vector<std::uint8_t> outcome;  ///< K codes
  std::uint32_t terrain_id{0};
  std::uint8_t terrain_type{0};
  float difficulty{0};
  std::uint64_t index{0};
  /// Start and goal redraws the sample needed after invalid spawns (stored as
  /// `spawn_redraws` uint8, saturating at 255; the statistics use this count).
  int spawn_redraws{0};
  /// No draw settled in sampling.spawn_redraws redraws: the last one is
  /// labelled with every trial, those whose spawn did not settle as falls
  /// (the chunk record's stats list such samples under "unsettled").
  bool unsettled{false};
  std::int64_t steps{0};  ///< physics steps (not stored)
  TimeUse time_use;       ///< the thread time it took (not stored)
};

}  // namespace stride::datagen
