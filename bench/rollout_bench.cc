// `stride bench rollout`: how fast the physics trials run, one world per
// thread, against issue 12's targets (25x real time per core with every URDF
// collider on, two threads at least 1.8x one thread: the one-thread run is the
// peer of the two-thread run), and (with --acceptance) the success rates and
// label checks of issue 12's acceptance table.

#include "rollout_bench.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "../apps/commands.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/datagen/acceptance.h"
#include "stride/datagen/rollout.h"

namespace stride::app {
namespace {

// Issue 12's speed targets, on flat ground with every collider on.
constexpr double kTargetRealTimePerCore = 25.0;
constexpr double kTargetTwoThreadSpeedup = 1.8;

struct BenchArgs {
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string config;
  double sim_seconds{60.0};
  bool acceptance{false};
  std::string suite{"trials"};
  bool randomised_friction{false};
  std::vector<std::string> cases;  // --case: only these acceptance rows
  int trials{100};
  int threads{1};
  std::int64_t seed{0};
  bool json{false};
};

struct SpeedResult {
  std::int64_t steps{0};
  double sim_time{0.0};
  double wall_time{0.0};  // of the slowest thread
  double cpu_time{0.0};   // summed over the threads
  double controller_time{0.0};  // summed over the threads
  int successes{0};
  int trials{0};
};

int CountColliders(const datagen::RobotModel& model) {
  int n = static_cast<int>(model.base.shapes.size());
  for (const datagen::ModelLeg& leg : model.legs)
    for (const datagen::ModelBody& body : leg.bodies) n += static_cast<int>(body.shapes.size());
  return n;
}

// Each thread (its own RolloutRunner, its own world) walks its robot to goals
// 1.5 m ahead (no pushes) until it has simulated `sim_seconds`. The worlds are
// built before the clock starts.
SpeedResult MeasureSpeed(const terrain::HeightMap& map, const RobotDescription& robot,
                         datagen::RolloutOptions options, double sim_seconds, int threads) {
  options.pushes.enabled = false;
  std::vector<SpeedResult> per(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      datagen::RolloutRunner runner(map, robot, options);
      const datagen::Pose2 start{0.0, 0.0, 0.0}, goal{1.5, 0.0, 0.0};
      runner.CheckPoses(start, goal);
      const double cpu_begin = ThreadCpuSeconds();
      const auto begin = std::chrono::steady_clock::now();
      for (int k = 0; per[t].sim_time < sim_seconds; ++k) {
        const datagen::TrialResult r =
            runner.RunTrial(start, goal, RandomStream(7, {std::uint64_t(t), std::uint64_t(k)}));
        per[t].steps += r.steps;
        per[t].controller_time += r.controller_time;
        per[t].sim_time = per[t].steps * runner.simulation().time_step();
        per[t].successes += r.outcome == datagen::TrialOutcome::kSuccess;
        ++per[t].trials;
      }
      per[t].wall_time =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
      per[t].cpu_time = ThreadCpuSeconds() - cpu_begin;
    });
  for (std::thread& th : pool) th.join();
  SpeedResult sum;
  for (const SpeedResult& p : per) {
    sum.steps += p.steps;
    sum.sim_time += p.sim_time;
    sum.wall_time = std::max(sum.wall_time, p.wall_time);
    sum.cpu_time += p.cpu_time;
    sum.controller_time += p.controller_time;
    sum.successes += p.successes;
    sum.trials += p.trials;
  }
  return sum;
}

void RunSpeed(const BenchArgs& a, const RobotDescription& robot,
              const datagen::RolloutOptions& options) {
  struct Ground {
    const char* name;
    terrain::HeightMap map;
  };
  // Flat ground is what the targets are on; rough ground (more contacts) is
  // for information.
  const std::vector<Ground> grounds = {{"flat", datagen::FlatTestMap()},
                                       {"rough", datagen::RoughTestMap()}};
  const std::string cpu = CpuModel();
  const int colliders = CountColliders(datagen::LoadRobotModel(robot));
  if (!a.json) {
    std::printf("cpu: %s (%u hardware threads here); time step %.4f s; all %d URDF colliders on\n",
                cpu.c_str(), std::thread::hardware_concurrency(), options.simulation.time_step,
                colliders);
    std::printf("%-6s %7s %10s %12s %9s %9s %9s %9s %9s\n", "ground", "threads", "steps/s",
                "steps/s/core", "RTF/core", "RTF/cpu-s", "vs 1 thr", "ctrl %", "success");
  }
  nlohmann::json rows = nlohmann::json::array();
  double flat_rtf_per_core = 0.0, flat_speedup = 0.0;
  for (const Ground& g : grounds) {
    double single = 0.0;
    for (const int threads : {1, 2}) {
      const SpeedResult r = MeasureSpeed(g.map, robot, options, a.sim_seconds, threads);
      const double steps_per_s = r.steps / r.wall_time;
      const double rtf_per_core = r.sim_time / r.wall_time / threads;
      const double rtf_per_cpu_s = r.cpu_time > 0 ? r.sim_time / r.cpu_time : 0.0;
      // The controller's share of a step's time (issue 13: at most 20 %).
      const double controller_share = r.cpu_time > 0 ? r.controller_time / r.cpu_time : 0.0;
      if (threads == 1) single = steps_per_s;
      const double speedup = steps_per_s / single;  // throughput against the 1-thread peer
      if (g.name == std::string("flat")) {
        if (threads == 1) flat_rtf_per_core = rtf_per_core;
        if (threads == 2) flat_speedup = speedup;
      }
      if (a.json) {
        rows.push_back({{"ground", g.name},
                        {"threads", threads},
                        {"steps_per_s", steps_per_s},
                        {"real_time_factor_per_core", rtf_per_core},
                        {"real_time_factor_per_cpu_s", rtf_per_cpu_s},
                        {"speedup", speedup},
                        {"controller_share", controller_share},
                        {"success", r.successes},
                        {"trials", r.trials}});
      } else {
        std::printf("%-6s %7d %10.0f %12.0f %8.1fx %8.1fx %8.2fx %8.1f%% %4d/%-4d\n", g.name,
                    threads, steps_per_s, steps_per_s / threads, rtf_per_core, rtf_per_cpu_s,
                    speedup, 100.0 * controller_share, r.successes, r.trials);
      }
    }
  }
  const bool rtf_ok = flat_rtf_per_core >= kTargetRealTimePerCore;
  const bool speedup_ok = flat_speedup >= kTargetTwoThreadSpeedup;
  if (a.json) {
    PrintJson({{"benchmark", "rollout"},
               {"cpu", cpu},
               {"hardware_threads", std::thread::hardware_concurrency()},
               {"time_step", options.simulation.time_step},
               {"colliders", colliders},
               {"rows", rows},
               {"targets",
                {{"real_time_factor_per_core", kTargetRealTimePerCore},
                 {"two_thread_speedup", kTargetTwoThreadSpeedup}}},
               {"flat",
                {{"real_time_factor_per_core", flat_rtf_per_core},
                 {"two_thread_speedup", flat_speedup},
                 {"passed", rtf_ok && speedup_ok}}}});
    return;
  }
  std::printf("\nflat ground, against issue 12's targets:\n");
  std::printf("  [%s] real time per core, 1 thread: %.1fx (target >= %.0fx)\n",
              rtf_ok ? "pass" : "FAIL", flat_rtf_per_core, kTargetRealTimePerCore);
  std::printf("  [%s] throughput, 2 threads / 1 thread: %.2fx (target >= %.1fx)\n",
              speedup_ok ? "pass" : "FAIL", flat_speedup, kTargetTwoThreadSpeedup);
  if (std::thread::hardware_concurrency() < 2)
    std::printf("  (one hardware thread here: the 2-thread figure cannot reach its target)\n");
}

void RunAcceptanceTable(const BenchArgs& a, const RobotDescription& robot,
                        const datagen::RolloutOptions& options) {
  const bool terminal = isatty(fileno(stderr));
  const datagen::AcceptanceSuite suite = datagen::ParseAcceptanceSuite(a.suite);
  const std::size_t cases = a.cases.empty()
                                ? datagen::AcceptanceCases(suite).size()
                                : std::set<std::string>(a.cases.begin(), a.cases.end()).size();
  std::size_t done = 0;
  const auto begin = std::chrono::steady_clock::now();
  const auto rows = datagen::RunAcceptance(
      robot, options, a.trials, static_cast<std::uint64_t>(a.seed),
      [&](const datagen::AcceptanceRow& r) {
        ++done;
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
        const double eta = elapsed / done * (cases - done);
        std::fprintf(
            stderr,
            terminal ? "\r[%zu/%zu] %-16s eta %4.0f s   " : "[%zu/%zu] %s done, eta %.0f s\n", done,
            cases, r.name.c_str(), eta);
      },
      a.threads, suite, a.randomised_friction, a.cases);
  if (terminal) std::fprintf(stderr, "\n");
  const bool nominal = suite == datagen::AcceptanceSuite::kTerrain && !a.randomised_friction;
  const auto checks = datagen::CheckAcceptance(rows, options, suite);
  bool all = true;
  for (const auto& c : checks) all = all && c.passed;
  if (a.json) {
    nlohmann::json jr = nlohmann::json::array(), jc = nlohmann::json::array();
    const auto num = [](double v) {
      return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
    };
    for (const auto& r : rows) {
      const bool valid = r.valid_trials() > 0;
      jr.push_back({{"case", r.name},
                    {"trials", r.trials},
                    {"invalid_spawns", r.invalid_spawns},
                    {"success_rate", valid ? nlohmann::json(r.success_rate) : nullptr},
                    {"risk", valid ? nlohmann::json(r.labels.risk) : nullptr},
                    {"time", num(r.labels.time)},
                    {"median_time", num(datagen::Median(r.success_times))},
                    {"energy", num(r.labels.energy)},
                    {"falls", r.outcomes[1]},
                    {"timeouts", r.outcomes[2]},
                    {"stuck", r.outcomes[3]}});
    }
    for (const auto& c : checks)
      jc.push_back(
          {{"requirement", c.requirement}, {"measured", c.measured}, {"passed", c.passed}});
    PrintJson({{"benchmark", "rollout_acceptance"},
               {"suite", a.suite},
               {"seed", a.seed},
               {"friction", nominal ? "nominal" : "randomised"},
               {"cases", jr},
               {"checks", jc},
               {"passed", all}});
    return;
  }
  std::printf("%-16s %5s %8s %8s %6s %8s %8s %9s %5s %5s %5s\n", "case", "K", "invalid",
              "success", "risk", "time s", "median s", "energy J", "fall", "stuck", "t/o");
  // "-" where there is nothing to average (no valid trial, no success).
  const auto cell = [](double v, int width, int digits, const char* unit = "") {
    char text[64];
    if (std::isfinite(v))
      std::snprintf(text, sizeof text, "%*.*f%s", width - int(std::strlen(unit)), digits, v, unit);
    else
      std::snprintf(text, sizeof text, "%*s", width, "-");
    return std::string(text);
  };
  for (const auto& r : rows) {
    const bool valid = r.valid_trials() > 0;
    const double nan = std::nan("");
    std::printf("%-16s %5d %8d %s %s %s %s %s %5d %5d %5d\n", r.name.c_str(), r.trials,
                r.invalid_spawns,
                cell(valid ? 100 * r.success_rate : nan, 8, 1, "%").c_str(),
                cell(valid ? r.labels.risk : nan, 6, 3).c_str(), cell(r.labels.time, 8, 2).c_str(),
                cell(datagen::Median(r.success_times), 8, 2).c_str(),
                cell(r.labels.energy, 9, 1).c_str(), r.outcomes[1], r.outcomes[3],
                r.outcomes[2]);
  }
  std::printf(
      "(invalid: spawns that failed, neither success nor failure; success and risk are "
      "over the valid trials; time and energy are means over successes)\n");
  std::printf("(foot friction: %s)\n\n",
              nominal ? "the robot's own in every trial; --randomised-friction draws it as configured"
                      : "drawn per trial as configured (trial.friction_scale)");
  for (const auto& c : checks)
    std::printf("[%s] %s: %s\n", c.passed ? "pass" : "FAIL", c.requirement.c_str(),
                c.measured.c_str());
  std::printf("\n%s\n", all ? "all checks pass" : "some checks FAIL");
}

}  // namespace

