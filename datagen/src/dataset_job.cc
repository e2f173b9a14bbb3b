#include "stride/datagen/dataset_job.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <numbers>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/core/parallel.h"
#include "stride/core/progress.h"
#include "stride/core/random.h"
#include "stride/core/version.h"
#include "stride/datagen/dataset_files.h"
#include "stride/terrain/feature_window.h"
#include "stride/terrain/footprint.h"
#include "stride/terrain/npz.h"

namespace stride::datagen {
namespace {

namespace fs = std::filesystem;

// Stream tags: every draw is seeded from (seed, {tag, index}).
constexpr std::uint64_t kTerrainTag = 0x7e77a1;
constexpr std::uint64_t kSampleTag = 0x5a3b1e;
constexpr std::uint64_t kTrialTag = 0x7b1a15;

// YAML scalars become numbers or booleans where they read as such.
nlohmann::json YamlToJson(const YAML::Node& node) {
  if (node.IsMap()) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& kv : node) {
      // The loaders have refused non-name keys (Config::KeyName); this is the last word.
      if (!kv.first.IsScalar()) STRIDE_THROW_INPUT("config: a key is not a name (a list or mapping)");
      j[kv.first.Scalar()] = YamlToJson(kv.second);
    }
    return j;
  }
  if (node.IsSequence()) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& item : node) j.push_back(YamlToJson(item));
    return j;
  }
  if (!node.IsDefined() || node.IsNull()) return nullptr;
  const std::string& s = node.Scalar();
  if (s == "true") return true;
  if (s == "false") return false;
  char* end = nullptr;
  const long long i = std::strtoll(s.c_str(), &end, 10);
  if (!s.empty() && end == s.c_str() + s.size()) return i;
  const double d = std::strtod(s.c_str(), &end);
  if (!s.empty() && end == s.c_str() + s.size()) return d;
  return s;
}

nlohmann::json FileAsJson(const std::string& path) {
  if (path.empty()) return nlohmann::json::object();
  return YamlToJson(Config::LoadFile(path).node());
}

std::string ResolvePath(const std::string& base_file, const std::string& path) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  return (fs::path(base_file).parent_path() / path).lexically_normal().string();
}

// --- Drawing samples -------------------------------------------------------------

struct TerrainDraw {
  terrain::TerrainType type{terrain::TerrainType::kFlat};
  double difficulty{0};
  std::uint64_t map_seed{0};
};

TerrainDraw DrawTerrain(const DatagenOptions& o, std::uint64_t terrain_id) {
  RandomStream rng(o.seed, {kTerrainTag, terrain_id});
  double total = 0;
  for (const auto& [name, w] : o.terrain.weights) total += w;
  double pick = rng.Uniform() * total;
  TerrainDraw draw;
  // std::map iterates in name order: the pick is independent of file order.
  for (const auto& [name, w] : o.terrain.weights) {
    if (w <= 0) continue;
    draw.type = *terrain::ParseTerrainType(name);
    if (pick < w) break;
    pick -= w;
  }
  draw.difficulty = rng.Uniform(o.terrain.difficulty[0], o.terrain.difficulty[1]);
  draw.map_seed = rng.NextU64();
  return draw;
}

// The robot can stand at `pose`: torso box clear of the terrain, every foot box
// touching steppable ground (the planner's reachability abstraction, level).
bool CanStand(const terrain::HeightMap& map, const RobotDescription& robot, const Pose2& pose,
              bool require_footholds) {
  const double ground = map.HeightAt({pose.x, pose.y});
  if (std::isnan(ground)) return false;
  const double base_z = ground + robot.standing_height;
  const Eigen::Rotation2Dd turn(pose.yaw);
  const auto footprint = [&](const BoxDescription& box) {
    terrain::Footprint f;
    f.center = Eigen::Vector2d(pose.x, pose.y) + turn * box.center.head<2>();
    f.yaw = pose.yaw;
    f.half_size = box.size.head<2>() / 2;
    return f;
  };
  const auto torso = terrain::SampleFootprint(map, footprint(robot.torso_box));
  if (torso.unknown > 0 ||
      torso.max_height > base_z + robot.torso_box.center.z() - robot.torso_box.size.z() / 2)
    return false;
  if (!require_footholds) return true;
  const auto& steppable = map.layer("steppable");
  for (const auto& foot : robot.foot_boxes) {
    const auto s = terrain::SampleFootprint(map, footprint(foot), &steppable);
    const double bottom = base_z + foot.center.z() - foot.size.z() / 2;
    const double top = base_z + foot.center.z() + foot.size.z() / 2;
    if (s.unknown > 0 || s.masked == 0 || s.max_height > top || s.max_height_masked < bottom)
      return false;
  }
  return true;
}

