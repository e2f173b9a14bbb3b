#include "stride/planner/planner.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <unordered_map>

#include "stride/core/angle.h"
#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/inference/cost_model.h"

namespace stride::planner {
namespace {

using Clock = std::chrono::steady_clock;
using Layer = terrain::HeightMap::Layer;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// Everything one query needs about the processed map.
struct Scene {
  const terrain::HeightMap& map;
  const GridReachabilityChecker& checker;
  LiftOptions lift;

  std::optional<Pose3> ValidPose(double x, double y, double yaw) const {
    const auto p = LiftPose(map, x, y, yaw, lift);
    if (!p || !checker.IsValid(*p)) return std::nullopt;
    return p;
  }
};

// Vertices in a bucket grid for neighbour queries.
struct Graph {
  std::vector<Pose3> poses;
  std::vector<std::array<int, 2>> edges;  // directed
  double bucket{0.5};
  std::unordered_map<std::int64_t, std::vector<int>> buckets;

  std::int64_t Key(int bx, int by) const { return (static_cast<std::int64_t>(bx) << 32) ^ (by & 0xffffffff); }
  std::pair<int, int> Bucket(const Pose3& p) const {
    return {static_cast<int>(std::floor(p.position.x() / bucket)), static_cast<int>(std::floor(p.position.y() / bucket))};
  }
  // Adds a vertex connected to its k nearest neighbours within `radius` (both directions).
  int Add(const Pose3& p, double radius, int k) {
    const int id = static_cast<int>(poses.size());
    const auto [bx, by] = Bucket(p);
    std::vector<std::pair<double, int>> near;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const auto it = buckets.find(Key(bx + dx, by + dy));
        if (it == buckets.end()) continue;
        for (int other : it->second) {
          const double d = (poses[other].position.head<2>() - p.position.head<2>()).norm();
          if (d <= radius && d > 1e-6) near.emplace_back(d, other);
        }
      }
    std::sort(near.begin(), near.end());
    if (static_cast<int>(near.size()) > k) near.resize(k);
    poses.push_back(p);
    buckets[Key(bx, by)].push_back(id);
    for (const auto& [d, other] : near) {
      edges.push_back({id, other});
      edges.push_back({other, id});
    }
    return id;
  }
};

// The nearest valid pose to (x, y, yaw) within `radius`, searched on rings of
// candidates (same yaw); nullopt if none.
std::optional<Pose3> Snap(const Scene& scene, const Pose2D& q, double radius) {
  if (auto p = scene.ValidPose(q.x, q.y, q.yaw)) return p;
  const double step = scene.map.resolution();
  for (double r = step; r <= radius + 1e-9; r += step) {
    const int n = std::max(8, static_cast<int>(std::ceil(2 * std::numbers::pi * r / step)));
    for (int k = 0; k < n; ++k) {
      const double a = 2 * std::numbers::pi * k / n;
      if (auto p = scene.ValidPose(q.x + r * std::cos(a), q.y + r * std::sin(a), q.yaw)) return p;
    }
  }
  return std::nullopt;
}

// Why no pose at the query itself is valid, for invalid_start / invalid_goal.
const char* InvalidReason(const terrain::HeightMap& raw, const Scene& scene, const Pose2D& q) {
  const auto cell = raw.IndexAt({q.x, q.y});
  if (!cell) return "off map";
  if (std::isnan(raw.At(*cell))) return "unknown cell";
  const auto p = LiftPose(scene.map, q.x, q.y, q.yaw, scene.lift);
  if (!p) return "not steppable";
  return scene.checker.Check(*p).torso_clear ? "not steppable" : "collision";
}

// Sampling distribution over cells: (traversability filter) x (inverse vertex
// density), with the share of unknown cells capped (ArtPlanner's sampler).
class CellSampler {
 public:
  CellSampler(const terrain::HeightMap& map, const Layer& foothold, const Layer& unknown,
              const PlannerOptions::Sampling& o)
      : map_(map), unknown_(unknown), o_(o) {
    const int rows = map.rows(), cols = map.cols();
    // A robot centred here could have feet on footholds: foothold within 0.4 m.
    const int r = std::max(1, static_cast<int>(std::lround(0.4 / map.resolution())));
    filter_ = Layer::Zero(rows, cols);
    Layer row_max = Layer::Zero(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        float m = 0;
        for (int b = std::max(0, j - r); b <= std::min(cols - 1, j + r) && m == 0; ++b) m = std::max(m, foothold(i, b));
        row_max(i, j) = m;
      }
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        float m = 0;
        for (int a = std::max(0, i - r); a <= std::min(rows - 1, i + r) && m == 0; ++a) m = std::max(m, row_max(a, j));
        filter_(i, j) = m > 0 || unknown(i, j) != 0 ? 1.0f : 0.0f;
      }
    cell_ = o.density_sigma / 2;
    drows_ = static_cast<int>(std::ceil(rows * map.resolution() / cell_)) + 1;
    dcols_ = static_cast<int>(std::ceil(cols * map.resolution() / cell_)) + 1;
    density_.assign(static_cast<std::size_t>(drows_) * dcols_, 0.0);
    Rebuild();
  }

