#pragma once

// One planning query as `stride plan` runs it, and as the Python
// `stride.plan` runs it: the motion cost (learned, or the shortest-path
// baseline), the planner on a map, and the result as path.json.

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "stride/planner/planner.h"

namespace stride::planner {

/// The planners `stride navigate` compares (paper, Tables 1-2): named
/// configurations of the one planner, each one setting away from
/// "artplanner" (learned cost, risk pruning, graph search, Ceres refinement):
///   "no_motion_cost": the shortest-path cost (PlanQuery::shortest) instead of the learned one;
///   "no_pruning": risk_threshold 1, no edge is removed for its risk;
///   "motion_cost_optimizer": no graph (PlannerOptions::Search::graph false):
///     the straight line refined on the learned cost (the "Motion Cost Planner").
inline constexpr const char* kPlannerVariants[] = {"artplanner", "no_motion_cost", "no_pruning",
                                                   "motion_cost_optimizer"};

struct PlanQuery {
  std::string weights;    ///< cost network (.safetensors); unused with `shortest`
  bool shortest{false};   ///< no motion cost: the shortest valid path (the paper's baseline)
  /// One of kPlannerVariants, applied over the config (and `shortest`).
  std::string planner{"artplanner"};
  int threads{2};         ///< threads of the cost query, >= 1
  /// Dot products of the cost network: "fp32" or "bf16" (fp32 where the CPU
  /// lacks bf16; inference::CostModel::Options::precision).
  std::string precision{"fp32"};
  std::string robot;      ///< robot file (reachability boxes, stance height)
  std::string config;     ///< planner config (a `planner` section); "" = built-in defaults
  std::int64_t seed{-1};  ///< sampling seed; < 0 keeps the config's
  /// s; > 0 replaces the config's sampling.max_time, and the time budget
  /// with one that leaves sampling this long (a benchmark that must not
  /// depend on the machine's load lets the vertex and edge limits stop
  /// sampling); <= 0 keeps the config's.
  double max_time{0.0};
  Pose2D start;
  /// One goal, or an exploration path: then the plan goes to the farthest
  /// reachable pose of it (Planner::PlanToFarthest).
  std::vector<Pose2D> goals;
};

struct PlanAnswer {
  PlanResult result;
  int reached{-1};          ///< index of the goal planned to (-1: none)
  double time_max{1.0};     ///< s, the cost's normaliser of time
  double energy_max{1.0};   ///< J, the cost's normaliser of energy
  /// With `shortest` and a weights file: the path's edges as the learned
  /// cost sees them (Planner::EvaluatePath), so that a path planned without
  /// a motion cost can be judged by it; empty otherwise.
  std::vector<PlannedEdge> learned_edges;
};

/// Sets what `variant` (one of kPlannerVariants) changes in `options` and `query`.
/// @throws InputError naming the variants for an unknown one.
void ApplyPlannerVariant(const std::string& variant, PlannerOptions* options, PlanQuery* query);

/// What a query plans with: the robot, the options (the config with the
/// variant, seed and max_time applied), the query after its variant, and the
/// motion cost with its normalisers of time and energy.
struct PlanSetup {
  RobotDescription robot;
  PlannerOptions options;
  PlanQuery query;
  std::unique_ptr<MotionCost> cost;
  LearnedMotionCost* learned{nullptr};  ///< `cost`, when it is the learned one
  double time_max{1.0};                 ///< s
  double energy_max{1.0};               ///< J
};

/// Loads the robot, the config and the weights of a query.
/// @throws InputError as RunPlanQuery.
PlanSetup PreparePlanQuery(const PlanQuery& query);

/// Runs one query: loads the robot, the config and the weights, plans.
/// @throws InputError if a file is bad, `weights` is empty without
///         `shortest`, `goals` is empty, `planner` is unknown, or the map or
///         a pose is bad input for the planner (see Planner::Plan).
PlanAnswer RunPlanQuery(const terrain::HeightMap& map, const PlanQuery& query);

/// The content of path.json: status, path (x, y, z, roll, pitch, yaw), edges
/// (time in s, energy in J, risk, cost and the normalised time and energy),
/// cost, cost_before_refinement, max_risk, heading_change (rad), stats, "reason" for an invalid
/// start or goal and for no_path (PlanResult::reason), and "reached" when
/// `exploration` (a path of goals).
nlohmann::json PlanJson(const PlanAnswer& answer, bool exploration);

/// One line: status, poses, cost, risk, graph size and the time of each stage.
std::string PlanSummary(const PlanAnswer& answer);

}  // namespace stride::planner
