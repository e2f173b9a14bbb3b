#pragma once

// Geometric queries of a map under a rotated rectangle (a robot's torso or
// foot footprint), shared by data generation and planning.

#include <Eigen/Core>

#include "stride/terrain/height_map.h"

namespace stride::terrain {

/// A rectangle in the map plane: centre, yaw (rad) and half side lengths (m).
struct Footprint {
  Eigen::Vector2d center{Eigen::Vector2d::Zero()};
  double yaw{0.0};
  Eigen::Vector2d half_size{Eigen::Vector2d::Zero()};
};

/// What lies under a footprint: every cell whose centre is inside it (and,
/// for footprints smaller than a cell, the cell under its centre).
struct FootprintStats {
  int cells{0};        ///< cells under the footprint on the map
  int unknown{0};      ///< of them NaN, or off the map (counted once per off-map sample)
  float min_height{0};  ///< over known cells (NaN if none)
  float max_height{0};
  /// Highest known cell among those where `mask` is non-zero (NaN if none or no mask).
  float max_height_masked{0};
  int masked{0};  ///< cells where `mask` is non-zero
};

/// @param mask optional layer of the map (e.g. `steppable`).
FootprintStats SampleFootprint(const HeightMap& map, const Footprint& footprint,
                               const HeightMap::Layer* mask = nullptr);

}  // namespace stride::terrain
