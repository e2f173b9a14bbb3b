#include "stride/terrain/terrain_generator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <numbers>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride::terrain {
namespace {

using Layer = HeightMap::Layer;

double MaxNeighbourJump(const HeightMap& m) {
  const Layer& h = m.elevation();
  double jump = 0;
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) {
      if (i + 1 < m.rows())
        jump = std::max(jump, static_cast<double>(std::abs(h(i + 1, j) - h(i, j))));
      if (j + 1 < m.cols())
        jump = std::max(jump, static_cast<double>(std::abs(h(i, j + 1) - h(i, j))));
    }
  return jump;
}

double GradientPercentile(const HeightMap& m, double q) {
  const Layer& h = m.elevation();
  std::vector<double> g;
  for (int i = 1; i + 1 < m.rows(); ++i)
    for (int j = 1; j + 1 < m.cols(); ++j)
      g.push_back(std::hypot(h(i + 1, j) - h(i - 1, j), h(i, j + 1) - h(i, j - 1)) /
                  (2 * m.resolution()));
  std::sort(g.begin(), g.end());
  return g[static_cast<std::size_t>(q * (g.size() - 1))];
}

double StdDev(const HeightMap& m) {
  const auto e = m.elevation().cast<double>();
  return std::sqrt((e.array() - e.mean()).square().mean());
}

double Fraction(const HeightMap& m, const std::function<bool(float)>& pred) {
  const Layer& h = m.elevation();
  long n = 0;
  for (Eigen::Index k = 0; k < h.size(); ++k) n += pred(h.data()[k]);
  return static_cast<double>(n) / h.size();
}

double MeanAbsGradient(const HeightMap& m) {
  const Layer& h = m.elevation();
  double sum = 0;
  for (int i = 0; i + 1 < m.rows(); ++i)
    for (int j = 0; j + 1 < m.cols(); ++j)
      sum += std::abs(h(i + 1, j) - h(i, j)) + std::abs(h(i, j + 1) - h(i, j));
  return sum / (m.rows() * m.cols());
}

// What "harder" means for each type, measured on the map alone.
double DifficultyStatistic(TerrainType type, const HeightMap& m) {
  const Layer& h = m.elevation();
  switch (type) {
    case TerrainType::kFlat:
      return h.cwiseAbs().maxCoeff();
    case TerrainType::kSlope:
      return GradientPercentile(m, 0.9);  // steepest slope
    case TerrainType::kRough:
      return StdDev(m);  // roughness
    case TerrainType::kSteps:
      return MaxNeighbourJump(m);  // step height
    case TerrainType::kStairs:
      return MaxNeighbourJump(m);  // riser height
    case TerrainType::kObstacles:
      return h.cwiseAbs().maxCoeff();  // tallest box
    case TerrainType::kRails:
      return h.maxCoeff();  // rail height
    case TerrainType::kGaps:
      return Fraction(m, [](float v) { return v < -0.5f; });  // gap width
    case TerrainType::kPits:
      return -h.minCoeff();  // pit depth
    case TerrainType::kWalls:
      return Fraction(m, [](float v) { return v > 0.5f; });  // narrower doors
    case TerrainType::kSteppingStones:
      return Fraction(m, [](float v) { return v < -0.5f; });
    case TerrainType::kMixed:
      return MeanAbsGradient(m);
  }
  return 0;
}

TEST(TerrainGenerator, EveryTypeHasTheDefaultSizeAndASteppableLayer) {
  const TerrainOptions o;
  for (TerrainType t : AllTerrainTypes()) {
    const HeightMap m = GenerateTerrain(o, t, 0.5, 1);
    EXPECT_EQ(m.rows(), 200) << TerrainTypeName(t);
    EXPECT_EQ(m.cols(), 200) << TerrainTypeName(t);
    EXPECT_DOUBLE_EQ(m.resolution(), 0.04);
    ASSERT_TRUE(m.HasLayer("steppable")) << TerrainTypeName(t);
    const Layer& s = m.layer("steppable");
    EXPECT_TRUE((s.array() == 0.0f || s.array() == 1.0f).all()) << TerrainTypeName(t);
    EXPECT_TRUE(m.elevation().allFinite()) << TerrainTypeName(t);
    // Centred on the map frame's origin.
    EXPECT_NEAR(m.CellCenter({0, 0}).x(), -m.CellCenter({199, 199}).x(), 1e-9);
  }
}

TEST(TerrainGenerator, SameSeedGivesIdenticalMapsAndOtherSeedsDiffer) {
  const TerrainOptions o;
  for (TerrainType t : AllTerrainTypes()) {
    const HeightMap a = GenerateTerrain(o, t, 0.6, 42);
    const HeightMap b = GenerateTerrain(o, t, 0.6, 42);
    ASSERT_EQ(0, std::memcmp(a.elevation().data(), b.elevation().data(),
                             a.elevation().size() * sizeof(float)))
        << TerrainTypeName(t);
    EXPECT_TRUE(a.layer("steppable") == b.layer("steppable")) << TerrainTypeName(t);
    if (t == TerrainType::kFlat) continue;
    const HeightMap c = GenerateTerrain(o, t, 0.6, 43);
    EXPECT_FALSE(a.elevation() == c.elevation()) << TerrainTypeName(t);
  }
}

