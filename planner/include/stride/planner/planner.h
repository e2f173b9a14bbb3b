#pragma once

// ArtPlanner's graph planner (paper, "Method"): map processing, lazy
// sampling of reachability-checked poses with an inverse-density bias, one
// batched cost query for every directed edge, risk pruning, A*, and a Ceres
// refinement that lowers the path cost while every pose stays valid.

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stride/core/robot.h"
#include "stride/planner/map_processing.h"
#include "stride/planner/motion_cost.h"
#include "stride/planner/pose_lifting.h"
#include "stride/planner/reachability.h"

namespace stride {
class Config;
}

namespace stride::planner {

/// A planar query pose: x, y (m), yaw (rad), map frame.
struct Pose2D {
  double x{0}, y{0}, yaw{0};
};

struct PlannerOptions {
  MapProcessingOptions map;
  struct Sampling {
    /// Valid vertices per m^2 of the area samples are drawn from (cells a
    /// robot could stand on, and unknown cells): sampling stops at this
    /// density, so a 40 m map gets the graph of an 8 m one, 25 times over.
    /// 0: only the limits below.
    double vertex_density{60.0};
    int max_vertices{200000};  ///< stop at this many valid vertices (paper: N), whatever the area
    int max_edges{3000000};    ///< ... or this many directed edges (M; the cost query's batch)
    double max_time{2.0};  ///< s ... or after this long (T; see also PlannerOptions::time_budget)
    /// Draws stop at this many per vertex of the target (vertex_density x
    /// area, within max_vertices): a map with almost no valid pose ends
    /// early, whatever its size (40 m of mixed terrain needs ~3, an 8 m map
    /// of it ~12).
    double draws_per_vertex{20.0};
    int max_samples{2000000};  ///< ... and never more draws than this
    double edge_length{0.5};   ///< m, longest edge
    int neighbours{12};        ///< k nearest within edge_length
    double density_sigma{0.49};  ///< m, Gaussian of the inverse-density bias
    double unknown_share{0.1};   ///< cap on the share of samples drawn in unknown cells
    /// Share of samples whose yaw faces the (farthest) goal from the sample,
    /// give or take heading_sigma; the others draw it uniformly. Uniform
    /// headings alone make paths spin (4.6-44 rad of heading change over
    /// 6-14 m), as the graph offers few vertices facing the way to go.
    double heading_bias{0.75};
    double heading_sigma{0.3};  ///< rad, standard deviation around the goal's direction
    std::uint64_t seed{0};
    /// Threads of the reachability checks (draws stay on one thread, in
    /// batches of a fixed size, so the graph does not depend on this).
    int threads{2};
  } sampling;
  struct Cost {
    double w_time{1.0}, w_energy{0.0}, w_risk{5.0};  ///< c = w_t t + w_e e + w_r r (normalised t, e)
    double risk_threshold{0.5};                      ///< edges with risk above are removed
  } cost;
  struct Search {
    double start_radius{0.2};  ///< m, snap an invalid start to a valid pose this close
    double goal_radius{0.5};   ///< m, same for the goal
    /// true: sample a graph of valid poses, prune risky edges, A* (ArtPlanner).
    /// false: no graph: the straight line from the start to the goal,
    /// resampled every sampling.edge_length, is the path the refinement
    /// starts from, and the refinement keeps its optimum when cheaper without
    /// checking the poses' reachability or the risk threshold (the paper's
    /// "Motion Cost Planner": the motion cost network alone).
    bool graph{true};
  } search;
  struct Refinement {
    bool enabled{true};
    int iterations{30};       ///< Ceres iterations
    double smoothness{0.05};  ///< weight of the squared second difference of positions, 1/m^2
  } refinement;
  /// One time budget for the whole query (processing, sampling, cost query,
  /// search, refinement): base s on maps up to 64 m^2 (8 m x 8 m), plus
  /// per_m2 s for each m^2 beyond (20 m: 1.44 s, 40 m: 3.0 s by default).
  /// Sampling ends at kSamplingShare of it; the refinement gets what is left.
  struct TimeBudget {
    double base{1.0};
    double per_m2{0.0013};
    /// s, the budget of a map of `area` m^2.
    double For(double area) const { return base + per_m2 * std::max(0.0, area - 64.0); }
  } time_budget;
  double stance_height{0.5};  ///< m, base above the fitted ground plane (from the robot file)
  double max_tilt{0.6};       ///< rad, steepest ground plane a pose may stand on

