// The cloud-to-map step (mapping/cloud_mapper.h) against analytic cases and
// brute force, and `stride map from-cloud` / `stride bench from-cloud` through
// the built program.

#include "stride/mapping/cloud_mapper.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "stride/core/config.h"
#include "stride/core/random.h"
#include "stride/terrain/map_io.h"
#include "test_util.h"

namespace stride::mapping {
namespace {

namespace fs = std::filesystem;
using stride::testing::ErrorOf;
using stride::testing::RunStride;
using terrain::HeightMap;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

CloudMapperOptions NoFilters() {
  CloudMapperOptions o;
  o.ceiling_filter.enabled = false;
  o.overhang.enabled = false;
  return o;
}

// Points every `step` from (x0, y0) to at most (x1, y1), moved by a few
// millimetres so that on a grid of cell centres at multiples of the step they
// lie off the cell borders; height z(x, y) of the unmoved point.
template <typename Height>
void AddGrid(PointCloud* cloud, double x0, double x1, double y0, double y1, double step, Height z) {
  const int nx = static_cast<int>(std::floor((x1 - x0) / step + 1e-6));
  const int ny = static_cast<int>(std::floor((y1 - y0) / step + 1e-6));
  for (int a = 0; a <= nx; ++a)
    for (int b = 0; b <= ny; ++b) {
      const double x = x0 + a * step, y = y0 + b * step;
      cloud->points.emplace_back(static_cast<float>(x + 0.0013), static_cast<float>(y + 0.0017),
                                 static_cast<float>(z(x, y)));
    }
}

// Cells of `res` centred on multiples of it, covering [x0, x1] x [y0, y1]: the
// points of AddGrid (at multiples of res) fall near cell centres. (A map sized
// to the points starts at a point's border, so a grid of points at the cell
// size would lie on the borders.)
MapGeometry Around(double x0, double x1, double y0, double y1, double res = 0.04) {
  const double ox = std::floor(x0 / res) * res, oy = std::floor(y0 / res) * res;
  return {static_cast<int>(std::ceil((x1 - ox) / res)) + 1,
          static_cast<int>(std::ceil((y1 - oy) / res)) + 1,
          res,
          {ox, oy}};
}

// The exact upper bounds by brute force, without a grid traversal: for every
// ray and every cell of the map, the part of the ray inside the cell's square
// (Liang-Barsky clipping) and the ray's lower height at its two ends.
std::vector<float> BoundsByClipping(const MapGeometry& g, const std::vector<ScanView>& scans) {
  const HeightMap map(g.rows, g.cols, g.resolution, g.origin);
  std::vector<float> upper(static_cast<std::size_t>(g.rows) * g.cols, kNaN);
  const double h = 0.5 * g.resolution;
  for (const ScanView& scan : scans)
    for (const Eigen::Vector3f& q : scan.cloud.points) {
      const Eigen::Vector3d a = scan.origin, b = q.cast<double>(), d = b - a;
      const terrain::CellIndex end = map.CellAt(b.head<2>());
      for (int i = 0; i < g.rows; ++i)
        for (int j = 0; j < g.cols; ++j) {
          if (terrain::CellIndex{i, j} == end) continue;
          const Eigen::Vector2d c = map.CellCenter({i, j});
          double t0 = 0, t1 = 1;
          bool hit = true;
          for (int axis = 0; axis < 2 && hit; ++axis) {
            const double lo = c[axis] - h, hi = c[axis] + h;
            if (d[axis] == 0) {
              hit = a[axis] >= lo && a[axis] < hi;
              continue;
            }
            double ta = (lo - a[axis]) / d[axis], tb = (hi - a[axis]) / d[axis];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
          }
          if (!hit || !(t0 < t1)) continue;
          const float z = static_cast<float>(std::min(a.z() + t0 * d.z(), a.z() + t1 * d.z()));
          float& u = upper[static_cast<std::size_t>(i) * g.cols + j];
          if (std::isnan(u) || z < u) u = z;
        }
    }
  return upper;
}

// Upper bounds by sampling every ray every `step` cells.
std::vector<float> BoundsBySampling(const MapGeometry& g, const std::vector<ScanView>& scans,
                                    double step) {
  const HeightMap map(g.rows, g.cols, g.resolution, g.origin);
  std::vector<float> upper(static_cast<std::size_t>(g.rows) * g.cols, kNaN);
  for (const ScanView& scan : scans)
    for (const Eigen::Vector3f& q : scan.cloud.points) {
      const Eigen::Vector3d a = scan.origin, b = q.cast<double>();
      const terrain::CellIndex end = map.CellAt(b.head<2>());
      const int n = static_cast<int>(std::ceil((b - a).head<2>().norm() / (step * g.resolution)));
      for (int k = 0; k <= n; ++k) {
        const Eigen::Vector3d s = a + (b - a) * (n ? double(k) / n : 0.0);
        const terrain::CellIndex c = map.CellAt(s.head<2>());
        if (c == end) break;
        if (!map.IsInside(c)) continue;
        float& u = upper[static_cast<std::size_t>(c.i) * g.cols + c.j];
        if (std::isnan(u) || s.z() < u) u = static_cast<float>(s.z());
      }
    }
  return upper;
}

bool SameBits(const HeightMap::Layer& a, const HeightMap::Layer& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0;
}

TEST(CloudMapperOptions, DefaultsValidateAndTheShippedConfigHoldsThem) {
  const CloudMapperOptions d;
  EXPECT_NO_THROW(d.Validate());
  EXPECT_TRUE(d.ceiling_filter.enabled && d.virtual_surfaces.enabled && d.overhang.enabled);
  const CloudMapperOptions f =
      CloudMapperOptions::LoadFile(std::string(STRIDE_SOURCE_DIR) + "/configs/mapping.yaml");
  EXPECT_EQ(f.resolution, d.resolution);
  EXPECT_EQ(f.max_cells, d.max_cells);
  EXPECT_EQ(f.ceiling_filter.dead_zone, 1.0);
  EXPECT_EQ(f.ceiling_filter.slope, 0.3);
  EXPECT_EQ(f.ceiling_filter.offset, 0.2);
  EXPECT_EQ(f.ceiling_filter.max_height, 1.0);
  EXPECT_EQ(f.ceiling_filter.sensor_height_above_base, 0.0);
  EXPECT_EQ(f.overhang.tolerance, 0.1);
  EXPECT_TRUE(f.ceiling_filter.enabled && f.virtual_surfaces.enabled && f.overhang.enabled);
}

TEST(CloudMapperOptions, BadValuesAndUnknownKeysAreNamed) {
  CloudMapperOptions o;
  o.ceiling_filter.slope = -1;
  EXPECT_NE(ErrorOf([&] {
              o.Validate();
            }).find("mapping.ceiling_filter.slope: expected a number in [0, 10], got -1"),
            std::string::npos);
  o = {};
  o.resolution = 0;
  EXPECT_NE(ErrorOf([&] {
              o.Validate();
            }).find("mapping.resolution: expected a number in [0.0001, 10], got 0"),
            std::string::npos);
  o = {};
  o.overhang.tolerance = std::nan("");
  EXPECT_NE(ErrorOf([&] { o.Validate(); }).find("mapping.overhang.tolerance"), std::string::npos);
  const auto load = [](const std::string& yaml) {
    return ErrorOf([&] {
      CloudMapperOptions::FromConfig(Config::FromString(yaml, "m.yaml").Child("mapping"));
    });
  };
  EXPECT_NE(load("mapping:\n  ceiling_filter:\n    slop: 0.2\n").find("slop"), std::string::npos);
  EXPECT_NE(load("mapping:\n  overhang:\n    tolerance: -1\n").find("overhang.tolerance"),
            std::string::npos);
  EXPECT_NE(load("mapping:\n  resolutoin: 0.1\n").find("resolutoin"), std::string::npos);
  EXPECT_EQ(load("mapping:\n  virtual_surfaces:\n    enabled: false\n"), "(no error)");
}

TEST(CloudMapperOptions, CeilingThresholdRisesFromTheDeadZoneToItsCap) {
  const CloudMapperOptions o;
  EXPECT_DOUBLE_EQ(o.CeilingThreshold(0.0), 0.2);
  EXPECT_DOUBLE_EQ(o.CeilingThreshold(1.0), 0.2);
  EXPECT_DOUBLE_EQ(o.CeilingThreshold(2.0), 0.5);
  EXPECT_DOUBLE_EQ(o.CeilingThreshold(3.0), 0.8);
  EXPECT_DOUBLE_EQ(o.CeilingThreshold(10.0), 1.0);
}

// Points along +x on the floor (z = 0), the sensor 0.5 m up at x = 0, rays
// along the centre line of one row of cells: each cell's bound is the height
// of the lowest ray where it leaves the cell, h (1 - x_exit / x_point), over
// the points beyond the cell.
TEST(CloudMapper, FlatFloorAlongOneRowMatchesTheAnalyticRayHeights) {
  PointCloud cloud;
  for (int k = 1; k <= 20; ++k) cloud.points.emplace_back(0.1f * k + 0.013f, 0.0f, 0.0f);
  const double h = 0.5, res = 0.04;
  const MapGeometry g{60, 5, res, {0.0, -0.08}};  // row j = 2 has its centre at y = 0
  CloudMapStats stats;
  const HeightMap map = MapPointClouds({{cloud, {0.0, 0.0, h}}}, CloudMapperOptions{}, g, &stats);
  EXPECT_EQ(stats.kept, 20u);
  EXPECT_EQ(stats.ceiling_filtered + stats.overhang_dropped, 0u);
  const auto& ub = map.layer(kUpperBoundLayer);
  for (int i = 0; i < g.rows; ++i) {
    double expected = std::nan("");
    for (const auto& p : cloud.points) {
      const int cell = static_cast<int>(std::floor(p.x() / res + 0.5));
      if (cell > i) {
        expected = h * (1.0 - (i + 0.5) * res / p.x());
        break;  // the nearest point beyond the cell gives the lowest ray
      }
    }
    if (std::isnan(expected))
      EXPECT_TRUE(std::isnan(ub(i, 2))) << i;
    else
      EXPECT_NEAR(ub(i, 2), expected, 1e-6) << i;
    for (int j : {0, 1, 3, 4}) EXPECT_TRUE(std::isnan(ub(i, j))) << i << "," << j;
  }
  int observed = 0;
  for (int i = 0; i < g.rows; ++i)
    for (int j = 0; j < g.cols; ++j) {
      const bool has = map.layer(kObservedLayer)(i, j) == 1.0f;
      observed += has;
      if (has) {
        EXPECT_EQ(map.elevation()(i, j), 0.0f);
        EXPECT_EQ(map.layer(kCountLayer)(i, j), 1.0f);
        EXPECT_EQ(map.layer(kVarianceLayer)(i, j), 0.0f);  // one point: 0, documented
      } else {
        EXPECT_TRUE(std::isnan(map.elevation()(i, j)));
        EXPECT_TRUE(std::isnan(map.layer(kVarianceLayer)(i, j)));
      }
      // The floor is below the sensor: no virtual surface anywhere.
      EXPECT_TRUE(std::isnan(map.layer(kVirtualSurfaceLayer)(i, j)));
    }
  EXPECT_EQ(observed, 20);
}

// Many rays in every direction, points and sensor origins inside and outside
// the map: the traversal's bounds equal brute-force clipping of every ray
// against every cell, and lie at or below bounds sampled along the rays.
TEST(CloudMapper, UpperBoundsEqualBruteForceOnARandomCloud) {
  RandomStream rng(5);
  PointCloud a, b;
  for (int k = 0; k < 1500; ++k) {
    a.points.push_back(
        Eigen::Vector3d{rng.Uniform(-1.5, 3.5), rng.Uniform(-1.5, 3.0), rng.Uniform(-1.0, 1.5)}
            .cast<float>());
    b.points.push_back(
        Eigen::Vector3d{rng.Uniform(-1.5, 3.5), rng.Uniform(-1.5, 3.0), rng.Uniform(-1.0, 1.5)}
            .cast<float>());
  }
  // Axis-aligned and diagonal rays too.
  a.points.emplace_back(2.0f, 0.7f, 0.0f);
  a.points.emplace_back(0.3f, 2.5f, 0.0f);
  a.points.emplace_back(1.3f, 1.7f, 0.2f);
  const std::vector<ScanView> both = {{a, {0.31, 0.7, 0.6}}, {b, {-1.0, 3.2, 1.0}}};  // b: outside
  const MapGeometry g{50, 40, 0.05, {-0.2, -0.1}};
  // Two scans from different heights, and one alone (the mapper then need
  // not record which sensor height set a bound).
  for (const auto& scans : {both, std::vector<ScanView>{both[0]}}) {
    CloudMapStats stats;
    const HeightMap map = MapPointClouds(scans, NoFilters(), g, &stats);
    EXPECT_EQ(stats.rays, scans.size() == 2 ? 3003u : 1503u);
    EXPECT_GT(stats.outside_map, 500u * scans.size());
    const auto& ub = map.layer(kUpperBoundLayer);
    const std::vector<float> clipped = BoundsByClipping(g, scans);
    const std::vector<float> sampled = BoundsBySampling(g, scans, 1.0 / 64);
    int bounded = 0, mismatches = 0;
    for (std::size_t c = 0; c < clipped.size(); ++c) {
      const float e = ub.data()[c];
      if (std::isnan(clipped[c]) || std::isnan(e)) {
        mismatches += std::isnan(clipped[c]) != std::isnan(e);
      } else {
        ++bounded;
        mismatches += std::abs(e - clipped[c]) > 1e-5f;
      }
      if (!std::isnan(sampled[c])) {
        ASSERT_FALSE(std::isnan(e)) << c;
        EXPECT_LE(e, sampled[c] + 1e-5f) << c;
      }
    }
    EXPECT_EQ(mismatches, 0) << scans.size() << " scan(s)";
    EXPECT_GT(bounded, 1000) << scans.size() << " scan(s)";
  }
}

TEST(CloudMapper, WallFacePointsGiveTheWallsTop) {
  PointCloud cloud;
  AddGrid(&cloud, 0.2, 1.8, -0.4, 0.4, 0.04, [](double, double) { return 0.0; });
  for (int k = 0; k <= 40; ++k)  // a wall's face at x = 2.0, 0.8 m high
    for (int b = 0; b <= 20; ++b)
      cloud.points.emplace_back(2.0013f, -0.4 + 0.04 * b + 0.0017, 0.02 * k);
  CloudMapperOptions o;
  o.ceiling_filter.enabled = false;  // 0.8 m is above the sensor near the robot
  const HeightMap map = MapPointClouds({{cloud, {0, 0, 0.5}}}, o, Around(-0.1, 2.2, -0.5, 0.5));
  const terrain::CellIndex wall = map.CellAt({2.0013, 0.0017});
  EXPECT_NEAR(map.At(wall), 0.8, 1e-6);
  EXPECT_EQ(map.layer(kCountLayer)(wall.i, wall.j), 41.0f);
  // Population variance of 41 evenly spaced heights 0 .. 0.8: (0.02^2) (41^2 - 1) / 12.
  EXPECT_NEAR(map.layer(kVarianceLayer)(wall.i, wall.j), 0.0004 * (41 * 41 - 1) / 12.0, 1e-6);
}

TEST(CloudMapper, CeilingFilterKeepsATwentyDegreeIncline) {
  PointCloud cloud;
  const double slope = std::tan(20.0 * std::numbers::pi / 180);
  AddGrid(&cloud, 0.2, 3.88, -0.5, 0.5, 0.04, [&](double x, double) { return slope * x; });
  CloudMapStats stats;
  const HeightMap map =
      MapPointClouds({{cloud, {0, 0, 0.5}}}, CloudMapperOptions{}, std::nullopt, &stats);
  EXPECT_EQ(stats.ceiling_filtered, 0u);
  EXPECT_EQ(stats.overhang_dropped, 0u);
  EXPECT_EQ(stats.kept, cloud.size());
  // The farthest incline rises 0.92 m above the sensor: a fixed threshold
  // at the dead zone's 0.2 m would have dropped it.
  EXPECT_NEAR(map.ElevationRange().second, slope * 3.88, 1e-6);
}

PointCloud Tunnel() {
  // Floor z = 0 out to 8 m, a ceiling 1 m up (0.5 m above the sensor) from
  // 0.3 m to 6 m, 2 m wide.
  PointCloud cloud;
  AddGrid(&cloud, 0.2, 8.0, -1.0, 1.0, 0.04, [](double, double) { return 0.0; });
  AddGrid(&cloud, 0.3, 6.0, -1.0, 1.0, 0.04, [](double, double) { return 1.0; });
  return cloud;
}

TEST(CloudMapper, CeilingFilterDropsATunnelCeilingNearTheRobot) {
  const PointCloud cloud = Tunnel();
  CloudMapperOptions o;
  o.overhang.enabled = false;  // the filter alone
  CloudMapStats stats;
  const HeightMap map =
      MapPointClouds({{cloud, {0, 0, 0.5}}}, o, Around(-0.2, 8.2, -1.2, 1.2), &stats);
  std::size_t near = 0;  // ceiling points where 0.5 m exceeds the threshold: d < 2 m
  for (const auto& p : cloud.points) near += p.z() == 1.0f && std::hypot(p.x(), p.y()) < 2.0;
  EXPECT_EQ(stats.ceiling_filtered, near);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d c = map.CellCenter({i, j});
      if (c.norm() < 1.9 && c.x() > 0.3 && std::abs(c.y()) < 0.9) {
        EXPECT_EQ(map.At({i, j}), 0.0f) << c.transpose();
      }
    }
  // Beyond the filter's reach the ceiling is the top surface: a wall of spikes.
  EXPECT_EQ(map.At(map.CellAt({4.0, 0.0})), 1.0f);
}

TEST(CloudMapper, OverhangRuleRemovesATunnelCeilingFarFromTheRobot) {
  const PointCloud cloud = Tunnel();
  CloudMapStats stats;
  const HeightMap map = MapPointClouds({{cloud, {0, 0, 0.5}}}, CloudMapperOptions{},
                                       Around(-0.2, 8.2, -1.2, 1.2), &stats);
  EXPECT_GT(stats.overhang_dropped, 4000u);
  int cells = 0;
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d c = map.CellCenter({i, j});
      if (c.x() < 2.2 || c.x() > 5.5 || std::abs(c.y()) > 0.8) continue;
      ++cells;
      EXPECT_EQ(map.At({i, j}), 0.0f) << c.transpose();
    }
  EXPECT_GT(cells, 3000);
}

