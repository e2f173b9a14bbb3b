#pragma once

// What the perceptive trot knows of the terrain (issue 13): the ground-truth
// height map, read as a perceptive policy reads its height samples, and the
// per-cell measures its foothold choice, swing and speed need. Built once
// per map (a few milliseconds for 200 x 200 cells); every query afterwards
// is a few cell reads. Read-only after construction: one instance may serve
// any number of controllers on other threads.
//
// Per cell, from the elevation alone (any map works, generated or loaded):
//  - edge: the second difference of the height along x or y exceeds
//    kEdgeCurvature (a step, a rail, a trench rim; any planar slope is not
//    an edge, however steep);
//  - clearance: the distance to the nearest edge cell centre, up to
//    kClearanceRange (feet slip off edges and shins catch on them);
//  - slope: the angle of the central-difference gradient;
//  - unknown (NaN) cells are never footholds; their height reads as NaN.

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "stride/terrain/height_map.h"

namespace stride::datagen {

class TerrainPerception {
 public:
  /// m: a height second difference above this is an edge (0.03 m is below
  /// the smallest step the generator makes, above any smooth hill's).
  static constexpr double kEdgeCurvature = 0.03;
  /// m: clearances are measured up to this distance.
  static constexpr double kClearanceRange = 0.2;

  explicit TerrainPerception(const terrain::HeightMap& map);

  /// Bilinear height, NaN off the map or on unknown cells.
  double Height(const Eigen::Vector2d& xy) const;
  /// The highest cell within `radius` m of `xy` (cells whose centre lies
  /// within radius + half a cell), NaN if none is known.
  double MaxHeight(const Eigen::Vector2d& xy, double radius) const;
  /// m to the nearest edge, kClearanceRange when none is nearer; 0 off the
  /// map or on unknown cells.
  double Clearance(const Eigen::Vector2d& xy) const;
  /// rad, the ground's slope at the cell of `xy`; NaN off the map.
  double Slope(const Eigen::Vector2d& xy) const;
  /// The ground's upward unit normal at the cell of `xy` (+z off the map).
  Eigen::Vector3d Normal(const Eigen::Vector2d& xy) const;

  /// How a foothold is judged.
  struct FootholdRule {
    double search_radius{0.22};  ///< m around the nominal foothold
    double min_clearance{0.06};  ///< m from the nearest edge (foot radius and a margin)
    double good_clearance{0.12};  ///< m; closer than this costs, linearly more
    double max_slope{0.7};       ///< rad; steeper cells are not footholds (40 deg)
    double max_rise{0.32};       ///< m above the lift-off ground a foothold may lie
    double max_drop{0.35};       ///< m below it (deeper is a hole: a trench floor)
    double distance_scale{0.08};  ///< m; cost (distance / this)^2 from the nominal spot
    /// The leg's shin side: the ground at foothold + shin (world, m) may lie
    /// at most shin_rise above the foothold (a knee that points forward
    /// stands clear of a step's face). Zero: no such check.
    Eigen::Vector2d shin{Eigen::Vector2d::Zero()};
    double shin_rise{0.08};
    /// The direction of travel (world, unit; zero: none). A spot behind the
    /// nominal one and more than 5 cm below the ground 0.15 m ahead of it (a
    /// step up) costs as if it lay behind_weight times farther: the foot
    /// steps up rather than staying at the step's foot, where the hip passing
    /// over the edge folds the leg and a knee that points forward meets the
    /// riser.
    Eigen::Vector2d travel{Eigen::Vector2d::Zero()};
    double behind_weight{5.0};
  };
  struct Foothold {
    Eigen::Vector2d xy{Eigen::Vector2d::Zero()};
    double z{0.0};  ///< ground height there, m
    double cost{0.0};
    bool acceptable{false};  ///< false: no acceptable cell within reach; xy is the nominal spot
  };
  /// The best acceptable cell centre within the rule's search radius of
  /// `nominal` and within `max_offset` of `centre` (the leg's workspace), the
  /// one nearest to the nominal spot among equals; `ground` is the lift-off
  /// ground height the rise and drop limits refer to. `previous` (if any)
  /// keeps its place unless another cell is clearly better (no dithering).
  Foothold SelectFoothold(const Eigen::Vector2d& nominal, double ground,
                          const Eigen::Vector2d& centre, double max_offset,
                          const FootholdRule& rule,
                          const std::optional<Eigen::Vector2d>& previous = std::nullopt) const;

  /// Whether a foot at `xy` with ground `ground` under its lift-off would
  /// stand on acceptable ground by `rule`, and the cost there.
  bool Acceptable(const Eigen::Vector2d& xy, double ground, const FootholdRule& rule,
                  double* cost = nullptr) const;

  /// m, how far the ground rises above `ground` along the segment from `xy`
  /// to `xy` + `ahead` · `direction` (unit), sampled every half cell; 0
  /// where it does not rise or is unknown.
  double RiseAhead(const Eigen::Vector2d& xy, double ground, const Eigen::Vector2d& direction,
                   double ahead) const;

  /// How hard the ground is in the box `ahead` m long and 2 * `half_width`
  /// m wide ahead of `xy` along `heading` (rad): 0 for even ground, 1 for
  /// ground full of edges, height changes of 0.3 m or slopes of 0.6 rad.
  double Hardness(const Eigen::Vector2d& xy, double heading, double ground, double ahead,
                  double half_width) const;

  const terrain::HeightMap& map() const { return map_; }

 private:
  bool Cell(const Eigen::Vector2d& xy, int* i, int* j) const;

  const terrain::HeightMap& map_;
  terrain::HeightMap::Layer clearance_;  // m
  terrain::HeightMap::Layer slope_;      // rad, NaN on unknown cells
  terrain::HeightMap::Layer gx_, gy_;    // height gradient
};

}  // namespace stride::datagen
