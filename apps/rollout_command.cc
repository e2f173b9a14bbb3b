// `stride rollout`: K disturbed goal-reaching trials of the simulated robot on
// one map, each trial's outcome and the labels (DESIGN.md, "Labels").

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <string>

#include "../bench/rollout_bench.h"
#include "commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/datagen/rollout.h"
#include "stride/datagen/rollout_report.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct RolloutArgs {
  std::string robot;
  std::string map;
  std::string config;
  std::string start;
  std::string goal;
  int trials{8};
  std::int64_t seed{0};
  bool no_pushes{false};
  bool json{false};
  std::string png;
};

// Draws the trial paths over the rendered map: successes white, failures red;
// each swing as a blue line from lift-off to touchdown with its foothold a
// green dot (magenta where the perceptive trot found no acceptable one).
// The picture places cell (i, j) at column i, row (cols - 1 - j) of the map
// area, which starts 6 pixels in from the left and the top (no title).
void SavePathsPng(const terrain::HeightMap& map, const datagen::RolloutResult& result,
                  const datagen::Pose2& goal, const std::string& path) {
  terrain::RenderOptions render;
  render.scale = std::max(1, 600 / std::max(map.rows(), map.cols()));
  cv::Mat image = terrain::RenderHeightMap(map, render);
  const int scale = render.scale;
  const auto pixel = [&](double x, double y) {
    const double i = (x - map.origin().x()) / map.resolution();
    const double j = (y - map.origin().y()) / map.resolution();
    return cv::Point2d(6 + (i + 0.5) * scale, 6 + (map.cols() - 1 - j + 0.5) * scale);
  };
  const auto dot = [&](const cv::Point2d& p, const cv::Vec3b& colour, int radius) {
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx) {
        const int px = static_cast<int>(std::lround(p.x)) + dx,
                  py = static_cast<int>(std::lround(p.y)) + dy;
        if (px >= 0 && py >= 0 && px < image.cols && py < image.rows)
          image.at<cv::Vec3b>(py, px) = colour;
      }
  };
  const auto line = [&](const cv::Point2d& a, const cv::Point2d& b, const cv::Vec3b& colour) {
    const int n = std::max(1, static_cast<int>(std::ceil(cv::norm(b - a))));
    for (int s = 0; s <= n; ++s) dot(a + (b - a) * (double(s) / n), colour, 0);
  };
  for (const datagen::TrialResult& t : result.trials)
    for (const auto& step : t.footsteps)
      line(pixel(step.liftoff.x(), step.liftoff.y()), pixel(step.touchdown.x(), step.touchdown.y()),
           cv::Vec3b(255, 150, 0));
  for (const datagen::TrialResult& t : result.trials)
    for (const auto& step : t.footsteps)
      dot(pixel(step.touchdown.x(), step.touchdown.y()),
          step.acceptable ? cv::Vec3b(60, 200, 60) : cv::Vec3b(220, 60, 220), 1);
  for (const datagen::TrialResult& t : result.trials) {
    const cv::Vec3b colour = t.outcome == datagen::TrialOutcome::kSuccess ? cv::Vec3b(255, 255, 255)
                                                                          : cv::Vec3b(40, 40, 230);
    for (std::size_t k = 1; k < t.path.size(); ++k)
      line(pixel(t.path[k - 1][0], t.path[k - 1][1]), pixel(t.path[k][0], t.path[k][1]), colour);
  }
  dot(pixel(goal.x, goal.y), cv::Vec3b(0, 200, 255), 2);
  terrain::WritePng(path, image);
}