// m: the ground along a sample's segment departing from the start's by more
// than this is terrain to cross (a riser, a rim, a wall, a slope).
constexpr double kTerrainRise = 0.05;

}  // namespace

bool CrossesTerrain(const terrain::HeightMap& map, const Pose2& start, const Pose2& goal) {
  const Eigen::Vector2d a(start.x, start.y), b(goal.x, goal.y);
  const double ground = map.HeightAt(a);
  const int n = 1 + static_cast<int>(std::ceil((b - a).norm() / (0.5 * map.resolution())));
  for (int k = 1; k <= n; ++k) {
    const double h = map.HeightAt(a + (b - a) * (static_cast<double>(k) / n));
    if (!(std::abs(h - ground) <= kTerrainRise)) return true;  // NaN too
  }
  return false;
}

namespace {

struct Draws {
  Pose2 start, goal;
};

// Start where the robot can stand and the feature window is on the map; goal
// uniform in the disc of goal_radius, any yaw, where the torso fits; for a share
// across_features of the samples (drawn first), a pair whose segment
// crosses terrain when one is found. Redraw r (after r invalid spawns) draws
// from PoseStream(seed, index, r).
Draws DrawPoses(const DatagenOptions& o, const terrain::HeightMap& map, RolloutRunner& runner,
                std::uint64_t index, int redraw) {
  RandomStream rng = PoseStream(o.seed, index, redraw);
  const Eigen::Vector2d lo = map.CellCenter({0, 0}),
                        hi = map.CellCenter({map.rows() - 1, map.cols() - 1});
  // A goal is a place where the robot's torso fits, level at the ground under
  // its centre: a goal on a narrow trench's floor or inside a wall labels a
  // motion no planner asks about. Its feet are not asked for steppable ground
  // as a start's are: the planner lifts a pose onto the terrain's plane, so
  // its nodes straddle steps and rails that a level stance cannot, and a
  // level foothold test on both ends would leave no pair within goal_radius
  // across a step higher than the foot boxes (0.1 m).
  const auto draw_goal = [&](const Pose2& start, Pose2* goal) {
    for (int k = 0; k < 100; ++k) {
      const double r = o.sampling.goal_radius * std::sqrt(rng.Uniform());
      const double a = rng.Uniform(-std::numbers::pi, std::numbers::pi);
      goal->x = start.x + r * std::cos(a);
      goal->y = start.y + r * std::sin(a);
      goal->yaw = WrapAngle(rng.Uniform(-std::numbers::pi, std::numbers::pi));
      if (CanStand(map, o.robot, *goal, false)) return true;  // NaN off the map: false
    }
    return false;
  };
  // Pass 0 (a share across_features of the samples): feet on steppable
  // ground, the segment to the goal across terrain. Pass 1: feet on steppable
  // ground. Pass 2 (maps with no such place, e.g. the steepest slopes): torso
  // clear only, so hard terrain still has samples.
  const bool across =
      o.sampling.across_features > 0.0 && rng.Uniform() < o.sampling.across_features;
  for (int pass = across ? 0 : 1; pass < 3; ++pass) {
    for (int attempt = 0; attempt < o.sampling.start_attempts; ++attempt) {
      Draws d;
      d.start.x = rng.Uniform(lo.x(), hi.x());
      d.start.y = rng.Uniform(lo.y(), hi.y());
      d.start.yaw = WrapAngle(rng.Uniform(-std::numbers::pi, std::numbers::pi));
      if (!terrain::FeatureWindowAt(map, {d.start.x, d.start.y}, o.patch.size,
                                    o.patch.feature_stride)
               .inside)
        continue;
      if (pass == 0) {  // the cheap test first: most draws miss the terrain
        if (!draw_goal(d.start, &d.goal) || !CrossesTerrain(map, d.start, d.goal)) continue;
        if (!CanStand(map, o.robot, d.start, true)) continue;
      } else {
        if (!CanStand(map, o.robot, d.start, pass == 1)) continue;
        if (!draw_goal(d.start, &d.goal)) continue;
      }
      try {
        runner.CheckPoses(d.start, d.goal);
      } catch (const InputError&) {
        continue;
      }
      return d;
    }
  }
  STRIDE_THROW_INPUT("sample " << index
                               << ": found no start pose where the robot fits on its terrain after "
                               << (across ? 3 : 2) * o.sampling.start_attempts << " draws");
}

// One thread's world: the terrain it last generated and a runner on it.
struct Worker {
  std::int64_t terrain_id{-1};
  TerrainDraw draw;
  std::unique_ptr<terrain::HeightMap> map;
  std::optional<RobotModel> model;  // the robot's URDF, read once per thread
  std::unique_ptr<RolloutRunner> runner;
};

double SecondsSince(std::chrono::steady_clock::time_point begin) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
}

