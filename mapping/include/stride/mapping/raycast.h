#pragma once

// Rays on a height map: the first point where a ray enters the ground or the
// ceiling (paper, "Height Map Processing": the depth sensor whose points the
// mapper turns back into a map).
//
// The solids a ray can hit, in the map frame (m, z up):
//  - the ground: everything at or below the surface through the cell centres,
//    two triangles per quad of four neighbouring centres, split along the
//    (i, j)-(i+1, j+1) diagonal: the surface the physics and the planner's
//    reachability check use (planner/reachability.h). The solid covers only
//    the quads whose four corners are known; outside them (the half-cell
//    border band, beyond the map, quads with an unknown corner) there is no
//    ground and a ray passes. Where the covered area ends the solid has
//    vertical sides: a ray coming from outside below the surface hits the
//    side where it enters.
//  - the ceiling, when the map has a `ceiling` layer: over each cell square
//    with a finite value, solid from that height upward (a flat-bottomed
//    column; its top is not modelled). NaN cells are open to the sky.
// Both solids are closed: a ray that starts inside one (at or below the
// surface, at or above a ceiling underside) hits it at distance 0, at its
// origin. Touching counts as hitting: a ray that grazes a ridge exactly hits
// it.
//
// Two casters give the same answer (within float rounding, tested):
//  - Raycaster::Cast, the fast one: a max-height pyramid over the ground's
//    quads and a min-height pyramid over the ceiling's cells (each level the
//    max, or min, of 2 x 2 blocks of the finer one, built once in the
//    constructor); the ray walks the pyramid, skipping whole blocks it passes
//    above (below, for the ceiling), and tests the exact triangles only in
//    the finest quads it cannot skip;
//  - Raycaster::CastPlainDda, the peer: a plain 2-D DDA (Amanatides & Woo)
//    over every quad and cell the ray crosses, the same exact tests, no
//    skipping. For tests and `stride bench scan`.

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "stride/mapping/layers.h"  // kCeilingLayer: the layer read as the ceiling
#include "stride/terrain/height_map.h"

namespace stride::mapping {

/// What a ray hit first.
enum class HitKind : std::uint8_t { kMiss = 0, kGround = 1, kCeiling = 2 };

/// "miss", "ground", "ceiling".
const char* HitKindName(HitKind kind);

/// The first hit of a ray. Defaults mean "missed".
struct RayHit {
  HitKind kind{HitKind::kMiss};
  /// m along the ray from its origin; +inf on a miss.
  double distance{std::numeric_limits<double>::infinity()};
  /// The hit point in the map frame, m; NaN on a miss.
  Eigen::Vector3d point{Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN())};
  bool hit() const { return kind != HitKind::kMiss; }
};

/// Ray casting on one map. Copies the layers it needs (elevation, ceiling),
/// so the map may change or go away afterwards. Casts are const, noexcept and
/// allocation-free: thread-safe for concurrent casts.
class Raycaster {
 public:
  /// Builds the pyramids (O(cells)).
  explicit Raycaster(const terrain::HeightMap& map);

  /// The first hit within `max_range` of the ray from `origin` along
  /// `direction` (normalised here; it need not be unit). A zero or
  /// non-finite direction, a non-finite origin, or a max_range that is
  /// negative or NaN gives a miss. A hit at exactly max_range counts.
  RayHit Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
              double max_range) const noexcept;

  /// The same answer as Cast by a plain DDA over every crossed quad and
  /// cell, without the pyramids: the peer of tests and benchmarks.
  RayHit CastPlainDda(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                      double max_range) const noexcept;

  /// Height of the ground's surface at `xy` (the triangle over it), NaN
  /// where there is no ground (outside the quads, or an unknown corner).
  double GroundHeight(const Eigen::Vector2d& xy) const noexcept;
  /// The ceiling's underside over the cell containing `xy`, NaN where open
  /// or outside the map (or the map has no ceiling layer).
  double CeilingHeight(const Eigen::Vector2d& xy) const noexcept;
  /// True when `p` lies in the ground or the ceiling solid (a ray from it
  /// hits at distance 0).
  bool InsideSolid(const Eigen::Vector3d& p) const noexcept;

  bool has_ceiling() const { return has_ceiling_; }
  int rows() const { return rows_; }
  int cols() const { return cols_; }

  /// A max (ground) or min (ceiling) pyramid: level 0 per quad or cell,
  /// level k per 2^k x 2^k block of level 0, up to one block.
  struct Pyramid {
    std::vector<std::vector<float>> levels;
    std::vector<int> rows, cols;  ///< per level
  };

 private:
  struct GridRay;
  bool Setup(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_range,
             GridRay* ray) const noexcept;
  RayHit Finish(const GridRay& ray, double ground_t, double ceiling_t) const noexcept;

  int rows_{0}, cols_{0};
  double resolution_{1.0};
  Eigen::Vector2d origin_{0.0, 0.0};
  std::vector<float> elevation_;  ///< rows x cols, row-major
  std::vector<float> ceiling_;    ///< rows x cols, empty without a ceiling
  bool has_ceiling_{false};
  Pyramid ground_;           ///< max over each quad's four corners; -inf where a corner is unknown
  Pyramid ceiling_pyramid_;  ///< min of the cells' undersides; +inf where open
};

}  // namespace stride::mapping