TEST(CloudMapper, WhatTheFiltersDropIsTheCeilingLayer) {
  const PointCloud cloud = Tunnel();
  const HeightMap map =
      MapPointClouds({{cloud, {0, 0, 0.5}}}, CloudMapperOptions{}, Around(-0.2, 8.2, -1.2, 1.2));
  ASSERT_TRUE(map.HasLayer(kCeilingLayer));
  const auto& ceiling = map.layer(kCeilingLayer);
  int roofed = 0;
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d c = map.CellCenter({i, j});
      const bool under_roof = c.x() > 0.35 && c.x() < 5.95 && std::abs(c.y()) < 0.95;
      const bool open = c.x() > 6.05 || c.x() < 0.25 || std::abs(c.y()) > 1.05;
      // Near the robot (filtered) and far from it (overhang rule) alike.
      if (under_roof) {
        EXPECT_EQ(ceiling(i, j), 1.0f) << c.transpose();
        roofed += ceiling(i, j) == 1.0f;
      }
      if (open) {
        EXPECT_TRUE(std::isnan(ceiling(i, j))) << c.transpose();
      }
    }
  EXPECT_GT(roofed, 6000);  // 140 x 47 cells
  // A wall's face 1 m from one sensor (which filters its top) and 4 m from
  // another (which keeps it): the filtered points lie below the kept top and
  // hang over nothing, so the cell has no ceiling.
  PointCloud wall;
  for (int k = 0; k <= 40; ++k)
    for (int b = 0; b <= 20; ++b)
      wall.points.emplace_back(1.0013f, -0.4 + 0.04 * b + 0.0017, 0.02 * k);
  const auto bounds = Around(-3.1, 2.2, -0.5, 0.5);
  const HeightMap near = MapPointClouds({{wall, {0, 0, 0.5}}}, CloudMapperOptions{}, bounds);
  const terrain::CellIndex f = near.CellAt({1.0013, 0.0017});
  EXPECT_NEAR(near.At(f), 0.7, 1e-6);  // the filter took the face above 0.7 m ...
  EXPECT_NEAR(near.layer(kCeilingLayer)(f.i, f.j), 0.72, 1e-6);  // ... which hangs over it
  const HeightMap both =
      MapPointClouds({{wall, {0, 0, 0.5}}, {wall, {-3, 0, 0.5}}}, CloudMapperOptions{}, bounds);
  EXPECT_NEAR(both.At(f), 0.8, 1e-6);
  EXPECT_TRUE(std::isnan(both.layer(kCeilingLayer)(f.i, f.j)));
  CloudMapperOptions off;
  off.ceiling_layer = false;
  EXPECT_FALSE(MapPointClouds({{cloud, {0, 0, 0.5}}}, off, Around(-0.2, 8.2, -1.2, 1.2))
                   .HasLayer(kCeilingLayer));
}

