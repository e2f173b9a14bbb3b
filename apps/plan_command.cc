// `stride plan`: one planning query with the learned motion cost.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "../bench/inpaint_bench.h"
#include "../bench/mapping_bench.h"
#include "../bench/plan_bench.h"
#include "commands.h"
#include "plan_picture.h"
#include "stride/core/error.h"
#include "stride/datagen/dataset_files.h"
#include "stride/planner/plan_query.h"
#include "stride/planner/planner.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct PlanArgs {
  std::string weights, map, start, goal, config, out, png, robot{"configs/robots/anymal_c.yaml"};
  std::string exploration;
  std::int64_t seed{-1};
  int threads{0};
  std::string precision{"fp32"};
  bool shortest{false};
};

planner::Pose2D ToPose(const std::array<double, 3>& p) { return {p[0], p[1], p[2]}; }

void Run(const PlanArgs& a) {
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  planner::PlanQuery query;
  query.weights = a.weights;
  query.shortest = a.shortest;
  query.threads = a.threads > 0 ? a.threads : 2;
  query.precision = a.precision;
  query.robot = a.robot;
  query.config = a.config;
  query.seed = a.seed;
  query.start = ToPose(ParsePose(a.start, "--start"));
  if (!a.exploration.empty()) {
    const nlohmann::json poses = datagen::ReadJsonFile(a.exploration);
    if (!poses.is_array() || poses.empty())
      STRIDE_THROW_INPUT(a.exploration << ": expected a JSON list of [x, y, yaw] poses");
    for (const auto& p : poses) {
      if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
        STRIDE_THROW_INPUT(a.exploration << ": every pose must be [x, y, yaw], got " << p.dump());
      query.goals.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    }
  } else {
    if (a.goal.empty()) STRIDE_THROW_INPUT("--goal is required (or --exploration-path FILE)");
    query.goals.push_back(ToPose(ParsePose(a.goal, "--goal")));
  }
  const planner::PlanAnswer answer = planner::RunPlanQuery(map, query);
  const planner::PlanResult& r = answer.result;
  const nlohmann::json out = planner::PlanJson(answer, !a.exploration.empty());
  if (!a.out.empty()) {
    std::ofstream f(a.out);
    if (!f) STRIDE_THROW_INPUT(a.out << ": cannot write");
    f << out.dump(1) << "\n";
    if (!f) STRIDE_THROW_INPUT(a.out << ": write failed");
  }
  const auto& s = r.stats;
  if (!a.png.empty()) {
    char title[160];
    std::snprintf(title, sizeof(title), "%s: %s, cost %.3f, max risk %.2f, %d vertices, %lld edges (%lld pruned)",
                  a.map.c_str(), planner::PlanStatusName(r.status), r.cost, r.max_risk, s.vertices,
                  static_cast<long long>(s.edges), static_cast<long long>(s.pruned));
    terrain::RenderOptions render;
    terrain::WritePng(a.png, DrawPlan(map, r, query.start, query.goals, title, &render));
  }
  if (!r.reason.empty())
    std::printf(r.status == planner::PlanStatus::kNoPath ? "%s: %s\n" : "%s: %s at the query pose\n",
                planner::PlanStatusName(r.status), r.reason.c_str());
  std::printf("%s\n", planner::PlanSummary(answer).c_str());
}

}  // namespace

void RegisterPlanCommand(CLI::App& root) {
  auto a = std::make_shared<PlanArgs>();
  CLI::App* cmd = root.add_subcommand("plan", "Plan a path with the learned motion cost (one query)");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)");
  cmd->add_option("--map", a->map, "Height map (.npz)")->required();
  cmd->add_option("--start", a->start, "Start pose x,y,yaw (map frame, m and rad)")->required();
  cmd->add_option("--goal", a->goal, "Goal pose x,y,yaw");
  cmd->add_option("--exploration-path", a->exploration, "Instead of --goal: a JSON list of [x, y, yaw]; plan to the farthest reachable");
  cmd->add_option("--config", a->config, "Planner config (YAML, a 'planner' section; default: built-in = configs/planner.yaml)");
  cmd->add_option("--robot", a->robot, "Robot file (reachability boxes, stance height)")->capture_default_str();
  cmd->add_option("--out", a->out, "Write the result as JSON (path.json)");
  cmd->add_option("--png", a->png, "Draw map, foothold layer, graph coloured by risk and the path");
  cmd->add_option("--seed", a->seed, "Sampling seed (overrides the config)");
  cmd->add_option("--threads", a->threads, "Threads of the cost query (default 2)");
  cmd->add_option("--precision", a->precision,
                  "Dot products of the cost network: fp32 (default) or bf16 (fp32 where the CPU lacks bf16)")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_flag("--shortest", a->shortest, "No motion cost: the shortest valid path (the paper's baseline)");
  cmd->callback([a] { Run(*a); });

  RegisterPlanBench(root);
  RegisterInpaintBench(root);
  RegisterMappingBench(root);
}

}  // namespace stride::app