LabelledSample LabelSample(const DatagenOptions& o, Worker& w, std::uint64_t index) {
  const auto sample_begin = std::chrono::steady_clock::now();
  const auto terrain_id = static_cast<std::int64_t>(index / o.terrain.samples_per_terrain);
  if (w.terrain_id != terrain_id) {
    w.runner.reset();
    w.draw = DrawTerrain(o, static_cast<std::uint64_t>(terrain_id));
    w.map = std::make_unique<terrain::HeightMap>(terrain::GenerateTerrain(
        o.terrain_options, w.draw.type, w.draw.difficulty, w.draw.map_seed));
    w.terrain_id = terrain_id;
  }
  // A spawn that does not settle (the robot fell or slid before the clock
  // started) makes no label: the sample is drawn again, redraw r from its own
  // stream, up to sampling.spawn_redraws times. The trials keep the sample's
  // stream (seed, {trial tag, index}) whatever r: a redraw picks another place,
  // not other friction and pushes, so the disturbances the labels average over
  // are never selected by which spawns settled (a friction range too low for
  // any spawn stops the job rather than being quietly resampled upwards).
  LabelledSample s;
  Draws d;
  RolloutResult r;
  for (int redraw = 0;; ++redraw) {
    // A fresh world for every sample and every redraw: a Bullet world carries
    // solver and contact state from one trial to the next, so a reused one
    // would make a sample's labels depend on what its thread ran before.
    const auto setup_begin = std::chrono::steady_clock::now();
    if (!w.model) w.model = LoadRobotModel(o.robot);
    w.runner = std::make_unique<RolloutRunner>(*w.map, o.robot, *w.model, o.rollout);
    d = DrawPoses(o, *w.map, *w.runner, index, redraw);
    s.time_use.setup += SecondsSince(setup_begin);
    // After the last redraw: no draw settled, so the ground does not hold
    // the robot standing with some trial's friction (a plane steeper than
    // that friction allows: redraws keep the trials' friction, so no place
    // helps). That is the terrain's, not a spawn's: this draw is labelled
    // with all K trials, those that did not settle counting as falls.
    const bool last = redraw == o.sampling.spawn_redraws;
    r = w.runner->Run(d.start, d.goal, o.trials, RandomStream(o.seed, {kTrialTag, index}), false,
                      {}, last);
    s.steps += r.steps;
    for (const TrialResult& t : r.trials) {
      s.time_use.physics += t.physics_time;
      s.time_use.controller += t.controller_time;
    }
    if (!r.invalid_spawn || last) {
      s.spawn_redraws = redraw;
      s.unsettled = r.invalid_spawn;
      break;
    }
  }

  const auto window = terrain::FeatureWindowAt(*w.map, {d.start.x, d.start.y}, o.patch.size,
                                               o.patch.feature_stride);
  const auto patch = terrain::ExtractPatch(*w.map, window, w.map->HeightAt({d.start.x, d.start.y}));
  s.patch.assign(patch.data(), patch.data() + patch.size());
  s.start = {static_cast<float>(d.start.x), static_cast<float>(d.start.y),
             static_cast<float>(d.start.yaw)};
  s.goal = {static_cast<float>(d.goal.x), static_cast<float>(d.goal.y),
            static_cast<float>(d.goal.yaw)};
  s.time = static_cast<float>(r.labels.time);
  s.energy = static_cast<float>(r.labels.energy);
  s.risk = static_cast<float>(r.labels.risk);
  s.n_success = static_cast<std::uint8_t>(r.labels.n_success);
  for (const auto& t : r.trials) s.outcome.push_back(static_cast<std::uint8_t>(t.outcome));
  s.terrain_id = static_cast<std::uint32_t>(terrain_id);
  s.terrain_type = static_cast<std::uint8_t>(w.draw.type);
  s.difficulty = static_cast<float>(w.draw.difficulty);
  s.index = index;
  s.time_use.labelling = SecondsSince(sample_begin);
  return s;
}

// --- Chunks --------------------------------------------------------------------

template <typename T>
terrain::NpyArray Array(terrain::DType dtype, std::vector<std::size_t> shape,
                        const std::vector<T>& v) {
  return terrain::NpyArray::From(dtype, std::move(shape), v.data());
}