void RegisterRolloutBench(CLI::App& root) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "rollout",
      "Physics trial speed (real time per core, 1 and 2 threads, against issue 12's targets); "
      "--acceptance: issue 12's table");
  cmd->add_option("--robot", args->robot, "Robot description")->capture_default_str();
  cmd->add_option("--config", args->config,
                  "Trial settings (configs/rollout.yaml); built-in defaults if absent");
  cmd->add_option("--sim-seconds", args->sim_seconds, "Simulated seconds per thread and case")
      ->check(CLI::Range(0.1, 1e5))
      ->capture_default_str();
  cmd->add_flag("--acceptance", args->acceptance,
                "Run the acceptance cases instead of the speed table");
  cmd->add_option("--suite", args->suite,
                  "Acceptance table: 'trials' (issue 12: flat ground, pushes, slopes) or 'terrain' "
                  "(issue 13: steps, stairs, gap, ramps, bumps)")
      ->check(CLI::IsMember({"trials", "terrain"}))
      ->capture_default_str();
  cmd->add_flag("--randomised-friction", args->randomised_friction,
                "Terrain suite: draw each trial's foot friction as the config says (default: the "
                "robot's own friction, so the table judges the controller on geometry alone)");
  cmd->add_option("--case", args->cases,
                  "Run only this acceptance case (repeatable; its trials are the same as in the "
                  "whole table); the checks that need other rows are left out");
  cmd->add_option("--trials", args->trials, "Trials K per acceptance case")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--threads", args->threads,
                  "Acceptance cases run on this many threads (the table does not depend on it)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of the acceptance trials")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--json", args->json, "Print one line of JSON");
  cmd->callback([args] {
    const RobotDescription robot = LoadRobot(args->robot);
    const datagen::RolloutOptions options = args->config.empty()
                                                ? datagen::RolloutOptions{}
                                                : datagen::RolloutOptions::LoadFile(args->config);
    if (args->acceptance) {
      RunAcceptanceTable(*args, robot, options);
    } else {
      RunSpeed(*args, robot, options);
    }
  });
}

}  // namespace stride::app