  bool empty() const { return total_ <= 0; }

  void AddVertex(const Eigen::Vector3d& p) {
    const double u = (p.x() - map_.origin().x()) / cell_, v = (p.y() - map_.origin().y()) / cell_;
    const int reach = static_cast<int>(std::ceil(3 * o_.density_sigma / cell_));
    const int ci = static_cast<int>(std::lround(u)), cj = static_cast<int>(std::lround(v));
    for (int a = std::max(0, ci - reach); a <= std::min(drows_ - 1, ci + reach); ++a)
      for (int b = std::max(0, cj - reach); b <= std::min(dcols_ - 1, cj + reach); ++b) {
        const double d2 = ((a - u) * (a - u) + (b - v) * (b - v)) * cell_ * cell_;
        density_[static_cast<std::size_t>(a) * dcols_ + b] += std::exp(-d2 / (2 * o_.density_sigma * o_.density_sigma));
      }
  }

  // Cumulative weights from the current density.
  void Rebuild() {
    const int rows = map_.rows(), cols = map_.cols();
    known_cdf_.assign(static_cast<std::size_t>(rows) * cols, 0.0);
    unknown_cdf_.assign(static_cast<std::size_t>(rows) * cols, 0.0);
    double known = 0, unknown = 0;
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        const std::size_t k = static_cast<std::size_t>(i) * cols + j;
        const int a = static_cast<int>(std::lround(i * map_.resolution() / cell_));
        const int b = static_cast<int>(std::lround(j * map_.resolution() / cell_));
        const double w = filter_(i, j) / (1.0 + density_[static_cast<std::size_t>(a) * dcols_ + b]);
        if (unknown_(i, j) != 0) {
          unknown += w;
        } else {
          known += w;
        }
        known_cdf_[k] = known;
        unknown_cdf_[k] = unknown;
      }
    known_total_ = known;
    unknown_total_ = unknown;
    total_ = known + unknown;
  }

  // A position drawn from the distribution.
  Eigen::Vector2d Draw(RandomStream& rng) const {
    const double share = unknown_total_ / std::max(total_, 1e-300);
    const bool use_unknown = unknown_total_ > 0 && (known_total_ <= 0 || rng.Uniform() < std::min(share, o_.unknown_share));
    const auto& cdf = use_unknown ? unknown_cdf_ : known_cdf_;
    const double target = rng.Uniform() * (use_unknown ? unknown_total_ : known_total_);
    const auto it = std::upper_bound(cdf.begin(), cdf.end(), target);
    const auto k = static_cast<int>(std::min<std::ptrdiff_t>(it - cdf.begin(), static_cast<std::ptrdiff_t>(cdf.size()) - 1));
    const int i = k / map_.cols(), j = k % map_.cols();
    const Eigen::Vector2d c = map_.CellCenter({i, j});
    return c + map_.resolution() * Eigen::Vector2d(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5));
  }

 private:
  const terrain::HeightMap& map_;
  const Layer& unknown_;
  const PlannerOptions::Sampling& o_;
  Layer filter_;
  double cell_{0.25};
  int drows_{0}, dcols_{0};
  std::vector<double> density_;
  std::vector<double> known_cdf_, unknown_cdf_;
  double known_total_{0}, unknown_total_{0}, total_{0};
};

// Edge coordinates go to the cost relative to the map origin, subtracted in
// double: float32 of a UTM-frame coordinate (5e6 m) has a 0.5 m step.
void FillEdge(const Pose3& a, const Pose3& b, const Eigen::Vector2d& origin, float* out) {
  out[0] = static_cast<float>(a.position.x() - origin.x());
  out[1] = static_cast<float>(a.position.y() - origin.y());
  out[2] = static_cast<float>(a.yaw);
  out[3] = static_cast<float>(b.position.x() - origin.x());
  out[4] = static_cast<float>(b.position.y() - origin.y());
  out[5] = static_cast<float>(b.yaw);
}

