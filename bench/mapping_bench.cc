// `stride bench mapping`: the planner on maps made from what a depth sensor
// sees, against the ground truth, in the same run (paper, "Height Map
// Processing").

#include "mapping_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "../apps/commands.h"
#include "../apps/plan_picture.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/mapping/cloud_mapper.h"
#include "stride/mapping/depth_sensor.h"
#include "stride/mapping/layers.h"
#include "stride/planner/planner.h"
#include "stride/terrain/render.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

using terrain::HeightMap;
using Layer = HeightMap::Layer;

struct BenchArgs {
  std::string weights{"weights/motion_cost.safetensors"};
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string sensor{"configs/sensors/anymal_c.yaml"};
  std::string mapping_config;
  std::string config;
  std::string types{"slope,steps,gaps,pits,stairs,overhangs"};
  int terrains{12};
  std::uint64_t seed{1};
  int threads{2};
  std::string png;
  bool json{false};
};

// The three pipelines, in table order.
constexpr const char* kPipelines[] = {"ground_truth", "inpainting_only", "default"};
constexpr int kNumPipelines = 3;

// One query: a map, a start, and an exploration path of goals straight ahead
// (the plan goes to the farthest goal it can reach: Planner::PlanToFarthest).
struct Scenario {
  std::string name;
  HeightMap truth{1, 1, 0.04};
  planner::Pose2D start;
  std::vector<planner::Pose2D> goals;
  /// Plan without risk pruning (risk_threshold 1): for a case about the map
  /// alone, where the cost network's risk would stop every pipeline alike.
  bool no_pruning{false};
};

// 8 m x 8 m at 4 cm, centred on 0, with `steppable` from its geometry and
// `forbidden` cells (wall tops).
HeightMap Finish(HeightMap m, const Layer* forbidden = nullptr) {
  m.SetLayer("steppable", terrain::ComputeSteppable(m, terrain::SteppableOptions{}, forbidden));
  return m;
}

HeightMap Blank() { return HeightMap(200, 200, 0.04, {-3.98, -3.98}, 0.0f); }

// A tunnel along +x from x = 0 to 4 m, 1.4 m wide, roofed `clearance` above
// the floor, between walls 0.2 m thick reaching the roof.
HeightMap TunnelMap(double clearance) {
  HeightMap m = Blank();
  Layer forbidden = Layer::Zero(m.rows(), m.cols());
  Layer& ceiling = m.AddLayer(mapping::kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) {
      const Eigen::Vector2d p = m.CellCenter({i, j});
      if (p.x() < 0.0 || p.x() > 4.0) continue;
      if (std::abs(p.y()) <= 0.7) {
        ceiling(i, j) = static_cast<float>(clearance);
      } else if (std::abs(p.y()) <= 0.9) {
        m.elevation()(i, j) = static_cast<float>(clearance + 0.2);
        forbidden(i, j) = 1.0f;
      }
    }
  return Finish(std::move(m), &forbidden);
}

// Flat for x < 0.5 m, then a plane rising along +x at `degrees`.
HeightMap InclineMap(double degrees) {
  HeightMap m = Blank();
  const double slope = std::tan(degrees * std::numbers::pi / 180.0);
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      m.elevation()(i, j) =
          static_cast<float>(std::max(0.0, m.CellCenter({i, j}).x() - 0.5) * slope);
  return Finish(std::move(m));
}

constexpr double kCliffEdge = 1.5;  // m, x of the cliff's edge

// Flat ground that drops by `drop` at x = kCliffEdge.
HeightMap CliffMap(double drop) {
  HeightMap m = Blank();
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      if (m.CellCenter({i, j}).x() > kCliffEdge) m.elevation()(i, j) = static_cast<float>(-drop);
  return Finish(std::move(m));
}

std::vector<planner::Pose2D> GoalsAhead(const planner::Pose2D& start, double length, double step) {
  std::vector<planner::Pose2D> goals;
  const double c = std::cos(start.yaw), s = std::sin(start.yaw);
  for (double d = step; d <= length + 1e-9; d += step)
    goals.push_back({start.x + c * d, start.y + s * d, start.yaw});
  return goals;
}

