#include "stride/navigation/course_bench.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <sstream>

#include "stride/core/error.h"
#include "stride/core/parallel.h"
#include "stride/core/progress.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/core/statistics.h"
#include "stride/datagen/dataset_files.h"
#include "stride/navigation/navigate.h"
#include "stride/planner/plan_query.h"

namespace stride::navigation {
namespace {

constexpr std::uint64_t kCourseTag = 0x636f75727365ULL;  // "course"
constexpr int kPoseDraws = 200;

std::string FileText(const std::string& path) {
  if (path.empty()) return "";
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json NumberOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::lround(q * static_cast<double>(v.size() - 1)))];
}

// A settle and a stand at `pose` without pushes: does the robot stay up there?
bool Settles(datagen::RolloutRunner& runner, const datagen::Pose2& pose, std::uint64_t seed) {
  try {
    runner.CheckPoses(pose, pose);
    runner.CheckStandingPose(pose, "pose");
  } catch (const InputError&) {
    return false;
  }
  const datagen::TrialResult t = runner.RunTrial(pose, pose, RandomStream(seed));
  return !t.invalid_spawn && t.outcome == datagen::TrialOutcome::kSuccess;
}

}  // namespace

void CourseBenchOptions::Validate() const {
  if (weights.empty()) STRIDE_THROW_INPUT("weights: a weights file is required");
  if (types.empty()) STRIDE_THROW_INPUT("types: expected at least one terrain type");
  if (!(difficulty[0] >= 0.0 && difficulty[0] <= difficulty[1] && difficulty[1] <= 1.0))
    STRIDE_THROW_INPUT("difficulty: expected 0 <= lo <= hi <= 1, got [" << difficulty[0] << ", "
                                                                        << difficulty[1] << "]");
  if (!(hard_difficulty >= 0.0 && hard_difficulty <= 1.0))
    STRIDE_THROW_INPUT("hard_difficulty: expected a number in [0, 1], got " << hard_difficulty);
  if (!(size >= 8.0 && size <= 50.0))
    STRIDE_THROW_INPUT("size: expected a number in [8, 50] m, got " << size);
  if (!(min_distance >= 1.0 && min_distance <= size - 2.0))
    STRIDE_THROW_INPUT("min_distance: expected a number in [1, size - 2] = [1, "
                       << size - 2.0 << "] m, got " << min_distance);
  if (courses < 1) STRIDE_THROW_INPUT("courses: expected at least 1, got " << courses);
  if (runs < 1) STRIDE_THROW_INPUT("runs: expected at least 1, got " << runs);
  if (!(planner_max_time > 0.0))
    STRIDE_THROW_INPUT("planner_max_time: expected a positive number, got " << planner_max_time);
  for (const std::string& p : planners) {
    planner::PlannerOptions o;
    planner::PlanQuery q;
    planner::ApplyPlannerVariant(p, &o, &q);  // throws naming the variants
  }
  follower.Validate();
}

std::vector<std::string> CourseBenchOptions::PlannerNames() const {
  if (!planners.empty()) return planners;
  return {std::begin(planner::kPlannerVariants), std::end(planner::kPlannerVariants)};
}

nlohmann::json CourseBenchOptions::Identity() const {
  nlohmann::json types_json = nlohmann::json::array();
  for (auto t : types) types_json.push_back(terrain::TerrainTypeName(t));
  return {{"weights_sha256", datagen::Sha256OfFile(weights)},
          {"robot", FileText(robot)},
          {"planner_config", FileText(planner_config)},
          {"rollout_config", FileText(rollout_config)},
          {"terrain_config", FileText(terrain_config)},
          {"types", types_json},
          {"difficulty", difficulty},
          {"size", size},
          {"min_distance", min_distance},
          {"runs", runs},
          {"seed", seed},
          {"planners", PlannerNames()},
          {"follower",
           {{"lookahead", follower.lookahead},
            {"curvature_gain", follower.curvature_gain},
            {"search_ahead", follower.search_ahead}}},
          {"planner_max_time", planner_max_time}};
}

