#include "stride/terrain/terrain_generator.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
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

// Equal layers, NaN included (NaN != NaN, so compare bytes).
bool SameBytes(const Layer& a, const Layer& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Ceiling minus elevation over the cells with a ceiling (the clearance under each roof).
std::vector<double> Clearances(const HeightMap& m) {
  const Layer& c = m.layer("ceiling");
  std::vector<double> v;
  for (Eigen::Index k = 0; k < c.size(); ++k)
    if (!std::isnan(c.data()[k])) v.push_back(c.data()[k] - m.elevation().data()[k]);
  return v;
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
    case TerrainType::kOverhangs: {  // lower roofs: 1 / mean clearance
      const std::vector<double> c = Clearances(m);
      double sum = 0;
      for (double v : c) sum += v;
      return static_cast<double>(c.size()) / sum;
    }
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
    ASSERT_EQ(a.LayerNames(), b.LayerNames()) << TerrainTypeName(t);
    EXPECT_TRUE(!a.HasLayer("ceiling") || SameBytes(a.layer("ceiling"), b.layer("ceiling")));
    if (t == TerrainType::kFlat) continue;
    const HeightMap c = GenerateTerrain(o, t, 0.6, 43);
    EXPECT_FALSE(a.elevation() == c.elevation()) << TerrainTypeName(t);
  }
}

// FNV-1a over the bytes of the elevation and steppable layers.
std::uint64_t Checksum(const HeightMap& m) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char* name : {"elevation", "steppable"}) {
    const Layer& l = m.layer(name);
    const auto* p = reinterpret_cast<const unsigned char*>(l.data());
    for (std::size_t k = 0; k < static_cast<std::size_t>(l.size()) * sizeof(float); ++k)
      h = (h ^ p[k]) * 0x100000001b3ULL;
  }
  return h;
}

