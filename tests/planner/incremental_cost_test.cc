// MotionCost::UpdateMap on a scrolling robot-centred map: LearnedMotionCost's
// incremental map pass answers edge queries as a whole SetMap of the new map
// does (motion_cost.h gives the policy on the reference height).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/planner/motion_cost.h"
#include "test_util.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

const std::string kStrideNet = STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors";
const std::string kArtPlanner = STRIDE_SOURCE_DIR "/weights/artplanner.safetensors";

// Ground of an endless world at `altitude`: hills and a hashed roughness; the
// `flat` world is level at the altitude but for boxes, so that its median
// stays the altitude whatever part of it a map shows.
float World(std::int64_t i, std::int64_t j, float altitude, bool flat) {
  if (flat) return altitude + (((i / 9) % 4 == 0 && (j / 11) % 3 == 0) ? 0.25f : 0.0f);
  std::uint64_t h = static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
                    static_cast<std::uint64_t>(j) * 0xC2B2AE3D27D4EB4Full;
  h ^= h >> 29, h *= 0xBF58476D1CE4E5B9ull, h ^= h >> 32;
  const double noise = static_cast<double>(h % 1000) / 1000.0 - 0.5;
  return static_cast<float>(altitude + 0.4 * std::sin(0.07 * i) * std::cos(0.05 * j) +
                            0.02 * noise);
}

// The 8 m x 8 m map at 4 cm whose cell (0, 0) is world cell (top, left).
HeightMap MapAt(std::int64_t top, std::int64_t left, float altitude, bool flat) {
  HeightMap m(200, 200, 0.04, {0.04 * static_cast<double>(top), 0.04 * static_cast<double>(left)});
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      m.elevation()(i, j) = World(top + i, left + j, altitude, flat);
  return m;
}

// Edges anywhere on the map, relative to its origin (MotionCost::Query).
std::vector<float> Edges(int count) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> pos(0.1f, 7.8f), step(-0.5f, 0.5f), yaw(-3.1f, 3.1f);
  std::vector<float> e;
  for (int k = 0; k < count; ++k) {
    const float x = pos(rng), y = pos(rng);
    e.insert(e.end(), {x, y, yaw(rng), x + step(rng), y + step(rng), yaw(rng)});
  }
  return e;
}

std::vector<float> Query(const MotionCost& cost, const std::vector<float>& edges) {
  std::vector<float> out(edges.size() / 2);
  cost.Query(edges.data(), static_cast<std::int64_t>(edges.size() / 6), out.data());
  return out;
}

double MaxDifference(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k)
    worst = std::max(worst, std::abs(static_cast<double>(a[k]) - b[k]));
  return worst;
}

struct Step {
  int dr, dc;
  std::vector<CellRect> changed;
};

// SetMap on the first map, then UpdateMap through `steps`; after each, the
// queries against a fresh SetMap of the same map: at most `tolerance` apart
// (normalised time and energy, risk).
void ExpectUpdatesMatchSetMap(const std::string& weights, float altitude, bool flat,
                              const std::vector<Step>& steps, double tolerance,
                              const std::string& what) {
  LearnedMotionCost incremental(weights, 1), fresh(weights, 1);
  const std::vector<float> edges = Edges(3000);
  std::int64_t top = 300, left = -100;
  HeightMap map = MapAt(top, left, altitude, flat);
  incremental.SetMap(map);
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const Step& s = steps[k];
    top += s.dr, left += s.dc;
    HeightMap next = MapAt(top, left, altitude, flat);
    // The previous map's changes stay on their ground; this step's are new.
    for (int i = 0; i < next.rows(); ++i)
      for (int j = 0; j < next.cols(); ++j)
        if (map.IsInside({i + s.dr, j + s.dc}))
          next.elevation()(i, j) = map.elevation()(i + s.dr, j + s.dc);
    for (const CellRect& r : s.changed)
      next.elevation().block(r.row0, r.col0, r.rows, r.cols).array() += 0.3f;
    incremental.UpdateMap(next, s.dr, s.dc, s.changed);
    fresh.SetMap(next);
    const double d = MaxDifference(Query(incremental, edges), Query(fresh, edges));
    EXPECT_LE(d, tolerance) << what << ", step " << k << " (" << s.dr << ", " << s.dc << ")";
    map = next;
  }
}

