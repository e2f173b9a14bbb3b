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
  std::string weights;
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

void Run(const BenchArgs& a) {
  if (a.weights.empty()) STRIDE_THROW_INPUT("--weights is required");
  const RobotDescription robot = LoadRobot(a.robot);
  const planner::PlannerOptions options =
      a.config.empty() ? planner::PlannerOptions{} : planner::PlannerOptions::LoadFile(a.config);
  planner::LearnedMotionCost cost(a.weights, a.threads);
  planner::Planner planner(robot, cost, options);
  const terrain::TerrainOptions terrain_options;
  const terrain::TerrainType types[] = {
      terrain::TerrainType::kRough, terrain::TerrainType::kStairs, terrain::TerrainType::kObstacles,
      terrain::TerrainType::kMixed, terrain::TerrainType::kSteps,  terrain::TerrainType::kWalls};
  std::map<std::string, std::vector<double>> stages;
  std::vector<double> totals;
  std::map<std::string, int> statuses;
  const bool tty = !a.json && isatty(fileno(stderr));
  for (int t = 0; t < a.terrains; ++t) {
    const auto type = types[t % 6];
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
      stages["processing_s"].push_back(s.processing_s);
      stages["sampling_s"].push_back(s.sampling_s);
      stages["cost_query_s"].push_back(s.cost_query_s);
      stages["search_s"].push_back(s.search_s);
      stages["refine_s"].push_back(s.refine_s);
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
  const nlohmann::json out = {{"queries", totals.size()},
                              {"median_s", Percentile(totals, 0.5)},
                              {"p95_s", Percentile(totals, 0.95)},
                              {"max_s", Percentile(totals, 1.0)},
                              {"stages", st},
                              {"statuses", statuses},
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
  std::printf("  statuses: %s\n", nlohmann::json(statuses).dump().c_str());
}

}  // namespace

void RegisterPlanBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "plan", "Planning-time distribution over generated terrains");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)");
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