// Adding a type must not change any other type's maps, nor what a seed alone
// draws: the checksums and draws below were computed before `overhangs` existed.
TEST(TerrainGenerator, ExistingTypesKeepTheirBytesAndSeedsTheirDraws) {
  const std::map<std::string, std::uint64_t> pinned = {
      {"flat", 0xf093fc4c4cce2125ULL},
      {"slope", 0x30c0d8c53209cdceULL},
      {"rough", 0x88574039f29568c9ULL},
      {"steps", 0xae2386dc79336479ULL},
      {"stairs", 0xed5bf342cc090864ULL},
      {"obstacles", 0x29f5166b5b98c903ULL},
      {"rails", 0x6326971709f40b02ULL},
      {"gaps", 0xfb51bb526c831605ULL},
      {"pits", 0x2af1c2ed9200d290ULL},
      {"walls", 0x49f6885c6ebe5378ULL},
      {"stepping_stones", 0x23dc730e45cb129dULL},
      {"mixed", 0x9b6ad2f3a9a97a57ULL},
  };
  for (TerrainType t : GroundTerrainTypes()) {
    const HeightMap m = GenerateTerrain(TerrainOptions{}, t, 0.7, 11);
    EXPECT_EQ(Checksum(m), pinned.at(TerrainTypeName(t))) << TerrainTypeName(t);
    EXPECT_EQ(m.LayerNames(), std::vector<std::string>{"steppable"}) << TerrainTypeName(t);
  }
  const std::pair<const char*, double> drawn[] = {
      {"walls", 0.61389497950829719},
      {"slope", 0.51099379367689701},
      {"mixed", 0.92829845437647962},
      {"flat", 0.24070587320380188},
      {"stepping_stones", 0.96763838825617299},
      {"walls", 0.53958835273036743},
      {"gaps", 0.17113304269356899},
      {"slope", 0.14208983837801781},
  };
  for (std::uint64_t seed = 0; seed < std::size(drawn); ++seed) {
    const TerrainChoice c = ChooseTerrain("", std::nan(""), seed);
    EXPECT_STREQ(TerrainTypeName(c.type), drawn[seed].first) << "seed " << seed;
    EXPECT_EQ(c.difficulty, drawn[seed].second) << "seed " << seed;
  }
  for (std::uint64_t seed = 0; seed < 2000; ++seed)
    ASSERT_NE(ChooseTerrain("", 0.5, seed).type, TerrainType::kOverhangs) << "seed " << seed;
  EXPECT_EQ(ChooseTerrain("overhangs", 0.5, 3).type, TerrainType::kOverhangs);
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
  EXPECT_EQ(AllTerrainTypes().size(), 13u);
  for (TerrainType t : AllTerrainTypes()) EXPECT_EQ(ParseTerrainType(TerrainTypeName(t)), t);
  EXPECT_FALSE(ParseTerrainType("lava").has_value());
  // Overhangs came last: every other type keeps its id (datasets store ids).
  EXPECT_EQ(AllTerrainTypes().back(), TerrainType::kOverhangs);
  EXPECT_EQ(static_cast<int>(TerrainType::kOverhangs), 12);
  EXPECT_STREQ(TerrainTypeName(TerrainType::kOverhangs), "overhangs");
  const std::vector<TerrainType> ground(AllTerrainTypes().begin(), AllTerrainTypes().end() - 1);
  EXPECT_EQ(GroundTerrainTypes(), ground);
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
    ASSERT_EQ(a.HasLayer("ceiling"), b.HasLayer("ceiling")) << TerrainTypeName(t);
    EXPECT_TRUE(!a.HasLayer("ceiling") || SameBytes(a.layer("ceiling"), b.layer("ceiling")))
        << TerrainTypeName(t);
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

TEST(TerrainOptions, OverhangErrorsNameTheKey) {
  const auto message = [](const std::string& overhangs) {
    try {
      TerrainOptions::FromConfig(
          Config::FromString("terrain:\n  types:\n    overhangs:\n" + overhangs, "t.yaml")
              .Child("terrain"));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  std::string m = message("      tunnels: {clearance: [1.0, 0.0]}\n");
  EXPECT_NE(m.find("terrain.types.overhangs.tunnels.clearance"), std::string::npos) << m;
  m = message("      slabs: {hieght: 1}\n");
  EXPECT_NE(m.find("terrain.types.overhangs.slabs.hieght"), std::string::npos) << m;
  m = message("      ramps: {length: [5.0, 4.0]}\n");
  EXPECT_NE(m.find("terrain.types.overhangs.ramps.length"), std::string::npos) << m;
  EXPECT_NE(m.find("low <= high"), std::string::npos) << m;
  m = message("      ramps: {low_clearance: [0.8, 0.5], high_clearance: [1.6, 0.4]}\n");
  EXPECT_NE(m.find("terrain.types.overhangs.ramps.high_clearance"), std::string::npos) << m;
  m = message("      tunnels: {count: -1}\n");
  EXPECT_NE(m.find("terrain.types.overhangs.tunnels.count"), std::string::npos) << m;
  m = message("      roof: 1\n");
  EXPECT_NE(m.find("terrain.types.overhangs.roof"), std::string::npos) << m;
  EXPECT_EQ(message("      tunnels: {count: 2}\n"), "(no error)");

  // Options built in code are checked too (GenerateTerrain validates).
  TerrainOptions o;
  o.overhangs.slabs.clearance.at1 = 0.0;  // a ceiling on the ground
  try {
    GenerateTerrain(o, TerrainType::kOverhangs, 0.5, 1);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("terrain.types.overhangs.slabs.clearance"),
              std::string::npos)
        << e.what();
  }
}

// --- Overhangs -----------------------------------------------------------------

// Options with one kind of overhang only, so every ceiling cell belongs to it.
TerrainOptions Only(int tunnels, int slabs, int ramps) {
  TerrainOptions o;
  o.overhangs.tunnels.count = tunnels;
  o.overhangs.slabs.count = slabs;
  o.overhangs.ramps.count = ramps;
  return o;
}

int CountFinite(const Layer& l) { return static_cast<int>((l.array() == l.array()).count()); }

TEST(Overhangs, OnlyOverhangsHaveACeilingLayer) {
  for (TerrainType t : AllTerrainTypes()) {
    const HeightMap m = GenerateTerrain(TerrainOptions{}, t, 0.5, 2);
    EXPECT_EQ(m.HasLayer("ceiling"), t == TerrainType::kOverhangs) << TerrainTypeName(t);
  }
}

TEST(Overhangs, CeilingsLieAboveTheGroundAndNowhereAwayFromTheirWalls) {
  const TerrainOptions o;
  for (std::uint64_t seed : {1, 2, 3}) {
    for (double d : {0.0, 0.5, 1.0}) {
      const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, d, seed);
      const Layer& h = m.elevation();
      const Layer& c = m.layer("ceiling");
      ASSERT_EQ(c.rows(), m.rows());
      ASSERT_EQ(c.cols(), m.cols());
      int roofed = 0;
      // Every roof stands on walls or is a ledge of one: no roofed cell is
      // farther than the widest passage (half of 1.6 m) or the deepest ledge
      // (1.2 m) from a wall cell (walls are >= 0.55 m high, the ground < 0.3 m).
      const int reach = static_cast<int>(std::ceil(1.25 / m.resolution()));
      for (int i = 0; i < m.rows(); ++i) {
        for (int j = 0; j < m.cols(); ++j) {
          const float z = c(i, j);
          ASSERT_FALSE(std::isinf(z));
          if (std::isnan(z)) continue;
          ++roofed;
          ASSERT_GT(z, h(i, j)) << "cell " << i << ", " << j << " seed " << seed << " d " << d;
          bool near_wall = false;
          for (int a = std::max(0, i - reach); a <= std::min(m.rows() - 1, i + reach) && !near_wall;
               ++a)
            for (int b = std::max(0, j - reach); b <= std::min(m.cols() - 1, j + reach); ++b)
              if (h(a, b) > 0.4f && (a - i) * (a - i) + (b - j) * (b - j) <= reach * reach) {
                near_wall = true;
                break;
              }
          ASSERT_TRUE(near_wall) << "cell " << i << ", " << j << " seed " << seed << " d " << d;
        }
      }
      // The default features cover 10-30% of the map; the rest is open sky.
      const double share = static_cast<double>(roofed) / c.size();
      EXPECT_GT(share, 0.10) << "seed " << seed << " d " << d;
      EXPECT_LT(share, 0.30) << "seed " << seed << " d " << d;
    }
  }
}

TEST(Overhangs, TunnelClearanceIsTheRampValueAtEveryDifficulty) {
  const TerrainOptions o = Only(1, 0, 0);
  const auto& tunnel = o.overhangs.tunnels;
  for (std::uint64_t seed : {1, 2, 3}) {
    for (double d : {0.0, 0.5, 1.0}) {
      const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, d, seed);
      const Layer& c = m.layer("ceiling");
      const std::vector<double> clear = Clearances(m);
      ASSERT_FALSE(clear.empty());
      // A flat roof `clearance` above the passage's highest floor cell.
      const auto [lo, hi] = std::minmax_element(clear.begin(), clear.end());
      EXPECT_NEAR(*lo, tunnel.clearance.At(d), 1e-5) << "seed " << seed << " d " << d;
      EXPECT_LE(*hi, tunnel.clearance.At(d) + 6 * o.overhangs.ground_rms.At(d));
      const float roof = c.array().isNaN().select(-1.0f, c).maxCoeff();
      EXPECT_EQ(c.array().isNaN().select(roof, c).minCoeff(), roof);
      // Its area is width x length, and walls on both sides, as long and
      // roof_thickness above the roof.
      const double cell = m.resolution() * m.resolution();
      const double length = clear.size() * cell / tunnel.width.At(d);
      EXPECT_GT(length, tunnel.length[0] - 0.2) << "seed " << seed << " d " << d;
      EXPECT_LT(length, tunnel.length[1] + 0.2) << "seed " << seed << " d " << d;
      int wall = 0;
      for (Eigen::Index k = 0; k < m.elevation().size(); ++k) {
        if (m.elevation().data()[k] < 0.4f) continue;
        ++wall;
        EXPECT_NEAR(m.elevation().data()[k], roof + o.overhangs.roof_thickness, 1e-5);
        EXPECT_EQ(m.layer("steppable").data()[k], 0.0f);  // wall tops are not footholds
      }
      // (A 5-cell-thick wall is 5 or 6 cells across: 20%.)
      EXPECT_NEAR(wall * cell / (2 * o.overhangs.wall_thickness), length, 0.2 * length)
          << "seed " << seed << " d " << d;
    }
  }
}

