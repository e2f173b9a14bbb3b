#include "stride/datagen/acceptance.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "smooth_step.h"
#include "stride/core/error.h"
#include "stride/core/random.h"

namespace stride::datagen {
namespace {

constexpr double kResolution = 0.04;
constexpr int kRows = 100;  // 4 m along x
constexpr int kCols = 75;   // 3 m along y
const Eigen::Vector2d kOrigin(-1.5, -1.5);

// "n/a" for NaN (a mean or median without successes).
std::string Fixed(double v, int digits = 2) {
  if (std::isnan(v)) return "n/a";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

}  // namespace

terrain::HeightMap FlatTestMap() { return terrain::HeightMap(kRows, kCols, kResolution, kOrigin); }

terrain::HeightMap SlopeTestMap(double degrees) {
  terrain::HeightMap map = FlatTestMap();
  const double grade = std::tan(degrees * M_PI / 180.0);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      map.elevation()(i, j) = static_cast<float>(grade * map.CellCenter({i, j}).x());
  return map;
}

terrain::HeightMap StepTestMap(double height, double edge) {
  terrain::HeightMap map = FlatTestMap();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      if (map.CellCenter({i, j}).x() > edge) map.elevation()(i, j) = static_cast<float>(height);
  return map;
}

terrain::HeightMap RoughTestMap() {
  terrain::HeightMap map = FlatTestMap();
  RandomStream rng(12345);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      map.elevation()(i, j) =
          static_cast<float>(0.025 * std::sin(4.0 * p.x()) * std::cos(3.0 * p.y()) +
                             0.015 * std::sin(7.0 * p.x() + 1.0) + rng.Uniform(-0.01, 0.01));
    }
  return map;
}

terrain::HeightMap RampTestMap(double degrees, double edge) {
  terrain::HeightMap map = FlatTestMap();
  const double grade = std::tan(degrees * M_PI / 180.0);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      map.elevation()(i, j) =
          static_cast<float>(grade * std::max(0.0, map.CellCenter({i, j}).x() - edge));
  return map;
}

terrain::HeightMap StairsTestMap(double rise, double tread, int steps, double edge) {
  terrain::HeightMap map = FlatTestMap();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const double x = map.CellCenter({i, j}).x();
      const int n = x < edge ? 0 : std::min(steps, 1 + static_cast<int>((x - edge) / tread));
      map.elevation()(i, j) = static_cast<float>(rise * n);
    }
  return map;
}

terrain::HeightMap GapTestMap(double width, double depth, double edge) {
  terrain::HeightMap map = FlatTestMap();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const double x = map.CellCenter({i, j}).x();
      if (x > edge && x < edge + width) map.elevation()(i, j) = static_cast<float>(-depth);
    }
  return map;
}

terrain::HeightMap BumpsTestMap(double height, double edge) {
  terrain::HeightMap map = FlatTestMap();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d p = map.CellCenter({i, j});
      // Crest to trough `height`: a product of two waves (0.8 m and 1.0 m
      // long), blended in over the 0.2 m before the edge.
      const double bumps = 0.5 * height * std::sin(2.0 * M_PI * p.x() / 0.8 + 0.5) *
                           std::sin(2.0 * M_PI * p.y() / 1.0 + 0.3);
      map.elevation()(i, j) = static_cast<float>(SmoothStep((p.x() - edge + 0.2) / 0.2) * bumps);
    }
  return map;
}

const char* AcceptanceSuiteName(AcceptanceSuite suite) {
  return suite == AcceptanceSuite::kTerrain ? "terrain" : "trials";
}

AcceptanceSuite ParseAcceptanceSuite(const std::string& name) {
  if (name == "trials") return AcceptanceSuite::kTrialRules;
  if (name == "terrain") return AcceptanceSuite::kTerrain;
  STRIDE_THROW_INPUT("acceptance suite: expected 'trials' or 'terrain', got '" << name << "'");
}

