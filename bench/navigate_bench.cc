// `stride bench navigate`: planners compared by what the robot did on their
// paths (DESIGN.md, "Closed loop"; navigation/course_bench.h).

#include "navigate_bench.h"

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/navigation/course_bench.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct BenchArgs {
  navigation::CourseBenchOptions options;
  std::string weights{"weights/motion_cost.safetensors"};
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string types{"rough,steps,stairs,obstacles,rails,gaps,pits,stepping_stones,walls,mixed"};
  std::string planners;
  std::vector<double> difficulty{0.0, 0.8};
  std::string out, png;
  std::int64_t seed{1};
  int threads{2};
  int shard{0}, num_shards{1};
  bool json{false};
};

std::vector<std::string> SplitList(const std::string& list) {
  std::vector<std::string> out;
  std::size_t begin = 0;
  while (begin < list.size()) {
    const std::size_t end = std::min(list.find(',', begin), list.size());
    out.push_back(list.substr(begin, end - begin));
    begin = end + 1;
  }
  return out;
}

std::string Rate(const nlohmann::json& g) {
  if (g["arrival_rate"].is_null()) return "-";
  char s[64];
  std::snprintf(s, sizeof(s), "%3.0f%% [%2.0f-%3.0f]", 100 * g["arrival_rate"].get<double>(),
                100 * g["arrival_ci95"][0].get<double>(), 100 * g["arrival_ci95"][1].get<double>());
  return s;
}

std::string Number(const nlohmann::json& v, const char* format) {
  if (v.is_null()) return "-";
  char s[32];
  std::snprintf(s, sizeof(s), format, v.get<double>());
  return s;
}

void PrintGroup(const char* title, const nlohmann::json& summary, const char* group,
                const std::vector<std::string>& planners) {
  std::printf("%s\n", title);
  std::printf("  %-22s %16s %5s %5s %5s %7s %7s %7s %7s %8s %7s %9s %9s\n", "planner",
              "arrival [95% CI]", "runs", "fell", "stuck", "timeout", "no path", "contact",
              "time s", "energy J", "plan s", "risk mean", "risk p95");
  for (const std::string& name : planners) {
    const nlohmann::json& g = summary["planners"][name][group];
    std::printf("  %-22s %16s %5d %5d %5d %7d %7d %7d %7s %8s %7s %9s %9s\n", name.c_str(),
                Rate(g).c_str(), g["runs"].get<int>(), g["fell"].get<int>(), g["stuck"].get<int>(),
                g["timeout"].get<int>(), g["no_path"].get<int>(), g["collision_runs"].get<int>(),
                Number(g["mean_time"], "%.1f").c_str(), Number(g["mean_energy"], "%.0f").c_str(),
                Number(g["plan_time_median"], "%.2f").c_str(),
                Number(g["path_risk_mean"], "%.2f").c_str(),
                Number(g["path_risk_p95"], "%.2f").c_str());
  }
}