// What one pipeline made of one scenario.
struct Outcome {
  std::string status;
  bool solved{false};      ///< planned to the last goal
  double reach{0};         ///< m, start to the farthest goal planned to (0: none)
  bool false_free{false};  ///< a path pose invalid on the ground truth
  bool ends_unsafe{
      false};     ///< the last pose's feet within the safety margin of a drop (ground truth)
  int spikes{0};  ///< roofed floor cells whose map height is 0.3 m or more above the floor
  std::size_t points{0};     ///< sensed points (0 for the ground truth)
  double map_ms{0};          ///< sensing and mapping, ms
  planner::PlanResult plan;  ///< for the picture
  HeightMap map{1, 1, 0.04};
};

// The ground truth as the judge sees it: processed as the planner processes
// it (with the safety margin, for "ends unsafe"; without, for "false-free").
planner::MapProcessingOptions WithoutMargin(planner::MapProcessingOptions o) {
  o.safety_margin = 0;
  return o;
}

struct Judge {
  HeightMap margin, plain;
  planner::GridReachabilityChecker with_margin, without_margin;
  Judge(const HeightMap& truth, const planner::PlannerOptions& options,
        const RobotDescription& robot)
      : margin(planner::ProcessMap(truth, options.map)),
        plain(planner::ProcessMap(truth, WithoutMargin(options.map))),
        with_margin(margin, margin.layer("foothold"), planner::ReachabilityBoxes::FromRobot(robot)),
        without_margin(plain, plain.layer("foothold"),
                       planner::ReachabilityBoxes::FromRobot(robot)) {}
};

class Bench {
 public:
  explicit Bench(const BenchArgs& a)
      : args_(a),
        robot_(LoadRobot(a.robot)),
        options_(a.config.empty() ? planner::PlannerOptions{}
                                  : planner::PlannerOptions::LoadFile(a.config)),
        sensor_(mapping::DepthSensorOptions::LoadFile(a.sensor)),
        mapper_(a.mapping_config.empty() ? mapping::CloudMapperOptions{}
                                         : mapping::CloudMapperOptions::LoadFile(a.mapping_config)),
        cost_(a.weights, a.threads),
        planner_(robot_, cost_, options_),
        unpruned_(robot_, cost_, Unpruned(options_)) {
    lift_.stance_height = options_.stance_height;
    lift_.footprint = robot_.torso_box.size.head<2>();
    lift_.max_tilt = options_.max_tilt;
  }

  // The map pipeline `p` plans on: the truth, or what the sensor saw at the
  // start pose and 1 m before it on the way there (the cameras do not see
  // under the robot; a robot's map keeps what it saw walking in), mapped onto
  // the truth's cells.
  HeightMap MapFor(int p, const Scenario& s, const Judge& judge, Outcome* out) const {
    if (p == 0) return s.truth;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<mapping::Scan> scans;
    for (const double back : {1.0, 0.0}) {
      const double x = s.start.x - back * std::cos(s.start.yaw),
                   y = s.start.y - back * std::sin(s.start.yaw);
      const auto lifted = planner::LiftPose(judge.plain, x, y, s.start.yaw, lift_);
      if (!lifted || !judge.without_margin.IsValid(*lifted)) continue;  // no way in from behind
      scans.push_back(mapping::SimulateScan(s.truth, sensor_, {lifted->position, s.start.yaw},
                                            MixSeed(args_.seed + scans.size()), 1));
    }
    if (scans.empty())
      STRIDE_THROW_INPUT("bench mapping: scenario " << s.name
                                                    << ": the start has no ground to stand on");
    mapping::CloudMapperOptions o = mapper_;
    if (p == 1) {
      o.ceiling_filter.enabled = false;
      o.overhang.enabled = false;
      o.virtual_surfaces.enabled = false;
      o.ceiling_layer = false;
    }
    std::vector<mapping::ScanView> views;
    for (const auto& scan : scans) {
      views.push_back({scan.cloud, scan.origin});
      out->points += scan.cloud.size();
    }
    const mapping::MapGeometry geometry{s.truth.rows(), s.truth.cols(), s.truth.resolution(),
                                        s.truth.origin()};
    HeightMap m = mapping::MapPointClouds(views, o, geometry);
    out->map_ms =
        1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return m;
  }

  // Whether the scenario's start is a valid pose on the ground truth.
  bool StartIsValid(const Scenario& s, const Judge& judge) const {
    const auto p = planner::LiftPose(judge.plain, s.start.x, s.start.y, s.start.yaw, lift_);
    return p && judge.without_margin.IsValid(*p);
  }