// A cliff (a plateau, then ground 2 m lower, seen again from 10 m): the rays
// over the edge bound the hidden cells below the sensor: no virtual surface.
// An incline going up, seen in sparse rows: the rays to the upper rows bound
// the cells between them above the sensor: virtual surfaces, above the ground.
TEST(CloudMapper, VirtualSurfacesOnlyAboveSensorHeight) {
  PointCloud cliff;
  AddGrid(&cliff, 0.2, 2.0, -0.5, 0.5, 0.04, [](double, double) { return 0.0; });
  AddGrid(&cliff, 10.2, 12.0, -3.0, 3.0, 0.04, [](double, double) { return -2.0; });
  CloudMapStats stats;
  const MapGeometry g = Around(-0.2, 12.2, -3.2, 3.2);
  HeightMap map = MapPointClouds({{cliff, {0, 0, 0.5}}}, CloudMapperOptions{}, g, &stats);
  EXPECT_EQ(stats.virtual_cells, 0u);
  int hidden = 0;
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d c = map.CellCenter({i, j});
      if (c.x() < 2.2 || c.x() > 9.8 || std::abs(c.y()) > 0.4) continue;
      ++hidden;
      const float ub = map.layer(kUpperBoundLayer)(i, j);
      ASSERT_FALSE(std::isnan(ub)) << c.transpose();
      EXPECT_LT(ub, 0.5f);
      EXPECT_GE(ub, -2.0f);
      EXPECT_EQ(map.layer(kObservedLayer)(i, j), 0.0f);
      EXPECT_TRUE(std::isnan(map.layer(kVirtualSurfaceLayer)(i, j)));
    }
  EXPECT_GT(hidden, 1000);

  const double slope = std::tan(30.0 * std::numbers::pi / 180);
  const auto ground = [&](double x) { return x < 2.0 ? 0.0 : (x - 2.0) * slope; };
  PointCloud incline;
  AddGrid(&incline, 0.2, 2.0, -0.5, 0.5, 0.04, [](double, double) { return 0.0; });
  for (int m = 0; m < 8; ++m) {  // rows about 0.5 m apart, at multiples of the cell size
    const double row = 0.04 * std::round((2.52 + 0.5 * m) / 0.04);
    AddGrid(&incline, row, row, -0.5, 0.5, 0.04,
            [&](double x, double) { return ground(x + 0.0013); });
  }
  map = MapPointClouds({{incline, {0, 0, 0.5}}}, CloudMapperOptions{}, g, &stats);
  EXPECT_GT(stats.virtual_cells, 0u);
  int between = 0;
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Eigen::Vector2d c = map.CellCenter({i, j});
      const float vs = map.layer(kVirtualSurfaceLayer)(i, j);
      if (map.layer(kObservedLayer)(i, j) == 1.0f) {
        EXPECT_TRUE(std::isnan(vs));
      }
      if (!std::isnan(vs)) {
        EXPECT_GT(vs, 0.5f);                                          // above the sensor
        EXPECT_GE(vs, ground(c.x() - 0.02) - 1e-4) << c.transpose();  // an upper bound
      }
      if (c.x() < 3.2 || c.x() > 5.8 || std::abs(c.y()) > 0.2 ||
          map.layer(kObservedLayer)(i, j) == 1.0f)
        continue;
      ++between;
      ASSERT_FALSE(std::isnan(vs)) << c.transpose();
      EXPECT_LE(vs, ground(c.x()) + 0.5) << c.transpose();
    }
  EXPECT_GT(between, 300);
}