// Arrival rate by terrain type (groups) and planner (bars), with the 95%
// interval as a whisker; "all" and "hard" first.
void SavePng(const nlohmann::json& summary, const std::vector<std::string>& planners,
             const std::vector<std::string>& types, const std::string& path) {
  std::vector<std::pair<std::string, std::string>> groups = {{"all", "all"}, {"hard", "hard"}};
  for (const std::string& t : types) groups.push_back({t, "by_type"});
  const int bar = 14, gap = 22, left = 60, top = 50, height = 300;
  const int group_w = bar * static_cast<int>(planners.size()) + gap;
  const int width = left + group_w * static_cast<int>(groups.size()) + 20;
  const int legend_top = top + height + 135;
  const int legend_rows = (static_cast<int>(planners.size()) + 2) / 3;
  cv::Mat im(legend_top + 18 * legend_rows + 10, std::max(width, 540), CV_8UC3,
             cv::Scalar(255, 255, 255));
  const cv::Scalar ink(40, 40, 40);
  const auto text = [&](const std::string& s, int x, int y, double scale = 0.4) {
    cv::putText(im, s, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale, ink, 1, cv::LINE_AA);
  };
  char title[160];
  std::snprintf(title, sizeof(title), "arrival rate by planner and terrain (%d courses, %d hard)",
                summary["courses"].get<int>(), summary["hard_courses"].get<int>());
  text(title, left, 25, 0.5);
  for (int k = 0; k <= 4; ++k) {
    const int y = top + height - k * height / 4;
    cv::line(im, cv::Point(left - 4, y), cv::Point(im.cols - 10, y), cv::Scalar(225, 225, 225), 1);
    text(std::to_string(25 * k) + "%", 15, y + 4);
  }
  const cv::Scalar colours[] = {{60, 160, 60}, {60, 60, 220}, {200, 130, 40}, {40, 170, 230}};
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const int x0 = left + static_cast<int>(g) * group_w;
    for (std::size_t p = 0; p < planners.size(); ++p) {
      const nlohmann::json& planner = summary["planners"][planners[p]];
      const nlohmann::json* s = nullptr;
      if (groups[g].second == "by_type") {
        if (planner["by_type"].contains(groups[g].first)) s = &planner["by_type"][groups[g].first];
      } else {
        s = &planner[groups[g].first];
      }
      if (s == nullptr || (*s)["arrival_rate"].is_null()) continue;
      const int x = x0 + static_cast<int>(p) * bar;
      const auto y_of = [&](double r) {
        return top + height - static_cast<int>(std::lround(r * height));
      };
      cv::rectangle(im, cv::Point(x, y_of((*s)["arrival_rate"].get<double>())),
                    cv::Point(x + bar - 2, top + height), colours[p % 4], cv::FILLED);
      const int xc = x + bar / 2 - 1;
      cv::line(im, cv::Point(xc, y_of((*s)["arrival_ci95"][0].get<double>())),
               cv::Point(xc, y_of((*s)["arrival_ci95"][1].get<double>())), ink, 1);
    }
    // The group's name, turned to fit under its bars.
    cv::Mat label(16, 120, CV_8UC3, cv::Scalar(255, 255, 255));
    // Right-aligned: after the turn its end is next to the axis.
    int baseline = 0;
    const int w =
        cv::getTextSize(groups[g].first, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &baseline).width;
    cv::putText(label, groups[g].first, cv::Point(std::max(2, label.cols - w - 2), 12),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
    cv::rotate(label, label, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int lx = x0 + group_w / 2 - gap / 2 - 8;
    if (lx >= 0 && lx + label.cols <= im.cols && top + height + 6 + label.rows <= im.rows)
      label.copyTo(im(cv::Rect(lx, top + height + 6, label.cols, label.rows)));
  }
  for (std::size_t p = 0; p < planners.size(); ++p) {
    const int x = left + 170 * static_cast<int>(p % 3);
    const int y = legend_top + 10 + 18 * static_cast<int>(p / 3);
    cv::rectangle(im, cv::Point(x, y - 9), cv::Point(x + 12, y + 1), colours[p % 4], cv::FILLED);
    text(planners[p], x + 18, y);
  }
  terrain::WritePng(path, im);
}

void Run(BenchArgs& a) {
  navigation::CourseBenchOptions& o = a.options;
  o.weights = a.weights;
  o.robot = a.robot;
  o.types = terrain::ParseTerrainTypes(a.types, "--types");
  o.planners = SplitList(a.planners);
  if (a.difficulty.size() != 2)
    STRIDE_THROW_INPUT("--difficulty: expected two numbers lo,hi, got " << a.difficulty.size());
  o.difficulty = {a.difficulty[0], a.difficulty[1]};
  if (a.seed < 0) STRIDE_THROW_INPUT("--seed: expected a non-negative integer, got " << a.seed);
  o.seed = static_cast<std::uint64_t>(a.seed);
  o.Validate();
  navigation::CourseBenchJob job;
  job.threads = a.threads;
  job.directory = a.out;
  job.shard = a.shard;
  job.num_shards = a.num_shards;
  job.quiet = a.json;
  if (!a.json)
    std::fprintf(
        stderr, "bench navigate: %d courses (%.0f m), %zu planners, %d runs each, %d threads%s%s\n",
        o.courses, o.size, o.PlannerNames().size(), o.runs, a.threads,
        a.out.empty() ? "" : ", records in ", a.out.c_str());
  const std::vector<nlohmann::json> records = navigation::RunCourseBench(o, job);
  const nlohmann::json summary = navigation::SummarizeCourses(records, o);
  const std::vector<std::string> planners = o.PlannerNames();
  std::vector<std::string> types;
  for (auto t : o.types)
    if (std::find(types.begin(), types.end(), terrain::TerrainTypeName(t)) == types.end())
      types.push_back(terrain::TerrainTypeName(t));
  if (!a.png.empty()) SavePng(summary, planners, types, a.png);
  if (a.json) {
    PrintJson(summary);
    return;
  }
  const int done = summary["courses"].get<int>();
  if (done < o.courses)
    std::printf("%d of %d courses recorded (the other shards' are missing)\n", done, o.courses);
  char title[200];
  std::snprintf(title, sizeof(title),
                "all courses (%d; %d runs of each plan; a course without a path counts as %d runs "
                "that did not arrive)",
                done, o.runs, o.runs);
  PrintGroup(title, summary, "all", planners);
  std::snprintf(title, sizeof(title), "hard courses (difficulty >= %.2f: %d)", o.hard_difficulty,
                summary["hard_courses"].get<int>());
  PrintGroup(title, summary, "hard", planners);
  std::printf("arrival rate by terrain type\n  %-16s", "type");
  for (const std::string& p : planners) std::printf(" %22s", p.c_str());
  std::printf("\n");
  for (const std::string& t : types) {
    std::printf("  %-16s", t.c_str());
    for (const std::string& p : planners) {
      const nlohmann::json& by = summary["planners"][p]["by_type"];
      std::printf(" %22s", by.contains(t) ? Rate(by[t]).c_str() : "-");
    }
    std::printf("\n");
  }
  std::printf("predicted path risk against executed failure: AUROC %s over %d runs\n",
              Number(summary["risk_auroc"], "%.3f").c_str(), summary["risk_auroc_runs"].get<int>());
  if (!a.png.empty()) std::printf("picture: %s\n", a.png.c_str());
}

}  // namespace