// Ceres residual: sqrt(edge cost) between two planar poses, with central
// differences through the cost network (the engine has no gradients) over
// fixed steps of 5 mm and 0.01 rad. The network computes in float32: over
// Ceres' relative steps (1e-6 of a coordinate) its outputs change mostly by
// rounding, and most steps the solver then tries fail.
// Poses are relative to the map origin.
class EdgeCostFunction final : public ceres::SizedCostFunction<1, 3, 3> {
 public:
  EdgeCostFunction(const MotionCost* cost, const PlannerOptions::Cost& weights) : cost_(cost), weights_(weights) {}

  bool Evaluate(double const* const* poses, double* residual, double** jacobians) const override {
    residual[0] = Residual(poses[0], poses[1]);
    if (jacobians == nullptr) return true;
    static constexpr double kStep[3] = {0.005, 0.005, 0.01};  // m, m, rad
    for (int b = 0; b < 2; ++b) {
      if (jacobians[b] == nullptr) continue;
      for (int k = 0; k < 3; ++k) {
        std::array<std::array<double, 3>, 2> plus{}, minus{};
        for (int i = 0; i < 3; ++i) plus[0][i] = minus[0][i] = poses[0][i], plus[1][i] = minus[1][i] = poses[1][i];
        plus[b][k] += kStep[k];
        minus[b][k] -= kStep[k];
        jacobians[b][k] = (Residual(plus[0].data(), plus[1].data()) - Residual(minus[0].data(), minus[1].data())) /
                          (2 * kStep[k]);
      }
    }
    return true;
  }

 private:
  double Residual(const double* a, const double* b) const {
    const float edge[6] = {static_cast<float>(a[0]), static_cast<float>(a[1]), static_cast<float>(a[2]),
                           static_cast<float>(b[0]), static_cast<float>(b[1]), static_cast<float>(b[2])};
    float out[3];
    cost_->Query(edge, 1, out);
    const double c = weights_.w_time * out[0] + weights_.w_energy * out[1] + weights_.w_risk * out[2];
    return std::sqrt(std::max(c, 0.0) + 1e-12);
  }

  const MotionCost* cost_;
  PlannerOptions::Cost weights_;
};

struct SmoothnessResidual {
  double weight;
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* residual) const {
    residual[0] = T(weight) * (a[0] - T(2) * b[0] + c[0]);
    residual[1] = T(weight) * (a[1] - T(2) * b[1] + c[1]);
    return true;
  }
};

// The edges between consecutive poses in one cost query; returns their summed cost.
// m, the longest planar edge between consecutive poses.
double LongestEdge(const std::vector<Pose3>& poses) {
  double longest = 0.0;
  for (std::size_t k = 0; k + 1 < poses.size(); ++k)
    longest = std::max(longest, (poses[k + 1].position.head<2>() - poses[k].position.head<2>()).norm());
  return longest;
}

double EvaluateEdges(const MotionCost& cost, const PlannerOptions::Cost& w, const std::vector<Pose3>& poses,
                     const Eigen::Vector2d& origin, std::vector<PlannedEdge>* edges) {
  edges->clear();
  if (poses.size() < 2) return 0;
  std::vector<float> in(6 * (poses.size() - 1)), out(3 * (poses.size() - 1));
  for (std::size_t k = 0; k + 1 < poses.size(); ++k) FillEdge(poses[k], poses[k + 1], origin, &in[6 * k]);
  cost.Query(in.data(), static_cast<std::int64_t>(poses.size() - 1), out.data());
  double total = 0;
  for (std::size_t k = 0; k + 1 < poses.size(); ++k) {
    PlannedEdge e{out[3 * k], out[3 * k + 1], out[3 * k + 2], 0};
    e.cost = static_cast<float>(w.w_time * e.time + w.w_energy * e.energy + w.w_risk * e.risk);
    total += e.cost;
    edges->push_back(e);
  }
  return total;
}

// The map with its origin moved to 0: a UTM-frame map (origin near 5e6 m)
// then plans as the same map anywhere, as float32 edges and Ceres' relative
// steps see small coordinates.
terrain::HeightMap AtZeroOrigin(const terrain::HeightMap& map) {
  terrain::HeightMap local(map.rows(), map.cols(), map.resolution());
  local.SetLayer(terrain::HeightMap::kElevation, map.elevation());
  for (const auto& name : map.LayerNames()) local.SetLayer(name, map.layer(name));
  return local;
}

// A pose lifted onto the map without a reachability check (no graph): on
// the plane fitted under its footprint where there is one, else level at the
// height under its centre; nullopt off the map.
std::optional<Pose3> LiftedPose(const Scene& scene, double x, double y, double yaw) {
  if (auto p = LiftPose(scene.map, x, y, yaw, scene.lift)) return p;
  const double h = scene.map.HeightAt({x, y});
  if (std::isnan(h)) return std::nullopt;
  Pose3 p;
  p.position = {x, y, h + scene.lift.stance_height};
  p.yaw = yaw;
  return p;
}