// Writes chunk c (its samples in index order) and then its record.
nlohmann::json WriteChunk(const DatagenOptions& o, const std::string& dir, std::int64_t chunk,
                          const std::vector<LabelledSample>& samples) {
  using terrain::DType;
  const std::size_t n = samples.size(), P = static_cast<std::size_t>(o.patch.size),
                    K = static_cast<std::size_t>(o.trials);
  std::vector<float> patch, start, goal, time, energy, risk, difficulty;
  std::vector<std::uint8_t> n_success, outcome, terrain_type, spawn_redraws;
  std::vector<std::uint32_t> terrain_id;
  std::vector<std::uint64_t> index;
  nlohmann::json stats = {
      {"samples", n},       {"trials", n * K},      {"outcomes", {0, 0, 0, 0}},
      {"risk_sum", 0.0},    {"with_success", 0},    {"per_type", nlohmann::json::object()},
      {"spawn_redraws", 0}, {"samples_redrawn", 0}, {"unsettled", nlohmann::json::array()}};
  double time_max = 0, energy_max = 0;
  for (const auto& s : samples) {
    patch.insert(patch.end(), s.patch.begin(), s.patch.end());
    start.insert(start.end(), s.start.begin(), s.start.end());
    goal.insert(goal.end(), s.goal.begin(), s.goal.end());
    time.push_back(s.time);
    energy.push_back(s.energy);
    risk.push_back(s.risk);
    n_success.push_back(s.n_success);
    outcome.insert(outcome.end(), s.outcome.begin(), s.outcome.end());
    terrain_id.push_back(s.terrain_id);
    terrain_type.push_back(s.terrain_type);
    difficulty.push_back(s.difficulty);
    index.push_back(s.index);
    spawn_redraws.push_back(static_cast<std::uint8_t>(std::min(s.spawn_redraws, 255)));
    if (s.spawn_redraws > 0) {
      stats["spawn_redraws"] = stats["spawn_redraws"].get<std::int64_t>() + s.spawn_redraws;
      stats["samples_redrawn"] = stats["samples_redrawn"].get<std::int64_t>() + 1;
    }
    if (s.unsettled) stats["unsettled"].push_back(s.index);
    for (std::uint8_t code : s.outcome)
      stats["outcomes"][code] = stats["outcomes"][code].get<std::int64_t>() + 1;
    stats["risk_sum"] = stats["risk_sum"].get<double>() + s.risk;
    if (s.n_success > 0) {
      stats["with_success"] = stats["with_success"].get<std::int64_t>() + 1;
      time_max = std::max(time_max, static_cast<double>(s.time));
      energy_max = std::max(energy_max, static_cast<double>(s.energy));
    }
    auto& t = stats["per_type"]
                   [terrain::TerrainTypeName(static_cast<terrain::TerrainType>(s.terrain_type))];
    if (t.is_null()) t = {{"samples", 0}, {"risk_sum", 0.0}};
    t["samples"] = t["samples"].get<std::int64_t>() + 1;
    t["risk_sum"] = t["risk_sum"].get<double>() + s.risk;
  }
  stats["time_max"] = time_max;
  stats["energy_max"] = energy_max;

  terrain::NpzArrays arrays;
  arrays["patch"] = Array(DType::kFloat32, {n, P, P}, patch);
  arrays["start"] = Array(DType::kFloat32, {n, 3}, start);
  arrays["goal"] = Array(DType::kFloat32, {n, 3}, goal);
  arrays["time"] = Array(DType::kFloat32, {n}, time);
  arrays["energy"] = Array(DType::kFloat32, {n}, energy);
  arrays["risk"] = Array(DType::kFloat32, {n}, risk);
  arrays["n_success"] = Array(DType::kUInt8, {n}, n_success);
  arrays["outcome"] = Array(DType::kUInt8, {n, K}, outcome);
  arrays["terrain_id"] = Array(DType::kUInt32, {n}, terrain_id);
  arrays["terrain_type"] = Array(DType::kUInt8, {n}, terrain_type);
  arrays["difficulty"] = Array(DType::kFloat32, {n}, difficulty);
  arrays["index"] = Array(DType::kUInt64, {n}, index);
  arrays["spawn_redraws"] = Array(DType::kUInt8, {n}, spawn_redraws);
  const std::string file = dir + "/" + ChunkFileName(chunk);
  terrain::WriteNpz(file, arrays, /*compress=*/true);

  nlohmann::json record = {{"chunk", chunk},
                           {"file", ChunkFileName(chunk)},
                           {"first", samples.front().index},
                           {"count", n},
                           {"sha256", Sha256OfFile(file)},
                           {"bytes", fs::file_size(file)},
                           {"physics_version", kPhysicsVersion},
                           {"stats", stats}};
  WriteJsonFileAtomic(dir + "/" + ChunkRecordName(chunk), record);
  return record;
}