// Scans from two heights along one row: a ray rising from a sensor 0.5 m up
// and one falling from 3 m. Near the start the low sensor's ray sets the
// bounds, above its 0.5 m: virtual surfaces. Near the end the high sensor's
// ray sets them, 0.8 to 1.4 m: above the low sensor but below its own, so
// none, whichever scan comes first.
TEST(CloudMapper, VirtualSurfaceIsJudgedByTheSensorThatSetTheBound) {
  PointCloud rising, falling;
  rising.points = {{2.013f, 0.0f, 1.5f}};
  falling.points = {{2.013f, 0.0f, 0.8f}};
  const MapGeometry g{60, 3, 0.04, {0.0, -0.04}};  // row j = 1 has its centre at y = 0
  const ScanView low{rising, {0, 0, 0.5}}, high{falling, {0, 0, 3.0}};
  for (const auto& scans : {std::vector<ScanView>{low, high}, std::vector<ScanView>{high, low}}) {
    const HeightMap map = MapPointClouds(scans, NoFilters(), g);
    const auto& ub = map.layer(kUpperBoundLayer);
    const auto& vs = map.layer(kVirtualSurfaceLayer);
    for (int i = 0; i < g.rows; ++i) {
      const double x = map.CellCenter({i, 1}).x();
      if (x >= 0.1 && x <= 1.2) {
        const double entry = x - 0.02;  // the rising ray is lowest where it enters
        EXPECT_NEAR(vs(i, 1), 0.5 + entry / 2.013, 1e-5) << x;
      }
      if (x >= 1.7 && x <= 1.95) {
        const double exit = x + 0.02;  // the falling ray is lowest where it leaves
        EXPECT_NEAR(ub(i, 1), 3.0 - 2.2 * exit / 2.013, 1e-5) << x;
        EXPECT_TRUE(std::isnan(vs(i, 1))) << x;
      }
    }
  }
}

