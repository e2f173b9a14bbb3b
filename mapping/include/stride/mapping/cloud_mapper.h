#pragma once

// The cloud-to-map step (paper, "Height Map Processing"): one or more scans,
// each a point cloud in the map frame with the sensor origin it was taken
// from, into a 2.5-D terrain::HeightMap with
//
//   elevation        per cell the highest kept point (a 2.5-D map keeps the top
//                    surface: a wall's face points give the wall's top); NaN
//                    where no kept point fell
//   observed         1 where at least one kept point fell, else 0
//   count            kept points in the cell
//   variance         population variance of their z (m^2): 0 with one point,
//                    NaN with none (one point says nothing of the spread, but
//                    0 keeps "observed" and "has a variance" the same cells)
//   upper_bound      (virtual surfaces on) the paper's "Virtual Surfaces": a
//                    ray from the sensor origin to every point (the filtered
//                    ones too: any ray runs through free space) bounds the
//                    ground of each cell it crosses before its end cell, by the
//                    lowest height at which it passes through that cell; the
//                    layer is the minimum over all rays, NaN where none crossed
//   ceiling          (ceiling_layer on) the lowest point the two filters below
//                    dropped in the cell, where it lies above the cell's kept
//                    top; NaN elsewhere: the underside of a roof, for the
//                    planner's torso check (a roof the filters take out of the
//                    ground is still an obstacle)
//   virtual_surface  (virtual surfaces on) the upper bound where a cell is
//                    unobserved and its bound lies above the height of the
//                    sensor origin of the ray that set it; NaN elsewhere. Only
//                    those are used because below sensor height the virtual
//                    surface of a cliff looks like a gentle slope (paper); the
//                    planner reads this layer.
//
// Points are filtered in two steps before they enter elevation:
//  - the rising ceiling-point filter (paper, "Ceiling Point Filter"): a point
//    is dropped when its height above the robot exceeds
//      min(max_height, offset + slope * max(d - dead_zone, 0)),
//    d its horizontal distance from the robot. "The robot" is x, y of the scan's
//    sensor origin and z of the origin minus sensor_height_above_base (0 by
//    default: the sensor is taken to sit at base height, so the threshold is
//    measured from the sensor).
//  - the overhang rule: once every ray is cast, a point more than
//    overhang.tolerance above its own cell's upper bound is the underside of an
//    overhang (a ray passed below it through that cell), not ground. Without
//    it a tunnel's ceiling beyond the filter's short reach becomes a wall of
//    spikes in a 2.5-D map. Its cost: a structure thinner than a cell that
//    rays pass beside in the same cell (a pole's rim, a step's edge that rays
//    run along) can lose that cell's top to the rule.
//
// The rays use an exact 2-D grid traversal (Amanatides & Woo) with the ray's
// height at each cell's entry and exit, clipped to the map, integer stepping
// and no allocation per ray. One thread; the result depends only on the inputs
// (and the order of the scans only through ties).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "stride/mapping/layers.h"  // the names of the layers written here
#include "stride/mapping/point_cloud.h"
#include "stride/terrain/height_map.h"

namespace stride {
class Config;
}

namespace stride::mapping {

/// Settings of the cloud-to-map step; configs/mapping.yaml holds the defaults
/// with their ranges and reasons.
struct CloudMapperOptions {
  /// m per cell of a map sized to the points, [1e-4, 10]; the planner's 4 cm.
  double resolution{0.04};
  /// Largest map (rows x cols), [1, 1e9]; 16.8 M cells (4096^2, 64 MB a
  /// layer) stops a far outlier from asking for gigabytes.
  std::int64_t max_cells{16'777'216};

  /// The rising ceiling-point filter (paper, "Ceiling Point Filter").
  struct CeilingFilter {
    bool enabled{true};
    /// m, [0, 100]; horizontal radius around the robot with the lowest threshold.
    double dead_zone{1.0};
    /// m per m, [0, 10]; the threshold's rise beyond the dead zone: 0.3 keeps
    /// a 20 deg incline out to 4 m from a sensor 0.5 m above it.
    double slope{0.3};
    /// m, [0, 10]; the threshold inside the dead zone: passes under 0.2 m
    /// above the sensor, so low ceilings close by are dropped.
    double offset{0.2};
    /// m, [0, 100]; the threshold's cap far away.
    double max_height{1.0};
    /// m, [-10, 10]; the sensor's height above the robot's base; 0: the
    /// threshold is measured from the sensor itself.
    double sensor_height_above_base{0.0};
  } ceiling_filter;

