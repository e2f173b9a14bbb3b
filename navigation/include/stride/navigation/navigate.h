#pragma once

// The closed loop (DESIGN.md, "Closed loop"): plan once with one of the named
// planner configurations (planner::kPlannerVariants), then walk the path R
// times in the physics of a trial with datagen's path follower, each run with
// its own pushes and friction. A plan is judged by what the robot did on it:
// arrivals, falls, stuck and timeouts are counted, not predicted.

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "stride/datagen/path_follower.h"
#include "stride/datagen/rollout.h"
#include "stride/planner/plan_query.h"
#include "stride/terrain/height_map.h"

namespace stride::navigation {

struct NavigateQuery {
  /// The planning query: weights, `planner` (the configuration), robot file,
  /// planner config, sampling seed, start and one goal.
  planner::PlanQuery plan;
  /// Trial settings (configs/rollout.yaml: simulation, controller, pushes,
  /// friction, the outcome rules); "" = built-in defaults.
  std::string rollout_config;
  datagen::PathFollowerOptions follower;
  int runs{5};            ///< executions of the one plan, >= 1
  std::uint64_t seed{0};  ///< run r draws its pushes and friction from RandomStream(seed).Fork(r)
  bool record_paths{false};  ///< keep each run's trajectory (TrialResult::path), for pictures
  /// The benchmark's mode (course_bench.h): a plan without a path returns
  /// with no runs (the plan's status says why), and a run whose spawn did not
  /// settle is counted in NavigateResult::invalid_spawns and left out of the
  /// runs, instead of either throwing.
  bool keep_going{false};
};

struct NavigationRun {
  datagen::FollowResult follow;
  /// The largest risk predicted for an edge the robot walked onto
  /// (FollowResult::edges_walked of them): the plan's own, or for
  /// no_motion_cost (whose cost predicts none) the learned cost's
  /// (PlanAnswer::learned_edges).
  double max_risk_walked{0.0};
};

struct NavigateResult {
  planner::PlanAnswer plan;
  /// What was followed: the plan's poses as x, y, yaw, the first replaced by
  /// the query's start (where the robot stands; the planner may have snapped it).
  std::vector<datagen::Pose2> path;
  std::vector<NavigationRun> runs;
  double time_limit{0.0};  ///< s, of a run without pushes (each push adds the push allowance)
  double step_time{0.0};   ///< s per physics step (body contact steps to seconds)
  int reached{0}, fell{0}, stuck{0}, timeout{0};
  int invalid_spawns{0};  ///< runs left out (NavigateQuery::keep_going only)
};

/// The closed loop's names of the outcomes: "reached", "fell", "stuck", "timeout".
const char* NavigationOutcomeName(datagen::TrialOutcome outcome);

/// Plans once, then follows the path `runs` times; `progress` (may be empty)
/// is called after each run with the number done and that run.
/// @throws InputError for runs < 1, an unknown planner, a bad file, a start
///         or goal off the map or inside an obstacle, and unless
///         query.keep_going, a plan without a path (naming the planner's
///         status and why) or a start where the robot cannot stand (an
///         invalid spawn).
NavigateResult Navigate(const terrain::HeightMap& map, const NavigateQuery& query,
                        const std::function<void(int, const NavigationRun&)>& progress = {});

/// {"planner", "plan": {status, cost, max_risk, poses [[x, y, yaw]...],
/// edge_risk (as max_risk_walked judges them), vertices, edges, pruned}, "time_limit", "runs":
/// [{outcome, time, energy, distance, max_risk_walked, edges_walked, body_contact_time, pushes,
/// friction, end}], "summary": {runs, reached, fell, stuck, timeout, arrival_rate, mean_time,
/// mean_energy (over arrivals, null without), mean_body_contact_time (over all runs)}}. No
/// wall-clock time: the same query and seed give the same JSON.
nlohmann::json NavigateJson(const NavigateResult& result, const std::string& planner);

}  // namespace stride::navigation
