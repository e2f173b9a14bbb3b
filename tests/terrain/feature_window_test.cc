#include "stride/terrain/feature_window.h"

#include <gtest/gtest.h>

#include <cmath>

#include "stride/core/error.h"
#include "stride/terrain/footprint.h"

namespace stride::terrain {
namespace {

TEST(FeatureWindow, WindowIsCentredOnTheNearestFeature) {
  const HeightMap m(200, 200, 0.04, {-3.98, -3.98});
  const int P = 50, s = 2;
  EXPECT_EQ(FeatureGridSize(200, P, s), 76);
  EXPECT_EQ(FeatureGridSize(49, P, s), 0);
  EXPECT_EQ(FeatureGridSize(50, P, s), 1);
  for (int i = 25; i < 175; i += 7) {
    for (int j = 25; j < 175; j += 11) {
      const FeatureWindow w = FeatureWindowAt(m, m.CellCenter({i, j}), P, s);
      ASSERT_TRUE(w.inside) << i << "," << j;
      EXPECT_EQ(w.first.i, s * w.feature.i);
      // The window's centre (first + 24.5) is within one cell of the start cell.
      EXPECT_LE(std::abs(w.first.i + (P - 1) / 2.0 - i), s / 2.0 + 1e-9);
      EXPECT_LE(std::abs(w.first.j + (P - 1) / 2.0 - j), s / 2.0 + 1e-9);
      EXPECT_LT(w.feature.i, FeatureGridSize(200, P, s));
    }
  }
  // Near the border the window hangs over the edge: the map pass has no feature there.
  EXPECT_FALSE(FeatureWindowAt(m, m.CellCenter({3, 100}), P, s).inside);
  EXPECT_FALSE(FeatureWindowAt(m, m.CellCenter({100, 196}), P, s).inside);
  EXPECT_THROW(FeatureWindowAt(m, {0, 0}, 0, 2), InputError);
  EXPECT_THROW(FeatureWindowAt(m, {0, 0}, 50, 0), InputError);
}

TEST(FeatureWindow, PatchHoldsHeightsRelativeToTheReference) {
  HeightMap m(60, 60, 0.1, {0, 0});
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) m.elevation()(i, j) = static_cast<float>(i + 100 * j);
  const FeatureWindow w = FeatureWindowAt(m, m.CellCenter({30, 31}), 9, 3);
  const HeightMap::Layer p = ExtractPatch(m, w, 5.0);
  ASSERT_EQ(p.rows(), 9);
  EXPECT_FLOAT_EQ(p(0, 0), m.elevation()(w.first.i, w.first.j) - 5.0f);
  EXPECT_FLOAT_EQ(p(8, 2), m.elevation()(w.first.i + 8, w.first.j + 2) - 5.0f);
  const FeatureWindow edge = FeatureWindowAt(m, m.CellCenter({0, 0}), 9, 3);
  EXPECT_TRUE(std::isnan(ExtractPatch(m, edge, 0.0)(0, 0)));
}

TEST(Footprint, StatsUnderARotatedRectangle) {
  HeightMap m(50, 50, 0.1, {0, 0}, 0.0f);
  auto& steppable = m.AddLayer("steppable", 1.0f);
  for (int i = 20; i < 25; ++i)
    for (int j = 20; j < 25; ++j) m.elevation()(i, j) = 0.3f, steppable(i, j) = 0.0f;
  Footprint f;
  f.center = m.CellCenter({22, 22});
  f.yaw = 0.6;
  f.half_size = {0.5, 0.2};
  FootprintStats s = SampleFootprint(m, f, &steppable);
  EXPECT_GT(s.cells, 20);
  EXPECT_EQ(s.unknown, 0);
  EXPECT_FLOAT_EQ(s.max_height, 0.3f);
  EXPECT_FLOAT_EQ(s.min_height, 0.0f);
  EXPECT_FLOAT_EQ(s.max_height_masked, 0.0f);  // the box is not steppable
  EXPECT_LT(s.masked, s.cells);
  // Over the border: off-map samples count as unknown.
  f.center = {0.0, 0.0};
  s = SampleFootprint(m, f);
  EXPECT_GT(s.unknown, 0);
  // Smaller than a cell: the cell under the centre.
  f.center = m.CellCenter({22, 22});
  f.half_size = {0.01, 0.01};
  s = SampleFootprint(m, f);
  EXPECT_EQ(s.cells, 1);
  EXPECT_FLOAT_EQ(s.max_height, 0.3f);
}

}  // namespace
}  // namespace stride::terrain