std::int64_t ChunkCount(const DatagenOptions& o, std::int64_t chunk) {
  return std::min<std::int64_t>(o.chunk_size, o.samples - chunk * o.chunk_size);
}

// A chunk from an earlier run counts when its file and record exist, agree
// on the sample range and the physics version, and its bytes match the
// recorded sha256.
bool VerifyChunk(const DatagenOptions& o, const std::string& dir, std::int64_t chunk) {
  const std::string file = dir + "/" + ChunkFileName(chunk),
                    rec = dir + "/" + ChunkRecordName(chunk);
  if (!fs::exists(file) || !fs::exists(rec)) return false;
  try {
    const nlohmann::json r = ReadJsonFile(rec);
    return r.value("first", -1) == chunk * o.chunk_size &&
           r.value("count", -1) == ChunkCount(o, chunk) &&
           r.value("physics_version", -1) == kPhysicsVersion &&
           r.value("sha256", "") == Sha256OfFile(file);
  } catch (const InputError&) {
    return false;
  }
}

nlohmann::json BuildManifest(const DatagenOptions& o, const std::string& dir) {
  nlohmann::json chunks = nlohmann::json::array();
  std::int64_t completed = 0, trials = 0, with_success = 0, spawn_redraws = 0, samples_redrawn = 0,
               samples_unsettled = 0;
  std::array<std::int64_t, 4> outcomes{};
  double risk_sum = 0, time_max = 0, energy_max = 0;
  nlohmann::json per_type = nlohmann::json::object();
  for (std::int64_t c = 0; c < o.num_chunks(); ++c) {
    const std::string rec = dir + "/" + ChunkRecordName(c);
    if (!fs::exists(rec) || !fs::exists(dir + "/" + ChunkFileName(c))) continue;
    nlohmann::json r;
    try {
      r = ReadJsonFile(rec);
    } catch (const InputError&) {
      continue;
    }
    // A chunk of another physics is not this dataset's (VerifyChunk redoes it).
    if (r.value("physics_version", -1) != kPhysicsVersion) continue;
    const auto& s = r["stats"];
    completed += r["count"].get<std::int64_t>();
    trials += s["trials"].get<std::int64_t>();
    with_success += s["with_success"].get<std::int64_t>();
    spawn_redraws += s.value("spawn_redraws", std::int64_t{0});
    samples_redrawn += s.value("samples_redrawn", std::int64_t{0});
    if (s.contains("unsettled"))
      samples_unsettled += static_cast<std::int64_t>(s["unsettled"].size());
    for (int k = 0; k < 4; ++k) outcomes[k] += s["outcomes"][k].get<std::int64_t>();
    risk_sum += s["risk_sum"].get<double>();
    time_max = std::max(time_max, s["time_max"].get<double>());
    energy_max = std::max(energy_max, s["energy_max"].get<double>());
    for (auto it = s["per_type"].begin(); it != s["per_type"].end(); ++it) {
      auto& t = per_type[it.key()];
      if (t.is_null()) t = {{"samples", 0}, {"risk_sum", 0.0}};
      t["samples"] = t["samples"].get<std::int64_t>() + it.value()["samples"].get<std::int64_t>();
      t["risk_sum"] = t["risk_sum"].get<double>() + it.value()["risk_sum"].get<double>();
    }
    chunks.push_back({{"index", c},
                      {"file", r["file"]},
                      {"first", r["first"]},
                      {"count", r["count"]},
                      {"sha256", r["sha256"]},
                      {"bytes", r["bytes"]}});
  }
  for (auto it = per_type.begin(); it != per_type.end(); ++it) {
    it.value()["risk_mean"] =
        it.value()["risk_sum"].get<double>() / it.value()["samples"].get<double>();
    it.value().erase("risk_sum");
  }
  nlohmann::json types = nlohmann::json::array();
  for (auto t : terrain::AllTerrainTypes()) types.push_back(terrain::TerrainTypeName(t));
  nlohmann::json m = {{"format", "stride-dataset/1"},
                      {"physics_version", kPhysicsVersion},
                      {"program_version", kVersion},
                      {"config", o.resolved},
                      {"config_hash", Sha256OfString(o.resolved.dump())},
                      {"seed", o.seed},
                      {"samples_planned", o.samples},
                      {"chunk_size", o.chunk_size},
                      {"chunks_planned", o.num_chunks()},
                      {"trials", o.trials},
                      {"patch",
                       {{"size", o.patch.size},
                        {"feature_stride", o.patch.feature_stride},
                        {"resolution", o.terrain_options.resolution}}},
                      {"terrain_types", types},
                      {"outcome_codes", {"success", "fall", "timeout", "stuck"}},
                      {"arrays",
                       {"patch", "start", "goal", "time", "energy", "risk", "n_success", "outcome",
                        "terrain_id", "terrain_type", "difficulty", "index", "spawn_redraws"}},
                      {"chunks", chunks},
                      {"chunks_completed", chunks.size()},
                      {"samples_completed", completed},
                      {"complete", completed == o.samples},
                      {"label_stats",
                       {{"samples", completed},
                        {"trials", trials},
                        {"samples_with_success", with_success},
                        {"spawn_redraws", spawn_redraws},
                        {"samples_redrawn", samples_redrawn},
                        {"samples_unsettled", samples_unsettled},
                        {"outcomes",
                         {{"success", outcomes[0]},
                          {"fall", outcomes[1]},
                          {"timeout", outcomes[2]},
                          {"stuck", outcomes[3]}}},
                        {"risk_mean", completed ? risk_sum / completed : 0.0},
                        {"time_max", time_max},
                        {"energy_max", energy_max},
                        {"per_type", per_type}}}};
  return m;
}

}  // namespace

