// `stride navigate`: plan once, then walk the path R times in the simulation
// with pushes, and count arrivals and falls (DESIGN.md, "Closed loop").

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "../bench/navigate_bench.h"
#include "commands.h"
#include "plan_picture.h"
#include "stride/navigation/navigate.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct NavigateArgs {
  std::string weights, map, start, goal, config, rollout_config, png;
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string planner{"artplanner"};
  int runs{5};
  datagen::PathFollowerOptions follower;
  std::int64_t seed{0};
  int threads{2};
  bool json{false};
};

// The plan's picture with each run's trajectory on top: arrivals green,
// falls red with a cross where the robot fell, stuck and timeout orange with
// a square where the run ended.
void SaveNavigatePng(const terrain::HeightMap& map, const navigation::NavigateResult& r,
                     const planner::Pose2D& start, const planner::Pose2D& goal,
                     const std::string& planner, const std::string& path) {
  char title[200];
  std::snprintf(title, sizeof(title), "%s: reached %d of %zu, fell %d, stuck %d, timeout %d",
                planner.c_str(), r.reached, r.runs.size(), r.fell, r.stuck, r.timeout);
  terrain::RenderOptions render;
  cv::Mat image = DrawPlan(map, r.plan.result, start, {goal}, title, &render);
  const auto px = [&](float x, float y) {
    const Eigen::Vector2d q = terrain::MapToPixel(map, render, Eigen::Vector2d(x, y));
    return cv::Point(static_cast<int>(q.x()), static_cast<int>(q.y()));
  };
  for (const navigation::NavigationRun& run : r.runs) {
    const datagen::TrialResult& w = run.follow.walk;
    const bool reached = w.outcome == datagen::TrialOutcome::kSuccess;
    const bool fell = w.outcome == datagen::TrialOutcome::kFall;
    const cv::Scalar colour = reached ? cv::Scalar(60, 200, 60)
                              : fell  ? cv::Scalar(40, 40, 230)
                                      : cv::Scalar(0, 150, 255);
    for (std::size_t k = 1; k < w.path.size(); ++k)
      cv::line(image, px(w.path[k - 1][0], w.path[k - 1][1]), px(w.path[k][0], w.path[k][1]),
               colour, 2, cv::LINE_AA);
    if (reached || w.path.empty()) continue;
    cv::drawMarker(image, px(w.path.back()[0], w.path.back()[1]), colour,
                   fell ? cv::MARKER_TILTED_CROSS : cv::MARKER_SQUARE, 14, 2, cv::LINE_AA);
  }
  terrain::WritePng(path, image);
}

