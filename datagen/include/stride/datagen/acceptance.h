#pragma once

// The acceptance cases of the physics rollouts (issue 12, "Done when"): simple
// maps built in code (flat, planar slope), the motions to try on them, and the
// checks on their labels. `stride bench rollout --acceptance` runs them with K
// trials each and prints the table.
//
// Every trial k of a case runs as its own one-trial Run from the stream
// (seed, {case, k}): its goal (for a random-edge case) and its randomness
// (friction, pushes) depend on nothing else, so adding a case or a trial
// changes no other trial, and cases can run on any number of threads. A trial
// whose spawn fails (TrialResult::invalid_spawn) is counted apart: neither a
// success nor a failure.

#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "stride/datagen/rollout.h"
#include "stride/terrain/height_map.h"

namespace stride::datagen {

/// Flat ground at height 0, 4 m x 3 m at 0.04 m, the start (0, 0) well inside.
terrain::HeightMap FlatTestMap();
/// A planar slope rising along +x by `degrees` (falling for negative
/// degrees), height 0 at x = 0.
terrain::HeightMap SlopeTestMap(double degrees);
/// Flat ground with a step of `height` m for x > `edge` m.
terrain::HeightMap StepTestMap(double height, double edge = 0.45);
/// Mild rough ground: smooth bumps of about +-4 cm plus +-1 cm cell noise
/// (seeded, the same every call).
terrain::HeightMap RoughTestMap();

struct AcceptanceCase {
  std::string name;  ///< e.g. "turn_180_pushes"
  terrain::HeightMap map;
  Pose2 start;
  /// The goal of every trial; unused when random_edge > 0.
  Pose2 goal;
  /// m; > 0: each trial draws its own goal at this distance from the start,
  /// in a direction uniform in [-pi, pi), with a yaw change uniform in (-pi, pi].
  double random_edge{0.0};
  bool pushes{false};
};

/// Every case the checks need, in table order.
std::vector<AcceptanceCase> AcceptanceCases();

/// The goal of one trial of `c`: c.goal, or for a random-edge case a goal
/// drawn from `rng`.
Pose2 AcceptanceGoal(const AcceptanceCase& c, RandomStream rng);

struct AcceptanceRow {
  std::string name;
  int trials{0};          ///< K, trials run
  int invalid_spawns{0};  ///< of them, trials whose spawn failed (not failures)
  /// Over the valid trials (K - invalid_spawns); time and energy NaN and risk
  /// 1 without a success.
  Labels labels{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                1.0, 0};
  double success_rate{0.0};  ///< successes / valid trials; 0 without valid trials
  /// Each success's time (s) and end state, in trial order.
  std::vector<double> success_times;
  std::vector<EndState> success_ends;
  double sim_time{0.0};   ///< s simulated, settling included
  double wall_time{0.0};  ///< s

  /// Trials that measured something: K less the invalid spawns.
  int valid_trials() const { return trials - invalid_spawns; }
};

struct AcceptanceCheck {
  std::string requirement;  ///< the issue's wording
  std::string measured;     ///< the numbers it was judged on
  bool passed{false};
};

/// Runs every case with `trials` trials from `seed`, cases spread over
/// `threads` threads (one world each; the rows do not depend on it).
/// `progress` (may be empty) is called after each case, one call at a time.
/// @throws InputError on trials < 1 or threads < 1.
std::vector<AcceptanceRow> RunAcceptance(
    const RobotDescription& robot, const RolloutOptions& options, int trials, std::uint64_t seed,
    const std::function<void(const AcceptanceRow&)>& progress = {}, int threads = 1);

/// The median of `values` (the mean of the middle two for an even count);
/// NaN for none.
double Median(std::vector<double> values);

/// Judges the rows against the table; the settled-arrival rule is
/// options.trial's (arrival_tilt, arrival_speed, arrival_feet).
/// @throws InternalError if a row the checks need is missing.
std::vector<AcceptanceCheck> CheckAcceptance(const std::vector<AcceptanceRow>& rows,
                                             const RolloutOptions& options);

}  // namespace stride::datagen
