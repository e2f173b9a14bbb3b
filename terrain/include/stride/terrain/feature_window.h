#pragma once

// The window of a map that the cost network's map pass reads for one start
// position (DESIGN.md, "Cost network"). One function, shared by data
// generation (which stores the window as a sample's `patch`) and by the
// planner (which reads the start's feature from the map pass), so that
// training and serving cannot disagree.
//
// The map pass is an unpadded, fully convolutional network with receptive
// field P cells and total stride s: its feature (u, v) sees the input cells
// [s*u, s*u + P) x [s*v, s*v + P) and is centred on cell s*u + (P - 1) / 2.
// A start is served by the feature whose centre is nearest to the start's
// cell (ties towards the lower index).

#include <Eigen/Core>

#include "stride/terrain/height_map.h"

namespace stride::terrain {

struct FeatureWindow {
  CellIndex feature;  ///< index (u, v) in the map pass's output grid
  CellIndex first;    ///< first map cell of the window: (s*u, s*v)
  int size{0};        ///< P
  /// True when the whole window lies on the map, i.e. the map pass computes this feature.
  bool inside{false};
};

/// The window for a start at `position` (map frame).
/// @throws InputError if patch_size < 1 or feature_stride < 1.
FeatureWindow FeatureWindowAt(const HeightMap& map, const Eigen::Vector2d& position, int patch_size,
                              int feature_stride);

/// Output grid size of the map pass over a map with `cells` cells along one axis
/// (0 when the map is smaller than the window).
int FeatureGridSize(int cells, int patch_size, int feature_stride);

/// The window's elevations minus `reference_height` (cells off the map are NaN),
/// as a row-major P x P array.
HeightMap::Layer ExtractPatch(const HeightMap& map, const FeatureWindow& window,
                              double reference_height);

}  // namespace stride::terrain
