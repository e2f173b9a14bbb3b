// `stride bench plan`: how long one planning query takes, stage by stage.

#include "plan_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/planner/planner.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

struct BenchArgs {
  std::string weights{"weights/motion_cost.safetensors"};
  std::string types{"rough,stairs,obstacles,mixed,steps,walls"};
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string config;
  int terrains{6};
  int queries{4};
  int threads{2};
  bool json{false};
};

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::lround(q * (v.size() - 1)))];
}

// Summed risk of a path's edges under the learned cost (whose map pass is of
// the map the path was planned on; edges go relative to its origin).
double PathRisk(const planner::LearnedMotionCost& cost, const terrain::HeightMap& map,
                const std::vector<planner::Pose3>& path) {
  if (path.size() < 2) return 0;
  std::vector<float> edges, out(3 * (path.size() - 1));
  for (std::size_t k = 0; k + 1 < path.size(); ++k)
    for (const auto* p : {&path[k], &path[k + 1]})
      edges.insert(edges.end(), {static_cast<float>(p->position.x() - map.origin().x()),
                                 static_cast<float>(p->position.y() - map.origin().y()),
                                 static_cast<float>(p->yaw)});
  cost.Query(edges.data(), static_cast<std::int64_t>(path.size() - 1), out.data());
  double sum = 0;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) sum += out[3 * k + 2];
  return sum;
}

