#include "stride/planner/planner.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <queue>
#include <unordered_map>

#include "sampling.h"
#include "stride/core/angle.h"
#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/inference/cost_model.h"
#include "stride/mapping/layers.h"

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

  // A valid pose lifted from the footprint centre (x, y): a sample.
  std::optional<Pose3> ValidPose(double x, double y, double yaw) const {
    const auto p = LiftPose(map, x, y, yaw, lift);
    if (!p || !checker.IsValid(*p)) return std::nullopt;
    return p;
  }
  // A valid pose whose base is at (x, y): a query's start or goal, a refined pose.
  std::optional<Pose3> ValidPoseAtBase(double x, double y, double yaw) const {
    const auto p = LiftPoseAtBase(map, x, y, yaw, lift);
    if (!p || !checker.IsValid(*p)) return std::nullopt;
    return p;
  }
};

// The nearest valid pose to (x, y, yaw) within `radius`, searched on rings of
// candidates (same yaw); nullopt if none.
std::optional<Pose3> Snap(const Scene& scene, const Pose2D& q, double radius) {
  if (auto p = scene.ValidPoseAtBase(q.x, q.y, q.yaw)) return p;
  const double step = scene.map.resolution();
  for (double r = step; r <= radius + 1e-9; r += step) {
    const int n = std::max(8, static_cast<int>(std::ceil(2 * std::numbers::pi * r / step)));
    for (int k = 0; k < n; ++k) {
      const double a = 2 * std::numbers::pi * k / n;
      if (auto p = scene.ValidPoseAtBase(q.x + r * std::cos(a), q.y + r * std::sin(a), q.yaw))
        return p;
    }
  }
  return std::nullopt;
}

// Why no pose at the query itself is valid, for invalid_start / invalid_goal.
const char* InvalidReason(const terrain::HeightMap& raw, const Scene& scene, const Pose2D& q) {
  const auto cell = raw.IndexAt({q.x, q.y});
  if (!cell) return "off map";
  if (std::isnan(raw.At(*cell))) return "unknown cell";
  const auto p = LiftPoseAtBase(scene.map, q.x, q.y, q.yaw, scene.lift);
  if (!p) return "not steppable";
  return scene.checker.Check(*p).torso_clear ? "not steppable" : "collision";
}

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

// Ceres residuals of a whole path: sqrt(edge cost) between each pair of
// consecutive planar poses, with central differences through the cost
// network (the engine has no gradients) over fixed steps of 5 mm and
// 0.01 rad. The network computes in float32: over Ceres' relative steps
// (1e-6 of a coordinate) its outputs change mostly by rounding, and most
// steps the solver then tries fail.
// One residual block for the path, so that an evaluation asks every edge and
// every step of it in one batched query: 13 edges per path edge, where one
// query per edge paid the single-edge latency (2.3 us) 13 times over. The
// engine answers an edge alike alone or in a batch, so the values are those
// of one block per edge.
// Poses are relative to the map origin; each is a parameter block of 3.
class PathCostFunction final : public ceres::CostFunction {
 public:
  // `smoothness`: the weight of the residuals w (x[k-1] - 2 x[k] + x[k+1])
  // of positions that follow the edges' (none when 0).
  PathCostFunction(const MotionCost* cost, const PlannerOptions::Cost& weights, int poses,
                   double smoothness)
      : cost_(cost), weights_(weights), smoothness_(smoothness) {
    for (int k = 0; k < poses; ++k) mutable_parameter_block_sizes()->push_back(3);
    set_num_residuals(poses - 1 + (smoothness > 0 ? 2 * (poses - 2) : 0));
  }

  bool Evaluate(double const* const* poses, double* residuals, double** jacobians) const override {
    static constexpr double kStep[3] = {0.005, 0.005, 0.01};  // m, m, rad
    const int poses_n = static_cast<int>(parameter_block_sizes().size());
    const int edges = poses_n - 1;
    // Per edge: the edge itself, then (when a jacobian of one of its two
    // poses is wanted) +step and -step of each of that pose's coordinates.
    in_.clear();
    const auto add = [&](const double* a, const double* b) {
      for (int i = 0; i < 3; ++i) in_.push_back(static_cast<float>(a[i]));
      for (int i = 0; i < 3; ++i) in_.push_back(static_cast<float>(b[i]));
    };
    for (int k = 0; k < edges; ++k) {
      add(poses[k], poses[k + 1]);
      if (jacobians == nullptr) continue;
      for (int b = 0; b < 2; ++b) {
        if (jacobians[k + b] == nullptr) continue;
        for (int i = 0; i < 3; ++i)
          for (const double sign : {1.0, -1.0}) {
            std::array<std::array<double, 3>, 2> q{};
            for (int c = 0; c < 3; ++c) q[0][c] = poses[k][c], q[1][c] = poses[k + 1][c];
            q[b][i] += sign * kStep[i];
            add(q[0].data(), q[1].data());
          }
      }
    }
    const auto count = static_cast<std::int64_t>(in_.size() / 6);
    out_.resize(3 * in_.size() / 6);
    cost_->Query(in_.data(), count, out_.data());
    const int rows = num_residuals();
    if (jacobians != nullptr)
      for (int b = 0; b < poses_n; ++b)
        if (jacobians[b] != nullptr) std::fill_n(jacobians[b], 3 * rows, 0.0);
    std::size_t next = 0;
    for (int k = 0; k < edges; ++k) {
      residuals[k] = Residual(&out_[3 * next++]);
      if (jacobians == nullptr) continue;
      for (int b = 0; b < 2; ++b) {
        if (jacobians[k + b] == nullptr) continue;
        for (int i = 0; i < 3; ++i) {
          const double plus = Residual(&out_[3 * next++]);
          const double minus = Residual(&out_[3 * next++]);
          jacobians[k + b][3 * k + i] = (plus - minus) / (2 * kStep[i]);
        }
      }
    }
    if (smoothness_ <= 0) return true;
    // Rows edges + 2 (k - 1) + c, c in {x, y}, for k = 1 .. poses - 2.
    static constexpr double kTaps[3] = {1.0, -2.0, 1.0};
    for (int k = 1; k + 1 < poses_n; ++k)
      for (int c = 0; c < 2; ++c) {
        const int row = edges + 2 * (k - 1) + c;
        residuals[row] = smoothness_ * (poses[k - 1][c] - 2.0 * poses[k][c] + poses[k + 1][c]);
        if (jacobians == nullptr) continue;
        for (int t = 0; t < 3; ++t)
          if (jacobians[k - 1 + t] != nullptr)
            jacobians[k - 1 + t][3 * row + c] = smoothness_ * kTaps[t];
      }
    return true;
  }