// Path edges and cost, then the refinement: move the intermediate poses to
// lower the summed cost plus a smoothness term, keeping every edge within
// edge_length. `checked`: keep the result only if every pose stays valid,
// every edge stays under the risk threshold, and the cost went down;
// otherwise (no graph) only if the cost went down, the poses lifted onto the
// map where they can be.
void RefinePath(const Scene& scene, const MotionCost& cost, const PlannerOptions& options, bool checked,
                const Eigen::Vector2d& origin, std::vector<Pose3>* path_io, PlanResult* result_io) {
  std::vector<Pose3>& path = *path_io;
  PlanResult& result = *result_io;
  const auto& w = options.cost;
  const auto evaluate = [&](const std::vector<Pose3>& poses, std::vector<PlannedEdge>* edges) {
    return EvaluateEdges(cost, w, poses, origin, edges);
  };
  result.cost_before_refinement = evaluate(path, &result.edges);
  result.cost = result.cost_before_refinement;

  // Refinement: move the intermediate poses to lower the summed cost plus a
  // smoothness term; keep the result only if every pose stays valid, every
  // edge stays under the risk threshold, and the cost went down.
  if (options.refinement.enabled && path.size() > 2 && options.refinement.iterations > 0) {
    std::vector<std::array<double, 3>> x(path.size());
    for (std::size_t k = 0; k < path.size(); ++k)
      x[k] = {path[k].position.x() - origin.x(), path[k].position.y() - origin.y(), path[k].yaw};
    ceres::Problem problem;
    for (std::size_t k = 0; k + 1 < path.size(); ++k) {
      problem.AddResidualBlock(new EdgeCostFunction(&cost, w), nullptr, x[k].data(), x[k + 1].data());
    }
    const double weight = std::sqrt(options.refinement.smoothness);
    for (std::size_t k = 1; k + 1 < path.size(); ++k)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SmoothnessResidual, 2, 3, 3, 3>(new SmoothnessResidual{weight}),
                               nullptr, x[k - 1].data(), x[k].data(), x[k + 1].data());
    problem.SetParameterBlockConstant(x.front().data());
    problem.SetParameterBlockConstant(x.back().data());
    ceres::Solver::Options solver;
    solver.max_num_iterations = options.refinement.iterations;
    solver.linear_solver_type = ceres::DENSE_QR;
    solver.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    // No edge may grow beyond edge_length, as the network was trained on and
    // the graph's edges are, or beyond the path's longest before refinement
    // if that is longer (a start or goal joined from a little further).
    const double max_edge = std::max(options.sampling.edge_length, LongestEdge(path)) + 1e-9;
    // The optimum may leave the valid set (a pose off its footholds, an edge
    // over the threshold or too long): then try the way back towards the
    // graph path, halving the step, and keep the first candidate that is
    // valid, safe and cheaper.
    for (const double alpha : {1.0, 0.5, 0.25, 0.125}) {
      std::vector<Pose3> refined = path;
      bool valid = true;
      for (std::size_t k = 1; k + 1 < path.size() && valid; ++k) {
        const double px = path[k].position.x() + alpha * (x[k][0] + origin.x() - path[k].position.x());
        const double py = path[k].position.y() + alpha * (x[k][1] + origin.y() - path[k].position.y());
        const double yaw = path[k].yaw + alpha * inference::WrapAngle(x[k][2] - path[k].yaw);
        const auto p = checked ? scene.ValidPose(px, py, inference::WrapAngle(yaw))
                               : LiftedPose(scene, px, py, inference::WrapAngle(yaw));
        valid = p.has_value();
        if (valid) refined[k] = *p;
      }
      if (!valid || LongestEdge(refined) > max_edge) continue;
      std::vector<PlannedEdge> edges;
      const double c = evaluate(refined, &edges);
      const bool safe = !checked || std::all_of(edges.begin(), edges.end(),
                                    [&](const PlannedEdge& e) { return e.risk <= w.risk_threshold; });
      if (safe && c < result.cost) {
        path = refined;
        result.edges = edges;
        result.cost = c;
        break;
      }
    }
  }
  result.path = path;
  result.max_risk = 0;
  for (const auto& e : result.edges) result.max_risk = std::max(result.max_risk, static_cast<double>(e.risk));
}

