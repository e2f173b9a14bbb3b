#include "stride/planner/map_processing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/planner/pose_lifting.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

HeightMap Flat(int n = 100) {
  HeightMap m(n, n, 0.04, {0, 0}, 0.0f);
  return m;
}

TEST(MapProcessing, UnknownCellsAreFilledAndMarked) {
  HeightMap m = Flat();
  for (int i = 40; i < 50; ++i)
    for (int j = 40; j < 50; ++j) m.elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
  const HeightMap p = ProcessMap(m, {});
  EXPECT_TRUE(p.elevation().allFinite());
  EXPECT_NEAR(p.elevation()(45, 45), 0.0f, 1e-3) << p.elevation().block(38, 38, 14, 14);
  EXPECT_EQ(p.layer("unknown")(45, 45), 1.0f);
  EXPECT_EQ(p.layer("unknown")(10, 10), 0.0f);
  EXPECT_EQ(p.layer("foothold")(45, 45), 0.0f);  // unknown is no foothold
  EXPECT_EQ(p.layer("foothold")(10, 10), 1.0f);
  HeightMap empty(5, 5, 0.1, {0, 0}, std::numeric_limits<float>::quiet_NaN());
  EXPECT_THROW(ProcessMap(empty, {}), InputError);
}

// Issue 16: infinite heights are bad input, named as such, not inpainted
// nor passed on to the cost network.
TEST(MapProcessing, VirtualSurfacesReplaceInpaintingWhereTheMapHasThem) {
  // An incline rising along x at 0.2 m/m; its upper part (i >= 50) unobserved,
  // with a virtual surface 2 cm above the true slope over i in [50, 80).
  const float nan = std::numeric_limits<float>::quiet_NaN();
  HeightMap m(100, 60, 0.04, {0, 0}, 0.0f);
  HeightMap::Layer& v = m.AddLayer("virtual_surface", nan);
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 60; ++j) {
      const float slope = 0.2f * 0.04f * static_cast<float>(i);
      m.elevation()(i, j) = i < 50 ? slope : nan;
      if (i >= 50 && i < 80) v(i, j) = slope + 0.02f;
    }
  const HeightMap p = ProcessMap(m, {});
  EXPECT_EQ(p.elevation()(60, 30), v(60, 30));
  EXPECT_EQ(p.layer("virtual")(60, 30), 1.0f);
  EXPECT_EQ(p.layer("unknown")(60, 30), 0.0f);
  EXPECT_EQ(p.layer("foothold")(65, 30), 1.0f);  // a foothold: the planner may go up there
  EXPECT_EQ(p.layer("unknown")(90, 30), 1.0f);   // beyond the rays: unknown, filled, no foothold
  EXPECT_EQ(p.layer("foothold")(90, 30), 0.0f);
  EXPECT_EQ(p.layer("virtual")(20, 30), 0.0f);
  // Switched off: the same cells are unknown and not footholds.
  MapProcessingOptions off;
  off.virtual_surfaces = false;
  const HeightMap q = ProcessMap(m, off);
  EXPECT_EQ(q.layer("unknown")(60, 30), 1.0f);
  EXPECT_EQ(q.layer("foothold")(65, 30), 0.0f);
  EXPECT_EQ(q.layer("virtual")(60, 30), 0.0f);
}