void RunRollout(const RolloutArgs& a) {
  const RobotDescription robot = LoadRobot(a.robot);
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  datagen::RolloutOptions options =
      a.config.empty() ? datagen::RolloutOptions{} : datagen::RolloutOptions::LoadFile(a.config);
  if (a.no_pushes) options.pushes.enabled = false;
  const auto s = ParsePose(a.start, "--start");
  const auto g = ParsePose(a.goal, "--goal");
  const datagen::Pose2 start{s[0], s[1], s[2]}, goal{g[0], g[1], g[2]};
  datagen::RolloutRunner runner(map, robot, options);
  // Progress with an ETA on a terminal (stderr); nothing otherwise, so that
  // piped output stays byte-identical between identical runs.
  const bool terminal = isatty(fileno(stderr));
  const auto begin = std::chrono::steady_clock::now();
  const auto progress = [&](int done) {
    if (!terminal) return;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
    std::fprintf(stderr, "\rtrial %d/%d, eta %.0f s   ", done, a.trials,
                 elapsed / done * (a.trials - done));
    if (done == a.trials) std::fprintf(stderr, "\n");
  };
  const datagen::RolloutResult r =
      runner.Run(start, goal, a.trials, RandomStream(static_cast<std::uint64_t>(a.seed)),
                 !a.png.empty(), progress);
  if (!a.png.empty()) SavePathsPng(map, r, goal, a.png);
  const double rtf = r.wall_time > 0 ? r.sim_time / r.wall_time : 0.0;
  if (a.json) {
    PrintJson(datagen::RolloutReport(r, runner.TimeLimit(start, goal)));
    return;
  }
  for (std::size_t k = 0; k < r.trials.size(); ++k) {
    const datagen::TrialResult& t = r.trials[k];
    if (t.invalid_spawn) {
      std::printf("trial %3zu: invalid spawn (settle slide %.3f m, tilt %.3f rad)\n", k,
                  t.settle_slide, t.end.tilt);
      continue;
    }
    std::printf(
        "trial %3zu: %-7s  time %6.2f s  energy %8.1f J  friction %.2f  pushes %d  end: tilt %.3f "
        "rad, speed %.2f m/s, %d feet  max joint speed %.1f rad/s  settle slide %.3f m\n",
        k, datagen::OutcomeName(t.outcome), t.time, t.energy, t.friction, t.pushes, t.end.tilt,
        t.end.speed, t.end.feet_in_contact, t.max_joint_speed, t.settle_slide);
  }
  if (r.invalid_spawn)
    std::printf(
        "invalid spawn: the start pose does not settle; the run stopped at trial %zu and "
        "the labels mean nothing\n",
        r.trials.size() - 1);
  std::printf("labels: time %s s, energy %s J, risk %.3f (%d of %zu succeeded)\n",
              std::isfinite(r.labels.time) ? std::to_string(r.labels.time).c_str() : "none",
              std::isfinite(r.labels.energy) ? std::to_string(r.labels.energy).c_str() : "none",
              r.labels.risk, r.labels.n_success, r.trials.size());
  std::printf("sim: %lld steps, %.2f s simulated in %.2f s wall (%.1fx real time)\n",
              static_cast<long long>(r.steps), r.sim_time, r.wall_time, rtf);
  if (!a.png.empty()) std::printf("paths: %s\n", a.png.c_str());
}

}  // namespace

void RegisterRolloutCommands(CLI::App& root) {
  auto args = std::make_shared<RolloutArgs>();
  CLI::App* cmd = root.add_subcommand(
      "rollout",
      "K disturbed goal-reaching trials of the simulated robot; per-trial outcome and labels");
  cmd->add_option("--robot", args->robot, "Robot description (configs/robots/*.yaml)")->required();
  cmd->add_option("--map", args->map, "Height map (.npz)")->required();
  cmd->add_option("--start", args->start, "Start pose x,y,yaw (m, m, rad)")->required();
  cmd->add_option("--goal", args->goal, "Goal pose x,y,yaw (m, m, rad)")->required();
  cmd->add_option("--trials", args->trials, "Number of trials K")->check(CLI::Range(1, 100000));
  cmd->add_option("--seed", args->seed, "Random seed (trial k draws from stream (seed, k))")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--config", args->config,
                  "Trial settings (configs/rollout.yaml); built-in defaults if absent");
  cmd->add_flag("--no-pushes", args->no_pushes, "Disable random pushes");
  cmd->add_flag("--json", args->json, "Print one line of JSON");
  cmd->add_option("--png", args->png,
                  "Draw the trial paths, swings and footholds over the map into this PNG");
  cmd->callback([args] { RunRollout(*args); });
  RegisterRolloutBench(root);
}

}  // namespace stride::app