  Outcome Run(int p, const Scenario& s, const Judge& judge) {
    Outcome out;
    out.map = MapFor(p, s, judge, &out);
    if (!out.map.elevation().unaryExpr([](float v) { return std::isnan(v) ? 0.0f : 1.0f; }).any()) {
      out.status = "no_map";
      return out;
    }
    int reached = -1;
    out.plan =
        (s.no_pruning ? unpruned_ : planner_).PlanToFarthest(out.map, s.start, s.goals, &reached);
    out.status = planner::PlanStatusName(out.plan.status);
    if (out.plan.status == planner::PlanStatus::kSuccess && reached >= 0) {
      out.solved = reached + 1 == static_cast<int>(s.goals.size());
      out.reach = std::hypot(s.goals[reached].x - s.start.x, s.goals[reached].y - s.start.y);
      // Judged as planned (position and attitude): the feet boxes are 0.2 m
      // tall, so a sensed ground a few cm off the truth does not matter.
      for (const auto& pose : out.plan.path)
        if (!judge.without_margin.IsValid(pose)) out.false_free = true;
      out.ends_unsafe = !judge.with_margin.IsValid(out.plan.path.back());
    }
    // Spikes: a roof seen as ground over its floor, in roofed cells whose
    // neighbours are roofed too (beside a wall, the triangle from the floor
    // to the wall's top puts the wall's face into the floor's cell).
    if (s.truth.HasLayer(mapping::kCeilingLayer)) {
      const Layer& c = s.truth.layer(mapping::kCeilingLayer);
      const auto roofed = [&](int i, int j) {
        return i >= 0 && j >= 0 && i < c.rows() && j < c.cols() && std::isfinite(c(i, j));
      };
      for (int i = 0; i < c.rows(); ++i)
        for (int j = 0; j < c.cols(); ++j)
          if (roofed(i, j) && roofed(i - 1, j) && roofed(i + 1, j) && roofed(i, j - 1) &&
              roofed(i, j + 1) && out.map.elevation()(i, j) >= s.truth.elevation()(i, j) + 0.3f)
            ++out.spikes;
    }
    return out;
  }

  // Random scenarios: a start on the ground truth 2.5 m behind the centre,
  // facing the far side, goals every 0.25 m for 5 m.
  std::vector<Scenario> RandomScenarios() const {
    const auto types = terrain::ParseTerrainTypes(args_.types, "--types");
    const terrain::TerrainOptions terrain_options;
    std::vector<Scenario> out;
    for (int t = 0; t < args_.terrains; ++t) {
      RandomStream rng(args_.seed, {0x6d6170, static_cast<std::uint64_t>(t)});
      const terrain::TerrainType type = types[static_cast<std::size_t>(t) % types.size()];
      const double d = rng.Uniform(0.2, 0.8);
      Scenario s;
      s.truth = terrain::GenerateTerrain(terrain_options, type, d, rng.NextU64());
      s.name = std::string(terrain::TerrainTypeName(type)) + " d=" + std::to_string(d).substr(0, 4);
      const double yaw = rng.Uniform(-std::numbers::pi, std::numbers::pi);
      s.start = {-2.5 * std::cos(yaw), -2.5 * std::sin(yaw), yaw};
      s.goals = GoalsAhead(s.start, 5.0, 0.25);
      out.push_back(std::move(s));
    }
    return out;
  }

  const BenchArgs& args() const { return args_; }
  const planner::PlannerOptions& options() const { return options_; }
  const RobotDescription& robot() const { return robot_; }
  const mapping::DepthSensorOptions& sensor() const { return sensor_; }

 private:
  BenchArgs args_;
  RobotDescription robot_;
  planner::PlannerOptions options_;
  mapping::DepthSensorOptions sensor_;
  mapping::CloudMapperOptions mapper_;
  planner::LearnedMotionCost cost_;
  planner::Planner planner_, unpruned_;
  planner::LiftOptions lift_;

  static planner::PlannerOptions Unpruned(planner::PlannerOptions o) {
    o.cost.risk_threshold = 1.0;
    return o;
  }
};

struct Totals {
  int queries{0}, solved{0}, planned{0}, false_free{0}, ends_unsafe{0};
  double reach{0};
};

nlohmann::json OutcomeJson(const Outcome& o) {
  return {{"status", o.status},
          {"solved", o.solved},
          {"reach", o.reach},
          {"false_free", o.false_free},
          {"ends_unsafe", o.ends_unsafe},
          {"spikes", o.spikes},
          {"points", o.points},
          {"map_ms", o.map_ms}};
}