Course DrawCourse(const CourseBenchOptions& o, const terrain::TerrainOptions& terrain_options,
                  const RobotDescription& robot, const datagen::RolloutOptions& rollout, int index,
                  terrain::HeightMap* map) {
  RandomStream rng(o.seed, {kCourseTag, static_cast<std::uint64_t>(index)});
  Course c;
  c.index = index;
  c.type = o.types[static_cast<std::size_t>(index) % o.types.size()];
  c.difficulty = rng.Uniform(o.difficulty[0], o.difficulty[1]);
  c.map_seed = rng.NextU64();
  terrain::TerrainOptions t = terrain_options;
  t.size = {o.size, o.size};
  *map = terrain::GenerateTerrain(t, c.type, c.difficulty, c.map_seed);

  // The standing checks walk no motion: no pushes, the default friction range.
  datagen::RolloutOptions stand = rollout;
  stand.pushes.enabled = false;
  datagen::RolloutRunner runner(*map, robot, stand);
  // The origin is the centre of cell (0, 0).
  const Eigen::Vector2d centre =
      map->origin() + 0.5 * map->resolution() * Eigen::Vector2d(map->rows() - 1, map->cols() - 1);
  const double half = 0.5 * o.size;
  for (int draw = 0; draw < kPoseDraws; ++draw) {
    // Along one of the four axis directions, from a band 1-2.5 m inside one
    // edge to the same band at the opposite edge.
    const double angle = 0.5 * std::numbers::pi * static_cast<double>(rng.UniformInt(0, 3));
    const Eigen::Vector2d u(std::cos(angle), std::sin(angle)), v(-u.y(), u.x());
    const Eigen::Vector2d s =
        centre + (-half + rng.Uniform(1.0, 2.5)) * u + rng.Uniform(-half + 1.5, half - 1.5) * v;
    const Eigen::Vector2d g =
        centre + (half - rng.Uniform(1.0, 2.5)) * u + rng.Uniform(-half + 1.5, half - 1.5) * v;
    const std::uint64_t settle_seed = rng.NextU64();
    if ((g - s).norm() < o.min_distance) continue;
    const double yaw = std::atan2(g.y() - s.y(), g.x() - s.x());
    c.start = {s.x(), s.y(), yaw};
    c.goal = {g.x(), g.y(), yaw};
    if (Settles(runner, c.start, settle_seed) && Settles(runner, c.goal, settle_seed)) return c;
  }
  STRIDE_THROW_INPUT("course " << index << " (" << terrain::TerrainTypeName(c.type)
                               << ", difficulty " << c.difficulty << "): no start and goal "
                               << o.min_distance << " m apart where the robot settles, in "
                               << kPoseDraws << " draws");
}