TEST(Overhangs, SlabIsALedgeBesideItsWall) {
  const TerrainOptions o = Only(0, 1, 0);
  const auto& slab = o.overhangs.slabs;
  for (std::uint64_t seed : {1, 2, 3}) {
    Layer first_mask;
    for (double d : {0.0, 0.5, 1.0}) {
      const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, d, seed);
      const Layer& c = m.layer("ceiling");
      const std::vector<double> clear = Clearances(m);
      ASSERT_FALSE(clear.empty());
      EXPECT_NEAR(*std::min_element(clear.begin(), clear.end()), slab.clearance.At(d), 1e-5);
      const float roof = c.array().isNaN().select(-1.0f, c).maxCoeff();
      int wall = 0;
      for (Eigen::Index k = 0; k < m.elevation().size(); ++k)
        if (m.elevation().data()[k] > 0.4f) {
          ++wall;
          EXPECT_NEAR(m.elevation().data()[k], roof + o.overhangs.roof_thickness, 1e-5);
        }
      // One wall: the ledge is depth / thickness times its area (a 5-cell
      // wall is 5 or 6 cells across: 20%).
      const double depth = clear.size() * o.overhangs.wall_thickness / wall;
      EXPECT_GT(depth, slab.depth[0] * 0.8) << "seed " << seed;
      EXPECT_LT(depth, slab.depth[1] * 1.2) << "seed " << seed;
      // Nothing of its shape depends on d: the same cells are roofed at every d.
      const Layer mask = c.array().isNaN().cast<float>();
      if (first_mask.size() == 0) first_mask = mask;
      EXPECT_TRUE(mask == first_mask) << "seed " << seed << " d " << d;
    }
  }
}

