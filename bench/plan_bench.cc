// `stride bench plan`: how long one planning query takes, stage by stage, by
// status, on generated terrains of a chosen size or on a given map, with a
// share of the map's cells made unknown.

#include "plan_bench.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <sstream>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/planner/planner.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

struct BenchArgs {
  std::string weights{"weights/motion_cost.safetensors"};
  std::string types{"rough,stairs,obstacles,mixed,steps,walls"};
  std::string robot{"configs/robots/anymal_c.yaml"};
  std::string config;
  std::string map;  // a map file instead of generated terrains
  int terrains{6};
  int queries{4};
  int threads{2};
  double size{8.0};
  double known_radius{0.0};
  std::string unknown{"0"};
  std::string unknown_pattern{"scattered"};
  std::uint64_t seed{99};
  bool no_shortest{false};
  bool list{false};
  bool json{false};
  // Set by the callback: flags that make no sense beside --map.
  bool generator_flag_given{false};
};

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::lround(q * (v.size() - 1)))];
}

nlohmann::json Timing(const std::vector<double>& v) {
  return {{"queries", v.size()},
          {"median_s", Percentile(v, 0.5)},
          {"p95_s", Percentile(v, 0.95)},
          {"max_s", Percentile(v, 1.0)}};
}

// Peak resident set of this process so far, MiB (ru_maxrss is KiB on Linux).
double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// Summed risk of a path's edges under the learned cost (whose map pass is of
// the map the path was planned on; edges go relative to its origin).
double PathRisk(const planner::LearnedMotionCost& cost, const terrain::HeightMap& map,
                const std::vector<planner::Pose3>& path) {
  if (path.size() < 2) return 0;
  std::vector<float> edges, out(3 * (path.size() - 1));
  for (std::size_t k = 0; k + 1 < path.size(); ++k)
    for (const auto* p : {&path[k], &path[k + 1]})
      edges.insert(edges.end(), {static_cast<float>(p->position.x() - map.origin().x()),
                                 static_cast<float>(p->position.y() - map.origin().y()),
                                 static_cast<float>(p->yaw)});
  cost.Query(edges.data(), static_cast<std::int64_t>(path.size() - 1), out.data());
  double sum = 0;
  for (std::size_t k = 0; k + 1 < path.size(); ++k) sum += out[3 * k + 2];
  return sum;
}

// One way of making cells unknown: a share of the cells, scattered one by
// one or in a few square blocks ("none" for a share of 0).
struct UnknownSetting {
  double fraction{0};
  std::string pattern{"none"};
  std::string Label() const {
    if (fraction == 0) return "0";
    std::ostringstream s;
    s << fraction << " " << pattern;
    return s.str();
  }
};

std::vector<UnknownSetting> ParseUnknown(const std::string& list, const std::string& pattern) {
  if (pattern != "scattered" && pattern != "blocks" && pattern != "both")
    STRIDE_THROW_INPUT("--unknown-pattern: expected scattered, blocks or both, got '" << pattern
                                                                                      << "'");
  std::vector<UnknownSetting> settings;
  std::stringstream in(list);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double f = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !(f >= 0 && f <= 0.95))
      STRIDE_THROW_INPUT(
          "--unknown: expected fractions of unknown cells in [0, 0.95], "
          "comma-separated, got '"
          << list << "'");
    if (f == 0) {
      settings.push_back({0, "none"});
      continue;
    }
    for (const char* p : {"scattered", "blocks"})
      if (pattern == p || pattern == "both") settings.push_back({f, p});
  }
  if (settings.empty() || list.back() == ',')
    STRIDE_THROW_INPUT(
        "--unknown: expected fractions of unknown cells in [0, 0.95], "
        "comma-separated, got '"
        << list << "'");
  return settings;
}