TEST(MapProcessing, SmallUnknownHolesAreClosedAndLargeOnesKeepAMargin) {
  // Flat ground with scan-line gaps (every third row unknown for x > 1 m) and
  // a large unknown block (an occluded trench) at i in [60, 70).
  const float nan = std::numeric_limits<float>::quiet_NaN();
  HeightMap m(100, 100, 0.04, {0, 0}, 0.0f);
  for (int i = 25; i < 50; i += 3)
    for (int j = 0; j < 100; ++j) m.elevation()(i, j) = nan;
  for (int i = 60; i < 70; ++i)
    for (int j = 0; j < 100; ++j) m.elevation()(i, j) = nan;
  const MapProcessingOptions o;
  ASSERT_GT(o.unknown_hole_size, 0.04);
  const HeightMap p = ProcessMap(m, o);
  // A one-cell gap is closed: known, a foothold.
  EXPECT_EQ(p.layer("unknown")(28, 50), 0.0f);
  EXPECT_EQ(p.layer("foothold")(28, 50), 1.0f);
  // The block stays unknown, and feet keep safety_margin (0.3 m) from it.
  EXPECT_EQ(p.layer("unknown")(65, 50), 1.0f);
  EXPECT_EQ(p.layer("foothold")(65, 50), 0.0f);
  EXPECT_EQ(p.layer("foothold")(55, 50), 0.0f);  // 0.2 m before it
  EXPECT_EQ(p.layer("foothold")(51, 50), 1.0f);  // 0.36 m before it
  EXPECT_EQ(p.layer("foothold")(78, 50), 1.0f);  // 0.36 m after it
  // Switched off: every unknown cell stays off the footholds, and no margin.
  MapProcessingOptions off;
  off.unknown_hole_size = 0;
  off.margin_around_unknown = false;
  const HeightMap q = ProcessMap(m, off);
  EXPECT_EQ(q.layer("unknown")(28, 50), 1.0f);
  EXPECT_EQ(q.layer("foothold")(28, 50), 0.0f);
  EXPECT_EQ(q.layer("foothold")(57, 50), 1.0f);
}

TEST(MapProcessing, InfiniteHeightIsAnInputErrorNamingTheCell) {
  HeightMap m = Flat();
  m.elevation()(3, 7) = -std::numeric_limits<float>::infinity();
  try {
    ProcessMap(m, {});
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cell (3, 7) is -inf"), std::string::npos) << e.what();
  }
}

TEST(MapProcessing, InpaintingFollowsASlope) {
  HeightMap m = Flat();
  for (int i = 0; i < 100; ++i) m.elevation().row(i).setConstant(0.02f * i);
  for (int i = 30; i < 36; ++i)
    for (int j = 30; j < 36; ++j) m.elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
  const HeightMap p = ProcessMap(m, {});
  // A plane is harmonic: a small hole in a 27 deg slope is filled to within
  // 2 mm (Telea, the fill before issue 16, was 4 cm off across this 24 cm hole).
  for (int i = 30; i < 36; ++i) EXPECT_NEAR(p.elevation()(i, 33), 0.02f * i, 0.002f) << i;
}

namespace {

// A 27 deg plane along rows, 14 deg along columns, at 4 cm cells.
HeightMap::Layer Plane(int n) {
  HeightMap::Layer g(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) g(i, j) = 0.02f * i + 0.01f * j;
  return g;
}

// The largest error of `filled` against `truth` at least 8 cells inside
// the border (at the border the fill extrapolates flat).
float InnerError(const HeightMap::Layer& filled, const HeightMap::Layer& truth) {
  const int n = static_cast<int>(truth.rows());
  return (filled - truth).block(8, 8, n - 16, n - 16).cwiseAbs().maxCoeff();
}

}  // namespace

// Issue 16: 60% scattered unknown cells, the case Telea took 36 s for on
// 500 x 500; known cells are untouched, the rest close to the plane.
TEST(FillUnknownHeights, ScatteredUnknownOnAPlaneIsFilledClosely) {
  const HeightMap::Layer truth = Plane(200);
  HeightMap::Layer h = truth;
  RandomStream rng(3);
  int unknown = 0;
  for (int k = 0; k < h.size(); ++k)
    if (rng.Uniform(0.0, 1.0) < 0.6)
      h.data()[k] = std::numeric_limits<float>::quiet_NaN(), ++unknown;
  const HeightMap::Layer input = h;
  EXPECT_EQ(FillUnknownHeights(&h), unknown);
  EXPECT_TRUE(h.allFinite());
  for (int k = 0; k < h.size(); ++k)
    if (!std::isnan(input.data()[k])) {
      ASSERT_EQ(h.data()[k], input.data()[k]) << k;
    }
  EXPECT_LT(InnerError(h, truth), 0.005f);
}