TEST(CloudMapper, SameInputSameBytes) {
  const PointCloud cloud = Tunnel();
  const HeightMap a = MapPointClouds({{cloud, {0.1, 0.2, 0.5}}});
  const HeightMap b = MapPointClouds({{cloud, {0.1, 0.2, 0.5}}});
  ASSERT_EQ(a.LayerNames(), b.LayerNames());
  EXPECT_TRUE(SameBits(a.elevation(), b.elevation()));
  for (const auto& name : a.LayerNames())
    EXPECT_TRUE(SameBits(a.layer(name), b.layer(name))) << name;
}

// Two scans into one map: elevation the higher, counts the sum, bounds the
// lower of the two single-scan maps; each scan's ceiling filter measured from
// its own origin.
TEST(CloudMapper, MultipleScansCombine) {
  PointCloud a, b;
  AddGrid(&a, 0.2, 3.0, -1.0, 1.0, 0.04,
          [](double x, double y) { return 0.05 * std::sin(3 * x) * std::cos(2 * y) + 0.01; });
  AddGrid(&b, 1.5, 5.0, -1.0, 1.0, 0.04,
          [](double x, double y) { return 0.05 * std::sin(3 * x) * std::cos(2 * y); });
  a.points.emplace_back(4.52f, 0.32f,
                        0.45f);               // 0.05 m below a's sensor, 4.5 m away: a keeps it ...
  b.points.emplace_back(4.2f, 0.32f, 0.85f);  // ... 0.35 m above b's sensor, 0.2 m away: b drops it
  CloudMapperOptions o;
  o.overhang.enabled = false;  // the rule couples the scans; see below
  const MapGeometry g{140, 60, 0.04, {-0.2, -1.2}};
  const Eigen::Vector3d oa(0, 0, 0.5), ob(4.0, 0.3, 0.5);
  CloudMapStats sa, sb, sab;
  const HeightMap ma = MapPointClouds({{a, oa}}, o, g, &sa);
  const HeightMap mb = MapPointClouds({{b, ob}}, o, g, &sb);
  const HeightMap mab = MapPointClouds({{a, oa}, {b, ob}}, o, g, &sab);
  EXPECT_EQ(sa.ceiling_filtered, 0u);
  EXPECT_EQ(sb.ceiling_filtered, 1u);
  EXPECT_EQ(sab.ceiling_filtered, 1u);
  EXPECT_EQ(sab.kept, sa.kept + sb.kept);
  const auto nan_max = [](float x, float y) {
    return std::isnan(x) ? y : std::isnan(y) ? x : std::max(x, y);
  };
  const auto nan_min = [](float x, float y) {
    return std::isnan(x) ? y : std::isnan(y) ? x : std::min(x, y);
  };
  int overlap = 0;
  for (int i = 0; i < g.rows; ++i)
    for (int j = 0; j < g.cols; ++j) {
      const float ea = ma.elevation()(i, j), eb = mb.elevation()(i, j), e = mab.elevation()(i, j);
      overlap += !std::isnan(ea) && !std::isnan(eb);
      if (std::isnan(ea) && std::isnan(eb))
        EXPECT_TRUE(std::isnan(e));
      else
        EXPECT_EQ(e, nan_max(ea, eb));
      EXPECT_EQ(mab.layer(kCountLayer)(i, j),
                ma.layer(kCountLayer)(i, j) + mb.layer(kCountLayer)(i, j));
      const float u = mab.layer(kUpperBoundLayer)(i, j);
      const float uu = nan_min(ma.layer(kUpperBoundLayer)(i, j), mb.layer(kUpperBoundLayer)(i, j));
      if (std::isnan(uu))
        EXPECT_TRUE(std::isnan(u));
      else
        EXPECT_EQ(u, uu);
    }
  EXPECT_GT(overlap, 1000);
  EXPECT_EQ(mab.At(mab.CellAt({4.52, 0.32})), 0.45f);
}

