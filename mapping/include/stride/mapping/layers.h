#pragma once

// Names of the layers a sensed map carries (mapping/cloud_mapper.h writes
// them; the planner's map processing reads them). A map from the terrain
// generator has none of them but may have `ceiling`.

namespace stride::mapping {

/// 1 where at least one point fell into the cell and was kept, else 0.
inline constexpr const char* kObservedLayer = "observed";
/// Points kept in the cell.
inline constexpr const char* kCountLayer = "count";
/// Variance of the kept points' heights in the cell, m^2.
inline constexpr const char* kVarianceLayer = "variance";
/// The lowest height at which a sensor ray passed through the cell: the
/// ground there lies below it (paper, "Virtual Surfaces"); NaN where no ray
/// crossed.
inline constexpr const char* kUpperBoundLayer = "upper_bound";
/// For unobserved cells, the upper bound where it lies above the sensor that
/// cast the ray; NaN elsewhere. The planner may stand on it.
inline constexpr const char* kVirtualSurfaceLayer = "virtual_surface";
/// The underside of an overhang above the cell (m), NaN where open: the
/// terrain generator's ground truth, or what a sensed map saw of it.
inline constexpr const char* kCeilingLayer = "ceiling";

}  // namespace stride::mapping