// A hole 2.4 m across in the same plane: pull-push plus relaxation on every
// level keeps it within a few centimetres of the plane (Telea: about 1 m).
TEST(FillUnknownHeights, LargeBlockOnAPlaneStaysCloseToIt) {
  const HeightMap::Layer truth = Plane(120);
  HeightMap::Layer h = truth;
  h.block(30, 30, 60, 60).setConstant(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(FillUnknownHeights(&h), 3600);
  EXPECT_LT(InnerError(h, truth), 0.08f);
  // Smooth: no step between neighbouring filled cells beyond the slope's.
  for (int i = 30; i < 90; ++i)
    for (int j = 31; j < 90; ++j)
      ASSERT_LT(std::abs(h(i, j) - h(i, j - 1)), 0.03f) << i << ", " << j;
}

TEST(FillUnknownHeights, OneKnownCellFillsEverythingAndNoneIsAnError) {
  HeightMap::Layer h(7, 5);
  h.setConstant(std::numeric_limits<float>::quiet_NaN());
  h(6, 4) = 1.5f;
  EXPECT_EQ(FillUnknownHeights(&h), 34);
  for (int k = 0; k < h.size(); ++k) EXPECT_FLOAT_EQ(h.data()[k], 1.5f) << k;
  HeightMap::Layer known(3, 3);
  known.setConstant(0.25f);
  EXPECT_EQ(FillUnknownHeights(&known), 0);
  HeightMap::Layer none(3, 4);
  none.setConstant(std::numeric_limits<float>::quiet_NaN());
  EXPECT_THROW(FillUnknownHeights(&none), InputError);
}

TEST(MapProcessing, NarrowRailsAreClosedAndTinyIslandsRemoved) {
  HeightMap m = Flat();
  auto& steppable = m.AddLayer("steppable", 1.0f);
  for (int j = 0; j < 100; ++j) steppable(50, j) = steppable(51, j) = 0.0f;  // an 8 cm rail
  const HeightMap p = ProcessMap(m, {});
  EXPECT_EQ(p.layer("foothold")(50, 30), 1.0f);
  HeightMap island = Flat();
  auto& s = island.AddLayer("steppable", 0.0f);
  s(20, 20) = s(20, 21) = 1.0f;  // 2 cells: smaller than 0.1 m x 0.1 m
  for (int i = 60; i < 80; ++i)
    for (int j = 60; j < 80; ++j) s(i, j) = 1.0f;
  const HeightMap q = ProcessMap(island, {});
  EXPECT_EQ(q.layer("foothold")(20, 20), 0.0f);
  EXPECT_EQ(q.layer("foothold")(70, 70), 1.0f);
}

TEST(MapProcessing, MarginAroundDropsButNotAroundWalls) {
  HeightMap m = Flat(150);
  auto& s = m.AddLayer("steppable", 1.0f);
  // A deep trench at i in [40, 55) (0.6 m wide) and a 0.4 m thick wall at i in [110, 120).
  for (int i = 40; i < 55; ++i)
    for (int j = 0; j < 150; ++j) m.elevation()(i, j) = -1.0f, s(i, j) = 0.0f;
  for (int i = 110; i < 120; ++i)
    for (int j = 0; j < 150; ++j) m.elevation()(i, j) = 1.0f, s(i, j) = 0.0f;
  for (int i : {39, 55, 109, 120}) s.row(i).setZero();  // the faces
  const HeightMap p = ProcessMap(m, {});
  const auto& f = p.layer("foothold");
  EXPECT_EQ(f(35, 70), 0.0f);  // 0.2 m from the trench: inside the 0.3 m margin
  EXPECT_EQ(f(30, 70), 1.0f);  // 0.4 m away
  EXPECT_EQ(f(61, 70), 0.0f);  // the far side too
  EXPECT_EQ(f(68, 70), 1.0f);
  EXPECT_EQ(f(106, 70), 1.0f);  // 0.12 m from the wall: no margin
  EXPECT_EQ(f(123, 70), 1.0f);
  EXPECT_EQ(f(114, 70), 0.0f);  // the wall itself
}

// A plane z = 0.1 x - 0.2 y + 1 at `resolution` over 8 m x 8 m from (-4, -4).
HeightMap PlaneMap(double resolution) {
  const int n = static_cast<int>(std::lround(8.0 / resolution));
  HeightMap m(n, n, resolution, Eigen::Vector2d::Constant(-4 + resolution / 2));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector2d c = m.CellCenter({i, j});
      m.elevation()(i, j) = static_cast<float>(0.1 * c.x() - 0.2 * c.y() + 1);
    }
  return m;
}