  static PlannerOptions LoadFile(const std::string& path);
  static PlannerOptions FromConfig(const Config& planner_section);
  /// @throws InputError naming the bad field.
  void Validate() const;
};

enum class PlanStatus { kSuccess, kInvalidStart, kInvalidGoal, kNoPath };
const char* PlanStatusName(PlanStatus status);

struct PlannedEdge {
  float time{0}, energy{0}, risk{0};  ///< normalised time and energy, risk
  float cost{0};
};

struct PlanStats {
  int vertices{0};
  std::int64_t edges{0};  ///< directed edges
  std::int64_t queried{
      0};                  ///< of them, asked of the cost (a warm Replan keeps the others' answers)
  std::int64_t pruned{0};  ///< removed by the risk threshold
  std::int64_t samples{0};
  /// What ended sampling: a limit ("vertices", "edges", "samples", "time":
  /// max_vertices, max_edges, draws_per_vertex or max_samples, max_time) or "exhausted" (no cell
  /// left to draw from); "" when there was no sampling.
  std::string sampling_stop;
  double sampling_area{0};  ///< m^2 samples were drawn from (see Sampling::vertex_density)
  int vertex_target{
      0};  ///< the vertex limit on this map: vertex_density x sampling_area, within max_vertices
  double budget_s{0};  ///< s, PlannerOptions::time_budget on this map
  /// Replan: true when the query reused the previous one's work (see
  /// Planner::Replan); then `carried` vertices came over from its graph,
  /// `revalidated` of them were checked again (changed cells near them), and
  /// `changed_cells` of the map differed (new ground included).
  bool warm{false};
  int carried{0}, revalidated{0};
  std::int64_t changed_cells{0};
  double processing_s{0}, sampling_s{0}, cost_query_s{0}, search_s{0}, refine_s{0}, total_s{0};
};

struct PlanResult {
  PlanStatus status{PlanStatus::kNoPath};
  /// For invalid_start / invalid_goal, what is wrong at the query pose:
  /// "unknown cell", "collision" (torso) or "not steppable" (no ground plane
  /// or a foot off the footholds); for invalid_goal, that of the last goal.
  /// For no_path, about the farthest valid goal: "isolated start" or
  /// "isolated goal" (no vertex was sampled within edge_length of it),
  /// "pruned by risk" (a path exists through edges above risk_threshold) or
  /// "disconnected" (none at all: a wall, a drop, or too few vertices).
  std::string reason;
  std::vector<Pose3> path;
  std::vector<PlannedEdge> edges;  ///< path.size() - 1 of them
  double cost{0};                  ///< summed edge cost after refinement
  double cost_before_refinement{0};
  double max_risk{0};
  /// rad, summed |yaw change| along the path: how much the robot turns.
  double heading_change{0};
  PlanStats stats;
  /// The graph, for pictures: vertex positions and directed edges with risk.
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 2>> graph_edges;
  std::vector<float> graph_risk;
  terrain::HeightMap::Layer foothold;  ///< of the processed map
};

/// A goal this close to the start (m, and rad of yaw) is reached already:
/// the plan is the start pose alone, with no edge.
inline constexpr double kSamePoseDistance = 1e-3;
inline constexpr double kSamePoseYaw = 1e-3;
/// m per cell, the finest map the planner takes: its filters and boxes are
/// sized in cells, so a finer map costs (0.04 / resolution)^2 times the work
/// of the 4 cm maps of the paper for no gain.
inline constexpr double kMinResolution = 0.005;
/// Share of PlannerOptions::time_budget after which sampling stops (from the
/// start of the query): the cost query, the search and the refinement get the rest.
inline constexpr double kSamplingShare = 0.6;

class Workers;  // the threads that share a query's reachability checks

class Planner {
 public:
  /// @throws InputError on invalid options.
  Planner(const RobotDescription& robot, MotionCost& cost, PlannerOptions options);
  ~Planner();
  Planner(Planner&&) noexcept;