// Makes `setting.fraction` of the map's cells unknown (NaN), counting those
// unknown already; returns the share of unknown cells after. Scattered: known
// cells drawn one by one. Blocks: four squares of a quarter of the new unknown
// cells each, at random places; where they overlap more squares follow until
// the count is reached (the last one partly).
double MakeUnknown(terrain::HeightMap& map, const UnknownSetting& setting, RandomStream& rng) {
  auto& e = map.elevation();
  const std::int64_t n = e.size();
  std::int64_t unknown = 0;
  for (std::int64_t k = 0; k < n; ++k) unknown += std::isnan(e.data()[k]);
  const std::int64_t target = std::llround(setting.fraction * static_cast<double>(n));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  if (setting.pattern == "scattered" && target > unknown) {
    std::vector<std::int64_t> known;
    known.reserve(static_cast<std::size_t>(n - unknown));
    for (std::int64_t k = 0; k < n; ++k)
      if (!std::isnan(e.data()[k])) known.push_back(k);
    const std::int64_t m = static_cast<std::int64_t>(known.size());
    for (std::int64_t k = 0; k < target - unknown; ++k) {  // partial Fisher-Yates
      std::swap(known[static_cast<std::size_t>(k)],
                known[static_cast<std::size_t>(rng.UniformInt(k, m - 1))]);
      e.data()[known[static_cast<std::size_t>(k)]] = nan;
    }
    unknown = target;
  } else if (setting.pattern == "blocks" && target > unknown) {
    const int side = std::clamp(
        static_cast<int>(std::lround(std::sqrt(static_cast<double>(target - unknown) / 4.0))), 1,
        std::min(map.rows(), map.cols()));
    for (int b = 0; b < 100000 && unknown < target; ++b) {
      const int i0 = static_cast<int>(rng.UniformInt(0, map.rows() - side));
      const int j0 = static_cast<int>(rng.UniformInt(0, map.cols() - side));
      for (int i = i0; i < i0 + side && unknown < target; ++i)
        for (int j = j0; j < j0 + side && unknown < target; ++j)
          if (!std::isnan(e(i, j))) e(i, j) = nan, ++unknown;
    }
  }
  return static_cast<double>(unknown) / static_cast<double>(n);
}

// Generated terrains of side `size`: the generator's defaults, with feature
// counts scaled so that a larger map is as dense as an 8 m one (boxes and
// pits by area; walls, trenches and rail tracks, which cross the map, by side).
terrain::TerrainOptions TerrainOptionsForSize(double size) {
  terrain::TerrainOptions o;
  o.size = {size, size};
  const double side = size / 8.0;
  auto scale = [](int count, double by, int lo, int hi) {
    return std::clamp(static_cast<int>(std::lround(count * by)), lo, hi);
  };
  o.obstacles.count = scale(o.obstacles.count, side * side, 0, 10000);
  o.pits.count = scale(o.pits.count, side * side, 0, 10000);
  o.walls.count = scale(o.walls.count, side, 1, 100);
  o.gaps.count = scale(o.gaps.count, side, 1, 100);
  o.rails.tracks = scale(o.rails.tracks, side, 1, 100);
  o.Validate();
  return o;
}

// Counts of unknown cells in rectangles of a map, in O(1) each.
class UnknownCounts {
 public:
  explicit UnknownCounts(const terrain::HeightMap& map)
      : rows_(map.rows()),
        cols_(map.cols()),
        sum_(static_cast<std::size_t>(rows_ + 1) * static_cast<std::size_t>(cols_ + 1), 0) {
    for (int i = 0; i < rows_; ++i)
      for (int j = 0; j < cols_; ++j)
        At(i + 1, j + 1) =
            At(i, j + 1) + At(i + 1, j) - At(i, j) + (std::isnan(map.elevation()(i, j)) ? 1 : 0);
  }
  /// Unknown cells with |i - ci| <= r and |j - cj| <= r, inside the map.
  std::int64_t Around(int ci, int cj, int r) const {
    const int i0 = std::max(ci - r, 0), i1 = std::min(ci + r + 1, rows_);
    const int j0 = std::max(cj - r, 0), j1 = std::min(cj + r + 1, cols_);
    return Get(i1, j1) - Get(i0, j1) - Get(i1, j0) + Get(i0, j0);
  }

 private:
  std::int64_t& At(int i, int j) {
    return sum_[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_ + 1) +
                static_cast<std::size_t>(j)];
  }
  std::int64_t Get(int i, int j) const {
    return sum_[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_ + 1) +
                static_cast<std::size_t>(j)];
  }
  int rows_, cols_;
  std::vector<std::int64_t> sum_;
};

