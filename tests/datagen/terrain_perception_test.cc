// Foothold selection, swing profile and hardness of the perceptive trot's
// terrain reading (issue 13), on hand-made maps: a hole under the nominal
// foothold, an edge, a step, a trench floor too deep to step into, a slope.

#include "stride/datagen/terrain_perception.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace stride::datagen {
namespace {

constexpr double kRes = 0.04;

// 3 m x 2 m, x from -1 (rows) and y from -1 (cols).
terrain::HeightMap Flat() { return terrain::HeightMap(75, 50, kRes, {-1.0, -1.0}); }

template <class F>
terrain::HeightMap Make(F height) {
  terrain::HeightMap map = Flat();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      map.elevation()(i, j) = static_cast<float>(height(map.CellCenter({i, j})));
  return map;
}

const TerrainPerception::FootholdRule kRule;
const Eigen::Vector2d kCentre(0.0, 0.0);

TEST(TerrainPerception, FlatGroundKeepsTheNominalSpotExactly) {
  const terrain::HeightMap map = Flat();
  const TerrainPerception t(map);
  const Eigen::Vector2d nominal(0.113, -0.057);  // off any cell centre
  const auto f = t.SelectFoothold(nominal, 0.0, kCentre, 0.3, kRule);
  EXPECT_TRUE(f.acceptable);
  EXPECT_EQ(f.xy, nominal);
  EXPECT_NEAR(f.z, 0.0, 1e-9);
  EXPECT_NEAR(t.Clearance(nominal), TerrainPerception::kClearanceRange, 1e-6);
  EXPECT_NEAR(t.Hardness({0.0, 0.0}, 0.0, 0.0, 0.7, 0.3), 0.0, 1e-12);
}

TEST(TerrainPerception, HoleUnderTheNominalFootholdMovesItOut) {
  // A 0.2 m square hole, 0.5 m deep, centred on the nominal spot.
  const terrain::HeightMap map =
      Make([](const Eigen::Vector2d& p) { return p.cwiseAbs().maxCoeff() < 0.1 ? -0.5 : 0.0; });
  const TerrainPerception t(map);
  const Eigen::Vector2d nominal(0.0, 0.0);
  EXPECT_FALSE(t.Acceptable(nominal, 0.0, kRule));  // 0.5 m deeper than the ground: a hole
  const auto f = t.SelectFoothold(nominal, 0.0, kCentre, 0.3, kRule);
  ASSERT_TRUE(f.acceptable);
  EXPECT_GT(f.xy.cwiseAbs().maxCoeff(), 0.1 + kRule.min_clearance - kRes);  // outside, off the rim
  EXPECT_LE((f.xy - nominal).norm(), kRule.search_radius + 1e-9);
  EXPECT_NEAR(f.z, 0.0, 1e-6);
  EXPECT_GE(t.Clearance(f.xy), kRule.min_clearance);
}

TEST(TerrainPerception, EdgeIsAvoidedAndAStepUpIsAFoothold) {
  // A 0.15 m step up at x = 0.2.
  const terrain::HeightMap map =
      Make([](const Eigen::Vector2d& p) { return p.x() > 0.2 ? 0.15 : 0.0; });
  const TerrainPerception t(map);
  // Right at the edge: not a foothold; the choice is off the edge by the margin.
  const Eigen::Vector2d at_edge(0.2, 0.0);
  EXPECT_LT(t.Clearance(at_edge), kRule.min_clearance);
  const auto f = t.SelectFoothold(at_edge, 0.0, kCentre, 0.4, kRule);
  ASSERT_TRUE(f.acceptable);
  EXPECT_GE(std::abs(f.xy.x() - 0.2), kRule.min_clearance - 0.5 * kRes);
  EXPECT_NEAR(f.z, f.xy.x() > 0.2 ? 0.15 : 0.0, 1e-6);
  // Well onto the step: the step's top is a foothold, 0.15 m up.
  const auto up = t.SelectFoothold({0.4, 0.0}, 0.0, kCentre, 0.5, kRule);
  ASSERT_TRUE(up.acceptable);
  EXPECT_NEAR(up.z, 0.15, 1e-6);
  // The ground ahead of the step is hard; far from it, even.
  EXPECT_GT(t.Hardness({0.0, 0.0}, 0.0, 0.0, 0.4, 0.2), 0.3);
  EXPECT_NEAR(t.Hardness({-0.8, 0.0}, M_PI, 0.0, 0.1, 0.2), 0.0, 1e-12);
  // The swing sees the step top within its radius.
  EXPECT_NEAR(t.MaxHeight({0.19, 0.0}, 0.04), 0.15, 1e-6);
  EXPECT_NEAR(t.MaxHeight({0.1, 0.0}, 0.04), 0.0, 1e-6);
}

TEST(TerrainPerception, BelowAStepUpTheFootStepsUpRatherThanBack) {
  // A stair's 0.17 m riser at x = 0.2; the nominal spot 3 cm before it, too
  // near the edge (and the riser) to stand on. Without a direction of travel
  // the nearest acceptable spot is back on the lower ground; walking towards
  // the step, the foot goes up onto it (a foot left at the riser's foot
  // with the hip passing over the edge folds its leg into the riser).
  const terrain::HeightMap map =
      Make([](const Eigen::Vector2d& p) { return p.x() > 0.2 ? 0.17 : 0.0; });
  const TerrainPerception t(map);
  const Eigen::Vector2d nominal(0.17, 0.0);
  TerrainPerception::FootholdRule rule = kRule;
  const auto still = t.SelectFoothold(nominal, 0.0, kCentre, 0.5, rule);
  ASSERT_TRUE(still.acceptable);
  EXPECT_LT(still.xy.x(), 0.2) << still.xy.transpose();
  EXPECT_NEAR(still.z, 0.0, 1e-6);
  rule.travel = Eigen::Vector2d::UnitX();
  const auto up = t.SelectFoothold(nominal, 0.0, kCentre, 0.5, rule);
  ASSERT_TRUE(up.acceptable);
  EXPECT_GT(up.xy.x(), 0.2 + rule.min_clearance - 0.5 * kRes) << up.xy.transpose();
  EXPECT_NEAR(up.z, 0.17, 1e-6);
  // Walking away from the step (or along it), nothing changes.
  rule.travel = -Eigen::Vector2d::UnitX();
  EXPECT_EQ(t.SelectFoothold(nominal, 0.0, kCentre, 0.5, rule).xy, still.xy);
  rule.travel = Eigen::Vector2d::UnitY();
  EXPECT_EQ(t.SelectFoothold(nominal, 0.0, kCentre, 0.5, rule).xy, still.xy);
}

TEST(TerrainPerception, RiseAheadSeesAStepUpAheadOnly) {
  // A 0.17 m step up at x = 0.2 and a 0.3 m step down at x = -0.5.
  const terrain::HeightMap map = Make(
      [](const Eigen::Vector2d& p) { return p.x() > 0.2 ? 0.17 : (p.x() < -0.5 ? -0.3 : 0.0); });
  const TerrainPerception t(map);
  const Eigen::Vector2d x = Eigen::Vector2d::UnitX();
  EXPECT_NEAR(t.RiseAhead({0.0, 0.0}, 0.0, x, 0.3), 0.17, 1e-6);  // the riser 0.2 m ahead
  EXPECT_NEAR(t.RiseAhead({-0.2, 0.0}, 0.0, x, 0.3), 0.0, 1e-6);  // 0.4 m ahead: out of sight
  EXPECT_NEAR(t.RiseAhead({0.0, 0.0}, 0.0, -x, 0.3), 0.0, 1e-6);  // walking away from it
  EXPECT_NEAR(t.RiseAhead({0.0, 0.0}, 0.0, Eigen::Vector2d::UnitY(), 0.3), 0.0, 1e-6);
  EXPECT_NEAR(t.RiseAhead({-0.4, 0.0}, 0.0, -x, 0.3), 0.0, 1e-6);  // a step down is no climb
  // Standing on the lower ground, the step back up is one.
  EXPECT_NEAR(t.RiseAhead({-0.7, 0.0}, -0.3, x, 0.3), 0.3, 1e-6);
  // Off the map (unknown) nothing rises.
  EXPECT_NEAR(t.RiseAhead({1.9, 0.0}, 0.17, x, 0.3), 0.0, 1e-6);
}

TEST(TerrainPerception, StepTooHighIsNoFootholdAndTheLegIsNotAskedToReachIt) {
  // A 0.45 m wall from x = 0.1: beyond max_rise.
  const terrain::HeightMap map =
      Make([](const Eigen::Vector2d& p) { return p.x() > 0.1 ? 0.45 : 0.0; });
  const TerrainPerception t(map);
  EXPECT_FALSE(t.Acceptable({0.4, 0.0}, 0.0, kRule));
  // Nominal on the wall's top, and the workspace excludes the ground before it.
  const auto f = t.SelectFoothold({0.3, 0.0}, 0.0, {0.3, 0.0}, 0.1, kRule);
  EXPECT_FALSE(f.acceptable);
  EXPECT_EQ(f.xy, Eigen::Vector2d(0.3, 0.0));
}

TEST(TerrainPerception, TrenchIsCrossedNotSteppedInto) {
  // A 0.25 m wide, 1 m deep trench from x = 0 to 0.25; nominal in its middle.
  const terrain::HeightMap map = Make(
      [](const Eigen::Vector2d& p) { return p.x() > 0.0 && p.x() < 0.25 ? -1.0 : 0.0; });
  const TerrainPerception t(map);
  const auto f = t.SelectFoothold({0.125, 0.0}, 0.0, {0.125, 0.0}, 0.3, kRule);
  ASSERT_TRUE(f.acceptable);
  EXPECT_TRUE(f.xy.x() < 0.0 || f.xy.x() > 0.25) << f.xy.transpose();
  EXPECT_NEAR(f.z, 0.0, 1e-6);
}

TEST(TerrainPerception, PlanarSlopeHasNoEdgesAndItsNormal) {
  const double grade = std::tan(25.0 * M_PI / 180.0);
  const terrain::HeightMap map = Make([&](const Eigen::Vector2d& p) { return grade * p.x(); });
  const TerrainPerception t(map);
  EXPECT_NEAR(t.Clearance({0.3, 0.2}), TerrainPerception::kClearanceRange, 1e-6);
  EXPECT_NEAR(t.Slope({0.3, 0.2}), 25.0 * M_PI / 180.0, 1e-4);
  const Eigen::Vector3d n = t.Normal({0.3, 0.2});
  EXPECT_NEAR(n.dot(Eigen::Vector3d(-grade, 0.0, 1.0).normalized()), 1.0, 1e-6);
  EXPECT_TRUE(t.SelectFoothold({0.3, 0.2}, grade * 0.3, kCentre, 0.5, kRule).acceptable);
  // 45 deg is beyond max_slope: no foothold anywhere.
  const terrain::HeightMap steep = Make([](const Eigen::Vector2d& p) { return p.x(); });
  const TerrainPerception s(steep);
  EXPECT_FALSE(s.SelectFoothold({0.3, 0.2}, 0.3, kCentre, 0.5, kRule).acceptable);
}

TEST(TerrainPerception, UnknownCellsAreNeverFootholds) {
  terrain::HeightMap map = Flat();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      if (map.CellCenter({i, j}).norm() < 0.1) map.elevation()(i, j) = nan;
  const TerrainPerception t(map);
  EXPECT_FALSE(t.Acceptable({0.0, 0.0}, 0.0, kRule));
  EXPECT_EQ(t.Clearance({0.0, 0.0}), 0.0);
  const auto f = t.SelectFoothold({0.0, 0.0}, 0.0, kCentre, 0.4, kRule);
  ASSERT_TRUE(f.acceptable);
  EXPECT_GT(f.xy.norm(), 0.1 + kRule.min_clearance);
  // Off the map: nothing.
  EXPECT_FALSE(t.Acceptable({5.0, 5.0}, 0.0, kRule));
  EXPECT_TRUE(std::isnan(t.Height({5.0, 5.0})));
}

}  // namespace
}  // namespace stride::datagen
