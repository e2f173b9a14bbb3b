#include "stride/navigation/navigate.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"

namespace stride::navigation {
namespace {

nlohmann::json NumberOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace

const char* NavigationOutcomeName(datagen::TrialOutcome outcome) {
  switch (outcome) {
    case datagen::TrialOutcome::kSuccess:
      return "reached";
    case datagen::TrialOutcome::kFall:
      return "fell";
    case datagen::TrialOutcome::kStuck:
      return "stuck";
    case datagen::TrialOutcome::kTimeout:
      return "timeout";
  }
  return "unknown";
}

NavigateResult Navigate(const terrain::HeightMap& map, const NavigateQuery& query,
                        const std::function<void(int, const NavigationRun&)>& progress) {
  // Cheap checks before any simulation or planning.
  if (query.runs < 1) STRIDE_THROW_INPUT("runs: expected at least 1, got " << query.runs);
  {
    planner::PlannerOptions options;
    planner::PlanQuery plan = query.plan;
    planner::ApplyPlannerVariant(query.plan.planner, &options, &plan);
  }
  if (query.plan.goals.size() != 1)
    STRIDE_THROW_INPUT("goal: expected one goal pose, got " << query.plan.goals.size());
  const RobotDescription robot = LoadRobot(query.plan.robot);
  const datagen::RolloutOptions options =
      query.rollout_config.empty() ? datagen::RolloutOptions{}
                                   : datagen::RolloutOptions::LoadFile(query.rollout_config);
  datagen::RolloutRunner runner(map, robot, options);
  const planner::Pose2D& qs = query.plan.start;
  const planner::Pose2D& qg = query.plan.goals.front();
  const datagen::Pose2 start{qs.x, qs.y, qs.yaw}, goal{qg.x, qg.y, qg.yaw};
  runner.CheckPoses(start, goal);
  runner.CheckStandingPose(goal, "goal");

  NavigateResult out;
  out.plan = planner::RunPlanQuery(map, query.plan);
  const planner::PlanResult& plan = out.plan.result;
  if (plan.status != planner::PlanStatus::kSuccess && query.keep_going) return out;
  if (plan.status != planner::PlanStatus::kSuccess)
    STRIDE_THROW_INPUT("no path: planner " << query.plan.planner << " returned "
                                           << planner::PlanStatusName(plan.status)
                                           << (plan.reason.empty() ? "" : " (") << plan.reason
                                           << (plan.reason.empty() ? "" : ")"));
  for (const planner::Pose3& p : plan.path)
    out.path.push_back({p.position.x(), p.position.y(), p.yaw});
  out.path.front() = start;
  if (out.path.size() == 1) out.path.push_back(out.path.front());  // start at the goal

  // A plan without a motion cost predicts no risk: judge it by the learned cost.
  const std::vector<planner::PlannedEdge>& judged =
      out.plan.learned_edges.empty() ? plan.edges : out.plan.learned_edges;
  datagen::PathFollower follower(runner, query.follower);
  follower.CheckPath(out.path);
  double length = 0.0, turn = 0.0;
  const RandomStream base(query.seed);
  for (int r = 0; r < query.runs; ++r) {
    NavigationRun run;
    run.follow =
        follower.Follow(out.path, base.Fork(static_cast<std::uint64_t>(r)), query.record_paths);
    if (run.follow.walk.invalid_spawn && query.keep_going) {
      ++out.invalid_spawns;
      continue;
    }
    if (run.follow.walk.invalid_spawn)
      STRIDE_THROW_INPUT("start (" << start.x << ", " << start.y << ", " << start.yaw
                                   << "): the robot does not settle standing there (run " << r
                                   << ")");
    const int walked = std::min<int>(run.follow.edges_walked, static_cast<int>(judged.size()));
    for (int k = 0; k < walked; ++k)
      run.max_risk_walked = std::max(run.max_risk_walked, static_cast<double>(judged[k].risk));
    length = run.follow.path_length;
    turn = run.follow.path_turn;
    switch (run.follow.walk.outcome) {
      case datagen::TrialOutcome::kSuccess:
        ++out.reached;
        break;
      case datagen::TrialOutcome::kFall:
        ++out.fell;
        break;
      case datagen::TrialOutcome::kStuck:
        ++out.stuck;
        break;
      case datagen::TrialOutcome::kTimeout:
        ++out.timeout;
        break;
    }
    out.runs.push_back(run);
    if (progress) progress(r + 1, out.runs.back());
  }
  out.time_limit = runner.TimeLimit(length, turn);
  out.step_time = runner.simulation().time_step();
  return out;
}

nlohmann::json NavigateJson(const NavigateResult& r, const std::string& planner) {
  const planner::PlanResult& plan = r.plan.result;
  nlohmann::json poses = nlohmann::json::array(), risk = nlohmann::json::array();
  for (const datagen::Pose2& p : r.path) poses.push_back({p.x, p.y, p.yaw});
  for (const planner::PlannedEdge& e :
       r.plan.learned_edges.empty() ? plan.edges : r.plan.learned_edges)
    risk.push_back(e.risk);
  nlohmann::json runs = nlohmann::json::array();
  double time = 0.0, energy = 0.0;
  double contact = 0.0;
  for (const NavigationRun& run : r.runs) {
    const datagen::TrialResult& w = run.follow.walk;
    const double contact_time = static_cast<double>(w.body_contact_steps) * r.step_time;
    runs.push_back({{"outcome", NavigationOutcomeName(w.outcome)},
                    {"time", w.time},
                    {"energy", w.energy},
                    {"distance", w.distance},
                    {"max_risk_walked", run.max_risk_walked},
                    {"edges_walked", run.follow.edges_walked},
                    {"body_contact_time", contact_time},
                    {"pushes", w.pushes},
                    {"friction", w.friction},
                    {"end",
                     {{"tilt", w.end.tilt},
                      {"speed", w.end.speed},
                      {"feet_in_contact", w.end.feet_in_contact}}}});
    contact += contact_time;
    if (w.outcome == datagen::TrialOutcome::kSuccess) {
      time += w.time;
      energy += w.energy;
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const int n = static_cast<int>(r.runs.size());
  return {{"planner", planner},
          {"plan",
           {{"status", planner::PlanStatusName(plan.status)},
            {"cost", plan.cost},
            {"max_risk", plan.max_risk},
            {"poses", poses},
            {"edge_risk", risk},
            {"vertices", plan.stats.vertices},
            {"edges", plan.stats.edges},
            {"pruned", plan.stats.pruned}}},
          {"time_limit", r.time_limit},
          {"runs", runs},
          {"summary",
           {{"runs", n},
            {"reached", r.reached},
            {"fell", r.fell},
            {"stuck", r.stuck},
            {"timeout", r.timeout},
            {"arrival_rate", n > 0 ? static_cast<double>(r.reached) / n : 0.0},
            {"mean_time", NumberOrNull(r.reached > 0 ? time / r.reached : nan)},
            {"mean_energy", NumberOrNull(r.reached > 0 ? energy / r.reached : nan)},
            {"mean_body_contact_time", n > 0 ? contact / n : 0.0}}}};
}

}  // namespace stride::navigation