TEST(ResampleMap, PlanesStayPlanesBothWaysAndTheExtentIsKept) {
  for (const double from : {0.02, 0.08, 0.05}) {
    const HeightMap in = PlaneMap(from);
    const HeightMap out = ResampleMap(in, 0.04);
    ASSERT_EQ(out.rows(), 200) << from;
    ASSERT_EQ(out.cols(), 200) << from;
    EXPECT_NEAR(out.origin().x(), -3.98, 1e-12);
    EXPECT_NEAR(out.origin().y(), -3.98, 1e-12);
    double worst = 0;
    for (int i = 3; i < 197; ++i)  // away from the border, where the filter is clipped
      for (int j = 3; j < 197; ++j) {
        const Eigen::Vector2d c = out.CellCenter({i, j});
        worst = std::max(worst, std::abs(out.elevation()(i, j) - (0.1 * c.x() - 0.2 * c.y() + 1)));
      }
    EXPECT_LT(worst, 1e-5) << "from " << from << " m";
  }
}

TEST(ResampleMap, UnknownCellsAreLeftOutAndWideHolesStayUnknown) {
  HeightMap in = PlaneMap(0.02);
  in.elevation()(100, 100) =
      std::numeric_limits<float>::quiet_NaN();  // a single cell: filled from around it
  for (int i = 200; i < 240; ++i)
    for (int j = 200; j < 240; ++j) in.elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
  const HeightMap out = ResampleMap(in, 0.04);
  const Eigen::Vector2d c = out.CellCenter({50, 50});
  // The taps left tilt the filter's centroid by under a cell: within 1 mm on this slope.
  EXPECT_NEAR(out.elevation()(50, 50), 0.1 * c.x() - 0.2 * c.y() + 1, 1e-3);
  EXPECT_TRUE(std::isnan(out.elevation()(110, 110)));  // the middle of the 0.8 m hole
  EXPECT_FALSE(std::isnan(out.elevation()(98, 98)));   // outside it
}

TEST(ResampleMap, MasksStayMasksAndCeilingsAreNeverRaised) {
  HeightMap in(100, 100, 0.02);
  auto& steppable = in.AddLayer("steppable", 1.0f);
  auto& ceiling = in.AddLayer("ceiling", std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < 100; ++i) steppable(i, 51) = 0.0f;  // a one-cell crack
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 40; ++j) steppable(i, j) = 0.0f;
  ceiling(20, 20) = 0.9f;
  ceiling(21, 20) = 0.7f;
  const HeightMap out = ResampleMap(in, 0.04);
  ASSERT_EQ(out.rows(), 50);
  const auto& s = out.layer("steppable");
  EXPECT_TRUE((s.array() == 0.0f || s.array() == 1.0f).all());
  EXPECT_EQ(s(25, 10), 0.0f);
  EXPECT_EQ(s(25, 40), 1.0f);
  const auto& roof = out.layer("ceiling");
  EXPECT_EQ(roof(10, 10), 0.7f);  // input rows 20 and 21 fall into output row 10: the lower one
  EXPECT_TRUE(std::isnan(roof(30, 30)));
  EXPECT_THROW(ResampleMap(in, 0.0), InputError);
  EXPECT_THROW(ResampleMap(in, std::numeric_limits<double>::quiet_NaN()), InputError);
}

TEST(PoseLifting, PlaneFitGivesHeightRollAndPitch) {
  HeightMap m(100, 100, 0.04, {-2, -2});
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j)
      m.elevation()(i, j) = static_cast<float>(0.3 * m.CellCenter({i, j}).x() + 1.0);
  const Eigen::Vector3d normal = Eigen::Vector3d(-0.3, 0, 1).normalized();
  for (double yaw : {0.0, 0.7, 1.5708, -2.5}) {
    const auto p = LiftPose(m, 0.2, -0.1, yaw, {});
    ASSERT_TRUE(p.has_value());
    EXPECT_NEAR((p->Rotation() * Eigen::Vector3d::UnitZ() - normal).norm(), 0.0, 1e-3) << yaw;
    EXPECT_NEAR((p->position - Eigen::Vector3d(0.2, -0.1, 1.06) - 0.5 * normal).norm(), 0.0, 1e-3)
        << yaw;
    EXPECT_NEAR(p->yaw, yaw, 1e-12);
  }
  EXPECT_LT(LiftPose(m, 0.2, -0.1, 0.0, {})->pitch, 0.0);  // uphill ahead: nose up
  EXPECT_FALSE(LiftPose(m, 5.0, 0.0, 0.0, {}).has_value());
  EXPECT_FALSE(LiftPose(m, -1.95, 0.0, 0.0, {}).has_value());  // footprint over the border
}