RandomStream PoseStream(std::uint64_t seed, std::uint64_t index, int redraw) {
  if (redraw == 0) return RandomStream(seed, {kSampleTag, index});
  return RandomStream(seed, {kSampleTag, index, static_cast<std::uint64_t>(redraw)});
}

DatagenOptions DatagenOptions::LoadFile(const std::string& path) {
  const Config root = Config::LoadFile(path);
  const Config c = root.Child("datagen");
  root.RejectUnknownKeys();
  DatagenOptions o;
  std::int64_t seed = static_cast<std::int64_t>(o.seed);
  c.Read("seed", &seed, 0, std::numeric_limits<std::int64_t>::max());
  o.seed = static_cast<std::uint64_t>(seed);
  c.Read("samples", &o.samples, 1, 1'000'000'000'000LL);
  c.Read("chunk_size", &o.chunk_size, 1, 1'000'000);
  c.Read("trials", &o.trials, 1, 255);
  c.Read("robot", &o.robot_config);
  c.Read("rollout", &o.rollout_config);
  {
    const Config t = c.ChildOrEmpty("terrain");
    t.Read("config", &o.terrain_config);
    t.Read("difficulty", &o.terrain.difficulty, 0.0, 1.0);
    if (o.terrain.difficulty[0] > o.terrain.difficulty[1])
      STRIDE_THROW_INPUT(t.Where("difficulty") << ": expected [low, high] with low <= high");
    t.Read("samples_per_terrain", &o.terrain.samples_per_terrain, 1, 1'000'000);
    if (t.Has("mix")) {
      const Config mix = t.Child("mix");
      o.terrain.weights.clear();
      for (const auto& key : mix.Keys()) {
        if (!terrain::ParseTerrainType(key))
          STRIDE_THROW_INPUT(mix.Where(key) << ": unknown terrain type (expected one of "
                                            << terrain::TerrainTypeList() << ")");
        double w = 0;
        mix.Read(key, &w, 0.0, 1e9);
        o.terrain.weights[key] = w;
      }
    }
    t.RejectUnknownKeys();
  }
  {
    const Config s = c.ChildOrEmpty("sampling");
    s.Read("goal_radius", &o.sampling.goal_radius, 0.0, 10.0);
    s.Read("start_attempts", &o.sampling.start_attempts, 1, 1'000'000);
    s.Read("spawn_redraws", &o.sampling.spawn_redraws, 0, 1000);
    s.Read("across_features", &o.sampling.across_features, 0.0, 1.0);
    s.RejectUnknownKeys();
  }
  {
    const Config p = c.ChildOrEmpty("patch");
    p.Read("size", &o.patch.size, 1, 4096);
    p.Read("feature_stride", &o.patch.feature_stride, 1, 64);
    p.RejectUnknownKeys();
  }
  c.RejectUnknownKeys();
  if (o.robot_config.empty())
    STRIDE_THROW_INPUT(c.Where("robot") << ": missing (expected the robot file)");
  o.robot_config = ResolvePath(path, o.robot_config);
  o.rollout_config = ResolvePath(path, o.rollout_config);
  o.terrain_config = ResolvePath(path, o.terrain_config);
  o.terrain_options = o.terrain_config.empty()
                          ? terrain::TerrainOptions{}
                          : terrain::TerrainOptions::LoadFile(o.terrain_config);
  o.robot = LoadRobot(o.robot_config);
  o.rollout =
      o.rollout_config.empty() ? RolloutOptions{} : RolloutOptions::LoadFile(o.rollout_config);
  // No mix: every ground type alike. Overhangs only when a mix names them:
  // the simulation collides with their ceilings, but the cost network's
  // patch holds heights alone and cannot see what made such a trial fail.
  if (o.terrain.weights.empty())
    for (auto t : terrain::GroundTerrainTypes())
      o.terrain.weights[terrain::TerrainTypeName(t)] = 1.0;
  o.Validate();
  o.Resolve();
  return o;
}