TEST(TerrainGenerator, DifficultyMakesEveryTypeMonotonicallyHarder) {
  const TerrainOptions o;
  const double ds[] = {0.0, 0.25, 0.5, 0.75, 1.0};
  for (TerrainType t : AllTerrainTypes()) {
    for (std::uint64_t seed : {1, 2, 3}) {
      double previous = -1;
      for (double d : ds) {
        const double stat = DifficultyStatistic(t, GenerateTerrain(o, t, d, seed));
        if (t == TerrainType::kFlat) {
          EXPECT_EQ(stat, 0.0);
          continue;
        }
        EXPECT_GT(stat, previous) << TerrainTypeName(t) << " seed " << seed << " d " << d;
        previous = stat;
      }
    }
  }
}

TEST(TerrainGenerator, DifficultyStatisticsMatchTheConfiguredRamps) {
  const TerrainOptions o;
  // d = 1 hits the top of each ramp.
  EXPECT_NEAR(
      DifficultyStatistic(TerrainType::kSteps, GenerateTerrain(o, TerrainType::kSteps, 1.0, 5)),
      o.steps.height.at1, 1e-5);
  EXPECT_NEAR(
      DifficultyStatistic(TerrainType::kStairs, GenerateTerrain(o, TerrainType::kStairs, 1.0, 5)),
      o.stairs.step_height.at1, 1e-5);
  EXPECT_NEAR(
      DifficultyStatistic(TerrainType::kRough, GenerateTerrain(o, TerrainType::kRough, 1.0, 5)),
      o.rough.rms.at1, 1e-4);
  EXPECT_NEAR(
      DifficultyStatistic(TerrainType::kRails, GenerateTerrain(o, TerrainType::kRails, 0.0, 5)),
      o.rails.height.at0, 1e-6);
  EXPECT_NEAR(
      DifficultyStatistic(TerrainType::kPits, GenerateTerrain(o, TerrainType::kPits, 0.5, 5)),
      o.pits.depth.At(0.5), 1e-6);
}

TEST(TerrainGenerator, FlatIsAllSteppable) {
  const HeightMap m = GenerateTerrain(TerrainOptions{}, TerrainType::kFlat, 1.0, 7);
  EXPECT_EQ(m.layer("steppable").minCoeff(), 1.0f);
  EXPECT_EQ(m.elevation().cwiseAbs().maxCoeff(), 0.0f);
}

TEST(TerrainGenerator, WallsAndTheirFacesAreNotSteppable) {
  const HeightMap m = GenerateTerrain(TerrainOptions{}, TerrainType::kWalls, 0.5, 7);
  const Layer& h = m.elevation();
  const Layer& s = m.layer("steppable");
  int wall_cells = 0, face_cells = 0;
  for (int i = 1; i + 1 < m.rows(); ++i)
    for (int j = 1; j + 1 < m.cols(); ++j) {
      if (h(i, j) > 0.5f) {
        ++wall_cells;
        EXPECT_EQ(s(i, j), 0.0f);
      }
      // Ground cell at the foot of a wall face.
      const bool at_face = h(i, j) < 0.5f && (h(i + 1, j) > 0.5f || h(i - 1, j) > 0.5f ||
                                              h(i, j + 1) > 0.5f || h(i, j - 1) > 0.5f);
      if (at_face) {
        ++face_cells;
        EXPECT_EQ(s(i, j), 0.0f);
      }
    }
  EXPECT_GT(wall_cells, 500);
  EXPECT_GT(face_cells, 500);
  // Open ground away from walls stays steppable.
  EXPECT_GT(s.mean(), 0.5f);
}

TEST(TerrainGenerator, FloorsOfDeepGapsAndPitsAreNotSteppable) {
  const TerrainOptions o;
  const HeightMap gaps = GenerateTerrain(o, TerrainType::kGaps, 0.5, 3);
  for (Eigen::Index k = 0; k < gaps.elevation().size(); ++k)
    if (gaps.elevation().data()[k] < -0.5f) {
      EXPECT_EQ(gaps.layer("steppable").data()[k], 0.0f);
    }
  // Deep pits (d = 1: 0.45 m > deep_depth 0.3 m): floors forbidden.
  const HeightMap deep = GenerateTerrain(o, TerrainType::kPits, 1.0, 3);
  int floor_cells = 0;
  for (Eigen::Index k = 0; k < deep.elevation().size(); ++k)
    if (deep.elevation().data()[k] < -0.4f) {
      ++floor_cells;
      EXPECT_EQ(deep.layer("steppable").data()[k], 0.0f);
    }
  EXPECT_GT(floor_cells, 100);
  // Shallow pits (d = 0: 0.05 m): the middle of the floor is steppable.
  const HeightMap shallow = GenerateTerrain(o, TerrainType::kPits, 0.0, 3);
  double floor_steppable = 0;
  int n = 0;
  for (Eigen::Index k = 0; k < shallow.elevation().size(); ++k)
    if (shallow.elevation().data()[k] < -0.04f)
      floor_steppable += shallow.layer("steppable").data()[k], ++n;
  EXPECT_GT(floor_steppable / n, 0.5);
}