void RunNavigate(const NavigateArgs& a) {
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  navigation::NavigateQuery query;
  query.plan.weights = a.weights;
  query.plan.planner = a.planner;
  query.plan.threads = a.threads;
  query.plan.robot = a.robot;
  query.plan.config = a.config;
  query.plan.seed = a.seed;
  const auto s = ParsePose(a.start, "--start");
  const auto g = ParsePose(a.goal, "--goal");
  query.plan.start = {s[0], s[1], s[2]};
  query.plan.goals = {{g[0], g[1], g[2]}};
  query.rollout_config = a.rollout_config;
  query.runs = a.runs;
  query.follower = a.follower;
  query.seed = static_cast<std::uint64_t>(a.seed);
  query.record_paths = !a.png.empty();
  // Progress on stderr: with an ETA on a terminal, else one plain line a run.
  const bool terminal = isatty(fileno(stderr));
  const auto begin = std::chrono::steady_clock::now();
  const auto progress = [&](int done, const navigation::NavigationRun& run) {
    const char* outcome = navigation::NavigationOutcomeName(run.follow.walk.outcome);
    if (!terminal) {
      std::fprintf(stderr, "navigate: run %d/%d %s\n", done, a.runs, outcome);
      return;
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
    std::fprintf(stderr, "\rrun %d/%d %-7s eta %.0f s   ", done, a.runs, outcome,
                 elapsed / done * (a.runs - done));
    if (done == a.runs) std::fprintf(stderr, "\n");
  };
  const navigation::NavigateResult r = navigation::Navigate(map, query, progress);
  if (!a.png.empty())
    SaveNavigatePng(map, r, query.plan.start, query.plan.goals[0], a.planner, a.png);
  if (a.json) {
    PrintJson(navigation::NavigateJson(r, a.planner));
    return;
  }
  std::printf("plan (%s): %s\n", a.planner.c_str(), planner::PlanSummary(r.plan).c_str());
  for (std::size_t k = 0; k < r.runs.size(); ++k) {
    const navigation::NavigationRun& run = r.runs[k];
    const datagen::TrialResult& w = run.follow.walk;
    std::printf(
        "run %3zu: %-7s  time %6.2f s  energy %8.1f J  distance %5.2f m  max risk walked %.2f  "
        "edges walked %d/%zu  body contact %.2f s  pushes %d  friction %.2f\n",
        k, navigation::NavigationOutcomeName(w.outcome), w.time, w.energy, w.distance,
        run.max_risk_walked, run.follow.edges_walked, r.path.size() - 1,
        static_cast<double>(w.body_contact_steps) * r.step_time, w.pushes, w.friction);
  }
  std::printf("reached %d of %zu, fell %d, stuck %d, timeout %d (time limit %.1f s + pushes)\n",
              r.reached, r.runs.size(), r.fell, r.stuck, r.timeout, r.time_limit);
  if (!a.png.empty()) std::printf("picture: %s\n", a.png.c_str());
}

}  // namespace

void RegisterNavigateCommand(CLI::App& root) {
  auto a = std::make_shared<NavigateArgs>();
  CLI::App* cmd = root.add_subcommand(
      "navigate",
      "Plan once, then walk the path R times in the simulation with pushes; count arrivals, "
      "falls, stuck and timeouts");
  cmd->footer(
      "Planners (one planner, each configuration one setting away from artplanner):\n"
      "  artplanner             learned motion cost, risk pruning (edges with risk > 0.5 "
      "removed),\n"
      "                         graph search, Ceres refinement\n"
      "  no_motion_cost         the shortest valid path: same reachability, no learned cost\n"
      "  no_pruning             learned cost without the risk threshold\n"
      "  motion_cost_optimizer  no graph: the straight line, refined with Ceres on the learned\n"
      "                         cost (the paper's \"Motion Cost Planner\")\n"
      "Outcomes: reached (a settled arrival at the last pose), fell, stuck, timeout.");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)");
  cmd->add_option("--map", a->map, "Height map (.npz)")->required();
  cmd->add_option("--start", a->start, "Start pose x,y,yaw (map frame, m and rad)")->required();
  cmd->add_option("--goal", a->goal, "Goal pose x,y,yaw")->required();
  cmd->add_option("--planner", a->planner,
                  "artplanner, no_motion_cost, no_pruning or motion_cost_optimizer (see below)")
      ->capture_default_str();
  cmd->add_option("--runs", a->runs,
                  "Executions of the plan, each with its own pushes and friction")
      ->capture_default_str();
  cmd->add_option(
         "--seed", a->seed,
         "Seed of the planner's sampling and of the runs (run r draws from stream (seed, r))")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--config", a->config,
                  "Planner config (YAML, a 'planner' section; default: built-in)");
  cmd->add_option(
      "--rollout-config", a->rollout_config,
      "Trial settings: pushes, friction, outcome rules (configs/rollout.yaml; default: built-in)");
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  AddFollowerOptions(cmd, &a->follower);
  cmd->add_option("--threads", a->threads, "Threads of the cost query")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one line of JSON");
  cmd->add_option("--png", a->png,
                  "Draw the plan and the executed trajectories (falls marked) into this PNG");
  cmd->callback([a] { RunNavigate(*a); });
  RegisterNavigateBench(root);
}

}  // namespace stride::app