  /// One query. The map's resolution is checked first (kMinResolution, and
  /// MotionCost::CheckResolution), before any processing. A goal within kSamePoseDistance and kSamePoseYaw of the start
  /// succeeds at once with a path of one pose. Bad input (start or goal off the map, NaN, a map the cost
  /// cannot serve) throws InputError; unreachable poses give a status.
  PlanResult Plan(const terrain::HeightMap& map, const Pose2D& start, const Pose2D& goal);

  /// Exploration-path mode: plan to the farthest pose of `path` (in order)
  /// that can be reached. `reached` gets the index of the chosen pose (-1 if none).
  PlanResult PlanToFarthest(const terrain::HeightMap& map, const Pose2D& start, const std::vector<Pose2D>& path,
                            int* reached);

  /// Each edge of `path` (map frame, as a PlanResult gives it) as this
  /// planner's cost sees it on `map`, processed as a query processes it: to
  /// judge a path another cost planned. Empty for fewer than two poses.
  /// @throws InputError if the map does not suit the cost.
  std::vector<PlannedEdge> EvaluatePath(const terrain::HeightMap& map, const std::vector<Pose3>& path);

  /// Replanning on a moving, robot-centred map, as a robot replans at
  /// 0.5-1 Hz: a query as Plan, which keeps what it built (the processed
  /// map, the cost's map pass, the graph, the path) for the next Replan.
  /// When the next map has the same size and resolution and its origin moved
  /// by whole cells, less than the map's size, the query is warm: the map is
  /// processed again, but the cost's map pass is updated only where changed
  /// cells reach (MotionCost::UpdateMap); the graph's vertices and edges come
  /// over, and only vertices whose lifting or check reads a changed cell
  /// (new ground included) or one now off the map are checked again (on
  /// the sampling threads), and only edges within the cost's reach
  /// (MotionCost::InfluenceRadius) of a changed height are asked again; the
  /// previous path's poses are added as vertices (a path through them alone
  /// is not refined again); and sampling tops the graph up to its vertex
  /// target (mostly in the scrolled-in ground, which has no vertices yet).
  /// Otherwise it plans cold. A map that scrolls by other than a multiple of
  /// the cost network's feature stride gets a whole new map pass.
  /// The cost must not serve another map between two Replans (Plan, on
  /// another map, makes the next Replan cold).
  PlanResult Replan(const terrain::HeightMap& map, const Pose2D& start, const Pose2D& goal);

 private:
  struct Memory;  // what Replan keeps
  // PlanToFarthest on checked queries, on a map whose origin is 0.
  // `map` has its origin at 0; `origin` is where it was (Replan's shift).
  PlanResult PlanInMapFrame(const terrain::HeightMap& map, const Eigen::Vector2d& origin,
                            const Pose2D& start, const std::vector<Pose2D>& goals,
                            std::chrono::steady_clock::time_point query_start, bool replan,
                            int* reached);
  // Checks a query, plans it in the map frame with the origin at 0, and moves the result back.
  PlanResult PlanChecked(const terrain::HeightMap& map, const Pose2D& start,
                         const std::vector<Pose2D>& goals, bool replan, int* reached);

  RobotDescription robot_;
  MotionCost& cost_;
  PlannerOptions options_;
  std::unique_ptr<Memory> memory_;
  std::unique_ptr<Workers> workers_;  // made by the first query, kept for the next
};

}  // namespace stride::planner
