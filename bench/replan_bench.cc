// `stride bench replan`: a robot walks across generated terrains, its
// robot-centred map scrolling by `step` per update; each update is planned
// warm (Planner::Replan) and, as the peer, cold (Planner::Plan with its own
// cost object) on the same map. The figure is the ratio of their times.

#include "replan_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "../apps/commands.h"
#include "../apps/replan_walk.h"
#include "stride/core/error.h"
#include "stride/core/robot.h"
#include "stride/inference/cost_model.h"
#include "stride/planner/planner.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

struct ReplanBenchArgs {
  std::string weights{"weights/motion_cost.safetensors"};
  std::string types{"rough,obstacles,stairs,mixed"};
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string config;
  double difficulty{0.3};
  int terrains{4};
  int threads{2};
  ReplanWalkOptions walk;
  bool json{false};
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void Run(const ReplanBenchArgs& a) {
  if (a.terrains < 1) STRIDE_THROW_INPUT("--terrains: expected >= 1, got " << a.terrains);
  if (a.threads < 1) STRIDE_THROW_INPUT("--threads: expected >= 1, got " << a.threads);
  if (!(a.difficulty >= 0 && a.difficulty <= 1))
    STRIDE_THROW_INPUT("--difficulty: expected [0, 1], got " << a.difficulty);
  const auto types = terrain::ParseTerrainTypes(a.types, "--types");
  const RobotDescription robot = LoadRobot(a.robot);
  const planner::PlannerOptions options =
      a.config.empty() ? planner::PlannerOptions{} : planner::PlannerOptions::LoadFile(a.config);
  // One cost object each: a cost serves one map at a time, and the warm
  // planner's must keep the map it updates.
  planner::LearnedMotionCost warm_cost(a.weights, a.threads), cold_cost(a.weights, a.threads);
  ReplanWalkOptions walk = a.walk;
  walk.quantum = warm_cost.model().info().feature_stride;  // scrolls that keep the map pass
  terrain::TerrainOptions terrain_options;
  // Room to walk `updates` steps along x with the window inside the world.
  const double length = a.walk.window + a.walk.updates * a.walk.step + 2.0;
  terrain_options.size = {length, a.walk.window + 2.0};

  std::vector<double> warm_s, cold_s, ratio;
  std::map<std::string, std::vector<double>> stage;
  std::vector<double> carried, revalidated, changed;
  int updates = 0, warm_ok = 0, cold_ok = 0, walks = 0;
  std::map<std::string, int> ends;
  const bool tty = isatty(fileno(stderr));
  for (int t = 0; t < a.terrains; ++t) {
    const auto type = types[t % types.size()];
    const terrain::HeightMap world =
        terrain::GenerateTerrain(terrain_options, type, a.difficulty, 100 + t);
    planner::Planner warm(robot, warm_cost, options), cold(robot, cold_cost, options);
    // From near the -x end towards the +x end, at the first y where the robot can stand.
    std::vector<ReplanStep> steps;
    for (const double y : {0.0, 1.0, -1.0, 2.0, -2.0}) {
      const planner::Pose2D start{-length / 2 + a.walk.window / 2, y, 0},
          goal{length / 2 - 1.0, y, 0};
      steps = ReplanWalk(world, warm, &cold, start, goal, walk);
      if (steps.front().warm.status != planner::PlanStatus::kInvalidStart) break;
    }
    ++walks;
    // How the walk ended: all its updates, or the status (and reason) of the one that failed.
    const auto& last = steps.back().warm;
    ++ends[static_cast<int>(steps.size()) == walk.updates ? std::string("all updates")
           : last.status == planner::PlanStatus::kSuccess
               ? std::string("arrived")
               : std::string(planner::PlanStatusName(last.status)) + ": " + last.reason];
    for (std::size_t k = 1; k < steps.size(); ++k) {  // the first update is cold for both
      const auto& s = steps[k];
      ++updates;
      warm_ok += s.warm.status == planner::PlanStatus::kSuccess;
      cold_ok += s.cold.status == planner::PlanStatus::kSuccess;
      if (!s.warm.stats.warm) continue;
      warm_s.push_back(s.warm.stats.total_s);
      cold_s.push_back(s.cold.stats.total_s);
      ratio.push_back(s.warm.stats.total_s / s.cold.stats.total_s);
      const auto& w = s.warm.stats;
      stage["processing_s"].push_back(w.processing_s);
      stage["sampling_s"].push_back(w.sampling_s);
      stage["cost_query_s"].push_back(w.cost_query_s);
      stage["search_s"].push_back(w.search_s);
      stage["refine_s"].push_back(w.refine_s);
      carried.push_back(w.carried);
      revalidated.push_back(w.revalidated);
      changed.push_back(static_cast<double>(w.changed_cells));
    }
    if (tty) std::fprintf(stderr, "\rbench replan: %d/%d terrains", t + 1, a.terrains);
  }
  if (tty) std::fprintf(stderr, "\n");
  const double warm_median = Median(warm_s), cold_median = Median(cold_s);
  nlohmann::json stages;
  for (const auto& [name, v] : stage) stages[name] = Median(v);
  const nlohmann::json out = {
      {"cpu", CpuModel()},
      {"threads", a.threads},
      {"window_m", a.walk.window},
      {"step_m", a.walk.step},
      {"new_data_m", a.walk.new_data},
      {"walks", walks},
      {"walk_ends", ends},
      {"updates", updates},
      {"warm_updates", warm_s.size()},
      {"warm_success", warm_ok},
      {"cold_success", cold_ok},
      {"warm_median_s", warm_median},
      {"cold_median_s", cold_median},
      {"ratio_of_medians", cold_median > 0 ? warm_median / cold_median : 0.0},
      {"median_ratio", Median(ratio)},
      {"max_warm_s", warm_s.empty() ? 0.0 : *std::max_element(warm_s.begin(), warm_s.end())},
      {"warm_stages_median_s", stages},
      {"carried_median", Median(carried)},
      {"revalidated_median", Median(revalidated)},
      {"changed_cells_median", Median(changed)}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf(
      "replanning on a %.0f m robot-centred map scrolled %.2f m per update (%d walks, %d updates; "
      "%s, %d threads)\n",
      a.walk.window, a.walk.step, walks, updates, CpuModel().c_str(), a.threads);
  std::printf("  per update        median s   max s\n");
  std::printf("  warm (Replan)      %8.4f  %6.4f\n", warm_median, out["max_warm_s"].get<double>());
  std::printf("  cold (Plan)        %8.4f  %6.4f\n", cold_median,
              cold_s.empty() ? 0.0 : *std::max_element(cold_s.begin(), cold_s.end()));
  std::printf("  warm / cold: %.2f (ratio of medians), %.2f (median of per-update ratios)\n",
              out["ratio_of_medians"].get<double>(), Median(ratio));
  std::printf("  warm stages (median s):");
  for (const auto& [name, v] : stage) std::printf(" %s %.4f", name.c_str(), Median(v));
  std::printf(
      "\n  successes: warm %d, cold %d of %d updates; carried %.0f vertices, revalidated %.0f, "
      "changed %.0f cells (medians)\n",
      warm_ok, cold_ok, updates, Median(carried), Median(revalidated), Median(changed));
  std::printf("  walks ended: %s\n", nlohmann::json(ends).dump().c_str());
}

}  // namespace

void RegisterReplanBench(CLI::App& root) {
  auto a = std::make_shared<ReplanBenchArgs>();
  CLI::App* cmd =
      BenchCommand(root).add_subcommand("replan",
                                        "Replanning on a scrolling robot-centred map: per-update "
                                        "time of a warm replan against a cold query");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")
      ->capture_default_str();
  cmd->add_option("--types", a->types, "Terrain types, comma-separated, used in turn")
      ->capture_default_str();
  cmd->add_option("--difficulty", a->difficulty, "Terrain difficulty, [0, 1]")
      ->capture_default_str();
  cmd->add_option("--terrains", a->terrains, "Walks, one per generated terrain")
      ->capture_default_str();
  cmd->add_option("--updates", a->walk.updates, "Replans per walk")->capture_default_str();
  cmd->add_option("--step", a->walk.step, "m walked between two updates")->capture_default_str();
  cmd->add_option("--window", a->walk.window, "m, side of the robot-centred map")
      ->capture_default_str();
  cmd->add_option("--new-data", a->walk.new_data,
                  "m, side of a square re-measured per update (0: none)")
      ->capture_default_str();
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  cmd->add_option("--config", a->config, "Planner config (default: built-in)");
  cmd->add_option("--threads", a->threads, "Threads of the cost network")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