// Why the graph holds no path from vertex 0 (the start) to `goal`:
// "isolated start" or "isolated goal" (no edge leaves or reaches it: nothing
// valid was sampled within edge_length, or every edge there is blocked),
// "pruned by risk" (a path exists through edges the risk threshold removed)
// or "disconnected" (not even then: a wall, a drop, or too few vertices).
std::string NoPathReason(std::size_t vertices, const std::vector<std::array<int, 2>>& edges,
                         int goal) {
  bool from_start = false, into_goal = false;
  std::vector<std::vector<int>> next(vertices);
  for (const auto& [a, b] : edges) {
    from_start |= a == 0;
    into_goal |= b == goal;
    next[a].push_back(b);
  }
  if (!from_start) return "isolated start";
  if (!into_goal) return "isolated goal";
  std::vector<char> seen(vertices, 0);
  std::vector<int> stack{0};
  seen[0] = 1;
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    if (v == goal) return "pruned by risk";
    for (const int w : next[v])
      if (!seen[w]) {
        seen[w] = 1;
        stack.push_back(w);
      }
  }
  return "disconnected";
}

}  // namespace

const char* PlanStatusName(PlanStatus status) {
  switch (status) {
    case PlanStatus::kSuccess: return "success";
    case PlanStatus::kInvalidStart: return "invalid_start";
    case PlanStatus::kInvalidGoal: return "invalid_goal";
    case PlanStatus::kNoPath: return "no_path";
  }
  return "unknown";
}

void PlannerOptions::Validate() const {
  map.Validate();
  const auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) STRIDE_THROW_INPUT("planner." << name << ": expected a number > 0, got " << v);
  };
  positive(sampling.max_vertices, "sampling.max_vertices");
  positive(sampling.max_edges, "sampling.max_edges");
  positive(sampling.max_time, "sampling.max_time");
  positive(sampling.max_samples, "sampling.max_samples");
  positive(sampling.edge_length, "sampling.edge_length");
  positive(sampling.neighbours, "sampling.neighbours");
  positive(sampling.density_sigma, "sampling.density_sigma");
  positive(stance_height, "stance_height");
  if (!(cost.risk_threshold >= 0 && cost.risk_threshold <= 1))
    STRIDE_THROW_INPUT("planner.cost.risk_threshold: expected a number in [0, 1], got " << cost.risk_threshold);
}

PlannerOptions PlannerOptions::FromConfig(const Config& c) {
  PlannerOptions o;
  {
    const Config m = c.ChildOrEmpty("map");
    m.Read("hole_size", &o.map.hole_size, 0.0, 10.0);
    m.Read("safety_margin", &o.map.safety_margin, 0.0, 10.0);
    m.Read("drop_height", &o.map.drop_height, 0.0, 10.0);
    m.Read("min_island", &o.map.min_island, 0.0, 10.0);
    m.Read("virtual_surfaces", &o.map.virtual_surfaces);
    m.Read("unknown_hole_size", &o.map.unknown_hole_size, 0.0, 10.0);
    m.Read("margin_around_unknown", &o.map.margin_around_unknown);
    m.RejectUnknownKeys();
  }
  {
    const Config s = c.ChildOrEmpty("sampling");
    s.Read("max_vertices", &o.sampling.max_vertices, 2, 10'000'000);
    s.Read("max_edges", &o.sampling.max_edges, 1, 100'000'000);
    s.Read("max_time", &o.sampling.max_time, 0.001, 3600.0);
    s.Read("max_samples", &o.sampling.max_samples, 1, 100'000'000);
    s.Read("edge_length", &o.sampling.edge_length, 0.01, 10.0);
    s.Read("neighbours", &o.sampling.neighbours, 1, 1000);
    s.Read("density_sigma", &o.sampling.density_sigma, 0.01, 10.0);
    s.Read("unknown_share", &o.sampling.unknown_share, 0.0, 1.0);
    std::int64_t seed = 0;
    s.Read("seed", &seed, 0, std::numeric_limits<std::int64_t>::max());
    o.sampling.seed = static_cast<std::uint64_t>(seed);
    s.RejectUnknownKeys();
  }
  {
    const Config k = c.ChildOrEmpty("cost");
    k.Read("w_time", &o.cost.w_time, 0.0, 1e6);
    k.Read("w_energy", &o.cost.w_energy, 0.0, 1e6);
    k.Read("w_risk", &o.cost.w_risk, 0.0, 1e6);
    k.Read("risk_threshold", &o.cost.risk_threshold, 0.0, 1.0);
    k.RejectUnknownKeys();
  }
  {
    const Config s = c.ChildOrEmpty("search");
    s.Read("start_radius", &o.search.start_radius, 0.0, 10.0);
    s.Read("goal_radius", &o.search.goal_radius, 0.0, 10.0);
    s.Read("graph", &o.search.graph);
    s.RejectUnknownKeys();
  }
  {
    const Config r = c.ChildOrEmpty("refinement");
    r.Read("enabled", &o.refinement.enabled);
    r.Read("iterations", &o.refinement.iterations, 0, 10000);
    r.Read("smoothness", &o.refinement.smoothness, 0.0, 1e6);
    r.RejectUnknownKeys();
  }
  c.Read("max_tilt", &o.max_tilt, 0.0, 1.5);
  c.RejectUnknownKeys();
  o.Validate();
  return o;
}