void DatagenOptions::Validate() const {
  if (samples < 1) STRIDE_THROW_INPUT("datagen.samples: expected >= 1, got " << samples);
  if (chunk_size < 1) STRIDE_THROW_INPUT("datagen.chunk_size: expected >= 1, got " << chunk_size);
  if (trials < 1 || trials > 255)
    STRIDE_THROW_INPUT("datagen.trials: expected 1 to 255, got " << trials);
  if (!(sampling.across_features >= 0.0 && sampling.across_features <= 1.0))
    STRIDE_THROW_INPUT("datagen.sampling.across_features: expected 0 to 1, got "
                       << sampling.across_features);
  if (sampling.spawn_redraws < 0 || sampling.spawn_redraws > 1000)
    STRIDE_THROW_INPUT("datagen.sampling.spawn_redraws: expected 0 to 1000, got "
                       << sampling.spawn_redraws);
  double total = 0;
  for (const auto& [name, w] : terrain.weights) total += w;
  if (!(total > 0)) STRIDE_THROW_INPUT("datagen.terrain.mix: at least one type needs a weight > 0");
  const double rows = terrain_options.size[0] / terrain_options.resolution;
  const double cols = terrain_options.size[1] / terrain_options.resolution;
  if (patch.size > std::min(rows, cols))
    STRIDE_THROW_INPUT("datagen.patch.size: " << patch.size
                                              << " cells is larger than the terrain maps (" << rows
                                              << " x " << cols << " cells)");
}

void DatagenOptions::Resolve() {
  nlohmann::json mix = nlohmann::json::object();
  for (const auto& [name, w] : terrain.weights) mix[name] = w;
  resolved = {{"datagen",
               {{"seed", seed},
                {"samples", samples},
                {"chunk_size", chunk_size},
                {"trials", trials},
                {"terrain",
                 {{"mix", mix},
                  {"difficulty", terrain.difficulty},
                  {"samples_per_terrain", terrain.samples_per_terrain}}},
                {"sampling",
                 {{"goal_radius", sampling.goal_radius},
                  {"start_attempts", sampling.start_attempts},
                  {"spawn_redraws", sampling.spawn_redraws},
                  {"across_features", sampling.across_features}}},
                {"patch", {{"size", patch.size}, {"feature_stride", patch.feature_stride}}}}},
              {"terrain", FileAsJson(terrain_config)},
              {"robot", FileAsJson(robot_config)},
              {"rollout", FileAsJson(rollout_config)}};
}