void Run(const BenchArgs& a) {
  if (a.terrains < 0) STRIDE_THROW_INPUT("--terrains: expected >= 0, got " << a.terrains);
  if (a.threads < 1) STRIDE_THROW_INPUT("--threads: expected >= 1, got " << a.threads);
  Bench bench(a);
  // With --json the table goes to stderr and stdout holds the JSON alone.
  FILE* text = a.json ? stderr : stdout;

  // The paper's three cases, then random terrains.
  std::vector<Scenario> fixed(3);
  fixed[0].name = "tunnel 0.8 m";
  fixed[0].truth = TunnelMap(0.8);
  fixed[0].start = {-2.0, 0.0, 0.0};
  fixed[0].goals = GoalsAhead(fixed[0].start, 5.0, 0.25);
  fixed[1].name = "incline 20 deg";
  fixed[1].no_pruning = true;  // the shipped network's risk prunes a 20 deg incline on any map
  fixed[1].truth = InclineMap(20.0);
  fixed[1].start = {-1.0, 0.0, 0.0};
  fixed[1].goals = GoalsAhead(fixed[1].start, 4.5, 0.25);
  fixed[2].name = "cliff 1 m";
  fixed[2].truth = CliffMap(1.0);
  fixed[2].start = {-1.5, 0.0, 0.0};
  fixed[2].goals = GoalsAhead(fixed[2].start, 4.5, 0.25);
  std::vector<Scenario> scenarios = fixed;
  for (auto& s : bench.RandomScenarios()) scenarios.push_back(std::move(s));

  std::fprintf(text,
               "stride bench mapping: %zu scenarios (3 fixed, %d random), sensor %s, CPU %s\n",
               scenarios.size(), a.terrains, a.sensor.c_str(), CpuModel().c_str());
  std::fflush(text);
  Totals totals[kNumPipelines];
  nlohmann::json records = nlohmann::json::array();
  std::vector<std::vector<Outcome>> fixed_outcomes;
  for (std::size_t k = 0; k < scenarios.size(); ++k) {
    const Scenario& s = scenarios[k];
    const Judge judge(s.truth, bench.options(), bench.robot());
    const bool start_valid = bench.StartIsValid(s, judge);
    nlohmann::json record = {{"scenario", s.name}, {"start_valid", start_valid}};
    if (!start_valid) {
      record["skipped"] = "the start is not a valid pose on the ground truth";
      records.push_back(record);
      std::fprintf(text, "  %-22s skipped: the start is not a valid pose on the ground truth\n",
                   s.name.c_str());
      continue;
    }
    std::vector<Outcome> outcomes;
    for (int p = 0; p < kNumPipelines; ++p) {
      outcomes.push_back(bench.Run(p, s, judge));
      const Outcome& o = outcomes.back();
      record[kPipelines[p]] = OutcomeJson(o);
      Totals& t = totals[p];
      ++t.queries;
      t.solved += o.solved;
      t.planned += o.reach > 0;
      t.false_free += o.false_free;
      t.ends_unsafe += o.ends_unsafe;
      t.reach += o.reach;
    }
    std::fprintf(text, "  %-22s", s.name.c_str());
    for (int p = 0; p < kNumPipelines; ++p)
      std::fprintf(text, "  %s: %-8s %.2f m%s%s", kPipelines[p], outcomes[p].status.c_str(),
                   outcomes[p].reach, outcomes[p].false_free ? " FALSE-FREE" : "",
                   outcomes[p].ends_unsafe ? " ENDS-UNSAFE" : "");
    std::fprintf(text, "\n");
    std::fflush(text);
    records.push_back(record);
    if (k < fixed.size()) fixed_outcomes.push_back(std::move(outcomes));
  }

  nlohmann::json summary = nlohmann::json::object();
  std::fprintf(text, "\n%-16s %8s %8s %10s %11s %12s\n", "pipeline", "queries", "solved",
               "mean reach", "false-free", "ends unsafe");
  for (int p = 0; p < kNumPipelines; ++p) {
    const Totals& t = totals[p];
    const double n = std::max(1, t.queries);
    std::fprintf(text, "%-16s %8d %7.0f%% %8.2f m %10.1f%% %11.1f%%\n", kPipelines[p], t.queries,
                 100 * t.solved / n, t.reach / n, 100.0 * t.false_free / std::max(1, t.planned),
                 100.0 * t.ends_unsafe / std::max(1, t.planned));
    summary[kPipelines[p]] = {{"queries", t.queries},       {"solved", t.solved},
                              {"planned", t.planned},       {"mean_reach", t.reach / n},
                              {"false_free", t.false_free}, {"ends_unsafe", t.ends_unsafe}};
  }
  // The fixed cases' figures.
  nlohmann::json cases = nlohmann::json::object();
  if (fixed_outcomes.size() == fixed.size()) {
    const auto& tunnel = fixed_outcomes[0];
    const auto& incline = fixed_outcomes[1];
    const auto& cliff = fixed_outcomes[2];
    const double gain = incline[1].reach > 0 ? incline[2].reach / incline[1].reach - 1.0
                                             : std::numeric_limits<double>::infinity();
    std::fprintf(text,
                 "\ntunnel 0.8 m: roofed floor cells seen as spikes: inpainting only %d, default "
                 "%d; reach %.2f / %.2f m\n",
                 tunnel[1].spikes, tunnel[2].spikes, tunnel[1].reach, tunnel[2].reach);
    std::fprintf(text,
                 "incline 20 deg (no risk pruning): reach ground truth %.2f m, inpainting only "
                 "%.2f m, with virtual "
                 "surfaces %.2f m (%+.0f%%)\n",
                 incline[0].reach, incline[1].reach, incline[2].reach, 100 * gain);
    std::fprintf(text,
                 "cliff 1 m: paths ending within the safety margin: ground truth %s, inpainting "
                 "only %s, default %s\n",
                 cliff[0].ends_unsafe ? "yes" : "no", cliff[1].ends_unsafe ? "yes" : "no",
                 cliff[2].ends_unsafe ? "yes" : "no");
    cases = {
        {"tunnel_spikes", {{"inpainting_only", tunnel[1].spikes}, {"default", tunnel[2].spikes}}},
        {"incline_reach",
         {{"inpainting_only", incline[1].reach}, {"default", incline[2].reach}, {"gain", gain}}},
        {"cliff_ends_unsafe",
         {{"ground_truth", cliff[0].ends_unsafe},
          {"inpainting_only", cliff[1].ends_unsafe},
          {"default", cliff[2].ends_unsafe}}}};
    if (!a.png.empty()) {
      // Rows: the fixed cases; columns: the pipelines.
      std::vector<cv::Mat> images;
      for (std::size_t k = 0; k < fixed.size(); ++k)
        for (int p = 0; p < kNumPipelines; ++p) {
          terrain::RenderOptions ro;
          images.push_back(DrawPlan(fixed_outcomes[k][p].map, fixed_outcomes[k][p].plan,
                                    fixed[k].start, fixed[k].goals,
                                    fixed[k].name + ": " + kPipelines[p], &ro));
        }
      terrain::WritePng(a.png, terrain::TileImages(images, kNumPipelines));
      std::fprintf(text, "picture: %s\n", a.png.c_str());
    }
  }
  if (a.json)
    PrintJson({{"cpu", CpuModel()},
               {"sensor", a.sensor},
               {"summary", summary},
               {"cases", cases},
               {"scenarios", records}});
}

}  // namespace

void RegisterMappingBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "mapping",
      "Plan on sensed maps (simulated depth sensor -> mapper) against the ground truth: a tunnel, "
      "an incline, a "
      "cliff and random terrains; queries solved, false-free paths, reach");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")
      ->capture_default_str();
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  cmd->add_option("--sensor", a->sensor, "Sensor file (configs/sensors/*.yaml)")
      ->capture_default_str();
  cmd->add_option("--mapping-config", a->mapping_config,
                  "Mapper settings (a `mapping` section); default: built-in");
  cmd->add_option("--config", a->config, "Planner config (a `planner` section); default: built-in");
  cmd->add_option("--types", a->types, "Terrain types of the random scenarios")
      ->capture_default_str();
  cmd->add_option("--terrains", a->terrains, "Random scenarios (besides the three fixed cases)")
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the random scenarios and the sensor noise")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads of the cost query")->capture_default_str();
  cmd->add_option("--png", a->png,
                  "Draw the fixed cases' plans (rows) in each pipeline (columns) into this PNG");
  cmd->add_flag("--json", a->json, "Print the results as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
