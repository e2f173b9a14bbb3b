#include "stride/planner/reachability.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/mapping/layers.h"
#include "stride/planner/pose_lifting.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

ReachabilityBoxes TestBoxes() {
  // ANYmal-like (configs/robots/anymal_c.yaml): base frame at the base centre.
  ReachabilityBoxes b;
  b.torso = {{0, 0, 0}, {0.8, 0.45, 0.25}};
  b.feet = {BoxDescription{{0.28, 0.2, -0.5}, {0.25, 0.15, 0.2}},
            BoxDescription{{0.28, -0.2, -0.5}, {0.25, 0.15, 0.2}},
            BoxDescription{{-0.28, 0.2, -0.5}, {0.25, 0.15, 0.2}},
            BoxDescription{{-0.28, -0.2, -0.5}, {0.25, 0.15, 0.2}}};
  return b;
}

Pose3 At(double x, double y, double z, double yaw = 0, double roll = 0, double pitch = 0) {
  Pose3 p;
  p.position = {x, y, z};
  p.yaw = yaw;
  p.roll = roll;
  p.pitch = pitch;
  return p;
}

template <typename Checker>
void ExpectBasicCases() {
  HeightMap m(100, 100, 0.04, {-2, -2}, 0.0f);
  HeightMap::Layer foothold = HeightMap::Layer::Ones(100, 100);
  // A 0.2 m box at x in [0.8, 1.2], and an unsteppable patch around (-1, -1).
  for (int i = 70; i < 80; ++i)
    for (int j = 40; j < 60; ++j) m.elevation()(i, j) = 0.2f;
  for (int i = 15; i < 35; ++i)
    for (int j = 15; j < 35; ++j) foothold(i, j) = 0.0f;
  const Checker c(m, foothold, TestBoxes());
  EXPECT_TRUE(c.IsValid(At(0, 0, 0.5)));
  EXPECT_TRUE(c.IsValid(At(0, 0, 0.45, 0.7)));
  ReachabilityResult r = c.Check(At(0, 0, 0.1));  // torso in the ground
  EXPECT_FALSE(r.torso_clear);
  r = c.Check(At(0, 0, 0.75));  // feet in the air
  EXPECT_TRUE(r.torso_clear);
  for (bool f : r.foot_contact) EXPECT_FALSE(f);
  r = c.Check(At(1.0, 0, 0.3));  // torso on the box
  EXPECT_FALSE(r.torso_clear);
  r = c.Check(At(-0.72, -0.8, 0.5));  // the left feet over the unsteppable patch
  EXPECT_TRUE(r.torso_clear);
  EXPECT_FALSE(r.valid());
  r = c.Check(At(0, 0, -1.0));  // wholly buried: torso collides, feet touch
  EXPECT_FALSE(r.torso_clear);
  for (bool f : r.foot_contact) EXPECT_TRUE(f);
  EXPECT_FALSE(c.IsValid(At(0, 0, 0.5, 0, 0.0, 1.2)));  // pitched 70 deg: the torso digs in
}

TEST(FclReachability, BasicCases) { ExpectBasicCases<FclReachabilityChecker>(); }
TEST(GridReachability, BasicCases) { ExpectBasicCases<GridReachabilityChecker>(); }