// Where queries are drawn: a square inside the map, a margin from its border,
// on cells that are known (and, on a given map, steppable-looking), and with
// every cell within `known_cells` known when that is > 0.
struct QueryArea {
  double x0, x1, y0, y1;
  const terrain::HeightMap::Layer* steppable{nullptr};  // null: any known cell
  const UnknownCounts* unknown{nullptr};
  int known_cells{0};
};

std::optional<planner::Pose2D> DrawPose(const terrain::HeightMap& map, const QueryArea& area,
                                        RandomStream& rng) {
  // Over a map with every cell known the first draw is taken: the same draws
  // as the bench made before it had unknown cells.
  for (int tries = 0; tries < 10000; ++tries) {
    const double x = rng.Uniform(area.x0, area.x1);
    const double y = rng.Uniform(area.y0, area.y1);
    const auto cell = map.IndexAt({x, y});
    if (!cell || std::isnan(map.At(*cell))) continue;
    if (area.steppable && (*area.steppable)(cell->i, cell->j) == 0.0f) continue;
    if (area.known_cells > 0 && area.unknown->Around(cell->i, cell->j, area.known_cells) > 0)
      continue;
    return planner::Pose2D{x, y, rng.Uniform(-std::numbers::pi, std::numbers::pi)};
  }
  return std::nullopt;
}

// A no_path between poses less than 15 m apart for want of a connection:
// one side cut off in a small piece of the graph, or the graph split.
bool NearNoConnection(const planner::PlanResult& r, double distance) {
  return r.status == planner::PlanStatus::kNoPath && distance < 15.0 &&
         (r.reason == "isolated start" || r.reason == "isolated goal" ||
          r.reason == "disconnected");
}

// ... that suggests the graph was too thin rather than the terrain
// impassable: sampling ended before its vertex target (by time or draws).
// With the target reached, a denser graph gives the same answer (40 m
// maps at 2.5 times the density: the same pockets stay isolated).
bool TooFewVerticesSuspect(const planner::PlanResult& r, double distance) {
  return NearNoConnection(r, distance) && r.stats.sampling_stop != "vertices" &&
         r.stats.sampling_stop != "edges";
}

struct QueryRecord {
  int map{0};
  std::string type;
  std::size_t setting{0};
  planner::Pose2D start, goal;
  double distance{0};
  planner::PlanStatus status{planner::PlanStatus::kNoPath};
  std::string reason, sampling_stop;
  planner::PlanStats stats;
  bool near_no_connection{false};
  bool suspect{false};
};

const char* StatusGroup(planner::PlanStatus s) {
  switch (s) {
    case planner::PlanStatus::kSuccess:
      return "success";
    case planner::PlanStatus::kNoPath:
      return "no_path";
    default:
      return "invalid";
  }
}

