#include "stride/planner/map_processing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "stride/core/error.h"
#include "stride/planner/pose_lifting.h"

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
  // Telea is first order: on a 27 deg slope, within 4 cm across a 24 cm hole.
  for (int i = 30; i < 36; ++i) EXPECT_NEAR(p.elevation()(i, 33), 0.02f * i, 0.04f) << i;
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
  EXPECT_EQ(f(35, 70), 0.0f);   // 0.2 m from the trench: inside the 0.3 m margin
  EXPECT_EQ(f(30, 70), 1.0f);   // 0.4 m away
  EXPECT_EQ(f(61, 70), 0.0f);   // the far side too
  EXPECT_EQ(f(68, 70), 1.0f);
  EXPECT_EQ(f(106, 70), 1.0f);  // 0.12 m from the wall: no margin
  EXPECT_EQ(f(123, 70), 1.0f);
  EXPECT_EQ(f(114, 70), 0.0f);  // the wall itself
}

TEST(PoseLifting, PlaneFitGivesHeightRollAndPitch) {
  HeightMap m(100, 100, 0.04, {-2, -2});
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) m.elevation()(i, j) = static_cast<float>(0.3 * m.CellCenter({i, j}).x() + 1.0);
  const Eigen::Vector3d normal = Eigen::Vector3d(-0.3, 0, 1).normalized();
  for (double yaw : {0.0, 0.7, 1.5708, -2.5}) {
    const auto p = LiftPose(m, 0.2, -0.1, yaw, {});
    ASSERT_TRUE(p.has_value());
    EXPECT_NEAR((p->Rotation() * Eigen::Vector3d::UnitZ() - normal).norm(), 0.0, 1e-3) << yaw;
    EXPECT_NEAR((p->position - Eigen::Vector3d(0.2, -0.1, 1.06) - 0.5 * normal).norm(), 0.0, 1e-3) << yaw;
    EXPECT_NEAR(p->yaw, yaw, 1e-12);
  }
  EXPECT_LT(LiftPose(m, 0.2, -0.1, 0.0, {})->pitch, 0.0);  // uphill ahead: nose up
  EXPECT_FALSE(LiftPose(m, 5.0, 0.0, 0.0, {}).has_value());
  EXPECT_FALSE(LiftPose(m, -1.95, 0.0, 0.0, {}).has_value());  // footprint over the border
}

}  // namespace
}  // namespace stride::planner