TEST(Reachability, RejectsUnknownCellsAndMismatchedLayers) {
  HeightMap m(10, 10, 0.1);
  EXPECT_THROW(GridReachabilityChecker(m, HeightMap::Layer::Ones(5, 5), TestBoxes()), InputError);
  m.elevation()(3, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(FclReachabilityChecker(m, HeightMap::Layer::Ones(10, 10), TestBoxes()), InputError);
}

// Boxes grown (delta > 0) or shrunk by delta in every direction.
ReachabilityBoxes Grow(ReachabilityBoxes b, double delta) {
  b.torso.size.array() += 2 * delta;
  for (auto& f : b.feet) f.size.array() += 2 * delta;
  return b;
}

TEST(Reachability, GridCheckerAgreesWithFclOnRandomPoses) {
  terrain::TerrainOptions o;
  const HeightMap m = terrain::GenerateTerrain(o, terrain::TerrainType::kMixed, 0.6, 21);
  const HeightMap::Layer& foothold = m.layer("steppable");
  const ReachabilityBoxes boxes = TestBoxes();
  const FclReachabilityChecker fcl(m, foothold, boxes);
  const GridReachabilityChecker grid(m, foothold, boxes);
  const double res = m.resolution();
  const GridReachabilityChecker bigger(m, foothold, Grow(boxes, res)),
      smaller(m, foothold, Grow(boxes, -res));
  RandomStream rng(3);
  const int n = 100000;
  int agree = 0, valid = 0, near_edge = 0;
  double fcl_s = 0, grid_s = 0;
  for (int k = 0; k < n; ++k) {
    const double x = rng.Uniform(-3.2, 3.2), y = rng.Uniform(-3.2, 3.2);
    const double ground = m.HeightAt({x, y});
    // Poses as the planner lifts them: stance height over the ground, roll and
    // pitch perturbed by ArtPlanner's 3.3 and 10 degrees.
    const Pose3 p = At(x, y, ground + 0.5 + rng.Normal(0, 0.03), rng.Uniform(-3.14, 3.14),
                       rng.Normal(0, 0.058), rng.Normal(0, 0.175));
    const auto t0 = std::chrono::steady_clock::now();
    const ReachabilityResult a = fcl.Check(p);
    const auto t1 = std::chrono::steady_clock::now();
    const ReachabilityResult b = grid.Check(p);
    const auto t2 = std::chrono::steady_clock::now();
    EXPECT_EQ(grid.IsValid(p), b.valid()) << k;
    fcl_s += std::chrono::duration<double>(t1 - t0).count();
    grid_s += std::chrono::duration<double>(t2 - t1).count();
    valid += a.valid();
    if (a.valid() == b.valid()) {
      ++agree;
      continue;
    }
    // A disagreement must be a box within one cell of the terrain: the grid
    // answer flips when the boxes grow or shrink by one cell.
    const ReachabilityResult hi = bigger.Check(p), lo = smaller.Check(p);
    bool explained = true;
    if (a.torso_clear != b.torso_clear) explained = explained && hi.torso_clear != lo.torso_clear;
    for (int f = 0; f < 4; ++f)
      if (a.foot_contact[f] != b.foot_contact[f])
        explained = explained && hi.foot_contact[f] != lo.foot_contact[f];
    EXPECT_TRUE(explained) << "pose " << x << ", " << y << ", " << p.position.z();
    near_edge += explained;
  }
  const double agreement = static_cast<double>(agree) / n;
  RecordProperty("agreement", std::to_string(agreement));
  std::printf(
      "reachability: %d poses, %.4f%% agree, %d valid, %d disagreements near an edge; "
      "FCL %.1f us/pose, grid %.1f us/pose\n",
      n, 100 * agreement, valid, near_edge, 1e6 * fcl_s / n, 1e6 * grid_s / n);
  EXPECT_GE(agreement, 0.999);
  EXPECT_GT(valid, n / 20);  // the test is not all-invalid poses
  EXPECT_LT(valid, n - n / 20);
}

// The grid checker first compares the box's lowest point with the highest
// cell of every block of cells its tests read, and stops when the box is
// above them all. Single-cell spikes on the blocks' borders (and beside
// them) must still be seen, from every side: wherever FCL's answer is firm
// (the same with the boxes 2 mm larger and smaller), the grid's is the same.
// IsValid, which stops at the first part that fails, agrees with Check.
TEST(GridReachability, SpikesOnTileBordersAreSeenFromEverySide) {
  HeightMap m(64, 64, 0.04, {-1.28, -1.28}, 0.0f);
  const HeightMap::Layer foothold = HeightMap::Layer::Ones(64, 64);
  const int spikes[][2] = {{23, 24}, {24, 31}, {31, 40}, {39, 39}, {40, 23}};
  for (const auto& s : spikes) m.elevation()(s[0], s[1]) = 0.3f;
  const ReachabilityBoxes boxes = TestBoxes();
  const FclReachabilityChecker fcl(m, foothold, boxes), fcl_hi(m, foothold, Grow(boxes, 0.002)),
      fcl_lo(m, foothold, Grow(boxes, -0.002));
  const GridReachabilityChecker grid(m, foothold, boxes);
  RandomStream rng(8);
  int firm = 0, touching = 0, valid = 0;
  for (int k = 0; k < 6000; ++k) {
    // The torso's underside 0.2-0.32 m up, near a spike (top 0.3 m).
    const auto& s = spikes[k % 5];
    const Eigen::Vector2d c = m.CellCenter({s[0], s[1]});
    const double yaw = rng.Uniform(-3.14, 3.14), z = rng.Uniform(0.325, 0.445);
    const Pose3 p = At(c.x() + rng.Uniform(-0.6, 0.6), c.y() + rng.Uniform(-0.6, 0.6), z, yaw,
                       rng.Normal(0, 0.05), rng.Normal(0, 0.1));
    const ReachabilityResult g = grid.Check(p);
    EXPECT_EQ(grid.IsValid(p), g.valid()) << k;
    valid += g.valid();
    const bool a = fcl.Check(p).torso_clear;
    if (fcl_hi.Check(p).torso_clear != a || fcl_lo.Check(p).torso_clear != a) continue;
    ++firm;
    touching += !a;
    EXPECT_EQ(g.torso_clear, a) << "pose " << k << " at " << p.position.transpose();
  }
  // A face of the level torso within a cell of a spike across a block
  // border: only the spike's triangles, in the row or column just past the
  // box's cells, reach into it (touching below 0.3 (1 - d / res), clear above).
  const double res = m.resolution(), half[2] = {0.4, 0.225};
  const int across[][4] = {{24, 40, 0, 1}, {23, 40, 0, -1}, {40, 24, 1, 1}, {40, 23, 1, -1}};
  for (const auto& [i, j, axis, side] : across) {
    HeightMap one(64, 64, 0.04, {-1.28, -1.28}, 0.0f);
    one.elevation()(i, j) = 0.3f;
    const FclReachabilityChecker fcl_one(one, foothold, boxes);
    const GridReachabilityChecker grid_one(one, foothold, boxes);
    for (const double d : {0.005, 0.01, 0.02, 0.03}) {
      const double reach = 0.3 * (1 - d / res);
      for (const double bottom : {reach - 0.02, reach + 0.02}) {
        Eigen::Vector2d base = one.CellCenter({i, j});
        base[axis] -= side * (d + half[axis]);
        const Pose3 p = At(base.x(), base.y(), bottom + 0.125);
        const bool clear = bottom > reach;
        EXPECT_EQ(fcl_one.Check(p).torso_clear, clear) << i << "," << j << " d " << d;
        EXPECT_EQ(grid_one.Check(p).torso_clear, clear) << i << "," << j << " d " << d;
      }
    }
  }
  EXPECT_GT(firm, 5000);
  EXPECT_GT(touching, 500);  // spikes in the torso
  EXPECT_LT(touching, firm - 500);
  EXPECT_GT(valid, 100);
}

// A flat floor with a slab overhang: ceiling at `under` over x in [0.4, 1.2).
HeightMap MapWithSlab(float under) {
  HeightMap m(100, 100, 0.04, {-2, -2}, 0.0f);
  HeightMap::Layer& c = m.AddLayer("ceiling", std::numeric_limits<float>::quiet_NaN());
  for (int i = 60; i < 80; ++i)
    for (int j = 0; j < 100; ++j) c(i, j) = under;
  return m;
}

template <typename Checker>
void ExpectCeilingCases() {
  const HeightMap::Layer foothold = HeightMap::Layer::Ones(100, 100);
  // Torso 0.25 m tall, centred 0.5 m up: its top at 0.625 m.
  const HeightMap low = MapWithSlab(0.6f), high = MapWithSlab(0.7f);
  const Checker under_low(low, foothold, TestBoxes()), under_high(high, foothold, TestBoxes());
  EXPECT_FALSE(under_low.Check(At(0.8, 0, 0.5)).torso_clear);  // the slab cuts the torso's top
  EXPECT_TRUE(under_high.IsValid(At(0.8, 0, 0.5)));            // 7.5 cm to spare
  EXPECT_TRUE(under_low.IsValid(At(0.8, 0, 0.45)));            // crouched: 2.5 cm to spare
  // Beside the slab: its edge is at x = 0.38 m (the square of cell 60), the
  // torso's front at x = -0.05 + 0.4 = 0.35 m. Yawed 90 degrees it is narrower.
  EXPECT_TRUE(under_low.IsValid(At(-0.05, 0, 0.5)));
  EXPECT_FALSE(under_low.Check(At(0.0, 0, 0.5)).torso_clear);
  EXPECT_TRUE(under_low.IsValid(At(0.13, 0, 0.5, M_PI / 2)));
  // Pitched up 15 degrees under the high slab: the front corner rises into it.
  EXPECT_FALSE(under_high.Check(At(0.8, 0, 0.5, 0, 0, -0.26)).torso_clear);
  // Wholly inside the slab (a column far above): not clear either.
  EXPECT_FALSE(under_low.Check(At(0.8, 0, 5.0)).torso_clear);
}

TEST(FclReachability, CeilingCases) { ExpectCeilingCases<FclReachabilityChecker>(); }
TEST(GridReachability, CeilingCases) { ExpectCeilingCases<GridReachabilityChecker>(); }

TEST(Reachability, RejectsAnInfiniteCeiling) {
  HeightMap m = MapWithSlab(0.6f);
  m.layer("ceiling")(3, 3) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(GridReachabilityChecker(m, HeightMap::Layer::Ones(100, 100), TestBoxes()),
               InputError);
}

TEST(Reachability, GridCheckerAgreesWithFclUnderRandomCeilings) {
  // Flat ground (the torso never reaches it here) under patches of ceiling,
  // flat or tilted, at random heights around the torso's top.
  HeightMap m(160, 160, 0.04, {-3.2, -3.2}, 0.0f);
  HeightMap::Layer& c = m.AddLayer("ceiling", std::numeric_limits<float>::quiet_NaN());
  RandomStream layout(11);
  for (int patch = 0; patch < 40; ++patch) {
    const int i0 = static_cast<int>(layout.UniformInt(0, m.rows() - 30)),
              j0 = static_cast<int>(layout.UniformInt(0, m.cols() - 30));
    const int di = static_cast<int>(layout.UniformInt(3, 30)),
              dj = static_cast<int>(layout.UniformInt(3, 30));
    const double base = layout.Uniform(0.5, 0.9), tilt = layout.Uniform(-0.01, 0.01);
    for (int i = i0; i < i0 + di; ++i)
      for (int j = j0; j < j0 + dj; ++j) c(i, j) = static_cast<float>(base + tilt * (i - i0));
  }
  const HeightMap::Layer foothold = HeightMap::Layer::Ones(m.rows(), m.cols());
  const ReachabilityBoxes boxes = TestBoxes();
  const FclReachabilityChecker fcl(m, foothold, boxes);
  const GridReachabilityChecker grid(m, foothold, boxes);
  RandomStream rng(4);
  const int n = 20000;
  int agree = 0, blocked = 0;
  for (int k = 0; k < n; ++k) {
    const double x = rng.Uniform(-3.0, 3.0), y = rng.Uniform(-3.0, 3.0);
    const Pose3 p = At(x, y, 0.5 + rng.Normal(0, 0.03), rng.Uniform(-3.14, 3.14),
                       rng.Normal(0, 0.058), rng.Normal(0, 0.175));
    const bool a = fcl.Check(p).torso_clear, b = grid.Check(p).torso_clear;
    agree += a == b;
    blocked += !a;
  }
  std::printf("ceiling: %d poses, %d torso checks agree, %d blocked\n", n, agree, blocked);
  // Both tests are exact against the same columns: only poses touching within
  // rounding could differ.
  EXPECT_GE(agree, n - 2);
  EXPECT_GT(blocked, n / 10);
  EXPECT_LT(blocked, n - n / 10);
}

// A window of `m` (every layer), rows i0.., columns j0.., in the same frame.
HeightMap Window(const HeightMap& m, int i0, int j0, int rows, int cols) {
  HeightMap w(rows, cols, m.resolution(), m.CellCenter({i0, j0}));
  w.elevation() = m.elevation().block(i0, j0, rows, cols);
  for (const auto& name : m.LayerNames()) w.SetLayer(name, m.layer(name).block(i0, j0, rows, cols));
  return w;
}

// Whether cell range `c` (rows i0..i1, columns j0..j1) lies on `m`.
bool OnMap(const HeightMap& m, int i0, int i1, int j0, int j1) {
  return i0 >= 0 && j0 >= 0 && i1 < m.rows() && j1 < m.cols();
}

// Whether every cell that lifting a pose at (x, y, yaw) and checking `p` read lies on `m`.
bool ReadsOnMap(const HeightMap& m, const GridReachabilityChecker& checker, const LiftOptions& lift,
                double x, double y, double yaw, const Pose3& p) {
  const auto [lo, hi] = FootprintCells(m, x, y, yaw, lift);
  if (!OnMap(m, lo.i, hi.i, lo.j, hi.j)) return false;
  for (const auto& c : checker.ReadRanges(p))
    if (!OnMap(m, c.i0, c.i1, c.j0, c.j1)) return false;
  return true;
}

HeightMap MixedWithCeiling(int seed) {
  terrain::TerrainOptions o;
  HeightMap m = terrain::GenerateTerrain(o, terrain::TerrainType::kMixed, 0.6, seed);
  HeightMap::Layer& ceiling =
      m.AddLayer(mapping::kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
  for (int i = 40; i < 70; ++i)
    for (int j = 60; j < 140; ++j) ceiling(i, j) = m.elevation()(i, j) + 0.75f;
  return m;
}

// Replan carries a vertex over from a scrolled map without checking it
// again when every cell its lifting and its check read is still on the map:
// then its answer must not depend on where the map ends. Near the border it may.
TEST(GridReachability, APoseThatReadsWithinTheMapDoesNotSeeItsEnd) {
  const HeightMap m = MixedWithCeiling(5);
  const HeightMap w = Window(m, 30, 20, 120, 150);
  const ReachabilityBoxes boxes = TestBoxes();
  const GridReachabilityChecker whole(m, m.layer("steppable"), boxes),
      part(w, w.layer("steppable"), boxes);
  LiftOptions lift;
  lift.footprint = boxes.torso.size.head<2>();
  RandomStream rng(8);
  int within = 0, checked = 0, differ_outside = 0, lifted = 0;
  for (int k = 0; k < 40000; ++k) {
    // Anywhere over the window, up to half a robot past its edges.
    const Eigen::Vector2d lo = w.origin() - Eigen::Vector2d::Constant(0.4);
    const double x = rng.Uniform(lo.x(), lo.x() + 120 * w.resolution() + 0.8);
    const double y = rng.Uniform(lo.y(), lo.y() + 150 * w.resolution() + 0.8);
    const double yaw = rng.Uniform(-3.14, 3.14);
    const auto whole_pose = LiftPose(m, x, y, yaw, lift);
    if (!whole_pose) continue;
    Pose3 p = *whole_pose;
    p.position.z() += rng.Normal(0, 0.03);
    const ReachabilityResult a = whole.Check(p), b = part.Check(p);
    const bool same = a.torso_clear == b.torso_clear && a.foot_contact == b.foot_contact;
    ++checked;
    if (ReadsOnMap(w, part, lift, x, y, yaw, p)) {
      ++within;
      const auto part_pose = LiftPose(w, x, y, yaw, lift);
      ASSERT_TRUE(part_pose.has_value()) << k;
      ++lifted;
      EXPECT_NEAR((whole_pose->position - part_pose->position).norm(), 0.0, 1e-9) << k;
      EXPECT_TRUE(same) << "pose " << k << " at " << x << ", " << y;
      EXPECT_EQ(whole.IsValid(p), part.IsValid(p)) << k;
    } else {
      differ_outside += !same;
    }
  }
  std::printf("%d checked, %d read within the window; %d outside it answer otherwise\n", checked,
              within, differ_outside);
  EXPECT_GT(within, checked / 3);
  EXPECT_GT(differ_outside, 100);  // the map's end does matter past the ranges
}

// Replan checks a carried vertex again only when a changed cell lies in what
// its lifting and its check read: changes anywhere else must not matter.
TEST(GridReachability, ChangesOutsideTheCellsAPoseReadsDoNotChangeItsAnswer) {
  const HeightMap m = MixedWithCeiling(6);
  const ReachabilityBoxes boxes = TestBoxes();
  const GridReachabilityChecker checker(m, m.layer("steppable"), boxes);
  LiftOptions lift;
  lift.footprint = boxes.torso.size.head<2>();
  RandomStream rng(9);
  int tested = 0, valid = 0;
  for (int k = 0; k < 400 && tested < 150; ++k) {
    const double x = rng.Uniform(-3.0, 3.0), y = rng.Uniform(-3.0, 3.0);
    const double yaw = rng.Uniform(-3.14, 3.14);
    const auto pose = LiftPose(m, x, y, yaw, lift);
    if (!pose || !ReadsOnMap(m, checker, lift, x, y, yaw, *pose)) continue;
    // Every cell outside the ranges gets new heights, footholds and ceilings.
    HeightMap::Layer read = HeightMap::Layer::Zero(m.rows(), m.cols());
    const auto [lo, hi] = FootprintCells(m, x, y, yaw, lift);
    read.block(lo.i, lo.j, hi.i - lo.i + 1, hi.j - lo.j + 1).setOnes();
    for (const auto& c : checker.ReadRanges(*pose))
      read.block(c.i0, c.j0, c.i1 - c.i0 + 1, c.j1 - c.j0 + 1).setOnes();
    HeightMap changed = m;
    HeightMap::Layer& steppable = changed.layer("steppable");
    HeightMap::Layer& ceiling = changed.layer(mapping::kCeilingLayer);
    for (int i = 0; i < m.rows(); ++i)
      for (int j = 0; j < m.cols(); ++j) {
        if (read(i, j) != 0) continue;
        changed.elevation()(i, j) += static_cast<float>(rng.Uniform(-0.6, 0.6));
        steppable(i, j) = rng.Uniform() < 0.5 ? 1.0f : 0.0f;
        ceiling(i, j) = rng.Uniform() < 0.5 ? changed.elevation()(i, j) + 0.6f
                                            : std::numeric_limits<float>::quiet_NaN();
      }
    const GridReachabilityChecker after(changed, steppable, boxes);
    const auto again = LiftPose(changed, x, y, yaw, lift);
    ASSERT_TRUE(again.has_value()) << k;
    EXPECT_EQ((again->position - pose->position).norm(), 0.0) << k;
    const ReachabilityResult a = checker.Check(*pose), b = after.Check(*pose);
    EXPECT_EQ(a.torso_clear, b.torso_clear) << k;
    EXPECT_EQ(a.foot_contact, b.foot_contact) << k;
    EXPECT_EQ(checker.IsValid(*pose), after.IsValid(*pose)) << k;
    ++tested;
    valid += a.valid();
  }
  EXPECT_EQ(tested, 150);
  EXPECT_GT(valid, 10);  // valid poses too, not only failing ones
}

}  // namespace
}  // namespace stride::planner
