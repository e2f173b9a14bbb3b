#include "stride/planner/plan_query.h"

#include <cstdio>
#include <memory>

#include "stride/core/error.h"
#include "stride/core/robot.h"
#include "stride/inference/cost_model.h"

namespace stride::planner {

void ApplyPlannerVariant(const std::string& variant, PlannerOptions* options, PlanQuery* query) {
  if (variant == "artplanner") return;
  if (variant == "no_motion_cost") {
    query->shortest = true;
  } else if (variant == "no_pruning") {
    options->cost.risk_threshold = 1.0;
  } else if (variant == "motion_cost_optimizer") {
    options->search.graph = false;
  } else {
    std::string names;
    for (const char* name : kPlannerVariants) names += std::string(names.empty() ? "" : ", ") + name;
    STRIDE_THROW_INPUT("planner: unknown planner '" << variant << "'; expected one of " << names);
  }
}

PlanSetup PreparePlanQuery(const PlanQuery& plan_query) {
  PlanSetup s;
  s.query = plan_query;
  PlanQuery& query = s.query;
  s.robot = LoadRobot(query.robot);
  s.options = query.config.empty() ? PlannerOptions{} : PlannerOptions::LoadFile(query.config);
  ApplyPlannerVariant(query.planner, &s.options, &query);
  if (query.seed >= 0) s.options.sampling.seed = static_cast<std::uint64_t>(query.seed);
  if (query.max_time > 0) {
    s.options.sampling.max_time = query.max_time;
    s.options.time_budget = {query.max_time / kSamplingShare, 0.0};
    s.options.Validate();
  }
  if (query.goals.empty()) STRIDE_THROW_INPUT("goal: at least one goal pose is required");
  if (!query.shortest && query.weights.empty())
    STRIDE_THROW_INPUT("weights: a weights file is required (or shortest, the no-cost baseline)");
  if (query.threads < 1) STRIDE_THROW_INPUT("threads: expected at least 1, got " << query.threads);
  if (query.shortest) {
    s.time_max = 10.0;
    s.cost =
        std::make_unique<ShortestPathCost>(s.robot.max_speed, s.robot.max_yaw_rate, s.time_max);
  } else {
    auto learned = std::make_unique<LearnedMotionCost>(query.weights, query.threads, query.precision);
    s.time_max = learned->model().info().time_max;
    s.energy_max = learned->model().info().energy_max;
    s.learned = learned.get();
    s.cost = std::move(learned);
  }
  return s;
}

PlanAnswer RunPlanQuery(const terrain::HeightMap& map, const PlanQuery& plan_query) {
  PlanSetup s = PreparePlanQuery(plan_query);
  const PlanQuery& query = s.query;
  const RobotDescription& robot = s.robot;
  const PlannerOptions& options = s.options;
  PlanAnswer answer;
  answer.time_max = s.time_max;
  answer.energy_max = s.energy_max;
  Planner planner(robot, *s.cost, options);
  answer.result = planner.PlanToFarthest(map, query.start, query.goals, &answer.reached);
  if (query.shortest && !query.weights.empty() && answer.result.status == PlanStatus::kSuccess) {
    LearnedMotionCost learned(query.weights, query.threads, query.precision);
    answer.learned_edges = Planner(robot, learned, options).EvaluatePath(map, answer.result.path);
  }
  return answer;
}

nlohmann::json PlanJson(const PlanAnswer& answer, bool exploration) {
  const PlanResult& r = answer.result;
  nlohmann::json path = nlohmann::json::array(), edges = nlohmann::json::array();
  for (const auto& p : r.path)
    path.push_back({{"x", p.position.x()}, {"y", p.position.y()}, {"z", p.position.z()},
                    {"roll", p.roll}, {"pitch", p.pitch}, {"yaw", p.yaw}});
  for (const auto& e : r.edges)
    edges.push_back({{"time", e.time * answer.time_max},
                     {"energy", e.energy * answer.energy_max},
                     {"risk", e.risk},
                     {"cost", e.cost},
                     {"time_normalized", e.time},
                     {"energy_normalized", e.energy}});
  const auto& s = r.stats;
  nlohmann::json out = {{"status", PlanStatusName(r.status)},
                        {"path", path},
                        {"edges", edges},
                        {"cost", r.cost},
                        {"cost_before_refinement", r.cost_before_refinement},
                        {"max_risk", r.max_risk},
                        {"heading_change", r.heading_change},
                        {"stats",
                         {{"vertices", s.vertices},
                          {"edges", s.edges},
                          {"pruned", s.pruned},
                          {"samples", s.samples},
                          {"sampling_stop", s.sampling_stop},
                          {"sampling_area", s.sampling_area},
                          {"vertex_target", s.vertex_target},
                          {"budget_s", s.budget_s},
                          {"processing_s", s.processing_s},
                          {"sampling_s", s.sampling_s},
                          {"cost_query_s", s.cost_query_s},
                          {"search_s", s.search_s},
                          {"refine_s", s.refine_s},
                          {"total_s", s.total_s}}}};
  if (exploration) out["reached"] = answer.reached;
  if (!r.reason.empty()) out["reason"] = r.reason;
  return out;
}

std::string PlanSummary(const PlanAnswer& answer) {
  const PlanResult& r = answer.result;
  const auto& s = r.stats;
  char line[512];
  std::snprintf(line, sizeof(line),
                "%s: %zu poses, cost %.3f (%.3f before refinement), max risk %.2f; %d vertices, "
                "%lld edges, %lld pruned%s%s; %.3f s (processing %.3f, sampling %.3f, cost query "
                "%.3f, search %.3f, refinement %.3f)",
                PlanStatusName(r.status), r.path.size(), r.cost, r.cost_before_refinement,
                r.max_risk, s.vertices, static_cast<long long>(s.edges),
                static_cast<long long>(s.pruned), s.sampling_stop.empty() ? "" : ", sampling stopped by ",
                s.sampling_stop.c_str(), s.total_s, s.processing_s, s.sampling_s,
                s.cost_query_s, s.search_s, s.refine_s);
  return line;
}

}  // namespace stride::planner