void Run(const BenchArgs& a) {
  if (a.weights.empty()) STRIDE_THROW_INPUT("--weights: expected a weights file");
  if (a.terrains < 1 || a.queries < 1)
    STRIDE_THROW_INPUT("--terrains and --queries: expected >= 1");
  const auto types = terrain::ParseTerrainTypes(a.types, "--types");
  const RobotDescription robot = LoadRobot(a.robot);
  const planner::PlannerOptions options =
      a.config.empty() ? planner::PlannerOptions{} : planner::PlannerOptions::LoadFile(a.config);
  planner::LearnedMotionCost cost(a.weights, a.threads);
  planner::Planner planner(robot, cost, options);
  // The paper's "No Motion Cost" planner on the same graph (same map, seed and
  // limits): the shortest valid path of the graph, scored afterwards by the
  // learned risk. Unrefined: refinement would move it off the graph, towards
  // the straight line.
  planner::ShortestPathCost no_cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  planner::PlannerOptions graph_only = options;
  graph_only.refinement.enabled = false;
  planner::Planner shortest(robot, no_cost, graph_only);
  const terrain::TerrainOptions terrain_options;
  std::map<std::string, std::vector<double>> stages;
  std::vector<double> totals, success_totals;
  // no_path and invalid answers return early (no search, or no sampling):
  // their times would flatter the distribution, so successes have their own.
  std::map<std::string, int> statuses, sampling_stops;
  struct RiskSums {
    int pairs{0};
    double learned{0}, shortest{0};
  };
  std::map<std::string, RiskSums> risk;
  const bool tty = !a.json && isatty(fileno(stderr));
  for (int t = 0; t < a.terrains; ++t) {
    const auto type = types[static_cast<std::size_t>(t) % types.size()];
    const terrain::HeightMap map =
        terrain::GenerateTerrain(terrain_options, type, 0.5, static_cast<std::uint64_t>(t));
    RandomStream rng(99, {static_cast<std::uint64_t>(t)});
    for (int q = 0; q < a.queries; ++q) {
      const planner::Pose2D start{rng.Uniform(-3, 3), rng.Uniform(-3, 3),
                                  rng.Uniform(-std::numbers::pi, std::numbers::pi)};
      const planner::Pose2D goal{rng.Uniform(-3, 3), rng.Uniform(-3, 3),
                                 rng.Uniform(-std::numbers::pi, std::numbers::pi)};
      const planner::PlanResult r = planner.Plan(map, start, goal);
      ++statuses[planner::PlanStatusName(r.status)];
      const auto& s = r.stats;
      totals.push_back(s.total_s);
      if (r.status == planner::PlanStatus::kSuccess) success_totals.push_back(s.total_s);
      ++sampling_stops[s.sampling_stop.empty() ? "none" : s.sampling_stop];
      stages["processing_s"].push_back(s.processing_s);
      stages["sampling_s"].push_back(s.sampling_s);
      stages["cost_query_s"].push_back(s.cost_query_s);
      stages["search_s"].push_back(s.search_s);
      stages["refine_s"].push_back(s.refine_s);
      if (r.status == planner::PlanStatus::kSuccess) {
        // Before the next learned plan: `cost` still holds this map's pass.
        const planner::PlanResult b = shortest.Plan(map, start, goal);
        if (b.status == planner::PlanStatus::kSuccess) {
          // Both paths scored the same way, apart from the planner's bookkeeping.
          const double learned = PathRisk(cost, map, r.path);
          const double baseline = PathRisk(cost, map, b.path);
          for (const char* key : {"all", terrain::TerrainTypeName(type)}) {
            auto& sums = risk[key];
            ++sums.pairs;
            sums.learned += learned;
            sums.shortest += baseline;
          }
        }
      }
      if (tty)
        std::fprintf(stderr, "\rbench plan: %zu/%d queries", totals.size(), a.terrains * a.queries);
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  nlohmann::json st = nlohmann::json::object();
  for (const auto& [name, v] : stages)
    st[name] = {{"median_s", Percentile(v, 0.5)},
                {"p95_s", Percentile(v, 0.95)},
                {"max_s", Percentile(v, 1.0)}};
  nlohmann::json risk_json = nlohmann::json::object();
  for (const auto& [key, sums] : risk)
    risk_json[key] = {{"pairs", sums.pairs},
                      {"learned_mean", sums.learned / sums.pairs},
                      {"shortest_mean", sums.shortest / sums.pairs}};
  const nlohmann::json out = {{"queries", totals.size()},
                              {"median_s", Percentile(totals, 0.5)},
                              {"p95_s", Percentile(totals, 0.95)},
                              {"max_s", Percentile(totals, 1.0)},
                              {"success",
                               {{"queries", success_totals.size()},
                                {"median_s", Percentile(success_totals, 0.5)},
                                {"p95_s", Percentile(success_totals, 0.95)},
                                {"max_s", Percentile(success_totals, 1.0)}}},
                              {"stages", st},
                              {"statuses", statuses},
                              {"sampling_stops", sampling_stops},
                              {"path_risk", risk_json},
                              {"threads", a.threads}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf(
      "planning time over %zu queries (%d terrains x %d start-goal pairs, 8 m x 8 m at 4 cm, %d "
      "threads)\n",
      totals.size(), a.terrains, a.queries, a.threads);
  std::printf("  %-14s %10s %10s %10s\n", "stage", "median s", "p95 s", "max s");
  for (const auto& [name, v] : stages)
    std::printf("  %-14s %10.3f %10.3f %10.3f\n", name.c_str(), Percentile(v, 0.5),
                Percentile(v, 0.95), Percentile(v, 1.0));
  std::printf("  %-14s %10.3f %10.3f %10.3f\n", "total", Percentile(totals, 0.5),
              Percentile(totals, 0.95), Percentile(totals, 1.0));
  std::printf("  %-14s %10.3f %10.3f %10.3f   (%zu successful queries only)\n", "total, success",
              Percentile(success_totals, 0.5), Percentile(success_totals, 0.95),
              Percentile(success_totals, 1.0), success_totals.size());
  std::printf("  statuses: %s\n", nlohmann::json(statuses).dump().c_str());
  std::printf("  sampling stopped by: %s\n", nlohmann::json(sampling_stops).dump().c_str());
  std::printf(
      "summed predicted risk along the path, learned cost vs shortest valid path (same graph)\n");
  std::printf("  %-16s %6s %10s %10s\n", "terrain", "pairs", "learned", "shortest");
  for (const auto& [key, sums] : risk)
    std::printf("  %-16s %6d %10.3f %10.3f\n", key.c_str(), sums.pairs, sums.learned / sums.pairs,
                sums.shortest / sums.pairs);
}

}  // namespace

void RegisterPlanBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "plan", "Planning-time distribution over generated terrains");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")
      ->capture_default_str();
  cmd->add_option("--types", a->types, "Terrain types, comma-separated, used in turn")
      ->capture_default_str();
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  cmd->add_option("--config", a->config, "Planner config (default: built-in)");
  cmd->add_option("--terrains", a->terrains, "Generated terrains")->capture_default_str();
  cmd->add_option("--queries", a->queries, "Random start-goal pairs per terrain")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads of the cost query")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
