#pragma once

// The closed-loop benchmark (`stride bench navigate`; DESIGN.md, "Closed
// loop"): generated courses, each planner of planner::kPlannerVariants on
// every one of them with the same seeds, and each plan walked R times with
// pushes. What a planner is judged by is what the robot did: arrivals, falls,
// stuck and timeouts, non-foot collisions; and how well the risk the learned
// cost predicted for a path foretold those failures.
//
// A course is a square map of one terrain type (the types are taken in turn;
// "mixed" is rough ground with several others on it), its difficulty drawn
// from a range, with a start near one edge and a goal near the opposite one,
// both places where the robot settles standing. Each course's result is a
// JSON record that depends only on the options and the course index, so a
// run can resume (records already written are kept) and be split into shards.

#include <array>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "stride/datagen/path_follower.h"
#include "stride/datagen/rollout.h"
#include "stride/terrain/height_map.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::navigation {

struct CourseBenchOptions {
  std::string weights;         ///< the learned cost (.safetensors)
  std::string robot;           ///< robot file
  std::string planner_config;  ///< a `planner` section; "" = built-in defaults
  std::string rollout_config;  ///< trial settings; "" = built-in defaults
  std::string terrain_config;  ///< terrain ranges; "" = built-in defaults
  /// The courses' types, course c taking types[c % size]. Not empty.
  std::vector<terrain::TerrainType> types;
  /// Uniform range of the courses' difficulty, within [0, 1]. Beyond 0.8
  /// the trot fails most 0.6 m motions of most types (scripts/difficulty_table.py),
  /// and a 6 m course of them with every planner.
  std::array<double, 2> difficulty{0.0, 0.8};
  /// Courses at or above this difficulty count as hard in the summary: the
  /// upper half of the default range, where a 0.6 m motion of a hard type
  /// fails about half the time. [0, 1]
  double hard_difficulty{0.4};
  double size{12.0};                  ///< m, side of the square map, [8, 50]
  double min_distance{6.0};           ///< m between start and goal, [1, size - 2]
  int courses{40};                    ///< >= 1
  int runs{3};                        ///< walks of each plan, >= 1
  std::uint64_t seed{1};              ///< every draw: course c's from (seed, c)
  std::vector<std::string> planners;  ///< planner::kPlannerVariants names; empty = all four
  datagen::PathFollowerOptions follower;
  /// The sampling limit on time of the planner config is replaced by this
  /// (s): a course's result must not depend on how loaded the machine is,
  /// so its vertex and edge limits stop sampling, not the clock. > 0
  double planner_max_time{600.0};

  /// @throws InputError naming the bad field.
  void Validate() const;
  /// The planners run: `planners`, or all four.
  std::vector<std::string> PlannerNames() const;
  /// Everything a course record depends on, as JSON (records carry its hash).
  nlohmann::json Identity() const;
};

struct Course {
  int index{0};
  terrain::TerrainType type{terrain::TerrainType::kFlat};
  double difficulty{0.0};
  std::uint64_t map_seed{0};
  datagen::Pose2 start, goal;  ///< map frame; start faces the goal, the goal keeps that heading
};

/// Course `index`: its type, difficulty and map (written to `map`), and a
/// start and goal where the robot settles standing.
/// @throws InputError if no such pair is found in 200 draws.
Course DrawCourse(const CourseBenchOptions& options, const terrain::TerrainOptions& terrain,
                  const RobotDescription& robot, const datagen::RolloutOptions& rollout, int index,
                  terrain::HeightMap* map);

/// Runs every planner on course `index` and walks each plan `runs` times.
/// The record: {"course", "identity" (hash of Identity()), "type",
/// "difficulty", "start", "goal", "planners": {name: {"status", "plan_time",
/// "path_risk" (predicted: 1 - prod(1 - risk) over the path's edges as the
/// learned cost sees them), "path_hazard" (-sum log(1 - risk): the same
/// order, unsaturated), "max_edge_risk", "invalid_spawns", "runs":
/// [{"outcome", "time", "energy", "distance", "body_contact_time",
/// "max_risk_walked"}]}}}. Only "plan_time" depends on the machine.
/// @throws InputError on bad files or options.
nlohmann::json RunCourse(const CourseBenchOptions& options, int index);

struct CourseBenchJob {
  int threads{2};         ///< courses run in parallel, >= 1
  std::string directory;  ///< course records (course-NNNNN.json) are kept here; "" = none
  int shard{0};           ///< this process runs the courses with c % num_shards == shard
  int num_shards{1};
  bool quiet{false};  ///< no progress on stderr
};

/// Runs the courses of this shard that `directory` holds no record of, and
/// returns every record there (of any shard) with the ones run, by course.
/// @throws InputError on bad options, a shard out of range, a directory
///         holding records of other options (naming the course), or what
///         RunCourse throws.
std::vector<nlohmann::json> RunCourseBench(const CourseBenchOptions& options,
                                           const CourseBenchJob& job);

/// The benchmark's tables from course records (any subset of the courses):
/// {"courses", "hard_courses", "planners": {name: {"all", "hard", "by_type": {type: ...}}},
/// "risk_auroc", "risk_auroc_runs"}, each group {"courses", "runs", "reached",
/// "arrival_rate", "arrival_ci95": [lo, hi] (Wilson), "fell", "stuck", "timeout",
/// "no_path", "collision_runs", "mean_time", "mean_energy" (over arrivals, null
/// without), "plan_time_median", "path_risk_mean", "path_risk_p95"}. A course
/// a planner found no path on counts as `runs` runs that did not arrive.
/// risk_auroc: the AUROC of a run's predicted path risk (ranked by its
/// hazard) against its not arriving, over every walked run of every planner
/// (null without both kinds).
nlohmann::json SummarizeCourses(const std::vector<nlohmann::json>& records,
                                const CourseBenchOptions& options);

}  // namespace stride::navigation