JobSummary RunDatagen(const DatagenOptions& o, const std::string& dir, const JobOptions& job) {
  if (job.num_shards < 1) STRIDE_THROW_INPUT("--num-shards: expected >= 1, got " << job.num_shards);
  if (job.shard < 0 || job.shard >= job.num_shards)
    STRIDE_THROW_INPUT("--shard: expected 0 to " << job.num_shards - 1 << " (with --num-shards "
                                                 << job.num_shards << "), got " << job.shard);
  o.Validate();
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "chunks", ec);
  if (ec || !fs::is_directory(fs::path(dir) / "chunks"))
    STRIDE_THROW_INPUT(dir << ": cannot create the dataset directory"
                           << (ec ? ": " + ec.message() : ""));
  const std::string manifest_path = dir + "/manifest.json";
  {
    DirectoryLock lock(dir);
    if (fs::exists(manifest_path)) {
      const nlohmann::json old = ReadJsonFile(manifest_path);
      // Labels of another robot, controller or trial rules must not mix with
      // these, whatever the configuration says.
      const auto version = old.find("physics_version");
      if (version == old.end() || !version->is_number_integer() ||
          version->get<std::int64_t>() != kPhysicsVersion)
        STRIDE_THROW_INPUT(
            dir << ": its manifest.json has "
                << (version == old.end()
                        ? std::string("no physics_version (made before it was recorded: version 1)")
                        : "physics_version " + version->dump())
                << ", this program makes physics_version " << kPhysicsVersion
                << "; the robot, controller or trial rules changed the labels, so refusing to "
                   "mix them. Use another --out directory.");
      // The planned size may change: sample i depends on (seed, i) alone, so a
      // dataset grows (or is cut back) by chunks and the chunks it has stay
      // valid. The redraw limit may not: a sample no draw of which settled is
      // labelled at its last draw.
      auto diff = DiffJson(old.value("config", nlohmann::json::object()), o.resolved);
      std::erase_if(diff, [](const std::string& d) { return d.starts_with("datagen.samples:"); });
      if (!diff.empty()) {
        std::string keys;
        for (std::size_t k = 0; k < diff.size() && k < 20; ++k) keys += "\n  " + diff[k];
        if (diff.size() > 20) keys += "\n  ... (" + std::to_string(diff.size() - 20) + " more)";
        STRIDE_THROW_INPUT(
            dir << " holds a dataset made with another configuration; refusing to mix them. "
                << "Keys that differ (there -> here):" << keys
                << "\nUse another --out directory, or the original configuration to resume.");
      }
      const auto before = old.value("samples_planned", o.samples);
      if (before != o.samples)
        std::cerr << "datagen: " << dir << ": planned size changed from " << before << " to "
                  << o.samples << " samples; the chunks already there are kept\n";
    }
    WriteJsonFileAtomic(manifest_path, BuildManifest(o, dir));
  }

  JobSummary summary;
  std::vector<std::int64_t> pending;
  for (std::int64_t c = job.shard; c < o.num_chunks(); c += job.num_shards) {
    ++summary.chunks_owned;
    if (VerifyChunk(o, dir, c)) {
      ++summary.chunks_reused;
    } else {
      pending.push_back(c);
    }
  }
  std::vector<std::uint64_t> queue;
  for (std::int64_t c : pending)
    for (std::int64_t k = 0; k < ChunkCount(o, c); ++k)
      queue.push_back(static_cast<std::uint64_t>(c * o.chunk_size + k));

  const int threads = std::max(
      1, job.threads > 0 ? job.threads : static_cast<int>(std::thread::hardware_concurrency()));
  ProgressReporter progress("datagen", "samples", static_cast<std::int64_t>(queue.size()));
  progress.set_quiet(job.quiet);

  struct ChunkState {
    std::vector<LabelledSample> samples;
    std::int64_t remaining{0};
  };
  std::map<std::int64_t, ChunkState> chunk_state;
  for (std::int64_t c : pending) {
    chunk_state[c].samples.resize(static_cast<std::size_t>(ChunkCount(o, c)));
    chunk_state[c].remaining = ChunkCount(o, c);
  }
  std::mutex mutex;  // guards chunk_state bookkeeping and summary
  const auto begin = std::chrono::steady_clock::now();
  std::vector<Worker> workers(static_cast<std::size_t>(threads));
  const auto label = [&](int thread, std::size_t k) {
    const std::uint64_t index = queue[k];
    LabelledSample s = LabelSample(o, workers[static_cast<std::size_t>(thread)], index);
    const auto chunk = static_cast<std::int64_t>(index / static_cast<std::uint64_t>(o.chunk_size));
    std::vector<LabelledSample> finished;
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++summary.samples_generated;
      summary.trials += o.trials;
      for (auto code : s.outcome) ++summary.outcomes[code];
      summary.time_use.setup += s.time_use.setup;
      summary.time_use.physics += s.time_use.physics;
      summary.time_use.controller += s.time_use.controller;
      summary.time_use.labelling += s.time_use.labelling;
      ChunkState& st = chunk_state[chunk];
      st.samples[index - static_cast<std::uint64_t>(chunk * o.chunk_size)] = std::move(s);
      if (--st.remaining == 0) finished = std::move(st.samples);
    }
    if (!finished.empty()) {
      WriteChunk(o, dir, chunk, finished);
      {
        DirectoryLock lock(dir);
        WriteJsonFileAtomic(manifest_path, BuildManifest(o, dir));
      }
      std::lock_guard<std::mutex> lock(mutex);
      ++summary.chunks_generated;
    }
    progress.Advance();
  };
  try {
    ParallelFor(queue.size(), threads, label);
  } catch (...) {
    progress.Finish();
    throw;
  }
  progress.Finish();

  {
    DirectoryLock lock(dir);
    summary.manifest = BuildManifest(o, dir);
    WriteJsonFileAtomic(manifest_path, summary.manifest);
  }
  summary.wall_time =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  return summary;
}

}  // namespace stride::datagen
