#pragma once

// The acceptance cases of the physics rollouts: simple maps built in code, the
// motions to try on them, and the checks on their labels. Two suites:
//  - trial rules (issue 12, "Done when"): flat ground and planar slopes, with
//    and without pushes;
//  - terrain (issue 13, "Done when"): steps, stairs, a gap, ramps and rough
//    ground, no pushes, the feature 0.4 m ahead of the front feet (x = 0.8)
//    and the goal (base centre) 0.6 m past its end; each trial starts at its own lateral offset (+-0.3 m) and yaw
//    (+-0.15 rad), so the K trials meet the feature at different feet.
// `stride bench rollout --acceptance [--suite terrain]` runs one with K
// trials each and prints the table.
//
// Every trial k of a case runs as its own one-trial Run from the stream
// (seed, {case, k}): its goal (for a random-edge case) and its randomness
// (friction, pushes) depend on nothing else, so adding a case or a trial
// changes no other trial, and cases can run on any number of threads. A trial
// whose spawn fails (TrialResult::invalid_spawn) is counted apart: neither a
// success nor a failure.

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <utility>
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
/// Flat up to x = `edge`, then a planar ramp of `degrees` (down for negative).
terrain::HeightMap RampTestMap(double degrees, double edge = 0.4);
/// `steps` steps of `rise` m (down for negative) and `tread` m, the first
/// riser at x = `edge`; the last step's level goes on.
terrain::HeightMap StairsTestMap(double rise, double tread, int steps, double edge = 0.4);
/// A trench across the map, `width` m wide and `depth` m deep, from x = `edge`.
terrain::HeightMap GapTestMap(double width, double depth, double edge = 0.4);
/// Smooth bumps of `height` m from crest to trough (no cell noise) for
/// x > `edge`, blending in over 0.2 m before it.
terrain::HeightMap BumpsTestMap(double height, double edge = 0.4);

/// Which table: issue 12's trial rules or issue 13's terrain features.
enum class AcceptanceSuite { kTrialRules, kTerrain };
/// "trials", "terrain".
const char* AcceptanceSuiteName(AcceptanceSuite suite);
/// @throws InputError for another name.
AcceptanceSuite ParseAcceptanceSuite(const std::string& name);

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
  /// > 0: each trial shifts start and goal sideways (along y) by a uniform
  /// offset in [-lateral_jitter, lateral_jitter] m and turns the start by a
  /// uniform yaw in [-yaw_jitter, yaw_jitter] rad.
  double lateral_jitter{0.0};
  double yaw_jitter{0.0};
  /// Every trial at the robot's own foot friction (friction_scale [1, 1])
  /// unless the run asks for the configured randomisation: the terrain
  /// table judges the controller on geometry. (On a 25 deg slope, tan 25 deg
  /// = 0.47, the low end of the default randomisation, 0.48, leaves no
  /// margin for any controller.)
  bool nominal_friction{false};
};

/// Every case of `suite` the checks need, in table order.
std::vector<AcceptanceCase> AcceptanceCases(AcceptanceSuite suite = AcceptanceSuite::kTrialRules);

/// The goal of one trial of `c`: c.goal, or for a random-edge case a goal
/// drawn from `rng`.
Pose2 AcceptanceGoal(const AcceptanceCase& c, RandomStream rng);
/// Start and goal of one trial of `c`: the goal as AcceptanceGoal, both
/// jittered as the case says (from another fork of `rng`).
std::pair<Pose2, Pose2> AcceptanceTrial(const AcceptanceCase& c, const RandomStream& rng);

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
  /// Valid trials by outcome, indexed by TrialOutcome (success, fall, timeout, stuck).
  std::array<int, 4> outcomes{};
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
/// `only`: the names of the cases to run, in this order (empty: all); a
/// case's trials do not depend on which others run.
/// @throws InputError on trials < 1, threads < 1 or a name not in the suite.
std::vector<AcceptanceRow> RunAcceptance(
    const RobotDescription& robot, const RolloutOptions& options, int trials, std::uint64_t seed,
    const std::function<void(const AcceptanceRow&)>& progress = {}, int threads = 1,
    AcceptanceSuite suite = AcceptanceSuite::kTrialRules, bool randomised_friction = false,
    const std::vector<std::string>& only = {});

/// The median of `values` (the mean of the middle two for an even count);
/// NaN for none.
double Median(std::vector<double> values);

/// Judges the rows against the table; the settled-arrival rule is
/// options.trial's (arrival_tilt, arrival_speed, arrival_feet). A check
/// whose rows are not among `rows` (RunAcceptance's `only`) is left out.
std::vector<AcceptanceCheck> CheckAcceptance(
    const std::vector<AcceptanceRow>& rows, const RolloutOptions& options,
    AcceptanceSuite suite = AcceptanceSuite::kTrialRules);

}  // namespace stride::datagen