nlohmann::json RunCourse(const CourseBenchOptions& o, int index) {
  o.Validate();
  const RobotDescription robot = LoadRobot(o.robot);
  const datagen::RolloutOptions rollout = o.rollout_config.empty()
                                              ? datagen::RolloutOptions{}
                                              : datagen::RolloutOptions::LoadFile(o.rollout_config);
  const terrain::TerrainOptions terrain_options =
      o.terrain_config.empty() ? terrain::TerrainOptions{}
                               : terrain::TerrainOptions::LoadFile(o.terrain_config);
  terrain::HeightMap map(2, 2, 1.0, {0.0, 0.0});
  const Course c = DrawCourse(o, terrain_options, robot, rollout, index, &map);
  // One planning seed and one disturbance stream per course, the same for every planner.
  RandomStream rng(o.seed, {kCourseTag, static_cast<std::uint64_t>(index), 1});
  const auto plan_seed = static_cast<std::int64_t>(rng.NextU64() >> 2);
  const std::uint64_t run_seed = rng.NextU64();

  nlohmann::json planners = nlohmann::json::object();
  for (const std::string& name : o.PlannerNames()) {
    NavigateQuery q;
    q.plan.weights = o.weights;
    q.plan.planner = name;
    q.plan.threads = 1;
    q.plan.robot = o.robot;
    q.plan.config = o.planner_config;
    q.plan.seed = plan_seed;
    q.plan.max_time = o.planner_max_time;
    q.plan.start = {c.start.x, c.start.y, c.start.yaw};
    q.plan.goals = {{c.goal.x, c.goal.y, c.goal.yaw}};
    q.rollout_config = o.rollout_config;
    q.follower = o.follower;
    q.runs = o.runs;
    q.seed = run_seed;
    q.keep_going = true;
    const NavigateResult r = Navigate(map, q);
    const planner::PlanResult& plan = r.plan.result;
    // The path's failure probability if its edges failed independently, and
    // its hazard -sum log(1 - risk): the same order, without saturating at 1
    // on long paths (what the AUROC ranks).
    double survive = 1.0, hazard = 0.0, max_edge_risk = 0.0;
    const bool has_path = plan.status == planner::PlanStatus::kSuccess;
    if (has_path)
      for (const planner::PlannedEdge& e :
           r.plan.learned_edges.empty() ? plan.edges : r.plan.learned_edges) {
        const double risk = std::clamp(static_cast<double>(e.risk), 0.0, 1.0 - 1e-9);
        survive *= 1.0 - risk;
        hazard -= std::log1p(-risk);
        max_edge_risk = std::max(max_edge_risk, static_cast<double>(e.risk));
      }
    nlohmann::json runs = nlohmann::json::array();
    for (const NavigationRun& run : r.runs) {
      const datagen::TrialResult& w = run.follow.walk;
      runs.push_back(
          {{"outcome", NavigationOutcomeName(w.outcome)},
           {"time", w.time},
           {"energy", w.energy},
           {"distance", w.distance},
           {"body_contact_time", static_cast<double>(w.body_contact_steps) * r.step_time},
           {"max_risk_walked", run.max_risk_walked}});
    }
    planners[name] = {{"status", planner::PlanStatusName(plan.status)},
                      {"reason", plan.reason},
                      {"plan_time", plan.stats.total_s},
                      {"path_risk", has_path ? 1.0 - survive : 0.0},
                      {"path_hazard", hazard},
                      {"max_edge_risk", max_edge_risk},
                      {"invalid_spawns", r.invalid_spawns},
                      {"runs", runs}};
  }
  return {{"course", index},
          {"identity", datagen::Sha256OfString(o.Identity().dump())},
          {"type", terrain::TerrainTypeName(c.type)},
          {"difficulty", c.difficulty},
          {"start", {c.start.x, c.start.y, c.start.yaw}},
          {"goal", {c.goal.x, c.goal.y, c.goal.yaw}},
          {"planners", planners}};
}

std::vector<nlohmann::json> RunCourseBench(const CourseBenchOptions& o, const CourseBenchJob& job) {
  namespace fs = std::filesystem;
  o.Validate();
  if (job.threads < 1) STRIDE_THROW_INPUT("threads: expected at least 1, got " << job.threads);
  if (job.num_shards < 1 || job.shard < 0 || job.shard >= job.num_shards)
    STRIDE_THROW_INPUT("shard: expected 0 <= shard < num_shards, got " << job.shard << " of "
                                                                       << job.num_shards);
  const std::string identity = datagen::Sha256OfString(o.Identity().dump());
  const auto record_path = [&](int c) {
    char name[32];
    std::snprintf(name, sizeof(name), "course-%05d.json", c);
    return (fs::path(job.directory) / name).string();
  };
  std::vector<nlohmann::json> records(static_cast<std::size_t>(o.courses));
  std::vector<int> todo;
  if (!job.directory.empty()) {
    std::error_code ec;
    fs::create_directories(job.directory, ec);
    if (ec)
      STRIDE_THROW_INPUT(job.directory << ": cannot create the directory (" << ec.message() << ")");
  }
  for (int c = 0; c < o.courses; ++c) {
    if (!job.directory.empty() && fs::exists(record_path(c))) {
      nlohmann::json rec = datagen::ReadJsonFile(record_path(c));
      if (!rec.is_object() || rec.value("identity", "") != identity || rec.value("course", -1) != c)
        STRIDE_THROW_INPUT(record_path(c) << ": a course record of other options (weights, "
                                          << "configs, types, seed, runs or planners); "
                                          << "use another directory or remove it");
      records[static_cast<std::size_t>(c)] = std::move(rec);
    } else if (c % job.num_shards == job.shard) {
      todo.push_back(c);
    }
  }
  ProgressReporter progress("bench navigate", "courses", static_cast<std::int64_t>(todo.size()));
  progress.set_quiet(job.quiet);
  std::mutex mutex;
  const auto run = [&](int, std::size_t k) {
    nlohmann::json rec = RunCourse(o, todo[k]);
    if (!job.directory.empty()) datagen::WriteJsonFileAtomic(record_path(todo[k]), rec);
    std::lock_guard<std::mutex> lock(mutex);
    records[static_cast<std::size_t>(todo[k])] = std::move(rec);
    progress.Advance();
  };
  try {
    ParallelFor(todo.size(), job.threads, run);
  } catch (...) {
    progress.Finish();
    throw;
  }
  progress.Finish();
  std::vector<nlohmann::json> out;
  for (auto& r : records)
    if (!r.is_null()) out.push_back(std::move(r));
  return out;
}