TEST(ComputeSteppable, SlopesEdgesUnknownAndForbiddenCells) {
  const SteppableOptions o;  // 0.6 rad, 0.04 m edges, 0.04 m margin
  const auto plane = [](double gradient) {
    HeightMap m(30, 30, 0.04);
    for (int i = 0; i < 30; ++i)
      for (int j = 0; j < 30; ++j) m.elevation()(i, j) = static_cast<float>(gradient * i * 0.04);
    return m;
  };
  EXPECT_EQ(ComputeSteppable(plane(std::tan(20 * std::numbers::pi / 180)), o).minCoeff(), 1.0f);
  EXPECT_EQ(ComputeSteppable(plane(std::tan(40 * std::numbers::pi / 180)), o).maxCoeff(), 0.0f);

  HeightMap step(30, 30, 0.04);
  for (int i = 15; i < 30; ++i) step.elevation().row(i).setConstant(0.1f);
  const Layer s = ComputeSteppable(step, o);
  EXPECT_EQ(s(14, 10), 0.0f);  // both sides of the edge
  EXPECT_EQ(s(15, 10), 0.0f);
  EXPECT_EQ(s(13, 10), 0.0f);  // within the 1-cell margin
  EXPECT_EQ(s(16, 10), 0.0f);
  EXPECT_EQ(s(10, 10), 1.0f);  // away from it
  EXPECT_EQ(s(20, 10), 1.0f);

  HeightMap unknown(10, 10, 0.04);
  unknown.elevation()(5, 5) = std::numeric_limits<float>::quiet_NaN();
  Layer forbidden = Layer::Zero(10, 10);
  forbidden(1, 1) = 1;
  const Layer u = ComputeSteppable(unknown, o, &forbidden);
  EXPECT_EQ(u(5, 5), 0.0f);
  EXPECT_EQ(u(1, 1), 0.0f);
  EXPECT_EQ(u(5, 6), 1.0f);  // a known neighbour of an unknown cell is not an edge
}

TEST(TerrainGenerator, DifficultyOutsideUnitIntervalIsAnInputError) {
  const TerrainOptions o;
  EXPECT_THROW(GenerateTerrain(o, TerrainType::kRough, -0.01, 1), InputError);
  EXPECT_THROW(GenerateTerrain(o, TerrainType::kRough, 1.01, 1), InputError);
  EXPECT_THROW(GenerateTerrain(o, TerrainType::kRough, std::nan(""), 1), InputError);
}

TEST(TerrainTypes, NamesRoundTrip) {
  EXPECT_EQ(AllTerrainTypes().size(), 12u);
  for (TerrainType t : AllTerrainTypes()) EXPECT_EQ(ParseTerrainType(TerrainTypeName(t)), t);
  EXPECT_FALSE(ParseTerrainType("lava").has_value());
}

TEST(TerrainOptions, ShippedConfigHoldsExactlyTheBuiltInDefaults) {
  const TerrainOptions shipped =
      TerrainOptions::LoadFile(STRIDE_SOURCE_DIR "/configs/terrain.yaml");
  const TerrainOptions defaults;
  for (TerrainType t : AllTerrainTypes()) {
    const HeightMap a = GenerateTerrain(shipped, t, 0.7, 11);
    const HeightMap b = GenerateTerrain(defaults, t, 0.7, 11);
    EXPECT_TRUE(a.elevation() == b.elevation()) << TerrainTypeName(t);
    EXPECT_TRUE(a.layer("steppable") == b.layer("steppable")) << TerrainTypeName(t);
  }
  EXPECT_NO_THROW(defaults.Validate());
}

TEST(TerrainOptions, StrictLoadingNamesFileKeyAndExpectation) {
  const auto message = [](const std::string& yaml) {
    try {
      TerrainOptions::FromConfig(Config::FromString(yaml, "t.yaml").Child("terrain"));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  std::string m = message("terrain:\n  types:\n    stairs:\n      step_hieght: [0.1, 0.2]\n");
  EXPECT_NE(m.find("t.yaml"), std::string::npos) << m;
  EXPECT_NE(m.find("terrain.types.stairs.step_hieght"), std::string::npos) << m;
  m = message("terrain:\n  map:\n    resolution: -1\n");
  EXPECT_NE(m.find("terrain.map.resolution: expected a number in [0.005, 1]"), std::string::npos)
      << m;
  m = message("terrain:\n  types:\n    obstacles:\n      size: [1.0, 0.5]\n");
  EXPECT_NE(m.find("low <= high"), std::string::npos) << m;
  m = message("terrain:\n  types:\n    rough:\n      octaves: many\n");
  EXPECT_NE(m.find("expected an integer"), std::string::npos) << m;
  m = message("terrain:\n  lava: 1\n");
  EXPECT_NE(m.find("'terrain.lava'"), std::string::npos) << m;
}

}  // namespace
}  // namespace stride::terrain