std::vector<AcceptanceCase> AcceptanceCases(AcceptanceSuite suite) {
  std::vector<AcceptanceCase> cases;
  const Pose2 origin{0.0, 0.0, 0.0};
  if (suite == AcceptanceSuite::kTerrain) {
    // The feature starts at x = 0.8, about 0.4 m ahead of the front feet
    // (the base would overhang a 0.45 m step 0.4 m ahead of its centre);
    // the goal is the base centre 0.6 m past the feature's end.
    const double edge = 0.8;
    const auto add = [&](std::string name, terrain::HeightMap map, double feature_length) {
      AcceptanceCase c{std::move(name),
                       std::move(map),
                       origin,
                       {edge + feature_length + 0.6, 0.0, 0.0},
                       0.0,
                       false};
      c.lateral_jitter = 0.3;
      c.yaw_jitter = 0.15;
      c.nominal_friction = true;
      cases.push_back(std::move(c));
    };
    add("step_up_0.15", StepTestMap(0.15, edge), 0.0);
    add("step_up_0.25", StepTestMap(0.25, edge), 0.0);
    add("step_down_0.25", StepTestMap(-0.25, edge), 0.0);
    add("stairs_up", StairsTestMap(0.17, 0.29, 3, edge), 2 * 0.29);
    add("stairs_down", StairsTestMap(-0.17, 0.29, 3, edge), 2 * 0.29);
    add("gap_0.25", GapTestMap(0.25, 1.0, edge), 0.25);
    add("slope_25_up", RampTestMap(25.0, edge), 0.0);
    add("slope_25_down", RampTestMap(-25.0, edge), 0.0);
    add("bumps_0.08", BumpsTestMap(0.08, edge), 0.0);
    add("step_up_0.45", StepTestMap(0.45, edge), 0.0);
    add("slope_45_up", RampTestMap(45.0, edge), 0.0);
    return cases;
  }
  const auto add = [&](std::string name, terrain::HeightMap map, Pose2 goal, double random_edge,
                       bool pushes) {
    cases.push_back({std::move(name), std::move(map), origin, goal, random_edge, pushes});
  };
  add("edge_0.6_pushes", FlatTestMap(), origin, 0.6, true);
  add("turn_180_pushes", FlatTestMap(), {0.0, 0.0, M_PI}, 0.0, true);
  add("edge_0.6", FlatTestMap(), origin, 0.6, false);
  add("turn_180", FlatTestMap(), {0.0, 0.0, M_PI}, 0.0, false);
  add("flat_0.25_pushes", FlatTestMap(), {0.25, 0.0, 0.0}, 0.0, true);
  add("flat_0.5_pushes", FlatTestMap(), {0.5, 0.0, 0.0}, 0.0, true);
  add("flat_0.5", FlatTestMap(), {0.5, 0.0, 0.0}, 0.0, false);
  add("slope_10_up", SlopeTestMap(10.0), {0.5, 0.0, 0.0}, 0.0, false);
  // The issue names no pushes for this row; without them it compares with
  // flat_0.5 like the 10 deg row, and the time measures the slope alone.
  add("slope_37_down", SlopeTestMap(-37.0), {0.5, 0.0, 0.0}, 0.0, false);
  return cases;
}

Pose2 AcceptanceGoal(const AcceptanceCase& c, RandomStream rng) {
  if (c.random_edge <= 0.0) return c.goal;
  const double direction = rng.Uniform(-M_PI, M_PI);
  const double turn = M_PI - rng.Uniform(0.0, 2.0 * M_PI);  // (-pi, pi]
  return {c.start.x + c.random_edge * std::cos(direction),
          c.start.y + c.random_edge * std::sin(direction), WrapAngle(c.start.yaw + turn)};
}

std::pair<Pose2, Pose2> AcceptanceTrial(const AcceptanceCase& c, const RandomStream& rng) {
  Pose2 start = c.start, goal = AcceptanceGoal(c, rng.Fork(1));
  if (c.lateral_jitter > 0.0 || c.yaw_jitter > 0.0) {
    RandomStream jitter = rng.Fork(2);
    const double dy = jitter.Uniform(-c.lateral_jitter, c.lateral_jitter);
    start.y += dy;
    goal.y += dy;
    start.yaw = WrapAngle(start.yaw + jitter.Uniform(-c.yaw_jitter, c.yaw_jitter));
  }
  return {start, goal};
}

namespace {

AcceptanceRow RunCase(const AcceptanceCase& c, std::size_t index, const RobotDescription& robot,
                      RolloutOptions options, int trials, std::uint64_t seed,
                      bool randomised_friction) {
  options.pushes.enabled = c.pushes;
  if (c.nominal_friction && !randomised_friction) options.trial.friction_scale = {1.0, 1.0};
  RolloutRunner runner(c.map, robot, options);
  AcceptanceRow row;
  row.name = c.name;
  row.trials = trials;
  std::vector<TrialResult> valid;
  for (int k = 0; k < trials; ++k) {
    // Trial k's goal and its trial stream both come from (seed, {case, k}).
    const RandomStream stream(seed, {index, static_cast<std::uint64_t>(k)});
    const auto [start, goal] = AcceptanceTrial(c, stream);
    RolloutResult r = runner.Run(start, goal, 1, stream);
    row.sim_time += r.sim_time;
    row.wall_time += r.wall_time;
    if (r.invalid_spawn) {
      ++row.invalid_spawns;
      continue;
    }
    TrialResult& t = r.trials.front();
    ++row.outcomes[static_cast<int>(t.outcome)];
    if (t.outcome == TrialOutcome::kSuccess) {
      row.success_times.push_back(t.time);
      row.success_ends.push_back(t.end);
    }
    t.path.clear();
    valid.push_back(std::move(t));
  }
  if (!valid.empty()) {
    row.labels = ComputeLabels(valid);
    row.success_rate = static_cast<double>(row.labels.n_success) / valid.size();
  }
  return row;
}

}  // namespace

