// CostModel::UpdateFeatures: the map pass of a scrolled, partly changed map
// from the previous map's features. Every case compares against a whole
// ComputeMapFeatures of the new map: the same bits where the network runs
// direct convolutions (stride_net; ArtPlanner with fft_convolution off),
// within 1e-5 of the features' RMS where its 15x15 layer runs as an FFT.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/inference/cost_model.h"
#include "test_util.h"

namespace stride::inference {
namespace {

const std::string kStrideNet = STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors";
const std::string kArtPlanner = STRIDE_SOURCE_DIR "/weights/artplanner.safetensors";

// A robot-centred map cut from an endless deterministic world: cell (i, j) of
// a map whose first cell is world cell (top, left) holds World(top + i, left + j),
// so a map moved by (dr, dc) cells shows the previous map's cell (i + dr, j + dc).
float World(std::int64_t i, std::int64_t j) {
  // Hills, a step and a little hashed roughness, at an altitude that makes
  // the reference matter for float precision.
  std::uint64_t h = static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
                    static_cast<std::uint64_t>(j) * 0xC2B2AE3D27D4EB4Full;
  h ^= h >> 29, h *= 0xBF58476D1CE4E5B9ull, h ^= h >> 32;
  const double noise = static_cast<double>(h % 1000) / 1000.0 - 0.5;
  const double hills =
      0.4 * std::sin(0.07 * i) * std::cos(0.05 * j) + 0.2 * std::sin(0.013 * (i + 2 * j));
  const double step = (i + j) % 97 < 40 ? 0.15 : 0.0;
  return static_cast<float>(120.0 + hills + step + 0.02 * noise);
}

struct TestMap {
  int rows{0}, cols{0};
  std::int64_t top{0}, left{0};  // world cell of cell (0, 0)
  std::vector<float> heights;
  MapView View() const {
    // The origin moves with the map, as a robot-centred map's does.
    return {heights.data(),
            rows,
            cols,
            0.04,
            0.04 * static_cast<double>(top),
            -3.0 + 0.04 * static_cast<double>(left)};
  }
};

TestMap MakeMap(int rows, int cols, std::int64_t top, std::int64_t left) {
  TestMap m{rows, cols, top, left, std::vector<float>(static_cast<std::size_t>(rows) * cols)};
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      m.heights[static_cast<std::size_t>(i) * cols + j] = World(top + i, left + j);
  return m;
}

// `m` moved by (dr, dc) cells: the ground both maps show keeps the heights
// of `m` (changes included), the rest is new ground from the world.
TestMap Moved(const TestMap& m, int dr, int dc) {
  TestMap next = MakeMap(m.rows, m.cols, m.top + dr, m.left + dc);
  for (int i = 0; i < m.rows; ++i)
    for (int j = 0; j < m.cols; ++j) {
      const std::int64_t pi = std::int64_t{i} + dr, pj = std::int64_t{j} + dc;
      if (pi >= 0 && pi < m.rows && pj >= 0 && pj < m.cols)
        next.heights[static_cast<std::size_t>(i) * m.cols + j] =
            m.heights[static_cast<std::size_t>(pi) * m.cols + pj];
    }
  return next;
}

// New sensor data: heights in `r` raised by a bump (the same ground now looks different).
void Change(TestMap& m, const CellRect& r, float dz) {
  for (int i = r.row0; i < r.row0 + r.rows; ++i)
    for (int j = r.col0; j < r.col0 + r.cols; ++j)
      m.heights[static_cast<std::size_t>(i) * m.cols + j] += dz * (1.0f + 0.1f * ((i + j) % 3));
}

CostModel Model(const std::string& path, int threads, bool fft = true) {
  CostModel::Options o;
  o.num_threads = threads;
  o.fft_convolution = fft;
  return CostModel::Load(path, o);
}

// `got` against the whole map pass of `map`: bit for bit when `tolerance` is 0,
// else max |difference| <= tolerance * RMS of the features.
void ExpectWholeMapPass(const CostModel& model, const TestMap& map, float reference,
                        const FeatureMap& got, double tolerance, const std::string& what) {
  const FeatureMap want = model.ComputeMapFeatures(map.View(), reference);
  ASSERT_EQ(got.channels, want.channels) << what;
  ASSERT_EQ(got.rows, want.rows) << what;
  ASSERT_EQ(got.cols, want.cols) << what;
  ASSERT_EQ(got.values.size(), want.values.size()) << what;
  EXPECT_EQ(got.origin_x, want.origin_x) << what;
  EXPECT_EQ(got.origin_y, want.origin_y) << what;
  EXPECT_EQ(got.resolution, want.resolution) << what;
  EXPECT_EQ(got.stride, want.stride) << what;
  EXPECT_EQ(got.offset, want.offset) << what;
  EXPECT_EQ(got.window, want.window) << what;
  double sq = 0.0, worst = 0.0;
  std::size_t differ = 0, first = 0;
  for (std::size_t k = 0; k < want.values.size(); ++k) {
    sq += double(want.values[k]) * want.values[k];
    const double e = std::abs(double(got.values[k]) - want.values[k]);
    if (!(e <= worst)) worst = e;  // NaN counts as the worst
    if (got.values[k] != want.values[k] || std::isnan(got.values[k])) {
      if (differ++ == 0) first = k;
    }
  }
  const double rms = std::sqrt(sq / static_cast<double>(want.values.size()));
  if (tolerance == 0.0) {
    const std::size_t plane = static_cast<std::size_t>(want.rows) * want.cols;
    EXPECT_EQ(differ, 0u) << what << ": " << differ << " features differ, the first (channel "
                          << first / plane << ", u " << first % plane / want.cols << ", v "
                          << first % want.cols << ") by " << worst << " at most";
  } else {
    EXPECT_LE(worst, tolerance * rms) << what << ": max difference " << worst << ", RMS " << rms;
  }
}

struct Move {
  int dr, dc;                     // shift of the map, cells
  std::vector<CellRect> changed;  // then new data in these (new map) rectangles
};

// Starts from the whole map pass of a rows x cols map, applies `moves` one
// after another with UpdateFeatures and checks every result.
void RunMoves(const CostModel& model, int rows, int cols, const std::vector<Move>& moves,
              double tolerance, const std::string& what) {
  TestMap map = MakeMap(rows, cols, 1000, -400);
  const float reference = model.ReferenceHeight(map.View());
  FeatureMap f = model.ComputeMapFeatures(map.View(), reference);
  Workspace ws;
  for (std::size_t k = 0; k < moves.size(); ++k) {
    const Move& mv = moves[k];
    TestMap next = Moved(map, mv.dr, mv.dc);
    for (const CellRect& r : mv.changed) Change(next, r, 0.3f);
    const float* data = f.values.data();
    model.UpdateFeatures(next.View(), reference, mv.dr, mv.dc, mv.changed, &f, &ws);
    EXPECT_EQ(f.values.data(), data) << "the features were reallocated";
    const std::string step = what + ", move " + std::to_string(k) + " (" + std::to_string(mv.dr) +
                             ", " + std::to_string(mv.dc) + ")";
    ExpectWholeMapPass(model, next, reference, f, tolerance, step);
    map = next;
  }
}

// The moves a replanner makes: scrolls by multiples of the feature stride
// along rows, cols and both, positive and negative, then none.
const std::vector<Move>& Scrolls() {
  static const std::vector<Move> moves{{2, 0, {}},  {-4, 0, {}}, {0, 2, {}}, {0, -6, {}},
                                       {4, -2, {}}, {-2, 4, {}}, {0, 0, {}}};
  return moves;
}

// New sensor data without a move: a rectangle in the middle, one at a
// corner, one cell, two at once, an empty one.
const std::vector<Move>& Changes() {
  static const std::vector<Move> moves{{0, 0, {{55, 47, 9, 12}}},
                                       {0, 0, {{0, 0, 3, 4}}},
                                       {0, 0, {{70, 33, 1, 1}}},
                                       {0, 0, {{10, 80, 5, 30}, {100, 5, 21, 6}}},
                                       {0, 0, {{60, 60, 0, 5}}}};
  return moves;
}

// Both together, and moves that cannot reuse anything: shifts off the stride
// grid and past the map's side.
const std::vector<Move>& Mixed() {
  static const std::vector<Move> moves{{2, -4, {{40, 50, 8, 8}}},
                                       {-6, 2, {{0, 0, 121, 3}, {90, 70, 30, 40}}},
                                       {5, 0, {}},
                                       {0, -3, {{20, 20, 5, 5}}},
                                       {1, 1, {}},
                                       {250, 0, {}},
                                       {-2000, 4000, {}},
                                       {120, -110, {}},
                                       {2, 2, {}}};
  return moves;
}

TEST(IncrementalMapPassTest, StrideNetScrollsGiveTheWholeMapPassBitForBit) {
  const CostModel model = Model(kStrideNet, 1);
  RunMoves(model, 121, 110, Scrolls(), 0.0, "stride_net scrolls");
}

TEST(IncrementalMapPassTest, StrideNetChangedRectanglesGiveTheWholeMapPassBitForBit) {
  const CostModel model = Model(kStrideNet, 1);
  RunMoves(model, 121, 110, Changes(), 0.0, "stride_net changes");
}

TEST(IncrementalMapPassTest, StrideNetScrollsWithChangesAndFallbacksGiveTheWholeMapPass) {
  const CostModel model = Model(kStrideNet, 1);
  RunMoves(model, 121, 110, Mixed(), 0.0, "stride_net mixed");
}

TEST(IncrementalMapPassTest, StrideNetOnThePlannersMapWithTwoThreads) {
  // The planner's 200 x 200 map, scrolled as a walking robot's is.
  const CostModel model = Model(kStrideNet, 2);
  RunMoves(model, 200, 200, {{4, 0, {}}, {4, 2, {{90, 90, 12, 12}}}, {6, -2, {}}, {-5, 0, {}}}, 0.0,
           "stride_net 200 x 200, 2 threads");
}

TEST(IncrementalMapPassTest, StrideNetWithTwoThreadsGivesTheBitsOfOne) {
  const CostModel one = Model(kStrideNet, 1), two = Model(kStrideNet, 2);
  TestMap map = MakeMap(121, 110, 7, 9);
  const float reference = one.ReferenceHeight(map.View());
  FeatureMap a = one.ComputeMapFeatures(map.View(), reference), b = a;
  TestMap next = MakeMap(121, 110, 9, 5);
  Change(next, {30, 30, 10, 10}, 0.2f);
  one.UpdateFeatures(next.View(), reference, 2, -4, {{30, 30, 10, 10}}, &a);
  two.UpdateFeatures(next.View(), reference, 2, -4, {{30, 30, 10, 10}}, &b);
  EXPECT_EQ(a.values, b.values);
  RunMoves(two, 121, 110, Mixed(), 0.0, "stride_net mixed, 2 threads");
}

TEST(IncrementalMapPassTest, ArtPlannerWithFftIsWithinRounding) {
  for (int threads : {1, 2}) {
    const CostModel model = Model(kArtPlanner, threads);
    const std::string what = "artplanner (fft), " + std::to_string(threads) + " thread(s)";
    RunMoves(model, 121, 110, Scrolls(), 1e-5, what + ", scrolls");
    RunMoves(model, 121, 110, Changes(), 1e-5, what + ", changes");
    if (threads == 1) RunMoves(model, 121, 110, Mixed(), 1e-5, what + ", mixed");
  }
}

TEST(IncrementalMapPassTest, ArtPlannerWithDirectConvolutionsIsBitForBit) {
  const CostModel model = Model(kArtPlanner, 2, /*fft=*/false);
  RunMoves(model, 121, 110, {{2, -2, {{50, 50, 6, 6}}}, {0, 4, {}}, {3, 0, {}}}, 0.0,
           "artplanner (direct)");
}

TEST(IncrementalMapPassTest, KeptFeaturesAreMovedAndTheRestRecomputed) {
  // Marks in the old features show which were moved: a marked feature whose
  // window stays on unchanged ground keeps its mark at its new index; one
  // whose window meets a changed rectangle is recomputed.
  const CostModel model = Model(kStrideNet, 1);
  const TestMap map = MakeMap(200, 200, 0, 0);
  const float reference = model.ReferenceHeight(map.View());
  FeatureMap f = model.ComputeMapFeatures(map.View(), reference);
  const int c = 3;
  const std::size_t plane = static_cast<std::size_t>(f.rows) * f.cols;
  // A (4, -2) cell shift moves old feature (u, v) to (u - 2, v + 1).
  f.values[c * plane + 40 * f.cols + 40] = 1234.5f;  // to (38, 41): kept
  f.values[c * plane + 50 * f.cols + 5] = 1234.5f;   // to (48, 6): meets the change
  f.values[c * plane + 1 * f.cols + 75] = 1234.5f;   // leaves the map
  TestMap next = MakeMap(200, 200, 4, -2);
  const CellRect changed{100, 20, 4, 4};  // in the windows of features [26, 52) x [0, 12)
  Change(next, changed, 0.3f);
  model.UpdateFeatures(next.View(), reference, 4, -2, {changed}, &f);
  EXPECT_EQ(f.At(c, 38, 41), 1234.5f);
  const FeatureMap want = model.ComputeMapFeatures(next.View(), reference);
  EXPECT_EQ(f.At(c, 48, 6), want.At(c, 48, 6));
  f.values[c * plane + 38 * f.cols + 41] = want.At(c, 38, 41);
  EXPECT_EQ(f.values, want.values);
}

TEST(IncrementalMapPassTest, FeaturesOfAnotherMapOrModelAreRecomputed) {
  const CostModel stride_net = Model(kStrideNet, 1), artplanner = Model(kArtPlanner, 1);
  const TestMap map = MakeMap(121, 110, 0, 0);
  const float reference = stride_net.ReferenceHeight(map.View());
  // Another size, another model, an empty FeatureMap: everything recomputed.
  const TestMap small = MakeMap(80, 110, 0, 0);
  FeatureMap f = stride_net.ComputeMapFeatures(small.View(), reference);
  stride_net.UpdateFeatures(map.View(), reference, 0, 0, {}, &f);
  ExpectWholeMapPass(stride_net, map, reference, f, 0.0, "features of a smaller map");
  f = artplanner.ComputeMapFeatures(map.View(), reference);
  stride_net.UpdateFeatures(map.View(), reference, 2, 2, {}, &f);
  ExpectWholeMapPass(stride_net, map, reference, f, 0.0, "features of another model");
  f = FeatureMap{};
  stride_net.UpdateFeatures(map.View(), reference, 0, 0, {}, &f);
  ExpectWholeMapPass(stride_net, map, reference, f, 0.0, "no features");
}

TEST(IncrementalMapPassTest, ManyChangedRectanglesGiveTheWholeMapPass) {
  // More rectangles than the crop planner merges one by one (their bounding box).
  const CostModel model = Model(kStrideNet, 1);
  const TestMap map = MakeMap(121, 110, 0, 0);
  const float reference = model.ReferenceHeight(map.View());
  FeatureMap f = model.ComputeMapFeatures(map.View(), reference);
  TestMap next = MakeMap(121, 110, -2, 0);
  std::vector<CellRect> changed;
  for (int k = 0; k < 100; ++k) changed.push_back({40 + k % 10, 30 + (7 * k) % 20, 1, 2});
  for (const CellRect& r : changed) Change(next, r, 0.05f);
  model.UpdateFeatures(next.View(), reference, -2, 0, changed, &f);
  ExpectWholeMapPass(model, next, reference, f, 0.0, "100 changed rectangles");
}

TEST(IncrementalMapPassTest, MapPassWithAReferenceIsTheMapPassOfTheShiftedMap) {
  const CostModel model = Model(kArtPlanner, 1);
  const TestMap map = MakeMap(60, 64, 0, 0);
  const FeatureMap a = model.ComputeMapFeatures(map.View());
  const FeatureMap b = model.ComputeMapFeatures(map.View(), model.ReferenceHeight(map.View()));
  EXPECT_EQ(a.values, b.values);
  std::vector<float> shifted = map.heights;
  for (float& h : shifted) h -= 120.0f;
  MapView view = map.View();
  view.heights = shifted.data();
  EXPECT_EQ(model.ComputeMapFeatures(map.View(), 120.0f).values,
            model.ComputeFeatures(view).values);
}

TEST(IncrementalMapPassTest, RejectsBadInput) {
  using stride::testing::ErrorOf;
  const CostModel model = Model(kStrideNet, 1);
  const TestMap map = MakeMap(121, 110, 0, 0);
  const float reference = model.ReferenceHeight(map.View());
  FeatureMap f = model.ComputeMapFeatures(map.View(), reference);
  auto update = [&](const std::vector<CellRect>& changed, FeatureMap* out, float ref = 0.0f) {
    return ErrorOf([&] { model.UpdateFeatures(map.View(), ref, 2, 0, changed, out); });
  };
  EXPECT_NE(update({}, nullptr).find("'features' is null"), std::string::npos);
  EXPECT_NE(update({{0, 0, -1, 3}}, &f).find("'changed' rectangle 0 has a negative size"),
            std::string::npos);
  EXPECT_NE(update({{0, 0, 1, 1}, {5, 5, 3, -2}}, &f).find("'changed' rectangle 1"),
            std::string::npos);
  for (const CellRect& r : std::vector<CellRect>{
           {-1, 0, 2, 2}, {0, -1, 2, 2}, {120, 0, 2, 2}, {0, 100, 2, 11}, {122, 0, 0, 0}}) {
    EXPECT_NE(update({r}, &f).find("is not inside the 121 x 110 map"), std::string::npos)
        << r.row0 << ", " << r.col0 << ", " << r.rows << ", " << r.cols;
  }
  EXPECT_NE(update({{2147483000, 0, 2147483000, 1}}, &f).find("'changed' rectangle 0"),
            std::string::npos);
  EXPECT_NE(update({}, &f, std::numeric_limits<float>::quiet_NaN()).find("reference"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              model.ComputeMapFeatures(map.View(), std::numeric_limits<float>::infinity());
            }).find("reference"),
            std::string::npos);
  // A bad map as the map pass says it, wherever the bad cell is.
  TestMap holey = map;
  holey.heights[5 * 110 + 7] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(ErrorOf([&] {
              model.UpdateFeatures(holey.View(), reference, 0, 0, {}, &f);
            }).find("cell (5, 7) is not finite"),
            std::string::npos);
  MapView coarse = map.View();
  coarse.resolution = 0.05;
  EXPECT_NE(
      ErrorOf([&] { model.UpdateFeatures(coarse, reference, 0, 0, {}, &f); }).find("resolution"),
      std::string::npos);
  // Nothing was touched by the refused calls.
  EXPECT_EQ(f.values, model.ComputeMapFeatures(map.View(), reference).values);
}

}  // namespace
}  // namespace stride::inference
