#pragma once

// The acceptance cases of the physics rollouts (issue 3, "Done when"): simple
// maps built in code (flat, planar slope, one step), the motions to try on
// them, and the checks on their labels. `stride bench rollout --acceptance`
// runs them with K trials each and prints the table.

#include <functional>
#include <string>
#include <vector>

#include "stride/datagen/rollout.h"
#include "stride/terrain/height_map.h"

namespace stride::datagen {

/// Flat ground at height 0, 4 m x 3 m at 0.04 m, the start (0, 0) well inside.
terrain::HeightMap FlatTestMap();
/// A planar slope rising along +x by `degrees`, height 0 at x = 0.
terrain::HeightMap SlopeTestMap(double degrees);
/// Flat ground with a step of `height` m for x > `edge` m.
terrain::HeightMap StepTestMap(double height, double edge = 0.45);
/// Mild rough ground: smooth bumps of about +-4 cm plus +-1 cm cell noise
/// (seeded, the same every call).
terrain::HeightMap RoughTestMap();

struct AcceptanceCase {
  std::string name;  ///< e.g. "step_0.10"
  terrain::HeightMap map;
  Pose2 start;
  Pose2 goal;
  bool pushes{false};
};

/// Every case the checks need, in table order.
std::vector<AcceptanceCase> AcceptanceCases();

struct AcceptanceRow {
  std::string name;
  int trials{0};
  Labels labels;
  double success_rate{0.0};
  double sim_time{0.0};
  double wall_time{0.0};
};

struct AcceptanceCheck {
  std::string requirement;  ///< the issue's wording
  std::string measured;     ///< the numbers it was judged on
  bool passed{false};
};

/// Runs every case with `trials` trials from `seed`; `progress` (may be
/// empty) is called after each case.
std::vector<AcceptanceRow> RunAcceptance(
    const RobotDescription& robot, const RolloutOptions& options, int trials, std::uint64_t seed,
    const std::function<void(const AcceptanceRow&)>& progress = {});

/// Judges the rows against the table. Risk "does not decrease"
/// allows two binomial standard errors of noise.
std::vector<AcceptanceCheck> CheckAcceptance(const std::vector<AcceptanceRow>& rows);

}  // namespace stride::datagen