TEST(Overhangs, RampUndersideRisesLinearlyBetweenItsClearances) {
  const TerrainOptions o = Only(0, 0, 1);
  const auto& ramp = o.overhangs.ramps;
  for (std::uint64_t seed : {1, 2, 3}) {
    for (double d : {0.0, 0.5, 1.0}) {
      const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, d, seed);
      const Layer& c = m.layer("ceiling");
      // Least-squares plane z = a + b x + c y through the ceiling cells.
      Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
      Eigen::Vector3d atz = Eigen::Vector3d::Zero();
      for (int i = 0; i < m.rows(); ++i)
        for (int j = 0; j < m.cols(); ++j) {
          if (std::isnan(c(i, j))) continue;
          const Eigen::Vector2d p = m.CellCenter({i, j});
          const Eigen::Vector3d row(1.0, p.x(), p.y());
          ata += row * row.transpose();
          atz += row * c(i, j);
        }
      const Eigen::Vector3d plane = ata.ldlt().solve(atz);
      double residual = 0;
      for (int i = 0; i < m.rows(); ++i)
        for (int j = 0; j < m.cols(); ++j) {
          if (std::isnan(c(i, j))) continue;
          const Eigen::Vector2d p = m.CellCenter({i, j});
          residual = std::max(residual,
                              std::abs(c(i, j) - (plane[0] + plane[1] * p.x() + plane[2] * p.y())));
        }
      EXPECT_LT(residual, 1e-4) << "seed " << seed << " d " << d;
      // Rising (high - low) over the ramp's length.
      const double rise = ramp.high_clearance.At(d) - ramp.low_clearance.At(d);
      const double gradient = std::hypot(plane[1], plane[2]);
      EXPECT_GT(gradient, rise / ramp.length[1] * 0.99) << "seed " << seed << " d " << d;
      EXPECT_LT(gradient, rise / ramp.length[0] * 1.01) << "seed " << seed << " d " << d;
      const std::vector<double> clear = Clearances(m);
      EXPECT_GE(*std::min_element(clear.begin(), clear.end()), ramp.low_clearance.At(d) - 1e-5);
      EXPECT_LE(*std::max_element(clear.begin(), clear.end()),
                ramp.high_clearance.At(d) + 6 * o.overhangs.ground_rms.At(d));
    }
  }
}

TEST(Overhangs, SameLayoutAtEveryDifficultyOnlyLower) {
  // The passage narrows about its centre line and the roofs come down; where
  // each feature lies does not move.
  for (const TerrainOptions& o : {Only(1, 0, 0), Only(0, 0, 1), TerrainOptions{}}) {
    for (std::uint64_t seed : {4, 5}) {
      Eigen::Vector2d first_centroid = Eigen::Vector2d::Zero();
      double previous_clearance = std::numeric_limits<double>::infinity();
      for (double d : {0.0, 0.5, 1.0}) {
        const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, d, seed);
        const Layer& c = m.layer("ceiling");
        Eigen::Vector2d sum = Eigen::Vector2d::Zero();
        for (int i = 0; i < m.rows(); ++i)
          for (int j = 0; j < m.cols(); ++j)
            if (!std::isnan(c(i, j))) sum += m.CellCenter({i, j});
        const Eigen::Vector2d centroid = sum / CountFinite(c);
        if (d == 0.0) first_centroid = centroid;
        // One feature: its centroid stays (several: their areas change with d,
        // and with them where their joint centroid lies).
        const auto& oh = o.overhangs;
        if (oh.tunnels.count + oh.slabs.count + oh.ramps.count == 1) {
          EXPECT_LT((centroid - first_centroid).norm(), 0.04) << "seed " << seed << " d " << d;
        }
        const std::vector<double> clear = Clearances(m);
        const double least = *std::min_element(clear.begin(), clear.end());
        EXPECT_LT(least, previous_clearance) << "seed " << seed << " d " << d;
        previous_clearance = least;
      }
    }
  }
}

TEST(Overhangs, SteppableDescribesTheGroundAlone) {
  const TerrainOptions o;
  const HeightMap m = GenerateTerrain(o, TerrainType::kOverhangs, 0.5, 6);
  // The same ground without its ceiling, walls forbidden: the same layer.
  HeightMap ground(m.rows(), m.cols(), m.resolution(), m.origin());
  ground.elevation() = m.elevation();
  const Layer walls = (m.elevation().array() > 0.4f).cast<float>();
  EXPECT_TRUE(ComputeSteppable(ground, o.steppable, &walls) == m.layer("steppable"));
  // The floor under the roofs is ground to walk on (but near the walls).
  const Layer& c = m.layer("ceiling");
  double under = 0;
  for (Eigen::Index k = 0; k < c.size(); ++k)
    if (!std::isnan(c.data()[k])) under += m.layer("steppable").data()[k];
  EXPECT_GT(under / CountFinite(c), 0.8);
}

}  // namespace
}  // namespace stride::terrain
