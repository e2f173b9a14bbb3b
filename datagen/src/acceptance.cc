#include "stride/datagen/acceptance.h"

#include <cmath>
#include <map>
#include <sstream>

#include "stride/core/error.h"
#include "stride/core/random.h"

namespace stride::datagen {
namespace {

constexpr double kResolution = 0.04;
constexpr int kRows = 100;  // 4 m along x
constexpr int kCols = 75;   // 3 m along y
const Eigen::Vector2d kOrigin(-1.5, -1.5);

std::string Fixed(double v, int digits = 2) {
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

std::vector<AcceptanceCase> AcceptanceCases() {
  std::vector<AcceptanceCase> cases;
  const Pose2 origin{0.0, 0.0, 0.0};
  cases.push_back({"flat_0.5", FlatTestMap(), origin, {0.5, 0.0, 0.0}, false});
  cases.push_back({"flat_0.5_pushes", FlatTestMap(), origin, {0.5, 0.0, 0.0}, true});
  cases.push_back({"turn_180", FlatTestMap(), origin, {0.0, 0.0, M_PI}, false});
  cases.push_back({"slope_10_up", SlopeTestMap(10.0), origin, {0.5, 0.0, 0.0}, false});
  cases.push_back({"slope_40_up", SlopeTestMap(40.0), origin, {0.5, 0.0, 0.0}, false});
  // Step cases: the edge is 0.17 m ahead of the front feet; the goal puts all
  // four feet on the step.
  for (const double h : {0.0, 0.05, 0.1, 0.2, 0.3, 0.35}) {
    std::ostringstream name;
    name << "step_" << Fixed(h);
    cases.push_back({name.str(), StepTestMap(h), origin, {1.0, 0.0, 0.0}, false});
  }
  for (const double d : {0.2, 0.4, 0.6})
    cases.push_back({"flat_" + Fixed(d, 1), FlatTestMap(), origin, {d, 0.0, 0.0}, false});
  return cases;
}

std::vector<AcceptanceRow> RunAcceptance(
    const RobotDescription& robot, const RolloutOptions& options, int trials, std::uint64_t seed,
    const std::function<void(const AcceptanceRow&)>& progress) {
  std::vector<AcceptanceRow> rows;
  const std::vector<AcceptanceCase> cases = AcceptanceCases();
  for (std::size_t c = 0; c < cases.size(); ++c) {
    RolloutOptions o = options;
    o.pushes.enabled = cases[c].pushes;
    RolloutRunner runner(cases[c].map, robot, o);
    // Every case draws from its own stream: adding a case changes no other.
    const RolloutResult r =
        runner.Run(cases[c].start, cases[c].goal, trials, RandomStream(seed, {c}));
    AcceptanceRow row;
    row.name = cases[c].name;
    row.trials = trials;
    row.labels = r.labels;
    row.success_rate = static_cast<double>(r.labels.n_success) / trials;
    row.sim_time = r.sim_time;
    row.wall_time = r.wall_time;
    rows.push_back(row);
    if (progress) progress(row);
  }
  return rows;
}

std::vector<AcceptanceCheck> CheckAcceptance(const std::vector<AcceptanceRow>& rows) {
  std::map<std::string, const AcceptanceRow*> by_name;
  for (const AcceptanceRow& r : rows) by_name[r.name] = &r;
  const auto row = [&](const std::string& name) -> const AcceptanceRow& {
    const auto it = by_name.find(name);
    STRIDE_CHECK_MSG(it != by_name.end(), "acceptance row '" << name << "' missing");
    return *it->second;
  };
  const auto rate = [&](const std::string& name) { return row(name).success_rate; };
  std::vector<AcceptanceCheck> checks;
  const auto add = [&](std::string requirement, std::string measured, bool passed) {
    checks.push_back({std::move(requirement), std::move(measured), passed});
  };
  add("flat, no pushes, goal 0.5 m ahead: success >= 98%", Fixed(100 * rate("flat_0.5"), 1) + "%",
      rate("flat_0.5") >= 0.98);
  add("flat, default pushes, goal 0.5 m: success in [60%, 98%]",
      Fixed(100 * rate("flat_0.5_pushes"), 1) + "%",
      rate("flat_0.5_pushes") >= 0.6 && rate("flat_0.5_pushes") <= 0.98);
  add("flat, no pushes, turn in place 180 deg: success >= 90%",
      Fixed(100 * rate("turn_180"), 1) + "%", rate("turn_180") >= 0.9);
  const Labels& flat = row("flat_0.5").labels;
  const Labels& up = row("slope_10_up").labels;
  add("10 deg slope uphill 0.5 m: success >= 85%, time and energy above flat's",
      Fixed(100 * rate("slope_10_up"), 1) + "%, time " + Fixed(up.time) + " vs " +
          Fixed(flat.time) + " s, energy " + Fixed(up.energy, 1) + " vs " + Fixed(flat.energy, 1) +
          " J",
      rate("slope_10_up") >= 0.85 && up.time > flat.time && up.energy > flat.energy);
  add("40 deg slope uphill: success <= 20%", Fixed(100 * rate("slope_40_up"), 1) + "%",
      rate("slope_40_up") <= 0.2);
  add("step up 0.05 m: success >= 85%", Fixed(100 * rate("step_0.05"), 1) + "%",
      rate("step_0.05") >= 0.85);
  add("step up 0.35 m: success <= 10%", Fixed(100 * rate("step_0.35"), 1) + "%",
      rate("step_0.35") <= 0.1);
  {
    std::string measured;
    bool ok = true;
    double previous = -1.0;
    for (const char* name : {"step_0.00", "step_0.10", "step_0.20", "step_0.30"}) {
      const AcceptanceRow& r = row(name);
      const double risk = r.labels.risk;
      // Beyond noise: two binomial standard errors at the larger risk.
      const double p = std::max(risk, previous);
      const double noise = 2.0 * std::sqrt(std::max(p * (1 - p), 0.25 / r.trials) / r.trials);
      if (previous >= 0.0 && risk < previous - noise) ok = false;
      measured += (measured.empty() ? "risk " : " / ") + Fixed(risk);
      previous = std::max(previous, risk);
    }
    add("step up 0 / 0.1 / 0.2 / 0.3 m: risk does not decrease with height", measured, ok);
  }
  {
    const Labels& a = row("flat_0.2").labels;
    const Labels& b = row("flat_0.4").labels;
    const Labels& c = row("flat_0.6").labels;
    add("flat, goal 0.2 / 0.4 / 0.6 m: time and energy grow with distance",
        "time " + Fixed(a.time) + " / " + Fixed(b.time) + " / " + Fixed(c.time) + " s, energy " +
            Fixed(a.energy, 1) + " / " + Fixed(b.energy, 1) + " / " + Fixed(c.energy, 1) + " J",
        a.time < b.time && b.time < c.time && a.energy < b.energy && b.energy < c.energy);
  }
  return checks;
}

}  // namespace stride::datagen
