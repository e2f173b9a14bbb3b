#include "stride/terrain/height_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "stride/core/error.h"

namespace stride::terrain {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

TEST(HeightMap, ConstructorChecksItsArguments) {
  EXPECT_THROW(HeightMap(0, 5, 0.1), InputError);
  EXPECT_THROW(HeightMap(5, 5, 0.0), InputError);
  EXPECT_THROW(HeightMap(5, 5, -0.1), InputError);
  EXPECT_THROW(HeightMap(5, 5, std::numeric_limits<double>::infinity()), InputError);
  EXPECT_THROW(HeightMap(5, 5, 0.1, {std::nan(""), 0.0}), InputError);
  const HeightMap m(3, 4, 0.5, {1.0, 2.0}, 7.0f);
  EXPECT_EQ(m.rows(), 3);
  EXPECT_EQ(m.cols(), 4);
  EXPECT_EQ(m.elevation()(2, 3), 7.0f);
  EXPECT_DOUBLE_EQ(m.Size().x(), 1.5);
  EXPECT_DOUBLE_EQ(m.Size().y(), 2.0);
}

TEST(HeightMap, IndexPositionRoundTripAlongTheDocumentedAxes) {
  const HeightMap m(10, 20, 0.1, {-1.0, 3.0});
  // i runs along +x, j along +y.
  EXPECT_TRUE(m.CellCenter({0, 0}).isApprox(Eigen::Vector2d(-1.0, 3.0)));
  EXPECT_TRUE(m.CellCenter({2, 5}).isApprox(Eigen::Vector2d(-0.8, 3.5)));
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 20; ++j) {
      const auto idx = m.IndexAt(m.CellCenter({i, j}));
      ASSERT_TRUE(idx.has_value());
      EXPECT_EQ(*idx, (CellIndex{i, j}));
    }
  }
}

TEST(HeightMap, BoundsAreHalfACellAroundTheCentres) {
  const HeightMap m(10, 10, 0.1, {0.0, 0.0});
  EXPECT_TRUE(m.Contains({-0.049, -0.049}));
  EXPECT_FALSE(m.Contains({-0.051, 0.0}));
  EXPECT_TRUE(m.Contains({0.949, 0.949}));
  EXPECT_FALSE(m.Contains({0.951, 0.5}));
  EXPECT_FALSE(m.Contains({0.5, 0.951}));
  EXPECT_FALSE(m.IndexAt({std::nan(""), 0.0}).has_value());
  EXPECT_FALSE(m.IndexAt({1e300, 0.0}).has_value());
  EXPECT_FALSE(m.IsInside({-1, 0}));
  EXPECT_FALSE(m.IsInside({0, 10}));
  EXPECT_TRUE(m.IsInside({9, 9}));
  // A point just past the centre of cell 3 belongs to cell 3, just before the next edge too.
  EXPECT_EQ(m.IndexAt({0.349, 0.0})->i, 3);
  EXPECT_EQ(m.IndexAt({0.351, 0.0})->i, 4);
}

TEST(HeightMap, BilinearInterpolationIsExactOnAPlane) {
  HeightMap m(8, 6, 0.25, {1.0, -1.0});
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 6; ++j) {
      const auto p = m.CellCenter({i, j});
      m.elevation()(i, j) = static_cast<float>(0.5 * p.x() - 0.25 * p.y() + 2.0);
    }
  for (double x = 1.0; x <= 2.75; x += 0.13)
    for (double y = -1.0; y <= 0.25; y += 0.11)
      EXPECT_NEAR(m.HeightAt({x, y}), 0.5 * x - 0.25 * y + 2.0, 1e-5);
  // Outside: NaN.
  EXPECT_TRUE(std::isnan(m.HeightAt({0.0, 0.0})));
  // Border band: nearest border value (clamped), still inside the map.
  EXPECT_NEAR(m.HeightAt({0.9, -1.0}), m.elevation()(0, 0), 1e-6);
}

TEST(HeightMap, NaNCellsPoisonOnlyTheInterpolationsThatUseThem) {
  HeightMap m(4, 4, 1.0, {0.0, 0.0}, 1.0f);
  m.elevation()(1, 1) = kNaN;
  EXPECT_TRUE(std::isnan(m.HeightAt({0.5, 0.5})));
  EXPECT_TRUE(std::isnan(m.HeightAt({1.0, 1.0})));
  EXPECT_DOUBLE_EQ(m.HeightAt({2.5, 2.5}), 1.0);
  // On the grid line x = 2 the weights of row 1 are zero.
  EXPECT_DOUBLE_EQ(m.HeightAt({2.0, 1.5}), 1.0);
  const auto [lo, hi] = m.ElevationRange();
  EXPECT_EQ(lo, 1.0f);
  EXPECT_EQ(hi, 1.0f);
  HeightMap unknown(2, 2, 1.0, {0.0, 0.0}, kNaN);
  EXPECT_TRUE(std::isnan(unknown.ElevationRange().first));
}

TEST(HeightMap, LayersHaveTheMapsShapeAndNamesAreChecked) {
  HeightMap m(3, 5, 0.1);
  m.AddLayer("steppable", 1.0f);
  EXPECT_TRUE(m.HasLayer("steppable"));
  EXPECT_TRUE(m.HasLayer("elevation"));
  EXPECT_FALSE(m.HasLayer("foothold"));
  EXPECT_EQ(m.layer("steppable")(2, 4), 1.0f);
  EXPECT_THROW(m.SetLayer("bad", HeightMap::Layer::Zero(5, 3)), InputError);
  EXPECT_THROW(m.AddLayer("elevation"), InputError);
  try {
    m.layer("foothold");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("steppable"), std::string::npos) << e.what();
  }
  EXPECT_EQ(m.LayerNames(), std::vector<std::string>{"steppable"});
}

TEST(HeightMap, SubMapKeepsPositionsAndPadsWithNaN) {
  HeightMap m(6, 6, 0.5, {10.0, 20.0});
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) m.elevation()(i, j) = static_cast<float>(10 * i + j);
  m.AddLayer("steppable", 1.0f);
  const HeightMap s = m.SubMap({4, -1}, 4, 3);
  EXPECT_EQ(s.rows(), 4);
  EXPECT_EQ(s.cols(), 3);
  EXPECT_TRUE(s.origin().isApprox(m.CellCenter({4, -1})));
  EXPECT_EQ(s.elevation()(0, 1), 40.0f);         // cell (4, 0)
  EXPECT_EQ(s.elevation()(1, 2), 51.0f);         // cell (5, 1)
  EXPECT_TRUE(std::isnan(s.elevation()(0, 0)));  // j = -1: outside
  EXPECT_TRUE(std::isnan(s.elevation()(2, 1)));  // i = 6: outside
  EXPECT_TRUE(std::isnan(s.layer("steppable")(3, 0)));
  EXPECT_EQ(s.layer("steppable")(1, 1), 1.0f);
  // Same position, same height in both maps.
  const Eigen::Vector2d p = m.CellCenter({5, 1});
  EXPECT_EQ(s.HeightAt(p), m.HeightAt(p));
  EXPECT_THROW(m.SubMap({0, 0}, 0, 1), InputError);
  // Entirely outside: all NaN.
  EXPECT_TRUE(std::isnan(m.SubMap({100, 100}, 2, 2).elevation()(1, 1)));
}

}  // namespace
}  // namespace stride::terrain