void Run(const BenchArgs& a) {
  if (a.weights.empty()) STRIDE_THROW_INPUT("--weights: expected a weights file");
  if (a.terrains < 1 || a.queries < 1)
    STRIDE_THROW_INPUT("--terrains and --queries: expected >= 1");
  if (!a.map.empty() && a.generator_flag_given)
    STRIDE_THROW_INPUT(
        "--map: the map replaces generated terrains; --types, --size and "
        "--terrains do not apply to it");
  if (!(a.known_radius >= 0 && a.known_radius <= 5))
    STRIDE_THROW_INPUT("--known-radius: expected a radius in [0, 5] m, got " << a.known_radius);
  if (!(a.size >= 3 && a.size <= 200))
    STRIDE_THROW_INPUT("--size: expected the side of the generated maps in [3, 200] m, got "
                       << a.size);
  const auto types = terrain::ParseTerrainTypes(a.types, "--types");
  const auto settings = ParseUnknown(a.unknown, a.unknown_pattern);
  const RobotDescription robot = LoadRobot(a.robot);
  const planner::PlannerOptions options =
      a.config.empty() ? planner::PlannerOptions{} : planner::PlannerOptions::LoadFile(a.config);
  // A given map, and where queries on it may start and end.
  std::optional<terrain::HeightMap> given;
  terrain::HeightMap::Layer given_steppable;
  if (!a.map.empty()) {
    given = terrain::LoadHeightMap(a.map);
    given_steppable = given->HasLayer("steppable")
                          ? given->layer("steppable")
                          : terrain::ComputeSteppable(*given, terrain::SteppableOptions{});
  }
  const terrain::TerrainOptions terrain_options = TerrainOptionsForSize(a.size);
  planner::LearnedMotionCost cost(a.weights, a.threads);
  planner::Planner planner(robot, cost, options);
  // The paper's "No Motion Cost" planner on the same graph (same map, seed and
  // limits): the shortest valid path of the graph, scored afterwards by the
  // learned risk. Unrefined: refinement would move it off the graph, towards
  // the straight line.
  planner::ShortestPathCost no_cost(robot.max_speed, robot.max_yaw_rate, 10.0);
  planner::PlannerOptions graph_only = options;
  graph_only.refinement.enabled = false;
  planner::Planner shortest(robot, no_cost, graph_only);

  // Map m is base map m / S with unknown setting m % S (S settings): every
  // base terrain is benched with every setting, the same start-goal stream.
  const std::size_t n_settings = settings.size();
  const int maps = given ? static_cast<int>(n_settings) : a.terrains;
  std::vector<QueryRecord> records;
  std::vector<double> actual_fraction_sum(n_settings, 0.0);
  std::vector<int> maps_per_setting(n_settings, 0);
  struct RiskSums {
    int pairs{0};
    double learned{0}, shortest{0};
  };
  std::map<std::string, RiskSums> risk;
  const bool tty = !a.json && isatty(fileno(stderr));
  int rows = 0, cols = 0;
  double resolution = 0;
  std::optional<terrain::HeightMap> base;
  for (int m = 0; m < maps; ++m) {
    const std::size_t s = static_cast<std::size_t>(m) % n_settings;
    const std::uint64_t base_index = static_cast<std::uint64_t>(m) / n_settings;
    const auto type = types[base_index % types.size()];
    if (s == 0 || !base)
      base = given ? *given : terrain::GenerateTerrain(terrain_options, type, 0.5, base_index);
    terrain::HeightMap map = *base;
    RandomStream mask_rng(a.seed, {base_index, static_cast<std::uint64_t>(s), 0x6d61736bULL});
    actual_fraction_sum[s] += MakeUnknown(map, settings[s], mask_rng);
    ++maps_per_setting[s];
    rows = map.rows(), cols = map.cols(), resolution = map.resolution();
    QueryArea area{};
    if (given) {
      const double res = map.resolution();
      const double ex = (map.rows() - 1) * res, ey = (map.cols() - 1) * res;
      const double mx = std::min(1.0, 0.25 * ex), my = std::min(1.0, 0.25 * ey);
      area = {map.origin().x() + mx, map.origin().x() + ex - mx, map.origin().y() + my,
              map.origin().y() + ey - my, &given_steppable};
    } else {
      const double half = a.size / 2 - 1;  // 1 m from the border (3 m on 8 m maps)
      area = {-half, half, -half, half, nullptr};
    }
    const UnknownCounts unknown(map);
    area.unknown = &unknown;
    area.known_cells = static_cast<int>(std::ceil(a.known_radius / map.resolution() - 1e-9));
    RandomStream rng(a.seed, {base_index});
    for (int q = 0; q < a.queries; ++q) {
      const auto start = DrawPose(map, area, rng);
      const auto goal = start ? DrawPose(map, area, rng) : std::nullopt;
      if (!start || !goal)
        STRIDE_THROW_INPUT(
            (given ? a.map : std::string("generated map ") + std::to_string(m))
            << ": no known" << (given ? ", steppable-looking" : "") << " cell"
            << (a.known_radius > 0 ? " with every cell within --known-radius known" : "")
            << " found for a query pose in 10000 draws");
      const planner::PlanResult r = planner.Plan(map, *start, *goal);
      QueryRecord rec;
      rec.map = m;
      rec.type = given ? "map" : terrain::TerrainTypeName(type);
      rec.setting = s;
      rec.start = *start, rec.goal = *goal;
      rec.distance = std::hypot(goal->x - start->x, goal->y - start->y);
      rec.status = r.status;
      rec.reason = r.reason;
      rec.sampling_stop = r.stats.sampling_stop.empty() ? "none" : r.stats.sampling_stop;
      rec.stats = r.stats;
      rec.near_no_connection = NearNoConnection(r, rec.distance);
      rec.suspect = TooFewVerticesSuspect(r, rec.distance);
      records.push_back(rec);
      if (r.status == planner::PlanStatus::kSuccess && !a.no_shortest) {
        // Before the next learned plan: `cost` still holds this map's pass.
        const planner::PlanResult b = shortest.Plan(map, *start, *goal);
        if (b.status == planner::PlanStatus::kSuccess) {
          // Both paths scored the same way, apart from the planner's bookkeeping.
          const double learned = PathRisk(cost, map, r.path);
          const double baseline = PathRisk(cost, map, b.path);
          for (const std::string& key : {std::string("all"), rec.type}) {
            auto& sums = risk[key];
            ++sums.pairs;
            sums.learned += learned;
            sums.shortest += baseline;
          }
        }
      }
      if (tty)
        std::fprintf(stderr, "\rbench plan: %zu/%d queries", records.size(), maps * a.queries);
    }
  }
  if (tty) std::fprintf(stderr, "\n");

  // Aggregates. no_path and invalid answers return early (no search, or no
  // sampling): their times would flatter the distribution, so each status
  // group has its own row.
  std::map<std::string, std::vector<double>> stages, by_group, distance_by_group;
  std::vector<double> totals;
  std::map<std::string, int> statuses, sampling_stops, reasons;
  std::vector<std::vector<double>> setting_success(n_settings);
  std::vector<std::map<std::string, int>> setting_statuses(n_settings);
  int suspects = 0, near_no_connection = 0;
  nlohmann::json per_query = nlohmann::json::array();
  for (const auto& r : records) {
    const auto& st = r.stats;
    const std::string status = planner::PlanStatusName(r.status);
    const std::string group = StatusGroup(r.status);
    totals.push_back(st.total_s);
    by_group[group].push_back(st.total_s);
    distance_by_group[group].push_back(r.distance);
    ++statuses[status];
    ++sampling_stops[r.sampling_stop];
    if (r.status != planner::PlanStatus::kSuccess) ++reasons[status + ": " + r.reason];
    ++setting_statuses[r.setting][status];
    if (r.status == planner::PlanStatus::kSuccess) setting_success[r.setting].push_back(st.total_s);
    suspects += r.suspect;
    near_no_connection += r.near_no_connection;
    stages["processing_s"].push_back(st.processing_s);
    stages["sampling_s"].push_back(st.sampling_s);
    stages["cost_query_s"].push_back(st.cost_query_s);
    stages["search_s"].push_back(st.search_s);
    stages["refine_s"].push_back(st.refine_s);
    per_query.push_back({{"map", r.map},
                         {"type", r.type},
                         {"unknown", settings[r.setting].fraction},
                         {"pattern", settings[r.setting].pattern},
                         {"start", {r.start.x, r.start.y, r.start.yaw}},
                         {"goal", {r.goal.x, r.goal.y, r.goal.yaw}},
                         {"distance", r.distance},
                         {"status", status},
                         {"reason", r.reason},
                         {"sampling_stop", r.sampling_stop},
                         {"vertices", st.vertices},
                         {"edges", st.edges},
                         {"total_s", st.total_s},
                         {"near_no_connection", r.near_no_connection},
                         {"suspect", r.suspect}});
  }
  nlohmann::json st_json = nlohmann::json::object();
  for (const auto& [name, v] : stages)
    st_json[name] = {{"median_s", Percentile(v, 0.5)},
                     {"p95_s", Percentile(v, 0.95)},
                     {"max_s", Percentile(v, 1.0)}};
  nlohmann::json risk_json = nlohmann::json::object();
  for (const auto& [key, sums] : risk)
    risk_json[key] = {{"pairs", sums.pairs},
                      {"learned_mean", sums.learned / sums.pairs},
                      {"shortest_mean", sums.shortest / sums.pairs}};
  nlohmann::json unknown_json = nlohmann::json::array();
  for (std::size_t s = 0; s < n_settings; ++s)
    unknown_json.push_back(
        {{"fraction", settings[s].fraction},
         {"pattern", settings[s].pattern},
         {"maps", maps_per_setting[s]},
         {"actual_fraction",
          maps_per_setting[s] ? actual_fraction_sum[s] / maps_per_setting[s] : 0.0},
         {"statuses", setting_statuses[s]},
         {"success", Timing(setting_success[s])}});
  nlohmann::json distance_json = nlohmann::json::object();
  for (const auto& [group, v] : distance_by_group)
    distance_json[group] = {{"median", Percentile(v, 0.5)}, {"max", Percentile(v, 1.0)}};
  const double peak_rss = PeakRssMiB();
  const std::string cpu = CpuModel();
  const double size_x = rows * resolution, size_y = cols * resolution;
  const nlohmann::json out = {{"queries", totals.size()},
                              {"median_s", Percentile(totals, 0.5)},
                              {"p95_s", Percentile(totals, 0.95)},
                              {"max_s", Percentile(totals, 1.0)},
                              {"success", Timing(by_group["success"])},
                              {"no_path", Timing(by_group["no_path"])},
                              {"invalid", Timing(by_group["invalid"])},
                              {"stages", st_json},
                              {"statuses", statuses},
                              {"reasons", reasons},
                              {"sampling_stops", sampling_stops},
                              {"unknown", unknown_json},
                              {"distance", distance_json},
                              {"near_no_connection", near_no_connection},
                              {"suspect_no_path", suspects},
                              {"per_query", per_query},
                              {"path_risk", risk_json},
                              {"map",
                               {{"source", given ? a.map : std::string("generated")},
                                {"maps", maps},
                                {"rows", rows},
                                {"cols", cols},
                                {"resolution", resolution},
                                {"size", {size_x, size_y}}}},
                              {"peak_rss_mib", peak_rss},
                              {"cpu", cpu},
                              {"threads", a.threads}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf(
      "planning time over %zu queries (%d %s x %d start-goal pairs, %.3g m x %.3g m at "
      "%.3g cm, %d threads, %s)\n",
      totals.size(), maps, given ? "unknown settings of the map" : "maps", a.queries, size_x,
      size_y, 100 * resolution, a.threads, cpu.c_str());
  if (given) std::printf("  map: %s\n", a.map.c_str());
  std::printf("  %-16s %10s %10s %10s\n", "stage", "median s", "p95 s", "max s");
  for (const auto& [name, v] : stages)
    std::printf("  %-16s %10.3f %10.3f %10.3f\n", name.c_str(), Percentile(v, 0.5),
                Percentile(v, 0.95), Percentile(v, 1.0));
  std::printf("  %-16s %10.3f %10.3f %10.3f\n", "total", Percentile(totals, 0.5),
              Percentile(totals, 0.95), Percentile(totals, 1.0));
  for (const char* group : {"success", "no_path", "invalid"}) {
    const auto& v = by_group[group];
    std::printf("  %-16s %10.3f %10.3f %10.3f   (%zu queries)\n",
                (std::string("total, ") + group).c_str(), Percentile(v, 0.5), Percentile(v, 0.95),
                Percentile(v, 1.0), v.size());
  }
  std::printf("  statuses: %s\n", nlohmann::json(statuses).dump().c_str());
  std::printf("  reasons: %s\n", nlohmann::json(reasons).dump().c_str());
  std::printf("  sampling stopped by: %s\n", nlohmann::json(sampling_stops).dump().c_str());
  std::printf("  start-goal distance, m:");
  for (const auto& [group, v] : distance_by_group)
    std::printf("  %s median %.2f max %.2f", group.c_str(), Percentile(v, 0.5), Percentile(v, 1.0));
  std::printf(
      "\n  no_path < 15 m apart, isolated start/goal or disconnected: %d; of them with sampling "
      "short of its vertex target (too few vertices?): %d\n",
      near_no_connection, suspects);
  std::printf("  peak RSS: %.0f MiB\n", peak_rss);
  std::printf("by unknown cells (successful queries only)\n");
  std::printf("  %-16s %6s %8s %8s %10s %10s %10s  %s\n", "unknown", "maps", "actual", "success",
              "median s", "p95 s", "max s", "statuses");
  for (std::size_t s = 0; s < n_settings; ++s) {
    const auto& v = setting_success[s];
    std::printf("  %-16s %6d %8.3f %8zu %10.3f %10.3f %10.3f  %s\n", settings[s].Label().c_str(),
                maps_per_setting[s],
                maps_per_setting[s] ? actual_fraction_sum[s] / maps_per_setting[s] : 0.0, v.size(),
                Percentile(v, 0.5), Percentile(v, 0.95), Percentile(v, 1.0),
                nlohmann::json(setting_statuses[s]).dump().c_str());
  }
  if (a.list) {
    std::printf("queries\n  %4s %-16s %-16s %22s %22s %7s %8s %-10s %s\n", "map", "type", "unknown",
                "start x,y,yaw", "goal x,y,yaw", "dist m", "total s", "stop", "status");
    for (const auto& r : records) {
      char start[64], goal[64];
      std::snprintf(start, sizeof start, "%.2f,%.2f,%.2f", r.start.x, r.start.y, r.start.yaw);
      std::snprintf(goal, sizeof goal, "%.2f,%.2f,%.2f", r.goal.x, r.goal.y, r.goal.yaw);
      std::printf("  %4d %-16s %-16s %22s %22s %7.2f %8.3f %-10s %s%s%s%s\n", r.map, r.type.c_str(),
                  settings[r.setting].Label().c_str(), start, goal, r.distance, r.stats.total_s,
                  r.sampling_stop.c_str(), planner::PlanStatusName(r.status),
                  r.reason.empty() ? "" : ": ", r.reason.c_str(), r.suspect ? " (suspect)" : "");
    }
  }
  if (!a.no_shortest) {
    std::printf(
        "summed predicted risk along the path, learned cost vs shortest valid path (same "
        "graph)\n");
    std::printf("  %-16s %6s %10s %10s\n", "terrain", "pairs", "learned", "shortest");
    for (const auto& [key, sums] : risk)
      std::printf("  %-16s %6d %10.3f %10.3f\n", key.c_str(), sums.pairs, sums.learned / sums.pairs,
                  sums.shortest / sums.pairs);
  }
}

}  // namespace

void RegisterPlanBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "plan",
      "Planning-time distribution, by status and by share of unknown cells, over generated "
      "terrains or a given map");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")
      ->capture_default_str();
  CLI::Option* types =
      cmd->add_option("--types", a->types, "Terrain types, comma-separated, used in turn")
          ->capture_default_str();
  cmd->add_option("--robot", a->robot, "Robot file")->capture_default_str();
  cmd->add_option("--config", a->config, "Planner config (default: built-in)");
  CLI::Option* terrains =
      cmd->add_option("--terrains", a->terrains,
                      "Generated maps; map m is terrain m / S with unknown setting m % S (S "
                      "settings of --unknown and --unknown-pattern)")
          ->capture_default_str();
  CLI::Option* size =
      cmd->add_option("--size", a->size,
                      "Side of the generated maps, m (4 cm cells; feature counts scale with it)")
          ->capture_default_str();
  cmd->add_option("--map", a->map,
                  "Bench this map file (.npz) instead of generated terrains: --queries pairs "
                  "per unknown setting, drawn among known, steppable-looking cells");
  cmd->add_option("--queries", a->queries, "Random start-goal pairs per map")
      ->capture_default_str();
  cmd->add_option("--unknown", a->unknown,
                  "Shares of unknown (NaN) cells, comma-separated, used in turn per map "
                  "(e.g. 0,0.1,0.3,0.6); start and goal lie on known cells")
      ->capture_default_str();
  cmd->add_option("--known-radius", a->known_radius,
                  "Start and goal also need every cell within this distance (m, a square) "
                  "known: unknown cells are never footholds, and feet keep a margin from them")
      ->capture_default_str();
  cmd->add_option("--unknown-pattern", a->unknown_pattern,
                  "scattered (single cells), blocks (a few squares) or both (each share "
                  "twice)")
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the start-goal pairs and of the unknown cells")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads of the cost query")->capture_default_str();
  cmd->add_flag("--no-shortest", a->no_shortest,
                "Skip the path-risk comparison with the shortest valid path (a second plan per "
                "success)");
  cmd->add_flag("--list", a->list, "Also print every query (the JSON always has them)");
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a, types, terrains, size] {
    a->generator_flag_given = types->count() + terrains->count() + size->count() > 0;
    Run(*a);
  });
}

}  // namespace stride::app