  /// Upper bounds from the rays and the virtual_surface layer (paper,
  /// "Virtual Surfaces").
  struct VirtualSurfaces {
    bool enabled{true};
  } virtual_surfaces;

  /// The overhang rule. It needs the rays: they are cast when it or the
  /// virtual surfaces are on.
  struct Overhang {
    bool enabled{true};
    /// m, [0, 10]; how far a point may lie above its cell's upper bound and
    /// still be ground (sensor noise, ground rising within one cell).
    double tolerance{0.1};
  } overhang;

  /// Write the `ceiling` layer: per cell, the lowest point either filter
  /// dropped there, where it lies above the cell's kept top (or the cell has
  /// none). What the filters take out of the ground is still an obstacle for
  /// the torso: a roof too low to pass under must not vanish from the map.
  bool ceiling_layer{true};

  /// The ceiling filter's threshold (m above the robot) at horizontal distance
  /// `d` (m) from the robot.
  double CeilingThreshold(double d) const;

  /// Reads the `mapping` section of a config (every key optional).
  /// @throws InputError on an unknown key or a value out of range.
  static CloudMapperOptions FromConfig(const Config& mapping_section);
  /// Reads a file whose top level has one key, `mapping`.
  /// @throws InputError if unreadable, malformed, or as FromConfig.
  static CloudMapperOptions LoadFile(const std::string& path);
  /// @throws InputError naming the bad field, its value and the bound.
  void Validate() const;
};

/// One scan: points in the map frame and the sensor origin they were seen
/// from (m, map frame).
struct ScanView {
  const PointCloud& cloud;
  Eigen::Vector3d origin;
};

/// A map's cells: rows along x, cols along y, centre of cell (0, 0) at origin.
struct MapGeometry {
  int rows{1};
  int cols{1};
  double resolution{0.04};
  Eigen::Vector2d origin{0.0, 0.0};
};

/// What the mapper did with the points.
struct CloudMapStats {
  std::size_t points{0};            ///< in all scans
  std::size_t ceiling_filtered{0};  ///< dropped by the ceiling filter
  std::size_t outside_map{0};       ///< kept by the filter but outside a given geometry
  std::size_t overhang_dropped{0};  ///< dropped by the overhang rule
  std::size_t kept{0};              ///< entered elevation
  std::size_t rays{0};              ///< rays cast (0 with rays off)
  std::size_t observed_cells{0};
  std::size_t bounded_cells{0};  ///< cells with an upper bound
  std::size_t virtual_cells{0};  ///< cells with a virtual surface
  std::size_t ceiling_cells{0};  ///< cells with a ceiling
};

/// The cells that hold every point the ceiling filter keeps, at
/// options.resolution: the first cell's square starts at the points' smallest
/// x and y, and the map ends less than a cell past their largest (the map's
/// extent is the cloud's, up to a cell).
/// @throws InputError if no point is kept, the map would exceed
///         options.max_cells or 32768 cells a side, or as MapPointClouds.
MapGeometry BoundingGeometry(const std::vector<ScanView>& scans, const CloudMapperOptions& options);

/// Maps `scans` into one height map (layers: see the file comment). With
/// `geometry` the map has those cells (its resolution, not options'), and
/// points outside it only cast rays; without, BoundingGeometry's.
/// @throws InputError if options or geometry are invalid, a sensor origin or
///         a point is not finite or lies beyond 1e9 m, or as BoundingGeometry.
terrain::HeightMap MapPointClouds(const std::vector<ScanView>& scans,
                                  const CloudMapperOptions& options = {},
                                  const std::optional<MapGeometry>& geometry = std::nullopt,
                                  CloudMapStats* stats = nullptr);

}  // namespace stride::mapping