nlohmann::json SummarizeCourses(const std::vector<nlohmann::json>& records,
                                const CourseBenchOptions& o) {
  struct Group {
    int courses{0}, runs{0}, reached{0}, fell{0}, stuck{0}, timeout{0}, no_path{0}, collision{0};
    double time{0}, energy{0};
    std::vector<double> plan_time, path_risk;
    void Add(const nlohmann::json& p, int planned_runs) {
      ++courses;
      plan_time.push_back(p["plan_time"].get<double>());
      if (p["status"] != "success") {
        ++no_path;
        runs += planned_runs;
        return;
      }
      path_risk.push_back(p["path_risk"].get<double>());
      for (const auto& r : p["runs"]) {
        ++runs;
        const std::string outcome = r["outcome"];
        if (outcome == "reached") {
          ++reached;
          time += r["time"].get<double>();
          energy += r["energy"].get<double>();
        }
        fell += outcome == "fell";
        stuck += outcome == "stuck";
        timeout += outcome == "timeout";
        collision += r["body_contact_time"].get<double>() > 0.0;
      }
    }
    nlohmann::json Json() const {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      const auto ci = WilsonInterval(reached, runs);
      double risk_mean = nan;
      if (!path_risk.empty()) {
        risk_mean = 0;
        for (double r : path_risk) risk_mean += r / static_cast<double>(path_risk.size());
      }
      return {{"courses", courses},
              {"runs", runs},
              {"reached", reached},
              {"arrival_rate", NumberOrNull(runs > 0 ? static_cast<double>(reached) / runs : nan)},
              {"arrival_ci95", {ci[0], ci[1]}},
              {"fell", fell},
              {"stuck", stuck},
              {"timeout", timeout},
              {"no_path", no_path},
              {"collision_runs", collision},
              {"mean_time", NumberOrNull(reached > 0 ? time / reached : nan)},
              {"mean_energy", NumberOrNull(reached > 0 ? energy / reached : nan)},
              {"plan_time_median", NumberOrNull(Median(plan_time))},
              {"path_risk_mean", NumberOrNull(risk_mean)},
              {"path_risk_p95", NumberOrNull(Percentile(path_risk, 0.95))}};
    }
  };
  const std::vector<std::string> names = o.PlannerNames();
  std::map<std::string, Group> all, hard;
  std::map<std::string, std::map<std::string, Group>> by_type;
  std::vector<std::pair<double, bool>> scored;
  int hard_courses = 0;
  for (const nlohmann::json& rec : records) {
    const bool is_hard = rec["difficulty"].get<double>() >= o.hard_difficulty;
    hard_courses += is_hard;
    const std::string type = rec["type"];
    for (const std::string& name : names) {
      if (!rec["planners"].contains(name)) continue;
      const nlohmann::json& p = rec["planners"][name];
      all[name].Add(p, o.runs);
      if (is_hard) hard[name].Add(p, o.runs);
      by_type[name][type].Add(p, o.runs);
      if (p["status"] == "success")
        for (const auto& r : p["runs"])
          scored.emplace_back(p["path_hazard"].get<double>(), r["outcome"] != "reached");
    }
  }
  nlohmann::json planners = nlohmann::json::object();
  for (const std::string& name : names) {
    nlohmann::json types = nlohmann::json::object();
    for (const auto& [type, g] : by_type[name]) types[type] = g.Json();
    planners[name] = {{"all", all[name].Json()}, {"hard", hard[name].Json()}, {"by_type", types}};
  }
  return {{"courses", records.size()},
          {"hard_courses", hard_courses},
          {"planners", planners},
          {"risk_auroc", NumberOrNull(Auroc(scored))},
          {"risk_auroc_runs", scored.size()}};
}

}  // namespace stride::navigation