TEST(CloudMapper, BoundingGeometryHoldsEveryPointWithinACell) {
  RandomStream rng(9);
  PointCloud cloud;
  for (int k = 0; k < 2000; ++k)
    cloud.points.push_back(
        Eigen::Vector3d{rng.Uniform(-3.7, 2.9), rng.Uniform(10.1, 13.3), rng.Uniform(-1, 0)}
            .cast<float>());
  Eigen::Vector3f lo = cloud.points[0], hi = lo;
  for (const auto& p : cloud.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  for (double res : {0.04, 0.1, 0.37}) {
    CloudMapperOptions o = NoFilters();
    o.resolution = res;
    const HeightMap map = MapPointClouds({{cloud, {0, 11, 0.5}}}, o);
    EXPECT_EQ(map.resolution(), res);
    EXPECT_NEAR(map.origin().x() - res / 2, lo.x(), 1e-9);
    EXPECT_NEAR(map.origin().y() - res / 2, lo.y(), 1e-9);
    EXPECT_GE(map.Size().x(), hi.x() - lo.x());
    EXPECT_LT(map.Size().x(), hi.x() - lo.x() + res);
    EXPECT_GE(map.Size().y(), hi.y() - lo.y());
    EXPECT_LT(map.Size().y(), hi.y() - lo.y() + res);
    std::size_t counted = 0;
    for (int k = 0; k < map.layer(kCountLayer).size(); ++k)
      counted += map.layer(kCountLayer).data()[k];
    EXPECT_EQ(counted, cloud.size());
  }
}

TEST(CloudMapper, BadInputsAreInputErrors) {
  PointCloud cloud;
  cloud.points = {{0, 0, 2}, {1, 0, 2}};
  EXPECT_NE(ErrorOf([&] {
              MapPointClouds({{cloud, {0, 0, 0.5}}});
            }).find("the ceiling filter drops all 2 points"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { MapPointClouds({}); }).find("the scans are empty"), std::string::npos);
  cloud.points = {{0, 0, 0}, {1000, 0, 0}, {0, 1000, 0}};
  EXPECT_NE(ErrorOf([&] {
              MapPointClouds({{cloud, {0, 0, 0.5}}});
            }).find("more than max_cells (16777216)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              MapPointClouds({{cloud, {0, std::nan(""), 0.5}}});
            }).find("scan 0: the sensor origin must be finite and within 1e+09 m"),
            std::string::npos);
  PointCloud far = cloud;
  far.points.emplace_back(2e9f, 0.0f, 0.0f);
  EXPECT_NE(ErrorOf([&] {
              MapPointClouds({{far, {0, 0, 0.5}}}, {}, MapGeometry{4, 4, 0.1, {0, 0}});
            }).find("scan 0: point 3 (2e+09, 0, 0) is not finite or beyond 1e+09 m"),
            std::string::npos);
  const MapGeometry bad{0, 5, 0.1, {0, 0}};
  EXPECT_NE(ErrorOf([&] {
              MapPointClouds({{cloud, {0, 0, 0.5}}}, {}, bad);
            }).find("rows and cols must be >= 1"),
            std::string::npos);
  // A given geometry maps whatever falls in it, even nothing.
  const HeightMap empty =
      MapPointClouds({{cloud, {0, 0, 0.5}}}, {}, MapGeometry{4, 4, 0.1, {50, 50}});
  EXPECT_TRUE(std::isnan(empty.ElevationRange().first));
}