 private:
  double Residual(const float* out) const {
    const double c = weights_.w_time * out[0] + weights_.w_energy * out[1] + weights_.w_risk * out[2];
    return std::sqrt(std::max(c, 0.0) + 1e-12);
  }

  const MotionCost* cost_;
  PlannerOptions::Cost weights_;
  double smoothness_;
  // Evaluate's batch (Ceres evaluates from one thread: num_threads is 1).
  mutable std::vector<float> in_, out_;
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

// Cells a map may have at the cost's resolution after resampling: 200 m x
// 200 m at 4 cm (1.6 GB of layers beyond that).
constexpr double kMaxResampledCells = 25e6;

// The resolution the planner works at: the cost's (MotionCost::Resolution),
// to which a map at another one is resampled, else the map's own.
// @throws InputError if the resampled map would be too large, or the cost refuses it.
double WorkingResolution(const MotionCost& cost, const terrain::HeightMap& map) {
  const double want = cost.Resolution();
  const double res = want > 0 ? want : map.resolution();
  const double cells =
      map.rows() * (map.resolution() / res) * map.cols() * (map.resolution() / res);
  if (cells > kMaxResampledCells)
    STRIDE_THROW_INPUT(
        "map of " << map.rows() * map.resolution() << " m x " << map.cols() * map.resolution()
                  << " m would have " << cells << " cells at the cost's " << res
                  << " m resolution, more than the " << kMaxResampledCells << " the planner takes");
  cost.CheckResolution(res);
  return res;
}

// The map with its origin at 0 (AtZeroOrigin), resampled to `resolution` if it has another.
terrain::HeightMap LocalMap(const terrain::HeightMap& map, double resolution) {
  terrain::HeightMap local = AtZeroOrigin(map);
  if (std::abs(resolution - map.resolution()) <= 1e-9 * resolution) return local;
  return ResampleMap(local, resolution);
}

// `layer` of `from` on the cells of `to` (the same ground at another
// resolution), each cell taking the value of the cell of `from` its centre
// falls in; 0 off `from`.
Layer OnCellsOf(const Layer& layer, const terrain::HeightMap& from, const terrain::HeightMap& to) {
  Layer out = Layer::Zero(to.rows(), to.cols());
  for (int i = 0; i < to.rows(); ++i)
    for (int j = 0; j < to.cols(); ++j)
      if (const auto cell = from.IndexAt(to.CellCenter({i, j})))
        out(i, j) = layer(cell->i, cell->j);
  return out;
}

// A pose lifted onto the map without a reachability check (no graph): on
// the plane fitted under its footprint where there is one, else level at the
// height under its centre; nullopt off the map.
std::optional<Pose3> LiftedPose(const Scene& scene, double x, double y, double yaw) {
  if (auto p = LiftPoseAtBase(scene.map, x, y, yaw, scene.lift)) return p;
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
// The refinement stops at `deadline` (the query's time budget), and is
// skipped when it has passed.
void RefinePath(const Scene& scene, const MotionCost& cost, const PlannerOptions& options,
                bool checked, const Eigen::Vector2d& origin, Clock::time_point deadline,
                std::vector<Pose3>* path_io, PlanResult* result_io) {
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
  const double time_left = Seconds(Clock::now(), deadline);
  if (options.refinement.enabled && path.size() > 2 && options.refinement.iterations > 0 &&
      time_left > 0) {
    std::vector<std::array<double, 3>> x(path.size());
    for (std::size_t k = 0; k < path.size(); ++k)
      x[k] = {path[k].position.x() - origin.x(), path[k].position.y() - origin.y(), path[k].yaw};
    ceres::Problem problem;
    std::vector<double*> blocks;
    for (auto& pose : x) blocks.push_back(pose.data());
    problem.AddResidualBlock(new PathCostFunction(&cost, w, static_cast<int>(path.size()),
                                                  std::sqrt(options.refinement.smoothness)),
                             nullptr, blocks);
    problem.SetParameterBlockConstant(x.front().data());
    problem.SetParameterBlockConstant(x.back().data());
    ceres::Solver::Options solver;
    solver.max_num_iterations = options.refinement.iterations;
    solver.max_solver_time_in_seconds = time_left;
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
        const auto p = checked ? scene.ValidPoseAtBase(px, py, inference::WrapAngle(yaw))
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
  result.heading_change = 0;
  for (std::size_t k = 0; k + 1 < path.size(); ++k)
    result.heading_change += std::abs(WrapAngle(path[k + 1].yaw - path[k].yaw));
}

// Why the graph holds no path from vertex 0 (the start) to `goal`:
// "isolated start" or "isolated goal" (it sits in a small piece of the
// graph, under kIsolatedShare of the vertices and smaller than the other
// side's: nothing valid was sampled within edge_length of it, or what was
// is cut off from the rest), "pruned by risk" (a path exists through edges
// the risk threshold removed) or "disconnected" (not even then, and both
// sides are large: a wall or a drop splits the map).
constexpr double kIsolatedShare = 0.25;

std::string NoPathReason(std::size_t vertices, const std::vector<std::array<int, 2>>& edges,
                         int goal) {
  std::vector<std::vector<int>> next(vertices);
  for (const auto& [a, b] : edges) next[a].push_back(b);  // edges come in both directions
  // Vertices reachable from `from`, ignoring risk; true as soon as `to` is.
  const auto component = [&](int from, int to, std::size_t* size) {
    std::vector<char> seen(vertices, 0);
    std::vector<int> stack{from};
    seen[from] = 1;
    *size = 1;
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      if (v == to) return true;
      for (const int w : next[v])
        if (!seen[w]) {
          seen[w] = 1;
          ++*size;
          stack.push_back(w);
        }
    }
    return false;
  };
  std::size_t start_side = 0, goal_side = 0;
  if (component(0, goal, &start_side)) return "pruned by risk";
  component(goal, -1, &goal_side);
  const double small = kIsolatedShare * static_cast<double>(vertices);
  if (start_side <= goal_side && (next[0].empty() || start_side < small)) return "isolated start";
  if (goal_side < start_side && (next[goal].empty() || goal_side < small)) return "isolated goal";
  if (next[0].empty()) return "isolated start";
  if (next[goal].empty()) return "isolated goal";
  return "disconnected";
}

// What changed between the processed map of a replan and the one before
// it, whose cell (i + di, j + dj) shows the same ground as this map's (i, j).
struct MapChange {
  // rows x cols: 1 where the elevation, the foothold or the ceiling
  // changed, or the ground is new (outside the previous map).
  std::vector<int> cells;
  std::int64_t count{0};
  // rows x cols: 1 where the elevation changed, the ground is new, or next
  // to ground the map no longer holds: what the cost sees
  // (MotionCost::InfluenceRadius).
  std::vector<int> heights;
  // Tiles of old ground whose elevation changed: what the cost's map pass
  // must see again (MotionCost::UpdateMap; new ground it works out itself).
  std::vector<CellRect> height_rects;
};

constexpr int kChangeTile = 16;

// A warm replan checks vertices again on Sampling::threads from this many on.
constexpr std::size_t kParallelChecks = 64;

// Sampling draws this many candidates, checks them on Sampling::threads, then
// adds the valid ones in draw order: ~0.5 ms of checks (10 ms under a
// sanitizer), so the clock is looked at that often.
constexpr std::int64_t kSampleBatch = 64;

constexpr int kMaxThreads = 64;

// Edges per cost query: a large graph's are asked in chunks of this many.
constexpr std::size_t kQueryChunk =
    1 << 16;  // cells, the side of the tiles of MapChange::height_rects

MapChange CompareMaps(const terrain::HeightMap& before, const terrain::HeightMap& now, int di,
                      int dj) {
  const int rows = now.rows(), cols = now.cols();
  MapChange change;
  change.cells.assign(static_cast<std::size_t>(rows) * cols, 0);
  change.heights.assign(change.cells.size(), 0);
  const std::vector<std::string> names = {"foothold", mapping::kCeilingLayer};
  std::vector<std::pair<const Layer*, const Layer*>> layers;
  for (const auto& name : names) {
    if (now.HasLayer(name) != before.HasLayer(name)) {
      // A layer came or went: everything may have changed.
      change.cells.assign(change.cells.size(), 1);
      change.heights.assign(change.cells.size(), 1);
      change.count = static_cast<std::int64_t>(change.cells.size());
      change.height_rects = {{0, 0, rows, cols}};
      return change;
    }
    if (now.HasLayer(name)) layers.emplace_back(&before.layer(name), &now.layer(name));
  }
  const int tile_cols = (cols + kChangeTile - 1) / kChangeTile;
  const int tile_rows = (rows + kChangeTile - 1) / kChangeTile;
  std::vector<char> tile(static_cast<std::size_t>(tile_rows) * tile_cols, 0);
  const auto same = [](float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); };
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const int oi = i + di, oj = j + dj;
      bool changed = oi < 0 || oj < 0 || oi >= rows || oj >= cols;
      // For the cost, also the band along the side the map left, as wide as
      // the shift: a start near it took a feature now gone.
      bool height = changed || (di > 0 && i < di) || (di < 0 && i >= rows + di) ||
                    (dj > 0 && j < dj) || (dj < 0 && j >= cols + dj);
      if (!changed) {
        if (!same(before.elevation()(oi, oj), now.elevation()(i, j))) {
          changed = height = true;
          tile[static_cast<std::size_t>(i / kChangeTile) * tile_cols + j / kChangeTile] = 1;
        }
        for (const auto& [a, b] : layers) changed = changed || !same((*a)(oi, oj), (*b)(i, j));
      }
      if (height) change.heights[static_cast<std::size_t>(i) * cols + j] = 1;
      if (changed) {
        change.cells[static_cast<std::size_t>(i) * cols + j] = 1;
        ++change.count;
      }
    }
  // Runs of changed tiles along each tile row, one rectangle each.
  for (int ti = 0; ti < tile_rows; ++ti)
    for (int tj = 0; tj < tile_cols;) {
      if (!tile[static_cast<std::size_t>(ti) * tile_cols + tj]) {
        ++tj;
        continue;
      }
      int end = tj;
      while (end < tile_cols && tile[static_cast<std::size_t>(ti) * tile_cols + end]) ++end;
      const int r0 = ti * kChangeTile, c0 = tj * kChangeTile;
      change.height_rects.push_back(
          {r0, c0, std::min(kChangeTile, rows - r0), std::min(end * kChangeTile, cols) - c0});
      tj = end;
    }
  return change;
}

