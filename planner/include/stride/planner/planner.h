#pragma once

// ArtPlanner's graph planner (paper, "Method"): map processing, lazy
// sampling of reachability-checked poses with an inverse-density bias, one
// batched cost query for every directed edge, risk pruning, A*, and a Ceres
// refinement that lowers the path cost while every pose stays valid.

#include <array>
#include <cstdint>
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
    int max_vertices{10000};   ///< stop at this many valid vertices (paper: N)
    int max_edges{50000};      ///< ... or this many directed edges (M)
    double max_time{2.0};      ///< s ... or after this long (T)
    int max_samples{200000};   ///< hard cap on draws (maps with almost no valid pose)
    double edge_length{0.5};   ///< m, longest edge
    int neighbours{12};        ///< k nearest within edge_length
    double density_sigma{0.49};  ///< m, Gaussian of the inverse-density bias
    double unknown_share{0.1};   ///< cap on the share of samples drawn in unknown cells
    std::uint64_t seed{0};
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
  std::int64_t edges{0};   ///< directed edges queried
  std::int64_t pruned{0};  ///< removed by the risk threshold
  std::int64_t samples{0};
  /// What ended sampling: a limit ("vertices", "edges", "samples", "time":
  /// max_vertices, max_edges, max_samples, max_time) or "exhausted" (no cell
  /// left to draw from); "" when there was no sampling.
  std::string sampling_stop;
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

class Planner {
 public:
  /// @throws InputError on invalid options.
  Planner(const RobotDescription& robot, MotionCost& cost, PlannerOptions options);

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

 private:
  // PlanToFarthest on checked queries, on a map whose origin is 0.
  PlanResult PlanInMapFrame(const terrain::HeightMap& map, const Pose2D& start, const std::vector<Pose2D>& goals,
                            int* reached);

  RobotDescription robot_;
  MotionCost& cost_;
  PlannerOptions options_;
};

}  // namespace stride::planner