// Real clouds (PCL's, tests/fixtures/pcl, see point_cloud_test.cc): the map's
// extent and heights are the cloud's, within a cell; every point lies at or
// under its cell's top, and every top is a point's height.
TEST(CloudMapper, RealCloudsMapToTheirBoundingBox) {
  const char* env = std::getenv("STRIDE_REAL_CLOUDS");
  const std::string dir = env != nullptr ? env : STRIDE_SOURCE_DIR "/tests/fixtures/pcl";
  for (const auto& [file, res] :
       {std::pair{"lamppost.pcd", 0.04}, std::pair{"office1_keypoints.pcd", 0.1}}) {
    const PointCloud cloud = LoadPointCloud(dir + "/" + file);
    CloudMapperOptions o = NoFilters();
    o.resolution = res;
    const Eigen::Vector3d viewpoint(0, 0, 0);  // the files' VIEWPOINT
    const HeightMap map = MapPointClouds({{cloud, viewpoint}}, o);
    Eigen::Vector3f lo = cloud.points[0], hi = lo;
    std::set<float> heights;
    for (const auto& p : cloud.points)
      lo = lo.cwiseMin(p), hi = hi.cwiseMax(p), heights.insert(p.z());
    const Eigen::Vector2d corner = map.origin().array() - res / 2;
    EXPECT_NEAR(corner.x(), lo.x(), 1e-6) << file;
    EXPECT_NEAR(corner.y(), lo.y(), 1e-6) << file;
    EXPECT_GE(corner.x() + map.Size().x(), hi.x()) << file;
    EXPECT_LT(corner.x() + map.Size().x(), hi.x() + res) << file;
    EXPECT_GE(corner.y() + map.Size().y(), hi.y()) << file;
    EXPECT_LT(corner.y() + map.Size().y(), hi.y() + res) << file;
    const auto [elo, ehi] = map.ElevationRange();
    EXPECT_EQ(ehi, hi.z()) << file;
    EXPECT_GE(elo, lo.z()) << file;
    for (const auto& p : cloud.points) {
      const Eigen::Vector2d u =
          (p.head<2>().cast<double>() - map.origin()) / res + Eigen::Vector2d::Constant(0.5);
      if ((u.array() - u.array().round()).abs().minCoeff() < 1e-4) continue;  // on a cell border
      const auto c = map.IndexAt(p.head<2>().cast<double>());
      ASSERT_TRUE(c.has_value()) << file;
      EXPECT_GE(map.At(*c), p.z()) << file;
    }
    for (int k = 0; k < map.elevation().size(); ++k) {
      const float e = map.elevation().data()[k];
      if (!std::isnan(e)) {
        EXPECT_TRUE(heights.count(e)) << file << ": " << e;
      }
    }
    EXPECT_GT(map.layer(kObservedLayer).sum(), 20.0f) << file;
    // With every default (filters on), it maps too.
    EXPECT_NO_THROW(MapPointClouds({{cloud, viewpoint}}, CloudMapperOptions{})) << file;
  }
}

// --- the program -----------------------------------------------------------

class FromCloudCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_from_cloud_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  void WriteText(const std::string& name, const std::string& text) const {
    std::ofstream(P(name)) << text;
  }
  // A floor with a 0.1 m bump, 2 m x 2 m around the origin, as an ascii .pcd.
  PointCloud WriteFloor(const std::string& name) const {
    PointCloud cloud;
    AddGrid(&cloud, -1.0, 1.0, -1.0, 1.0, 0.05, [](double x, double y) {
      return 0.1 * std::exp(-((x - 0.5) * (x - 0.5) + y * y) / 0.05);
    });
    cloud.points.emplace_back(0.1f, 0.1f, 1.5f);  // a ceiling point near the sensor
    std::string text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " +
                       std::to_string(cloud.size()) +
                       "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
                       std::to_string(cloud.size()) + "\nDATA ascii\n";
    char line[96];
    for (const auto& p : cloud.points) {
      std::snprintf(line, sizeof(line), "%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
      text += line;
    }
    WriteText(name, text);
    return cloud;
  }
  fs::path dir_;
};

TEST_F(FromCloudCli, WritesTheMapTheLibraryMakesWithPictureAndJson) {
  const PointCloud cloud = WriteFloor("floor.pcd");
  auto r = RunStride("map from-cloud --cloud " + P("floor.pcd") +
                     " --origin 0,0,0.5 --resolution 0.05 --out " + P("m.npz") + " --png " +
                     P("m.png") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"points_read\":" + std::to_string(cloud.size())), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("\"ceiling_filtered\":1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"virtual_surface\""), std::string::npos) << r.output;
  EXPECT_GT(fs::file_size(P("m.png")), 1000u);
  const HeightMap file = terrain::LoadHeightMap(P("m.npz"));
  CloudMapperOptions o;
  o.resolution = 0.05;
  const HeightMap lib = MapPointClouds({{cloud, {0, 0, 0.5}}}, o);
  ASSERT_EQ(file.LayerNames(), lib.LayerNames());
  EXPECT_TRUE(SameBits(file.elevation(), lib.elevation()));
  for (const auto& name : lib.LayerNames())
    EXPECT_TRUE(SameBits(file.layer(name), lib.layer(name))) << name;
  EXPECT_EQ(file.origin(), lib.origin());
  r = RunStride("map info " + P("m.npz"));
  EXPECT_EQ(r.code, 0) << r.output;
}