std::vector<AcceptanceRow> RunAcceptance(
    const RobotDescription& robot, const RolloutOptions& options, int trials, std::uint64_t seed,
    const std::function<void(const AcceptanceRow&)>& progress, int threads, AcceptanceSuite suite,
    bool randomised_friction, const std::vector<std::string>& only) {
  if (trials < 1) STRIDE_THROW_INPUT("trials: expected at least 1, got " << trials);
  if (threads < 1) STRIDE_THROW_INPUT("threads: expected at least 1, got " << threads);
  std::vector<AcceptanceCase> cases = AcceptanceCases(suite);
  // Each case's place in the whole suite: its trials' random streams.
  std::vector<std::size_t> index(cases.size());
  for (std::size_t c = 0; c < cases.size(); ++c) index[c] = c;
  if (!only.empty()) {
    std::vector<AcceptanceCase> chosen;
    std::vector<std::size_t> chosen_index;
    for (const std::string& name : only) {
      const auto it = std::find_if(cases.begin(), cases.end(),
                                   [&](const AcceptanceCase& c) { return c.name == name; });
      if (it == cases.end()) {
        std::string known;
        for (const AcceptanceCase& c : cases) known += (known.empty() ? "" : ", ") + c.name;
        STRIDE_THROW_INPUT("acceptance case '" << name << "' is not in the "
                                               << AcceptanceSuiteName(suite)
                                               << " suite; its cases: " << known);
      }
      const auto place = static_cast<std::size_t>(it - cases.begin());
      if (std::find(chosen_index.begin(), chosen_index.end(), place) != chosen_index.end())
        continue;  // asked twice: run once
      chosen.push_back(*it);
      chosen_index.push_back(place);
    }
    cases = std::move(chosen);
    index = std::move(chosen_index);
  }
  std::vector<AcceptanceRow> rows(cases.size());
  std::atomic<std::size_t> next{0};
  std::mutex mutex;  // guards progress and error
  std::exception_ptr error;
  const auto work = [&] {
    for (std::size_t c; (c = next++) < cases.size();) {
      try {
        rows[c] = RunCase(cases[c], index[c], robot, options, trials, seed, randomised_friction);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        next = cases.size();
        return;
      }
      const std::lock_guard<std::mutex> lock(mutex);
      if (progress && !error) progress(rows[c]);
    }
  };
  std::vector<std::thread> pool;
  const int extra = std::min<int>(threads, static_cast<int>(cases.size())) - 1;
  for (int t = 0; t < extra; ++t) pool.emplace_back(work);
  work();
  for (std::thread& th : pool) th.join();
  if (error) std::rethrow_exception(error);
  return rows;
}

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  return 0.5 * (*std::max_element(values.begin(), values.begin() + mid) + upper);
}