PlannerOptions PlannerOptions::LoadFile(const std::string& path) {
  const Config root = Config::LoadFile(path);
  PlannerOptions o = FromConfig(root.Child("planner"));
  root.RejectUnknownKeys();
  return o;
}

Planner::Planner(const RobotDescription& robot, MotionCost& cost, PlannerOptions options)
    : robot_(robot), cost_(cost), options_(std::move(options)) {
  options_.stance_height = robot.standing_height;
  options_.Validate();
}

PlanResult Planner::Plan(const terrain::HeightMap& map, const Pose2D& start, const Pose2D& goal) {
  int reached = -1;
  return PlanToFarthest(map, start, {goal}, &reached);
}

PlanResult Planner::PlanToFarthest(const terrain::HeightMap& map, const Pose2D& query_start,
                                   const std::vector<Pose2D>& query_goals, int* reached) {
  const auto t0 = Clock::now();
  *reached = -1;
  const auto finite = [](const Pose2D& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.yaw); };
  if (!finite(query_start)) STRIDE_THROW_INPUT("start pose must be finite (x, y, yaw)");
  if (query_goals.empty()) STRIDE_THROW_INPUT("no goal pose given");
  if (!(map.resolution() >= kMinResolution))
    STRIDE_THROW_INPUT("map resolution " << map.resolution() << " m is finer than the " << kMinResolution
                                         << " m the planner takes: resample the map");
  cost_.CheckResolution(map.resolution());
  // Yaw wrapped to (-pi, pi] (DESIGN.md): a yaw of 16 pi plans exactly as 0.
  const auto wrapped = [](Pose2D p) {
    p.yaw = WrapAngle(p.yaw);
    return p;
  };
  const Pose2D start = wrapped(query_start);
  std::vector<Pose2D> goals;
  for (const auto& g : query_goals) goals.push_back(wrapped(g));
  if (!map.Contains({start.x, start.y}))
    STRIDE_THROW_INPUT("start (" << start.x << ", " << start.y << ") is off the map");
  for (const auto& g : goals) {
    if (!finite(g)) STRIDE_THROW_INPUT("goal pose must be finite (x, y, yaw)");
    if (!map.Contains({g.x, g.y})) STRIDE_THROW_INPUT("goal (" << g.x << ", " << g.y << ") is off the map");
  }

  // Plan with the map's origin moved to 0 (AtZeroOrigin); the result is moved back at the end.
  const Eigen::Vector2d origin = map.origin();
  const terrain::HeightMap local = AtZeroOrigin(map);
  const auto to_local = [&](Pose2D p) {
    p.x -= origin.x();
    p.y -= origin.y();
    return p;
  };
  std::vector<Pose2D> local_goals;
  for (const auto& g : goals) local_goals.push_back(to_local(g));
  PlanResult result = PlanInMapFrame(local, to_local(start), local_goals, reached);
  for (auto& p : result.path) p.position.head<2>() += origin;
  for (auto& v : result.vertices) v.head<2>() += origin;
  result.stats.total_s = Seconds(t0, Clock::now());
  return result;
}

std::vector<PlannedEdge> Planner::EvaluatePath(const terrain::HeightMap& map, const std::vector<Pose3>& path) {
  std::vector<PlannedEdge> edges;
  if (path.size() < 2) return edges;
  cost_.CheckResolution(map.resolution());
  const terrain::HeightMap processed = ProcessMap(AtZeroOrigin(map), options_.map);
  cost_.SetMap(processed);
  std::vector<Pose3> local = path;
  for (auto& p : local) p.position.head<2>() -= map.origin();
  EvaluateEdges(cost_, options_.cost, local, processed.origin(), &edges);
  return edges;
}