// Counts of set cells in square windows of a 0/1 grid (a summed-area table).
class WindowCount {
 public:
  WindowCount(const std::vector<int>& cells, int rows, int cols)
      : rows_(rows), cols_(cols), sum_(static_cast<std::size_t>(rows + 1) * (cols + 1), 0) {
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j)
        at(i + 1, j + 1) =
            at(i, j + 1) + at(i + 1, j) - at(i, j) + cells[static_cast<std::size_t>(i) * cols + j];
  }
  // Set cells within `r` cells of (i, j) (a square), clipped to the grid.
  std::int64_t Around(int i, int j, int r) const { return In(i - r, i + r, j - r, j + r); }
  // Set cells in rows i0..i1, columns j0..j1, clipped to the grid.
  std::int64_t In(int i0, int i1, int j0, int j1) const {
    const int a0 = std::clamp(i0, 0, rows_), a1 = std::clamp(i1 + 1, 0, rows_);
    const int b0 = std::clamp(j0, 0, cols_), b1 = std::clamp(j1 + 1, 0, cols_);
    if (a0 >= a1 || b0 >= b1) return 0;
    return at(a1, b1) - at(a0, b1) - at(a1, b0) + at(a0, b0);
  }

 private:
  std::int64_t& at(int i, int j) { return sum_[static_cast<std::size_t>(i) * (cols_ + 1) + j]; }
  std::int64_t at(int i, int j) const {
    return sum_[static_cast<std::size_t>(i) * (cols_ + 1) + j];
  }
  int rows_, cols_;
  std::vector<std::int64_t> sum_;
};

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
  if (!(sampling.draws_per_vertex >= 1) || !std::isfinite(sampling.draws_per_vertex))
    STRIDE_THROW_INPUT("planner.sampling.draws_per_vertex: expected a number >= 1, got "
                       << sampling.draws_per_vertex);
  positive(sampling.edge_length, "sampling.edge_length");
  positive(sampling.neighbours, "sampling.neighbours");
  positive(sampling.density_sigma, "sampling.density_sigma");
  if (sampling.threads < 1 || sampling.threads > kMaxThreads)
    STRIDE_THROW_INPUT("planner.sampling.threads: expected 1 to " << kMaxThreads << ", got "
                                                                  << sampling.threads);
  if (!(sampling.vertex_density >= 0) || !std::isfinite(sampling.vertex_density))
    STRIDE_THROW_INPUT("planner.sampling.vertex_density: expected a number >= 0, got "
                       << sampling.vertex_density);
  if (!(sampling.heading_bias >= 0 && sampling.heading_bias <= 1))
    STRIDE_THROW_INPUT("planner.sampling.heading_bias: expected a number in [0, 1], got "
                       << sampling.heading_bias);
  if (!(sampling.heading_sigma >= 0) || !std::isfinite(sampling.heading_sigma))
    STRIDE_THROW_INPUT("planner.sampling.heading_sigma: expected a number >= 0, got "
                       << sampling.heading_sigma);
  positive(time_budget.base, "time_budget.base");
  if (!(time_budget.per_m2 >= 0) || !std::isfinite(time_budget.per_m2))
    STRIDE_THROW_INPUT("planner.time_budget.per_m2: expected a number >= 0, got "
                       << time_budget.per_m2);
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
    s.Read("vertex_density", &o.sampling.vertex_density, 0.0, 1e6);
    s.Read("max_vertices", &o.sampling.max_vertices, 2, 10'000'000);
    s.Read("max_edges", &o.sampling.max_edges, 1, 100'000'000);
    s.Read("max_time", &o.sampling.max_time, 0.001, 3600.0);
    s.Read("draws_per_vertex", &o.sampling.draws_per_vertex, 1.0, 1e4);
    s.Read("max_samples", &o.sampling.max_samples, 1, 100'000'000);
    s.Read("edge_length", &o.sampling.edge_length, 0.01, 10.0);
    s.Read("neighbours", &o.sampling.neighbours, 1, 1000);
    s.Read("density_sigma", &o.sampling.density_sigma, 0.01, 10.0);
    s.Read("unknown_share", &o.sampling.unknown_share, 0.0, 1.0);
    s.Read("heading_bias", &o.sampling.heading_bias, 0.0, 1.0);
    s.Read("heading_sigma", &o.sampling.heading_sigma, 0.0, 10.0);
    std::int64_t seed = 0;
    s.Read("seed", &seed, 0, std::numeric_limits<std::int64_t>::max());
    o.sampling.seed = static_cast<std::uint64_t>(seed);
    s.Read("threads", &o.sampling.threads, 1, kMaxThreads);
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
  {
    const Config b = c.ChildOrEmpty("time_budget");
    b.Read("base", &o.time_budget.base, 0.001, 1e6);
    b.Read("per_m2", &o.time_budget.per_m2, 0.0, 1e3);
    b.RejectUnknownKeys();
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

// What Replan keeps of a query for the next: the map's geometry, the
// processed map (origin at 0), the graph and the path (in its frame).
struct Planner::Memory {
  Eigen::Vector2d origin{0, 0};
  terrain::HeightMap processed;
  std::vector<Pose3> vertices;
  std::vector<std::array<int, 2>> edges;
  std::vector<float> edge_out;  // the cost's answer for each edge, 3 floats
  std::vector<Pose3> path;
};

Planner::Planner(const RobotDescription& robot, MotionCost& cost, PlannerOptions options)
    : robot_(robot), cost_(cost), options_(std::move(options)) {
  options_.stance_height = robot.standing_height;
  options_.Validate();
}

Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;

PlanResult Planner::Plan(const terrain::HeightMap& map, const Pose2D& start, const Pose2D& goal) {
  int reached = -1;
  return PlanToFarthest(map, start, {goal}, &reached);
}

PlanResult Planner::PlanToFarthest(const terrain::HeightMap& map, const Pose2D& start,
                                   const std::vector<Pose2D>& goals, int* reached) {
  memory_.reset();
  return PlanChecked(map, start, goals, false, reached);
}

PlanResult Planner::Replan(const terrain::HeightMap& map, const Pose2D& start, const Pose2D& goal) {
  int reached = -1;
  return PlanChecked(map, start, {goal}, true, &reached);
}

PlanResult Planner::PlanChecked(const terrain::HeightMap& map, const Pose2D& query_start,
                                const std::vector<Pose2D>& query_goals, bool replan, int* reached) {
  const auto t0 = Clock::now();
  *reached = -1;
  const auto finite = [](const Pose2D& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.yaw); };
  if (!finite(query_start)) STRIDE_THROW_INPUT("start pose must be finite (x, y, yaw)");
  if (query_goals.empty()) STRIDE_THROW_INPUT("no goal pose given");
  if (!(map.resolution() >= kMinResolution))
    STRIDE_THROW_INPUT("map resolution " << map.resolution() << " m is finer than the " << kMinResolution
                                         << " m the planner takes: resample the map");
  const double resolution = WorkingResolution(cost_, map);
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

  // Plan with the map's origin moved to 0 (AtZeroOrigin), at the cost's
  // resolution; the result is moved back at the end.
  const Eigen::Vector2d origin = map.origin();
  const terrain::HeightMap local = LocalMap(map, resolution);
  const auto to_local = [&](Pose2D p) {
    p.x -= origin.x();
    p.y -= origin.y();
    return p;
  };
  std::vector<Pose2D> local_goals;
  for (const auto& g : goals) local_goals.push_back(to_local(g));
  PlanResult result =
      PlanInMapFrame(local, origin, to_local(start), local_goals, t0, replan, reached);
  if (local.resolution() != map.resolution())
    result.foothold = OnCellsOf(result.foothold, local,
                                terrain::HeightMap(map.rows(), map.cols(), map.resolution()));
  for (auto& p : result.path) p.position.head<2>() += origin;
  for (auto& v : result.vertices) v.head<2>() += origin;
  result.stats.total_s = Seconds(t0, Clock::now());
  return result;
}