std::vector<AcceptanceCheck> CheckAcceptance(const std::vector<AcceptanceRow>& rows,
                                             const RolloutOptions& options, AcceptanceSuite suite) {
  std::map<std::string, const AcceptanceRow*> by_name;
  for (const AcceptanceRow& r : rows) by_name[r.name] = &r;
  // A check whose rows were not run (RunAcceptance's `only`) is left out.
  const auto has = [&](std::initializer_list<const char*> names) {
    return std::all_of(names.begin(), names.end(),
                       [&](const char* n) { return by_name.count(n) > 0; });
  };
  const auto row = [&](const std::string& name) -> const AcceptanceRow& {
    return *by_name.at(name);
  };
  std::vector<AcceptanceCheck> checks;
  const auto add = [&](std::string requirement, std::string measured, bool passed) {
    checks.push_back({std::move(requirement), std::move(measured), passed});
  };
  // A success rate against a bound: at least `bound`, or (at_most) at most it.
  const auto rate = [&](const std::string& requirement, const std::string& name, double bound,
                        bool at_most) {
    if (by_name.count(name) == 0) return;
    const AcceptanceRow& r = row(name);
    std::ostringstream measured;
    measured << Fixed(100 * r.success_rate, 1) << "% (" << r.labels.n_success << " of "
             << r.valid_trials() << " valid; " << r.invalid_spawns << " invalid spawns)";
    const bool within = at_most ? r.success_rate <= bound + 1e-12 : r.success_rate >= bound - 1e-12;
    add(requirement, measured.str(), r.valid_trials() > 0 && within);
  };
  const auto success = [&](const std::string& requirement, const std::string& name,
                           double required) { rate(requirement, name, required, false); };
  if (suite == AcceptanceSuite::kTerrain) {
    const auto at_most = [&](const std::string& requirement, const std::string& name,
                             double bound) { rate(requirement, name, bound, true); };
    success("step up 0.15 m: success >= 90%", "step_up_0.15", 0.90);
    success("step up 0.25 m: success >= 60%", "step_up_0.25", 0.60);
    success("step down 0.25 m: success >= 90%", "step_down_0.25", 0.90);
    success("stairs 0.17 m / 0.29 m, three steps, up: success >= 80%", "stairs_up", 0.80);
    success("stairs 0.17 m / 0.29 m, three steps, down: success >= 80%", "stairs_down", 0.80);
    success("gap 0.25 m wide, 1 m deep: success >= 85%", "gap_0.25", 0.85);
    success("slope 25 deg up: success >= 90%", "slope_25_up", 0.90);
    success("slope 25 deg down: success >= 90%", "slope_25_down", 0.90);
    success("smooth rough ground, 8 cm bumps: success >= 90%", "bumps_0.08", 0.90);
    at_most("step up 0.45 m: success <= 10%", "step_up_0.45", 0.10);
    at_most("slope 45 deg up: success <= 20%", "slope_45_up", 0.20);
    return checks;
  }
  success(
      "flat, default pushes, 0.6 m edge in a random direction with a random yaw change: "
      "success >= 95%",
      "edge_0.6_pushes", 0.95);
  success("flat, default pushes, turn in place by 180 deg: success >= 95%", "turn_180_pushes",
          0.95);
  success(
      "flat, no pushes, 0.6 m edge in a random direction with a random yaw change: "
      "success >= 99%",
      "edge_0.6", 0.99);
  success("flat, no pushes, turn in place by 180 deg: success >= 99%", "turn_180", 0.99);
  if (has({"flat_0.25_pushes", "flat_0.5_pushes"})) {
    const AcceptanceRow& a = row("flat_0.25_pushes");
    const AcceptanceRow& b = row("flat_0.5_pushes");
    const bool valid = a.valid_trials() > 0 && b.valid_trials() > 0;
    add("flat, default pushes, straight 0.25 m and 0.5 m edges: risks within 0.03 of each other",
        "risk " + Fixed(a.labels.risk, 3) + " vs " + Fixed(b.labels.risk, 3),
        valid && std::abs(a.labels.risk - b.labels.risk) <= 0.03 + 1e-12);
  }
  if (has({"flat_0.5", "slope_10_up"})) {
    const Labels& f = row("flat_0.5").labels;
    const Labels& up = row("slope_10_up").labels;
    add("10 deg slope, uphill 0.5 m, no pushes: energy and time above flat's",
        "time " + Fixed(up.time) + " vs " + Fixed(f.time) + " s, energy " + Fixed(up.energy, 1) +
            " vs " + Fixed(f.energy, 1) + " J",
        up.time > f.time && up.energy > f.energy);  // false for NaN (no success)
  }
  if (has({"flat_0.5", "slope_37_down"})) {
    const AcceptanceRow& down = row("slope_37_down");
    const double median = Median(down.success_times);
    const double flat_median = Median(row("flat_0.5").success_times);
    add("37 deg slope, downhill 0.5 m: median time of its successes >= 0.9 x flat ground's (no "
        "tumbling arrivals)",
        "median " + Fixed(median) + " s of " + std::to_string(down.success_times.size()) +
            " successes vs 0.9 x " + Fixed(flat_median) + " s",
        median >= 0.9 * flat_median);
  }
  {
    const RolloutOptions::Trial& rule = options.trial;
    int total = 0, unsettled = 0;
    std::string first;
    for (const AcceptanceRow& r : rows)
      for (std::size_t k = 0; k < r.success_ends.size(); ++k) {
        const EndState& e = r.success_ends[k];
        ++total;
        if (e.tilt < rule.arrival_tilt && e.speed < rule.arrival_speed &&
            e.feet_in_contact >= rule.arrival_feet)
          continue;
        if (++unsettled == 1)
          first = "; first: " + r.name + " success " + std::to_string(k) + ", tilt " +
                  Fixed(e.tilt, 3) + " rad, speed " + Fixed(e.speed, 3) + " m/s, " +
                  std::to_string(e.feet_in_contact) + " feet";
      }
    add("every successful trial: its end state satisfies the settled-arrival rule (tilt < " +
            Fixed(rule.arrival_tilt, 3) + " rad, speed < " + Fixed(rule.arrival_speed) +
            " m/s, >= " + std::to_string(rule.arrival_feet) + " feet in contact)",
        std::to_string(total - unsettled) + " of " + std::to_string(total) + " settled" + first,
        unsettled == 0);
  }
  return checks;
}

}  // namespace stride::datagen