// On a slope the base stands off the footprint centre (downhill, by the
// stance height times the slope's sine); LiftPoseAtBase puts the base at the
// asked position, and LiftedFrom gives the centre back.
TEST(PoseLifting, AtBaseThePoseStandsWhereAsked) {
  HeightMap m(100, 100, 0.04, {-2, -2});
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) {
      const Eigen::Vector2d c = m.CellCenter({i, j});
      m.elevation()(i, j) = static_cast<float>(0.3 * c.x() + 0.1 * std::sin(3 * c.y()));
    }
  const LiftOptions o;
  for (const double yaw : {0.0, 0.9, -2.0}) {
    const auto plain = LiftPose(m, 0.2, -0.1, yaw, o);
    ASSERT_TRUE(plain.has_value());
    EXPECT_GT((plain->position.head<2>() - Eigen::Vector2d(0.2, -0.1)).norm(),
              0.1);  // 0.5 sin(16.7 deg)
    EXPECT_NEAR((LiftedFrom(*plain, o.stance_height) - Eigen::Vector2d(0.2, -0.1)).norm(), 0.0,
                1e-9);
    const auto at = LiftPoseAtBase(m, 0.2, -0.1, yaw, o);
    ASSERT_TRUE(at.has_value()) << yaw;
    EXPECT_LE((at->position.head<2>() - Eigen::Vector2d(0.2, -0.1)).norm(), kBaseTolerance);
    EXPECT_NEAR(at->yaw, yaw, 1e-12);
  }
  EXPECT_FALSE(LiftPoseAtBase(m, 5.0, 0.0, 0.0, o).has_value());
}

// On rough ground the plane under the footprint jumps as cells enter and
// leave it, so the base need not settle on the asked position: the pose
// whose base comes nearest is taken when it is within kBaseSettle. Asked for
// the base of a pose LiftPose gives, LiftPoseAtBase finds one. With 8 full
// fixed-point steps and nothing but kBaseTolerance, it found none for 40% of
// them (d = 0.6), so refined paths and starts on rough ground were refused.
TEST(PoseLifting, AtBaseOnRoughGroundFindsAPoseNearTheAskedOne) {
  terrain::TerrainOptions to;
  const HeightMap m = terrain::GenerateTerrain(to, terrain::TerrainType::kRough, 0.6, 4);
  const LiftOptions o;
  RandomStream rng(17);
  int lifted = 0, found = 0, exact = 0;
  double worst = 0;
  for (int k = 0; k < 4000; ++k) {
    const double x = rng.Uniform(-3, 3), y = rng.Uniform(-3, 3), yaw = rng.Uniform(-3.1, 3.1);
    const auto plain = LiftPose(m, x, y, yaw, o);
    if (!plain) continue;
    ++lifted;
    // Ask for the base of a pose that exists: the fixed point has a solution.
    const Eigen::Vector2d want = plain->position.head<2>();
    const auto at = LiftPoseAtBase(m, want.x(), want.y(), yaw, o);
    if (!at) continue;
    ++found;
    const double miss = (at->position.head<2>() - want).norm();
    exact += miss <= kBaseTolerance;
    worst = std::max(worst, miss);
    EXPECT_LE(miss, kBaseSettle);
    EXPECT_NEAR(at->yaw, yaw, 1e-12);
  }
  std::printf("lift at base: %d of %d found (%d within %.0e m), worst miss %.4f m\n", found, lifted,
              exact, kBaseTolerance, worst);
  EXPECT_GT(lifted, 2000);
  EXPECT_GE(found, lifted * 999 / 1000);
  EXPECT_GE(exact, lifted * 2 / 3);
}

}  // namespace
}  // namespace stride::planner