TEST_F(FromCloudCli, TextReportAndSwitchesAndSeveralScans) {
  const PointCloud cloud = WriteFloor("a.pcd");
  WriteFloor("b.pcd");
  auto r =
      RunStride("map from-cloud --cloud " + P("a.pcd") + " --origin 0,0,0.5 --out " + P("m.npz") +
                " --config " + std::string(STRIDE_SOURCE_DIR) + "/configs/mapping.yaml");
  ASSERT_EQ(r.code, 0) << r.output;
  // What the library gives with the same (default) settings.
  CloudMapStats s;
  const HeightMap lib =
      MapPointClouds({{cloud, {0, 0, 0.5}}}, CloudMapperOptions{}, std::nullopt, &s);
  ASSERT_EQ(s.ceiling_filtered, 1u);
  char line[4][200];
  std::snprintf(line[0], 200,
                "1 scan(s): 1682 points read (0 non-finite dropped), %zu kept, 1 filtered as "
                "ceiling, %zu dropped as overhang",
                s.kept, s.overhang_dropped);
  std::snprintf(line[1], 200, "%d x %d cells at 0.04 m, x %.3f .. %.3f m, y %.3f .. %.3f m",
                lib.rows(), lib.cols(), lib.origin().x() - 0.02,
                lib.origin().x() - 0.02 + lib.Size().x(), lib.origin().y() - 0.02,
                lib.origin().y() - 0.02 + lib.Size().y());
  std::snprintf(line[2], 200, "elevation: %.3f .. %.3f m", lib.ElevationRange().first,
                lib.ElevationRange().second);
  std::snprintf(line[3], 200, "observed cells: %zu of %d", s.observed_cells,
                lib.rows() * lib.cols());
  for (const char* expected : line)
    EXPECT_NE(r.output.find(expected), std::string::npos) << expected << "\n" << r.output;
  EXPECT_NE(r.output.find("elevation: 0.000 .. 0.100 m"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("virtual surfaces: "), std::string::npos) << r.output;
  r = RunStride("map from-cloud --cloud " + P("a.pcd") + " --origin 0,0,0.5 --cloud " + P("b.pcd") +
                " --origin 0.2,0,0.5 --resolution 0.05 --no-ceiling-filter --no-virtual-surfaces "
                "--no-overhang-rule --out " +
                P("m2.npz") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"points_read\":3364"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"ceiling_filtered\":0"), std::string::npos) << r.output;
  const HeightMap m2 = terrain::LoadHeightMap(P("m2.npz"));
  EXPECT_FALSE(m2.HasLayer(kUpperBoundLayer));
  EXPECT_FALSE(m2.HasLayer(kVirtualSurfaceLayer));
  EXPECT_EQ(m2.layer(kCountLayer).sum(), 3364.0f);
  EXPECT_EQ(m2.ElevationRange().second, 1.5f);  // the ceiling point, unfiltered
}

TEST_F(FromCloudCli, BadInputIsExitTwoWithOneClearMessage) {
  WriteFloor("a.pcd");
  WriteText(
      "bad.pcd",
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nDATA ascii\n1.5 2.5 3.5\n4.5 5.5 6.5\n");
  WriteText("nan.pcd",
            "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\nnan 0 0\n0 nan 0\n");
  WriteText("bad.yaml", "mapping:\n  resolution: 0.04\n  colour: red\n");
  const std::string out = " --out " + P("m.npz");
  const std::string a = " --cloud " + P("a.pcd");
  struct Case {
    std::string args, expected;
  };
  const std::vector<Case> cases = {
      {a + a + " --origin 0,0,0.5" + out,
       "--cloud and --origin come in pairs (one sensor origin per scan): got 2 --cloud and 1 "
       "--origin"},
      {a + " --origin 0,0,0.5 --resolution 0" + out,
       "--resolution: expected a number > 0 (m per cell), got 0"},
      {a + " --origin 0,0,0.5 --resolution -0.1" + out, "--resolution: expected a number > 0"},
      {" --cloud " + P("bad.pcd") + " --origin 0,0,0.5" + out,
       P("bad.pcd") + ": DATA ascii ends after 2 of POINTS 3 points (truncated)"},
      {" --cloud " + P("nan.pcd") + " --origin 0,0,0.5" + out, P("nan.pcd") + ": no finite point"},
      {" --cloud " + P("none.pcd") + " --origin 0,0,0.5" + out, "none.pcd: cannot read file"},
      {a + " --origin 0,0" + out, "--origin: expected x,y,z (three finite numbers, m), got '0,0'"},
      {a + " --origin 0,0,nan" + out, "--origin: expected x,y,z"},
      {a + " --origin 0,0,0.5 --config " + P("bad.yaml") + out, "colour"},
  };
  for (const Case& c : cases) {
    const auto r = RunStride("map from-cloud" + c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find("stride: error: "), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.expected), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_FALSE(fs::exists(P("m.npz"))) << c.args;
  }
  EXPECT_EQ(RunStride("map from-cloud --origin 0,0,0.5" + out).code, 2);  // no --cloud
  EXPECT_EQ(RunStride("map from-cloud --help").code, 0);
}

TEST(FromCloudBench, RunsSmallAndPrintsRatiosAndTheCpu) {
  const auto r = RunStride("bench from-cloud --points 3000 --size 60 --repeats 1 --json");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* key : {"\"full_ms\"", "\"no_rays_ms\"", "\"brute_force_bounds_ms\"",
                          "\"brute_over_rays\"", "\"cpu\""})
    EXPECT_NE(r.output.find(key), std::string::npos) << key << "\n" << r.output;
  EXPECT_NE(r.output.find("\"points\":3000"), std::string::npos) << r.output;
  EXPECT_EQ(RunStride("bench from-cloud --points 0").code, 2);
}

}  // namespace
}  // namespace stride::mapping