void AddFollowerOptions(CLI::App* cmd, datagen::PathFollowerOptions* f) {
  cmd->add_option("--lookahead", f->lookahead,
                  "m along the path from the tracked point to the pose aimed at, (0, 5]")
      ->capture_default_str();
  cmd->add_option("--curvature-gain", f->curvature_gain,
                  "m/rad: speed limit max_speed / (1 + gain x path curvature), [0, 10]")
      ->capture_default_str();
  cmd->add_option("--search-ahead", f->search_ahead,
                  "m ahead of the tracked point searched for the closest path point, (0, 10]")
      ->capture_default_str();
}

void RegisterNavigateBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "navigate",
      "Every planner on the same generated courses, each plan walked in the simulation with "
      "pushes: arrival rates, falls, collisions, and how well predicted risk foretells failure");
  cmd->footer(
      "A course is a square map of one terrain type (the types in turn), its difficulty drawn\n"
      "from --difficulty, with a start near one edge and a goal near the opposite one, both\n"
      "places where the robot settles standing. Every planner runs on the same courses,\n"
      "planning seeds and disturbance streams. With --out, each course's record is kept there:\n"
      "the same command resumes, and --shard K --num-shards N splits the courses between\n"
      "processes (a last run without --shard prints the whole table).");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")
      ->capture_default_str();
  cmd->add_option("--courses", a->options.courses, "Courses")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--runs", a->options.runs, "Walks of each plan, each with its own pushes")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--types", a->types,
                  "Course terrain types, taken in turn (" + terrain::TerrainTypeList() + ")")
      ->capture_default_str();
  cmd->add_option("--difficulty", a->difficulty, "Range of the courses' difficulty, lo,hi")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  cmd->add_option("--hard", a->options.hard_difficulty,
                  "Courses at or above this difficulty are the summary's hard ones")
      ->capture_default_str();
  cmd->add_option("--size", a->options.size, "m, side of a course's square map, [8, 50]")
      ->capture_default_str();
  cmd->add_option("--min-distance", a->options.min_distance, "m, least start-goal distance")
      ->capture_default_str();
  cmd->add_option("--planners", a->planners,
                  "Comma-separated planners (default all: artplanner, no_motion_cost, "
                  "no_pruning, motion_cost_optimizer)");
  cmd->add_option("--seed", a->seed, "Seed of the courses, plans and disturbances")
      ->capture_default_str();
  cmd->add_option("--config", a->options.planner_config,
                  "Planner config (YAML, a 'planner' section; default: built-in). Its "
                  "sampling.max_time is replaced, so that limits of vertices and edges stop "
                  "sampling, not the machine's load");
  cmd->add_option(
      "--rollout-config", a->options.rollout_config,
      "Trial settings: controller, pushes, friction, outcome rules (default: built-in)");
  cmd->add_option("--terrain-config", a->options.terrain_config,
                  "Terrain ranges (configs/terrain.yaml; default: built-in)");
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  AddFollowerOptions(cmd, &a->options.follower);
  cmd->add_option("--threads", a->threads, "Courses run in parallel")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--out", a->out, "Directory of course records: resume and shards");
  cmd->add_option("--shard", a->shard, "This process's shard, [0, num-shards)")
      ->capture_default_str();
  cmd->add_option("--num-shards", a->num_shards, "Shards the courses are split into")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--png", a->png, "Draw arrival rates by planner and terrain type into this PNG");
  cmd->add_flag("--json", a->json, "Print the summary as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