std::vector<PlannedEdge> Planner::EvaluatePath(const terrain::HeightMap& map, const std::vector<Pose3>& path) {
  std::vector<PlannedEdge> edges;
  if (path.size() < 2) return edges;
  memory_.reset();  // the cost serves another map now
  const terrain::HeightMap processed =
      ProcessMap(LocalMap(map, WorkingResolution(cost_, map)), options_.map);
  cost_.SetMap(processed);
  std::vector<Pose3> local = path;
  for (auto& p : local) p.position.head<2>() -= map.origin();
  EvaluateEdges(cost_, options_.cost, local, processed.origin(), &edges);
  return edges;
}

PlanResult Planner::PlanInMapFrame(const terrain::HeightMap& map, const Eigen::Vector2d& origin,
                                   const Pose2D& start, const std::vector<Pose2D>& goals,
                                   Clock::time_point t0, bool replan, int* reached) {
  PlanResult result;
  const double map_area =
      static_cast<double>(map.rows()) * map.cols() * map.resolution() * map.resolution();
  result.stats.budget_s = options_.time_budget.For(map_area);
  const auto budget = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(result.stats.budget_s));
  const auto deadline = t0 + budget;
  const auto sampling_deadline = t0 + std::chrono::duration_cast<Clock::duration>(
                                          kSamplingShare * std::chrono::duration<double>(budget));
  // Map processing.
  terrain::HeightMap processed = ProcessMap(map, options_.map);  // Replan keeps it (moved)
  const Layer& foothold = processed.layer("foothold");
  result.foothold = foothold;
  // Replan: warm when this map is the last one moved by whole cells.
  std::unique_ptr<Memory> before = std::move(memory_);
  int di = 0, dj = 0;
  if (replan && before && options_.search.graph && before->processed.rows() == map.rows() &&
      before->processed.cols() == map.cols() &&
      before->processed.resolution() == map.resolution()) {
    const Eigen::Vector2d shift = (origin - before->origin) / map.resolution();
    di = static_cast<int>(std::lround(shift.x()));
    dj = static_cast<int>(std::lround(shift.y()));
    if (std::abs(shift.x() - di) > 1e-6 || std::abs(shift.y() - dj) > 1e-6 ||
        std::abs(di) >= map.rows() || std::abs(dj) >= map.cols())
      before.reset();
  } else {
    before.reset();
  }
  MapChange change;
  if (before) {
    change = CompareMaps(before->processed, processed, di, dj);
    cost_.UpdateMap(processed, di, dj, change.height_rects);
    result.stats.warm = true;
    result.stats.changed_cells = change.count;
  } else {
    cost_.SetMap(processed);
  }
  const ReachabilityBoxes boxes = ReachabilityBoxes::FromRobot(robot_);
  const GridReachabilityChecker checker(processed, foothold, boxes);
  LiftOptions lift;
  lift.stance_height = options_.stance_height;
  lift.footprint = robot_.torso_box.size.head<2>();
  lift.max_tilt = options_.max_tilt;
  const Scene scene{processed, checker, lift};
  if (!workers_) workers_ = std::make_unique<Workers>(options_.sampling.threads);
  Workers& workers = *workers_;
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
  graph.AddUnconnected(*start_pose);  // vertex 0
  // Warm: carried edges whose answer still holds (reused[e]), and those answers.
  std::vector<char> reused;
  std::vector<float> reused_out;
  if (before) {
    // The previous graph, moved into this map's frame: a vertex near
    // changed cells is checked again, the others stand as they stood.
    const Eigen::Vector2d offset(di * map.resolution(), dj * map.resolution());
    const WindowCount changed(change.cells, map.rows(), map.cols());
    // How far from its base any pose's check reads (rotation keeps 3-D
    // lengths; the lifting's footprint lies within the stance height).
    double reach = lift.stance_height + lift.footprint.norm() / 2;
    const auto grow = [&](const BoxDescription& box) {
      reach = std::max(reach, box.center.norm() + box.size.norm() / 2);
    };
    grow(boxes.torso);
    for (const BoxDescription& foot : boxes.feet) grow(foot);
    const int bound = static_cast<int>(std::ceil(reach / map.resolution())) + 2;
    // Whether the check of pose `p` reads a changed cell, or one off the map.
    const auto reads_changed = [&](const Pose3& p) {
      const auto touched = [&](int i0, int i1, int j0, int j1) {
        return i0 < 0 || j0 < 0 || i1 >= map.rows() || j1 >= map.cols() ||
               changed.In(i0, i1, j0, j1) > 0;
      };
      const Eigen::Vector2d from = LiftedFrom(p, lift.stance_height);
      const auto [lo, hi] = FootprintCells(processed, from.x(), from.y(), p.yaw, lift);
      if (touched(lo.i, hi.i, lo.j, hi.j)) return true;
      for (const auto& c : checker.ReadRanges(p))
        if (touched(c.i0, c.i1, c.j0, c.j1)) return true;
      return false;
    };
    std::vector<Pose3> carried(before->vertices.size());
    // 0: off the map; 1: stands as it stood; 2: to be checked again.
    std::vector<char> state(before->vertices.size(), 0);
    std::vector<int> recheck;
    for (std::size_t v = 0; v < before->vertices.size(); ++v) {
      Pose3& p = carried[v];
      p = before->vertices[v];
      p.position.head<2>() -= offset;
      const auto cell = processed.IndexAt(p.position.head<2>());
      if (!cell) continue;
      // Checked again when a cell its check reads (lifting and boxes) has
      // changed or is now off the map. Most stand far from any change: first
      // a square as wide as any pose's support (and 2 cells more).
      const bool near = (di > 0 && cell->i < bound) || (di < 0 && cell->i + bound >= map.rows()) ||
                        (dj > 0 && cell->j < bound) || (dj < 0 && cell->j + bound >= map.cols()) ||
                        changed.Around(cell->i, cell->j, bound) > 0;
      state[v] = near && reads_changed(p) ? 2 : 1;
      if (state[v] == 2) recheck.push_back(static_cast<int>(v));
    }
    // The checks are independent: the workers share them (the result does
    // not depend on how they are shared).
    std::vector<std::optional<Pose3>> again(recheck.size());
    const auto check = [&](std::size_t begin, std::size_t end) {
      for (std::size_t k = begin; k < end; ++k) {
        const Pose3& p = carried[recheck[k]];
        const Eigen::Vector2d from = LiftedFrom(p, lift.stance_height);
        again[k] = scene.ValidPose(from.x(), from.y(), p.yaw);
      }
    };
    if (recheck.size() >= kParallelChecks) {
      workers.Run(recheck.size(), check);
    } else {
      check(0, recheck.size());
    }
    result.stats.revalidated = static_cast<int>(recheck.size());
    std::vector<int> id(before->vertices.size(), -1);
    std::vector<Pose3> moved;  // checked again, valid, but no longer where they were
    for (std::size_t v = 0, k = 0; v < before->vertices.size(); ++v) {
      if (state[v] == 0) continue;
      if (state[v] == 2) {
        const auto& p = again[k++];
        if (!p) continue;
        if ((p->position.head<2>() - carried[v].position.head<2>()).norm() > 1e-9) {
          // Its ground tilted: the base moved, and its edges' lengths with it.
          moved.push_back(*p);
          continue;
        }
        carried[v] = *p;
      }
      id[v] = graph.AddUnconnected(carried[v]);
    }
    // An edge keeps its answer when its start is beyond the cost's reach
    // of every changed height.
    const double influence = cost_.InfluenceRadius();
    const bool answers =
        std::isfinite(influence) && before->edge_out.size() == 3 * before->edges.size();
    std::vector<char> unaffected(graph.poses.size(), 0);
    if (answers) {
      const WindowCount heights(change.heights, map.rows(), map.cols());
      const int r = static_cast<int>(std::ceil(influence / map.resolution())) + 1;
      for (std::size_t v = 1; v < graph.poses.size(); ++v) {
        const auto cell = processed.IndexAt(graph.poses[v].position.head<2>());
        unaffected[v] = cell && heights.Around(cell->i, cell->j, r) == 0;
      }
    }
    // The edges between carried vertices, and their answers, compacted in
    // place (graph.edges is empty yet: vertex 0 is unconnected).
    graph.edges = std::move(before->edges);
    reused_out = std::move(before->edge_out);
    if (!answers) reused_out.assign(3 * graph.edges.size(), 0.0f);
    reused.resize(graph.edges.size());
    std::size_t kept = 0;
    for (std::size_t e = 0; e < graph.edges.size(); ++e) {
      const auto [a, b] = graph.edges[e];
      if (id[a] < 0 || id[b] < 0) continue;
      graph.edges[kept] = {id[a], id[b]};
      reused[kept] = unaffected[id[a]];
      std::copy_n(&reused_out[3 * e], 3, &reused_out[3 * kept]);
      ++kept;
    }
    graph.edges.resize(kept);
    reused.resize(kept);
    reused_out.resize(3 * kept);
    result.stats.carried = static_cast<int>(graph.poses.size()) - 1;
    for (const Pose3& p : moved) graph.Add(p, so.edge_length, so.neighbours);
  }
  graph.Connect(0, so.edge_length, so.neighbours);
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
  // Vertices [previous_path.first, .second): the previous path's poses.
  std::pair<int, int> previous_path{0, 0};
  if (before) {
    // The previous path, as vertices: it is likely still good, and its
    // refined poses are no vertex of the graph.
    const Eigen::Vector2d offset(di * map.resolution(), dj * map.resolution());
    previous_path.first = static_cast<int>(graph.poses.size());
    for (const Pose3& old : before->path) {
      const Eigen::Vector2d xy = old.position.head<2>() - offset;
      if (const auto p = scene.ValidPoseAtBase(xy.x(), xy.y(), old.yaw))
        graph.Add(*p, so.edge_length, so.neighbours);
    }
    previous_path.second = static_cast<int>(graph.poses.size());
  }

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
    RefinePath(scene, cost_, options_, false, processed.origin(), deadline, &path, &result);
    result.status = PlanStatus::kSuccess;
    const auto t5 = Clock::now();
    result.stats.refine_s = Seconds(t4, t5);
    result.stats.total_s = Seconds(t0, t5);
    return result;
  }

  // Lazy sampling: vertices are checked, edges are not.
  CellSampler sampler(processed, foothold, processed.layer("unknown"), so);
  for (const auto& p : graph.poses) sampler.AddVertex(p.position);
  result.stats.sampling_area = sampler.area();
  // The vertex limit follows the area (vertex_density), within max_vertices.
  const double by_area =
      so.vertex_density > 0 ? std::ceil(so.vertex_density * sampler.area()) : so.max_vertices;
  const int vertex_target =
      static_cast<int>(std::clamp(by_area, 2.0, static_cast<double>(so.max_vertices)));
  result.stats.vertex_target = vertex_target;
  const auto max_draws = static_cast<std::int64_t>(std::min<double>(
      so.max_samples, std::ceil(so.draws_per_vertex * static_cast<double>(vertex_target))));
  const Eigen::Vector2d heading_goal = graph.poses[goal_ids[farthest]].position.head<2>();
  RandomStream rng(so.seed, {0x91a2});
  std::int64_t samples = 0;
  // Candidates are drawn in batches from the distribution as it stood at
  // the batch's start, checked in parallel, and added in draw order.
  std::vector<Pose2D> drawn(kSampleBatch);
  std::vector<std::optional<Pose3>> lifted(kSampleBatch);
  const std::function<void(std::size_t, std::size_t)> check_drawn = [&](std::size_t begin,
                                                                        std::size_t end) {
    for (std::size_t k = begin; k < end; ++k)
      lifted[k] = scene.ValidPose(drawn[k].x, drawn[k].y, drawn[k].yaw);
  };
  for (;;) {
    const auto timed_out = [&] {
      const auto now = Clock::now();
      return Seconds(t1, now) > so.max_time || now > sampling_deadline;
    };
    const char* stop = sampler.empty()                                                 ? "exhausted"
                       : static_cast<int>(graph.poses.size()) >= vertex_target         ? "vertices"
                       : static_cast<std::int64_t>(graph.edges.size()) >= so.max_edges ? "edges"
                       : samples >= max_draws                                          ? "samples"
                       : timed_out()                                                   ? "time"
                                                                                       : nullptr;
    if (stop) {
      result.stats.sampling_stop = stop;
      break;
    }
    const auto batch = static_cast<std::size_t>(std::min(kSampleBatch, max_draws - samples));
    for (std::size_t k = 0; k < batch; ++k) {
      const Eigen::Vector2d xy = sampler.Draw(rng);
      // Facing the goal, mostly (Sampling::heading_bias).
      const Eigen::Vector2d to_goal = heading_goal - xy;
      const double yaw =
          rng.Uniform() < so.heading_bias && to_goal.squaredNorm() > 1e-12
              ? WrapAngle(std::atan2(to_goal.y(), to_goal.x()) + so.heading_sigma * rng.Normal())
              : rng.Uniform(-std::numbers::pi, std::numbers::pi);
      drawn[k] = {xy.x(), xy.y(), yaw};
    }
    workers.Run(batch, check_drawn);
    for (std::size_t k = 0; k < batch; ++k) {
      ++samples;
      if (!lifted[k]) continue;
      graph.Add(*lifted[k], so.edge_length, so.neighbours);
      sampler.AddVertex(lifted[k]->position);
      if (graph.poses.size() % 128 == 0) sampler.Rebuild();
      if (static_cast<int>(graph.poses.size()) >= vertex_target ||
          static_cast<std::int64_t>(graph.edges.size()) >= so.max_edges)
        break;
    }
  }
  const auto t2 = Clock::now();
  result.stats.sampling_s = Seconds(t1, t2);
  result.stats.samples = samples;
  result.stats.vertices = static_cast<int>(graph.poses.size());
  result.stats.edges = static_cast<std::int64_t>(graph.edges.size());

  // One batched cost query for every directed edge, then risk pruning.
  // A warm replan asks only for the edges whose answer may have changed.
  std::vector<float> edge_out(graph.edges.size() * 3);
  std::vector<int> ask;
  ask.reserve(graph.edges.size());
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (e < reused.size() && reused[e]) {
      std::copy_n(&reused_out[3 * e], 3, &edge_out[3 * e]);
    } else {
      ask.push_back(static_cast<int>(e));
    }
  }
  // In chunks of kQueryChunk edges, so that the inputs of a 1e6-edge graph
  // need not be held at once (the cost's threads share each chunk).
  const std::size_t chunk = std::min(ask.size(), kQueryChunk);
  std::vector<float> edge_in(chunk * 6), asked_out(chunk * 3);
  for (std::size_t begin = 0; begin < ask.size(); begin += kQueryChunk) {
    const std::size_t n = std::min(kQueryChunk, ask.size() - begin);
    for (std::size_t k = 0; k < n; ++k) {
      const auto [a, b] = graph.edges[ask[begin + k]];
      FillEdge(graph.poses[a], graph.poses[b], processed.origin(), &edge_in[6 * k]);
    }
    cost_.Query(edge_in.data(), static_cast<std::int64_t>(n), asked_out.data());
    for (std::size_t k = 0; k < n; ++k)
      std::copy_n(&asked_out[3 * k], 3, &edge_out[3 * ask[begin + k]]);
  }
  result.stats.queried = static_cast<std::int64_t>(ask.size());
  const auto t3 = Clock::now();
  result.stats.cost_query_s = Seconds(t2, t3);

  const auto& w = options_.cost;
  // The edges kept, by their start vertex (compressed rows: arcs
  // [first[v], first[v + 1]) leave v, in edge order).
  const auto kept = [&](std::size_t e) { return edge_out[3 * e + 2] <= w.risk_threshold; };
  std::vector<int> first(graph.poses.size() + 1, 0);
  for (std::size_t e = 0; e < graph.edges.size(); ++e)
    if (kept(e)) ++first[graph.edges[e][0] + 1];
  for (std::size_t v = 0; v < graph.poses.size(); ++v) first[v + 1] += first[v];
  std::vector<int> arc_to(first.back());
  std::vector<double> arc_cost(first.back());
  double rate = std::numeric_limits<double>::infinity();
  {
    std::vector<int> fill(first.begin(), first.end() - 1);
    for (std::size_t e = 0; e < graph.edges.size(); ++e) {
      if (!kept(e)) {
        ++result.stats.pruned;
        continue;
      }
      const float* o = &edge_out[3 * e];
      const double c = w.w_time * o[0] + w.w_energy * o[1] + w.w_risk * o[2];
      const auto [a, b] = graph.edges[e];
      arc_to[fill[a]] = b;
      arc_cost[fill[a]++] = c;
      const double length =
          (graph.poses[a].position.head<2>() - graph.poses[b].position.head<2>()).norm();
      if (length > 1e-9) rate = std::min(rate, c / length);
    }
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
      for (int k = first[v]; k < first[v + 1]; ++k) {
        const int to = arc_to[k];
        const double candidate = g_cost[v] + arc_cost[k];
        if (candidate < g_cost[to]) {
          g_cost[to] = candidate;
          parent[to] = v;
          open.push({candidate + heuristic(to), to});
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

  // What the next Replan starts from.
  const auto remember = [&](std::vector<Pose3> path) {
    if (!replan) return;
    // The last use of the processed map, the checker's and the scene's: moved.
    memory_ = std::make_unique<Memory>(Memory{origin, std::move(processed), std::move(graph.poses),
                                              std::move(graph.edges), std::move(edge_out),
                                              std::move(path)});
  };
  if (best_path.empty()) {
    result.status = PlanStatus::kNoPath;
    result.reason = NoPathReason(graph.poses.size(), graph.edges, goal_ids[farthest]);
    remember({});
    result.stats.total_s = Seconds(t0, Clock::now());
    return result;
  }

  std::vector<Pose3> path;
  for (int v : best_path) path.push_back(graph.poses[v]);
  // A path through the previous path's poses alone (between the new start
  // and the goal) was refined already: it is kept as it is. A path that only
  // joins them is refined whole: held, those poses left warm paths 20%
  // dearer than cold ones (Replan.AScrolledMapIsWarm..., under Clang).
  const bool refined_before =
      best_path.size() > 2 && std::all_of(best_path.begin() + 1, best_path.end() - 1, [&](int v) {
        return v >= previous_path.first && v < previous_path.second;
      });
  PlannerOptions refine = options_;
  refine.refinement.enabled = options_.refinement.enabled && !refined_before;
  RefinePath(scene, cost_, refine, true, processed.origin(), deadline, &path, &result);
  remember(path);
  const auto t5 = Clock::now();
  result.stats.refine_s = Seconds(t4, t5);
  result.status = PlanStatus::kSuccess;
  result.stats.total_s = Seconds(t0, t5);
  return result;
}

}  // namespace stride::planner