PlanResult Planner::PlanInMapFrame(const terrain::HeightMap& map, const Pose2D& start,
                                   const std::vector<Pose2D>& goals, int* reached) {
  const auto t0 = Clock::now();

  PlanResult result;
  // Map processing.
  const terrain::HeightMap processed = ProcessMap(map, options_.map);
  const Layer& foothold = processed.layer("foothold");
  result.foothold = foothold;
  cost_.SetMap(processed);
  const GridReachabilityChecker checker(processed, foothold, ReachabilityBoxes::FromRobot(robot_));
  LiftOptions lift;
  lift.stance_height = options_.stance_height;
  lift.footprint = robot_.torso_box.size.head<2>();
  lift.max_tilt = options_.max_tilt;
  const Scene scene{processed, checker, lift};
  const auto t1 = Clock::now();
  result.stats.processing_s = Seconds(t0, t1);

  // Start and goals, snapped to valid poses nearby.
  const auto start_pose = Snap(scene, start, options_.search.start_radius);
  if (!start_pose) {
    result.status = PlanStatus::kInvalidStart;
    result.reason = InvalidReason(map, scene, start);
    result.stats.total_s = Seconds(t0, Clock::now());
    return result;
  }
  // Start already at the farthest goal: nothing to plan. The graph would
  // have no edge between two coincident vertices and return an out-and-back.
  const Pose2D& last = goals.back();
  if (std::hypot(last.x - start.x, last.y - start.y) <= kSamePoseDistance &&
      std::abs(WrapAngle(last.yaw - start.yaw)) <= kSamePoseYaw) {
    result.path = {*start_pose};
    result.status = PlanStatus::kSuccess;
    *reached = static_cast<int>(goals.size()) - 1;
    result.stats.total_s = Seconds(t0, Clock::now());
    return result;
  }
  Graph graph;
  graph.bucket = options_.sampling.edge_length;
  const auto& so = options_.sampling;
  graph.Add(*start_pose, so.edge_length, so.neighbours);
  std::vector<int> goal_ids(goals.size(), -1);
  for (std::size_t g = 0; g < goals.size(); ++g)
    if (const auto p = Snap(scene, goals[g], options_.search.goal_radius)) goal_ids[g] = graph.Add(*p, so.edge_length, so.neighbours);
  if (std::all_of(goal_ids.begin(), goal_ids.end(), [](int id) { return id < 0; })) {
    result.status = PlanStatus::kInvalidGoal;
    result.reason = InvalidReason(map, scene, goals.back());
    result.stats.total_s = Seconds(t0, Clock::now());
    return result;
  }
  // The farthest goal that snapped to a valid pose.
  int farthest = static_cast<int>(goals.size()) - 1;
  while (goal_ids[farthest] < 0) --farthest;

  if (!options_.search.graph) {
    // No graph (the paper's "Motion Cost Planner"): the straight line to the
    // farthest valid goal, resampled every edge_length, refined on the cost.
    *reached = farthest;
    const Pose3 a = *start_pose, b = graph.poses[goal_ids[farthest]];
    const Eigen::Vector2d step = b.position.head<2>() - a.position.head<2>();
    const int n = std::max(1, static_cast<int>(std::ceil(step.norm() / so.edge_length - 1e-9)));
    const double turn = WrapAngle(b.yaw - a.yaw);
    std::vector<Pose3> path{a};
    for (int k = 1; k < n; ++k) {
      const double t = static_cast<double>(k) / n;
      const Eigen::Vector2d xy = a.position.head<2>() + t * step;
      const auto p = LiftedPose(scene, xy.x(), xy.y(), WrapAngle(a.yaw + t * turn));
      STRIDE_CHECK(p.has_value());  // between two poses on the map
      path.push_back(*p);
    }
    path.push_back(b);
    const auto t4 = Clock::now();
    RefinePath(scene, cost_, options_, false, processed.origin(), &path, &result);
    result.status = PlanStatus::kSuccess;
    const auto t5 = Clock::now();
    result.stats.refine_s = Seconds(t4, t5);
    result.stats.total_s = Seconds(t0, t5);
    return result;
  }

  // Lazy sampling: vertices are checked, edges are not.
  CellSampler sampler(processed, foothold, processed.layer("unknown"), so);
  for (const auto& p : graph.poses) sampler.AddVertex(p.position);
  RandomStream rng(so.seed, {0x91a2});
  std::int64_t samples = 0;
  for (;;) {
    const char* stop = sampler.empty()                                                  ? "exhausted"
                       : static_cast<int>(graph.poses.size()) >= so.max_vertices          ? "vertices"
                       : static_cast<std::int64_t>(graph.edges.size()) >= so.max_edges    ? "edges"
                       : samples >= so.max_samples                                         ? "samples"
                       : samples % 256 == 0 && Seconds(t1, Clock::now()) > so.max_time ? "time"
                                                                                        : nullptr;
    if (stop) {
      result.stats.sampling_stop = stop;
      break;
    }
    ++samples;
    const Eigen::Vector2d xy = sampler.Draw(rng);
    const double yaw = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    const auto pose = scene.ValidPose(xy.x(), xy.y(), yaw);
    if (!pose) continue;
    graph.Add(*pose, so.edge_length, so.neighbours);
    sampler.AddVertex(pose->position);
    if (graph.poses.size() % 1000 == 0) sampler.Rebuild();
  }
  const auto t2 = Clock::now();
  result.stats.sampling_s = Seconds(t1, t2);
  result.stats.samples = samples;
  result.stats.vertices = static_cast<int>(graph.poses.size());
  result.stats.edges = static_cast<std::int64_t>(graph.edges.size());

  // One batched cost query for every directed edge, then risk pruning.
  const Eigen::Vector2d origin = processed.origin();
  std::vector<float> edge_in(graph.edges.size() * 6), edge_out(graph.edges.size() * 3);
  for (std::size_t e = 0; e < graph.edges.size(); ++e)
    FillEdge(graph.poses[graph.edges[e][0]], graph.poses[graph.edges[e][1]], origin, &edge_in[6 * e]);
  if (!graph.edges.empty()) cost_.Query(edge_in.data(), static_cast<std::int64_t>(graph.edges.size()), edge_out.data());
  const auto t3 = Clock::now();
  result.stats.cost_query_s = Seconds(t2, t3);

  const auto& w = options_.cost;
  struct Arc {
    int to;
    double cost;
    std::size_t edge;
  };
  std::vector<std::vector<Arc>> adjacency(graph.poses.size());
  double rate = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const float* o = &edge_out[3 * e];
    if (o[2] > w.risk_threshold) {
      ++result.stats.pruned;
      continue;
    }
    const double c = w.w_time * o[0] + w.w_energy * o[1] + w.w_risk * o[2];
    const auto [a, b] = graph.edges[e];
    adjacency[a].push_back({b, c, e});
    const double length = (graph.poses[a].position.head<2>() - graph.poses[b].position.head<2>()).norm();
    if (length > 1e-9) rate = std::min(rate, c / length);
  }
  if (!std::isfinite(rate)) rate = 0;

  // A* to each goal, farthest first (exploration-path mode tries them in reverse).
  std::vector<int> best_path;
  for (int g = static_cast<int>(goals.size()) - 1; g >= 0 && best_path.empty(); --g) {
    const int target = goal_ids[g];
    if (target < 0) continue;
    const Eigen::Vector2d goal_xy = graph.poses[target].position.head<2>();
    const auto heuristic = [&](int v) { return rate * (graph.poses[v].position.head<2>() - goal_xy).norm(); };
    std::vector<double> g_cost(graph.poses.size(), std::numeric_limits<double>::infinity());
    std::vector<int> parent(graph.poses.size(), -1);
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
    g_cost[0] = 0;
    open.push({heuristic(0), 0});
    while (!open.empty()) {
      const auto [f, v] = open.top();
      open.pop();
      if (v == target) break;
      if (f > g_cost[v] + heuristic(v) + 1e-12) continue;
      for (const Arc& arc : adjacency[v]) {
        const double candidate = g_cost[v] + arc.cost;
        if (candidate < g_cost[arc.to]) {
          g_cost[arc.to] = candidate;
          parent[arc.to] = v;
          open.push({candidate + heuristic(arc.to), arc.to});
        }
      }
    }
    if (!std::isfinite(g_cost[target])) continue;
    for (int v = target; v >= 0; v = parent[v]) best_path.push_back(v);
    std::reverse(best_path.begin(), best_path.end());
    *reached = g;
  }
  const auto t4 = Clock::now();
  result.stats.search_s = Seconds(t3, t4);

  result.vertices.reserve(graph.poses.size());
  for (const auto& p : graph.poses) result.vertices.push_back(p.position);
  result.graph_edges = graph.edges;
  result.graph_risk.resize(graph.edges.size());
  for (std::size_t e = 0; e < graph.edges.size(); ++e) result.graph_risk[e] = edge_out[3 * e + 2];

  if (best_path.empty()) {
    result.status = PlanStatus::kNoPath;
    result.reason = NoPathReason(graph.poses.size(), graph.edges, goal_ids[farthest]);
    result.stats.total_s = Seconds(t0, Clock::now());
    return result;
  }

  std::vector<Pose3> path;
  for (int v : best_path) path.push_back(graph.poses[v]);
  RefinePath(scene, cost_, options_, true, origin, &path, &result);
  const auto t5 = Clock::now();
  result.stats.refine_s = Seconds(t4, t5);
  result.status = PlanStatus::kSuccess;
  result.stats.total_s = Seconds(t0, t5);
  return result;
}

}  // namespace stride::planner