const std::vector<Step>& Steps() {
  static const std::vector<Step> steps{
      {4, 0, {}}, {6, -2, {{90, 100, 12, 20}}}, {0, 0, {{10, 10, 5, 5}}}, {-2, 4, {}},
      {5, 0, {}},  // not a multiple of the stride: whole pass
      {2, 2, {}}};
  return steps;
}

TEST(IncrementalCostTest, StrideNetUpdateMapQueriesAsSetMap) {
  // A relative network keeps the first map's reference: the same costs up to
  // the rounding of its zero-sum first layer on a constant.
  ExpectUpdatesMatchSetMap(kStrideNet, 250.0f, false, Steps(), 1e-5, "stride_net");
}

TEST(IncrementalCostTest, ArtPlannerUpdateMapQueriesAsSetMap) {
  // Raw heights relative to the map median: where the median moves (rough
  // ground) UpdateMap is a whole SetMap, the same bits.
  ExpectUpdatesMatchSetMap(kArtPlanner, 250.0f, false, {{4, 0, {}}, {2, -2, {{90, 90, 8, 8}}}}, 0.0,
                           "artplanner, rough ground");
  // Where it stays (level ground with boxes) the pass is incremental: its
  // 15x15 FFT layer rounds differently on a crop.
  ExpectUpdatesMatchSetMap(kArtPlanner, 250.0f, true, {{4, 0, {}}, {2, -2, {{90, 90, 8, 8}}}}, 1e-5,
                           "artplanner, level ground");
}

// Counts SetMap calls: the default UpdateMap is one.
class CountingCost : public MotionCost {
 public:
  void SetMap(const HeightMap&) override { ++set_maps; }
  void Query(const float*, std::int64_t, float*) const override {}
  int set_maps{0};
};

TEST(IncrementalCostTest, DefaultUpdateMapIsSetMap) {
  CountingCost cost;
  const HeightMap map = MapAt(0, 0, 0.0f, false);
  cost.UpdateMap(map, 4, 0, {{1, 2, 3, 4}});
  EXPECT_EQ(cost.set_maps, 1);
}

TEST(IncrementalCostTest, UpdateMapBeforeSetMapAndOnAnotherSizeIsSetMap) {
  LearnedMotionCost incremental(kStrideNet, 1), fresh(kStrideNet, 1);
  const std::vector<float> edges = Edges(500);
  const HeightMap map = MapAt(0, 0, 10.0f, false);
  incremental.UpdateMap(map, 2, 0, {});
  fresh.SetMap(map);
  EXPECT_EQ(Query(incremental, edges), Query(fresh, edges));
  HeightMap small(120, 130, 0.04);
  for (int i = 0; i < small.rows(); ++i)
    for (int j = 0; j < small.cols(); ++j) small.elevation()(i, j) = World(i, j, 3.0f, false);
  incremental.UpdateMap(small, 2, 0, {});
  fresh.SetMap(small);
  EXPECT_EQ(Query(incremental, edges), Query(fresh, edges));
}

TEST(IncrementalCostTest, UpdateMapRejectsRectanglesOffTheMap) {
  using stride::testing::ErrorOf;
  LearnedMotionCost cost(kStrideNet, 1);
  const HeightMap map = MapAt(0, 0, 0.0f, false);
  cost.SetMap(map);
  for (const CellRect& r :
       std::vector<CellRect>{{-1, 0, 2, 2}, {0, 0, -2, 2}, {199, 0, 2, 1}, {0, 150, 1, 51}}) {
    EXPECT_NE(ErrorOf([&] { cost.UpdateMap(map, 0, 0, {r}); }).find("changed rectangle 0"),
              std::string::npos);
    CountingCost counting;
    EXPECT_NE(ErrorOf([&] { counting.UpdateMap(map, 0, 0, {r}); }).find("changed rectangle 0"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace stride::planner
