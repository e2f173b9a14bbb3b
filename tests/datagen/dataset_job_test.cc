// The dataset job's invalid spawns and physics version (DESIGN.md, "Dataset"
// and "Robot and labels"): a sample whose robot does not settle at the start is
// drawn again, deterministically, counted in the chunk, the manifest and
// `stride dataset info`; a resume over another physics version is refused.
//
// The invalid spawns are real ones: a small pyramid (45 deg sides round a
// 1.6 m flat top, every cell steppable so starts land on the sides too) and
// slippery feet (friction x 0.2): the robot falls or slides off the sides while
// it settles, never off the top. Goals lie within the success radius and any
// yaw counts, so a valid spawn costs little more than its settle.

#include "stride/datagen/dataset_job.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/datagen/dataset_files.h"
#include "stride/datagen/dataset_info.h"
#include "stride/terrain/npz.h"
#include "test_util.h"

namespace stride::datagen {
namespace {

namespace fs = std::filesystem;

constexpr int kSamples = 24;
constexpr int kChunkSize = 4;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

using Result = stride::testing::CommandResult;
using stride::testing::RunStride;

std::string Quote(const fs::path& p) {
  std::string quoted = p.string();
  quoted.insert(quoted.begin(), '\'');
  quoted.push_back('\'');
  return quoted;
}

// Per-sample arrays of every chunk of a dataset, concatenated in index order.
struct Samples {
  std::vector<double> start, goal, patch, redraws, index, risk, outcome;
};

Samples ReadSamples(const fs::path& dir) {
  Samples s;
  for (std::int64_t c = 0; c * kChunkSize < kSamples; ++c) {
    const terrain::NpzArrays a = terrain::ReadNpz((dir / ChunkFileName(c)).string());
    const auto append = [&](const char* name, std::vector<double>* out) {
      const auto v = a.at(name).ToDoubles();
      out->insert(out->end(), v.begin(), v.end());
    };
    append("start", &s.start);
    append("risk", &s.risk);
    append("outcome", &s.outcome);
    append("goal", &s.goal);
    append("patch", &s.patch);
    append("index", &s.index);
    EXPECT_EQ(a.at("spawn_redraws").dtype, terrain::DType::kUInt8);
    EXPECT_EQ(a.at("spawn_redraws").shape, std::vector<std::size_t>{a.at("index").Count()});
    append("spawn_redraws", &s.redraws);
  }
  return s;
}

class DatasetJob : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_dataset_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    WriteText(dir_ / "terrain.yaml", R"(terrain:
  map: {resolution: 0.04, size: [4.0, 4.0]}
  steppable: {max_slope: 1.5}
  types:
    slope: {gradient: [1.0, 1.0], pyramid_probability: 1.0, platform: 1.6}
)");
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A datagen config in the test directory; `settle_time` 0 makes every spawn
  // valid (nothing is simulated before the clock starts).
  std::string Config(const std::string& name, const std::string& sampling = "",
                     double settle_time = 0.5) const {
    WriteText(dir_ / (name + ".rollout.yaml"),
              "trial: {yaw_tolerance: 3.14159, friction_scale: [0.2, 0.2], settle_time: " +
                  std::to_string(settle_time) + "}\npushes: {enabled: false}\n");
    const fs::path path = dir_ / (name + ".yaml");
    WriteText(path, "datagen:\n  seed: 3\n  samples: " + std::to_string(kSamples) +
                        "\n  chunk_size: " + std::to_string(kChunkSize) +
                        "\n  trials: 2\n  robot: " + std::string(STRIDE_SOURCE_DIR) +
                        "/configs/robots/anymal_c.yaml\n  rollout: " + name +
                        ".rollout.yaml\n  terrain:\n    config: terrain.yaml\n"
                        "    samples_per_terrain: 6\n    mix: {slope: 1}\n"
                        "  sampling:\n    goal_radius: 0.05\n" +
                        sampling + "  patch: {size: 10}\n");
    return path.string();
  }

  // Each value of datagen.sampling.`key` is refused, naming the key.
  void ExpectSamplingKeyRejected(const std::string& key,
                                 std::initializer_list<const char*> values) const {
    for (const char* bad : values) {
      try {
        DatagenOptions::LoadFile(Config("bad_" + key + bad, "    " + key + ": " + bad + "\n"));
        ADD_FAILURE() << key << ": " << bad << " was accepted";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("datagen.sampling." + key), std::string::npos)
            << e.what();
      }
    }
  }

  static DatagenOptions ShippedConfig(const std::string& name) {
    return DatagenOptions::LoadFile(std::string(STRIDE_SOURCE_DIR) + "/configs/" + name);
  }

  JobSummary Run(const std::string& config, const fs::path& out, int threads, int shard = 0,
                 int num_shards = 1) const {
    JobOptions job;
    job.threads = threads;
    job.shard = shard;
    job.num_shards = num_shards;
    job.quiet = true;
    return RunDatagen(DatagenOptions::LoadFile(config), out.string(), job);
  }

  fs::path dir_;
};

void ExpectSameBytes(const fs::path& a, const fs::path& b) {
  for (std::int64_t c = 0; c * kChunkSize < kSamples; ++c)
    EXPECT_EQ(ReadText(a / ChunkFileName(c)), ReadText(b / ChunkFileName(c))) << "chunk " << c;
  EXPECT_EQ(ReadText(a / "manifest.json"), ReadText(b / "manifest.json"));
}

TEST(PoseStream, FirstDrawIsTheStreamSamplesAlwaysHadRedrawsHaveTheirOwn) {
  // The sample tag is part of the dataset format: every start and goal of
  // every dataset made so far came from (seed, {0x5a3b1e, index}).
  for (std::uint64_t index : {0ull, 7ull, 123456789ull}) {
    RandomStream first = PoseStream(5, index, 0), before(5, {0x5a3b1e, index});
    for (int k = 0; k < 4; ++k) EXPECT_EQ(first.NextU64(), before.NextU64()) << index;
    std::vector<std::uint64_t> heads;
    for (int r = 0; r < 4; ++r) heads.push_back(PoseStream(5, index, r).NextU64());
    for (int r = 1; r < 4; ++r) {
      EXPECT_EQ(PoseStream(5, index, r).NextU64(), heads[r]);  // deterministic
      for (int q = 0; q < r; ++q) EXPECT_NE(heads[r], heads[q]) << index << " " << r << " " << q;
    }
    EXPECT_NE(PoseStream(5, index, 1).NextU64(), PoseStream(5, index + 1, 1).NextU64());
    EXPECT_NE(PoseStream(5, index, 1).NextU64(), PoseStream(6, index, 1).NextU64());
  }
}

TEST(CrossesTerrain, ARiserARimAndUnknownGroundCountLevelGroundDoesNot) {
  // 4 m x 2 m from x = -2: level for x < 0, a 0.1 m step up at x = 0, a
  // 3 cm one at x = 1, unknown beyond x = 1.5.
  terrain::HeightMap map(100, 50, 0.04, {-2.0, -1.0});
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const double x = map.CellCenter({i, j}).x();
      map.elevation()(i, j) = x > 1.5   ? std::numeric_limits<float>::quiet_NaN()
                              : x > 1.0 ? 0.13f
                              : x > 0.0 ? 0.1f
                                        : 0.0f;
    }
  EXPECT_FALSE(CrossesTerrain(map, {-1.0, 0.0, 0.0}, {-0.4, 0.3, 1.0}));   // level
  EXPECT_FALSE(CrossesTerrain(map, {-0.6, -0.5, 0.0}, {-0.1, 0.5, 0.0}));  // up to the riser
  EXPECT_TRUE(CrossesTerrain(map, {-0.3, 0.0, 0.0}, {0.3, 0.0, 0.0}));     // over it, both ways
  EXPECT_TRUE(CrossesTerrain(map, {0.3, 0.0, 0.0}, {-0.3, 0.0, 0.0}));
  EXPECT_FALSE(CrossesTerrain(map, {0.7, 0.0, 0.0}, {1.3, 0.0, 0.0}));  // 3 cm: no feature
  EXPECT_TRUE(CrossesTerrain(map, {1.2, 0.0, 0.0}, {1.7, 0.0, 0.0}));   // into the unknown
}

TEST_F(DatasetJob, AcrossFeaturesIsAConfigKeyAndLevelGroundFallsBackToUniform) {
  DatagenOptions o = DatagenOptions::LoadFile(Config("plain"));
  EXPECT_EQ(o.sampling.across_features, 0.5);
  EXPECT_EQ(o.resolved["datagen"]["sampling"]["across_features"], 0.5);
  ExpectSamplingKeyRejected("across_features", {"-0.1", "1.5"});
  for (const char* shipped : {"datagen.yaml", "datagen_train.yaml"})
    EXPECT_EQ(ShippedConfig(shipped).sampling.across_features, 0.5) << shipped;
  // Every sample asks for a crossing, but 5 cm goals on the fixture's
  // slopes and landing seldom rise 5 cm: the draws fall back to uniform
  // ones and the job completes.
  const std::string config =
      Config("all_across", "    across_features: 1\n    start_attempts: 20\n");
  const JobSummary summary = Run(config, dir_ / "all_across", 2);
  EXPECT_EQ(summary.samples_generated, kSamples);
}

TEST_F(DatasetJob, GoalsLieWhereTheTorsoFitsNotOnATrenchFloor) {
  // 0.3 m trenches, 1 m deep, every 1.2 m on a 4 m map, and every sample
  // asked to cross one: a goal drawn within 0.6 m of a rim falls on a trench
  // floor often unless goals must be places where the torso (0.45 m wide)
  // fits.
  WriteText(dir_ / "gaps.yaml", R"(terrain:
  map: {resolution: 0.04, size: [4.0, 4.0]}
  types:
    gaps: {width: [0.3, 0.3], depth: 1.0, count: 3, spacing: [1.2, 1.2]}
)");
  WriteText(dir_ / "gaps.rollout.yaml", "trial: {settle_time: 0}\npushes: {enabled: false}\n");
  const fs::path config = dir_ / "gaps_job.yaml";
  WriteText(config, "datagen:\n  seed: 5\n  samples: " + std::to_string(kSamples) +
                        "\n  chunk_size: " + std::to_string(kChunkSize) +
                        "\n  trials: 1\n  robot: " + std::string(STRIDE_SOURCE_DIR) +
                        "/configs/robots/anymal_c.yaml\n  rollout: gaps.rollout.yaml\n"
                        "  terrain:\n    config: gaps.yaml\n    samples_per_terrain: 6\n"
                        "    mix: {gaps: 1}\n  sampling: {goal_radius: 0.6, across_features: 1}\n"
                        "  patch: {size: 41, feature_stride: 1}\n");
  Run(config.string(), dir_ / "gaps", 2);
  // With stride 1 the patch is centred on the start's cell, so the goal's
  // cell is within a cell of the rounded offset; the patch is relative to
  // the start's height, on a rim.
  const Samples s = ReadSamples(dir_ / "gaps");
  constexpr int P = 41, c = (P - 1) / 2;
  constexpr double res = 0.04;
  int crossing = 0;
  for (std::size_t n = 0; n < kSamples; ++n) {
    const int di = static_cast<int>(std::lround((s.goal[3 * n] - s.start[3 * n]) / res));
    const int dj = static_cast<int>(std::lround((s.goal[3 * n + 1] - s.start[3 * n + 1]) / res));
    double highest = -std::numeric_limits<double>::infinity();
    for (int a = -1; a <= 1; ++a)
      for (int b = -1; b <= 1; ++b)
        highest = std::max(highest, s.patch[n * P * P + (c + di + a) * P + (c + dj + b)]);
    EXPECT_GT(highest, -0.5) << "sample " << n << ": goal on a trench floor";
    // The segment dips into a trench on the way (the patch's lowest cell
    // along it), so the test is not met by goals that stay on one rim.
    double lowest = 0.0;
    for (int k = 0; k <= 40; ++k)
      lowest = std::min(lowest, s.patch[n * P * P + (c + di * k / 40) * P + (c + dj * k / 40)]);
    crossing += lowest < -0.5;
  }
  EXPECT_GE(crossing, kSamples / 2);
}

TEST_F(DatasetJob, SpawnRedrawsIsAConfigKeyWithARange) {
  DatagenOptions o = DatagenOptions::LoadFile(Config("plain"));
  EXPECT_EQ(o.sampling.spawn_redraws, 20);
  EXPECT_EQ(o.resolved["datagen"]["sampling"]["spawn_redraws"], 20);
  o = DatagenOptions::LoadFile(Config("five", "    spawn_redraws: 5\n"));
  EXPECT_EQ(o.sampling.spawn_redraws, 5);
  EXPECT_EQ(o.resolved["datagen"]["sampling"]["spawn_redraws"], 5);
  ExpectSamplingKeyRejected("spawn_redraws", {"-1", "1001", "2.5"});
  for (const char* shipped : {"datagen.yaml", "datagen_train.yaml"})
    EXPECT_EQ(ShippedConfig(shipped).sampling.spawn_redraws, 20) << shipped;
}

TEST_F(DatasetJob, InvalidSpawnsAreRedrawnTheSameWhateverThreadsAndShards) {
  const std::string config = Config("redraw");
  const JobSummary one = Run(config, dir_ / "one", 1);
  Run(config, dir_ / "two", 2);
  ExpectSameBytes(dir_ / "one", dir_ / "two");
  // Reduced (sanitizer runs): the threads only; the shards are another three
  // datagen runs and no more threads.
  const fs::path sharded = stride::testing::Reduced() ? dir_ / "two" : dir_ / "sharded";
  if (!stride::testing::Reduced()) {
    for (int shard = 0; shard < 3; ++shard) Run(config, sharded, 2, shard, 3);
    ExpectSameBytes(dir_ / "one", sharded);
  }

  // The setting provokes redraws (else this test would test nothing), and
  // the chunks, records, manifest and `dataset info` count them alike.
  const Samples s = ReadSamples(dir_ / "one");
  std::int64_t redraws = 0, redrawn = 0;
  for (double r : s.redraws) {
    redraws += static_cast<std::int64_t>(r);
    redrawn += r > 0;
  }
  ASSERT_GT(redrawn, 0) << "no invalid spawn: the test terrain no longer provokes any";
  ASSERT_LT(redrawn, kSamples) << "every spawn was invalid: the test terrain is too hard";
  std::int64_t record_redraws = 0, record_redrawn = 0;
  for (std::int64_t c = 0; c * kChunkSize < kSamples; ++c) {
    const nlohmann::json r = ReadJsonFile((dir_ / "one" / ChunkRecordName(c)).string());
    EXPECT_EQ(r["physics_version"], kPhysicsVersion);
    record_redraws += r["stats"]["spawn_redraws"].get<std::int64_t>();
    record_redrawn += r["stats"]["samples_redrawn"].get<std::int64_t>();
  }
  EXPECT_EQ(record_redraws, redraws);
  EXPECT_EQ(record_redrawn, redrawn);
  const nlohmann::json& m = one.manifest;
  EXPECT_EQ(m["physics_version"], kPhysicsVersion);
  EXPECT_EQ(m["label_stats"]["spawn_redraws"], redraws);
  EXPECT_EQ(m["label_stats"]["samples_redrawn"], redrawn);
  const auto arrays = m["arrays"].get<std::vector<std::string>>();
  EXPECT_NE(std::find(arrays.begin(), arrays.end(), "spawn_redraws"), arrays.end());

  const nlohmann::json info = InspectDataset((dir_ / "one").string());
  EXPECT_EQ(info["physics_version"], kPhysicsVersion);
  EXPECT_EQ(info["invalid_spawns"]["redraws"], redraws);
  EXPECT_EQ(info["invalid_spawns"]["samples"], redrawn);
  EXPECT_EQ(info["invalid_spawns"]["saturated"], false);
  Result r = RunStride("dataset info " + Quote(sharded) + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json cli = nlohmann::json::parse(r.output);
  EXPECT_EQ(cli["physics_version"], kPhysicsVersion);
  EXPECT_EQ(cli["invalid_spawns"], info["invalid_spawns"]);
  r = RunStride("dataset info " + Quote(dir_ / "one"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("physics version: " + std::to_string(kPhysicsVersion)), std::string::npos)
      << r.output;
  EXPECT_NE(
      r.output.find("invalid spawns: " + std::to_string(redraws) + " redraws (" +
                    std::to_string(redrawn) + " of " + std::to_string(kSamples) + " samples)"),
      std::string::npos)
      << r.output;
}

// HeightFieldShape answers Bullet's height-field queries bit for bit, so
// the labels do not change with it (chunks made before it stay valid), and
// the job says where its time went.
TEST_F(DatasetJob, FastHeightFieldGivesBulletsBytesAndTheTimeUseAddsUp) {
  DatagenOptions o = DatagenOptions::LoadFile(Config("field"));
  o.terrain.weights = {{"rough", 1.0}, {"stairs", 1.0}};
  o.sampling.goal_radius = 0.4;
  o.Resolve();
  JobOptions job;
  job.threads = 2;
  job.quiet = true;
  const JobSummary fast = RunDatagen(o, (dir_ / "fast").string(), job);
  o.rollout.simulation.bullet_height_field = true;
  RunDatagen(o, (dir_ / "bullet").string(), job);
  ExpectSameBytes(dir_ / "fast", dir_ / "bullet");

  const TimeUse& u = fast.time_use;
  EXPECT_GT(u.setup, 0.0);
  EXPECT_GT(u.physics, 0.0);
  EXPECT_GT(u.controller, 0.0);
  EXPECT_LE(u.setup + u.physics + u.controller, u.labelling);
  EXPECT_LE(u.labelling, job.threads * fast.wall_time);
  // How the shares compare is the benchmark's to say (stride bench datagen):
  // under a sanitizer the instrumented controller outweighs uninstrumented Bullet.
}

TEST_F(DatasetJob, SamplesWithoutRedrawKeepTheirPosesRedrawnOnesGetNewOnes) {
  Run(Config("redraw"), dir_ / "redraw", 2);
  // No settling, no invalid spawn: every sample has its first draw.
  Run(Config("first", "", /*settle_time=*/0.0), dir_ / "first", 2);
  const Samples a = ReadSamples(dir_ / "redraw"), b = ReadSamples(dir_ / "first");
  const std::size_t P2 = a.patch.size() / kSamples;
  int kept = 0, moved = 0;
  for (std::size_t i = 0; i < kSamples; ++i) {
    EXPECT_EQ(b.redraws[i], 0) << "sample " << i;
    const auto same = [&](const std::vector<double>& x, const std::vector<double>& y,
                          std::size_t n) {
      return std::equal(x.begin() + i * n, x.begin() + (i + 1) * n, y.begin() + i * n);
    };
    if (a.redraws[i] == 0) {
      ++kept;
      EXPECT_TRUE(same(a.start, b.start, 3) && same(a.goal, b.goal, 3) &&
                  same(a.patch, b.patch, P2))
          << "sample " << i << " needed no redraw but its poses changed";
    } else {
      ++moved;
      EXPECT_FALSE(same(a.start, b.start, 3)) << "sample " << i << " was redrawn in place";
    }
  }
  EXPECT_GT(kept, 0);
  EXPECT_GT(moved, 0);
}

// A sample none of whose draws settles is a terrain the robot cannot stand
// on with some trial's friction: it is labelled at its last draw, those
// trials as falls, rather than stopping the job (a 31 deg plane with the
// lowest friction of the default range is one).
TEST_F(DatasetJob, ASampleNoDrawOfWhichSettlesIsLabelledAtTheLastWithThoseTrialsAsFalls) {
  const fs::path ref = dir_ / "ref";
  Run(Config("ref"), ref, 2);
  const Samples s = ReadSamples(ref);
  std::size_t first = 0;
  while (first < kSamples && s.redraws[first] == 0) ++first;
  ASSERT_LT(first, kSamples) << "no invalid spawn: the test terrain no longer provokes any";

  const fs::path out = dir_ / "limited";
  const JobSummary limited = Run(Config("none", "    spawn_redraws: 0\n"), out, 2);
  const Samples l = ReadSamples(out);
  // Samples that settled at their first draw keep their bytes; the first one
  // that did not is now labelled there, with at least one fall.
  for (std::size_t k = 0; k < first; ++k) EXPECT_EQ(l.risk[k], s.risk[k]) << k;
  EXPECT_EQ(l.redraws[first], 0);
  int falls = 0;
  for (int t = 0; t < 2; ++t) falls += l.outcome[first * 2 + t] == 1;
  EXPECT_GE(falls, 1);
  EXPECT_GE(l.risk[first], 0.5);
  const nlohmann::json& stats = limited.manifest["label_stats"];
  EXPECT_GE(stats["samples_unsettled"].get<int>(), 1);
  const nlohmann::json rec =
      ReadJsonFile((out / ChunkRecordName(static_cast<std::int64_t>(first / kChunkSize))).string());
  const auto unsettled = rec["stats"]["unsettled"].get<std::vector<std::uint64_t>>();
  EXPECT_NE(std::find(unsettled.begin(), unsettled.end(), first), unsettled.end());
  EXPECT_EQ(InspectDataset(out.string())["invalid_spawns"]["unsettled"],
            stats["samples_unsettled"]);

  // The limit is part of the configuration: a resume with another is refused.
  try {
    Run(Config("again"), out, 2);
    ADD_FAILURE() << "a resume with another spawn_redraws was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("spawn_redraws"), std::string::npos) << e.what();
  }
}

TEST_F(DatasetJob, ResumeOverAnotherPhysicsVersionIsRefused) {
  const std::string config = Config("plain", "", /*settle_time=*/0.0);
  const fs::path out = dir_ / "out";
  JobOptions job;
  job.threads = 2;
  job.quiet = true;
  DatagenOptions o = DatagenOptions::LoadFile(config);
  o.samples = kChunkSize;  // one chunk is enough
  o.Resolve();
  RunDatagen(o, out.string(), job);
  nlohmann::json m = ReadJsonFile((out / "manifest.json").string());
  ASSERT_EQ(m["physics_version"], kPhysicsVersion);
  RunDatagen(o, out.string(), job);  // same version: resumes

  const auto expect_refused = [&](const std::string& found) {
    try {
      RunDatagen(o, out.string(), job);
      ADD_FAILURE() << "resumed over " << found;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(out.string()), std::string::npos) << what;
      EXPECT_NE(what.find(found), std::string::npos) << what;
      EXPECT_NE(what.find("makes physics_version " + std::to_string(kPhysicsVersion)),
                std::string::npos)
          << what;
    }
    const Result r = RunStride("datagen --quiet --samples " + std::to_string(kChunkSize) +
                               " --config " + Quote(config) + " --out " + Quote(out));
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find(found), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("makes physics_version " + std::to_string(kPhysicsVersion)),
              std::string::npos)
        << r.output;
  };
  m["physics_version"] = kPhysicsVersion + 1;
  WriteJsonFileAtomic((out / "manifest.json").string(), m);
  expect_refused("has physics_version " + std::to_string(kPhysicsVersion + 1));
  m.erase("physics_version");
  WriteJsonFileAtomic((out / "manifest.json").string(), m);
  expect_refused("has no physics_version");
}

TEST_F(DatasetJob, InfoOnADatasetFromBeforeRedrawsSaysUnknown) {
  DatagenOptions o = DatagenOptions::LoadFile(Config("plain", "", /*settle_time=*/0.0));
  o.samples = 2 * kChunkSize;
  o.Resolve();
  JobOptions job;
  job.quiet = true;
  const fs::path out = dir_ / "old";
  RunDatagen(o, out.string(), job);
  // Make it look like a dataset of physics version 1: no spawn_redraws array,
  // no physics_version in the manifest.
  nlohmann::json m = ReadJsonFile((out / "manifest.json").string());
  m.erase("physics_version");
  for (auto& c : m["chunks"]) {
    const std::string file = (out / c["file"].get<std::string>()).string();
    terrain::NpzArrays a = terrain::ReadNpz(file);
    a.erase("spawn_redraws");
    terrain::WriteNpz(file, a);
    c["sha256"] = Sha256OfFile(file);
  }
  WriteJsonFileAtomic((out / "manifest.json").string(), m);
  const nlohmann::json info = InspectDataset(out.string());
  EXPECT_TRUE(info["verified"]);
  EXPECT_TRUE(info["invalid_spawns"].is_null());
  EXPECT_TRUE(info["physics_version"].is_null());
  const Result r = RunStride("dataset info " + Quote(out));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("invalid spawns: unknown"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("physics version: 1 (not recorded"), std::string::npos) << r.output;
}

TEST_F(DatasetJob, InfoRefusesAHostileManifestNamingTheKey) {
  DatagenOptions o = DatagenOptions::LoadFile(Config("plain", "", /*settle_time=*/0.0));
  o.samples = kChunkSize;
  o.Resolve();
  JobOptions job;
  job.quiet = true;
  const fs::path out = dir_ / "hostile";
  RunDatagen(o, out.string(), job);
  const nlohmann::json good = ReadJsonFile((out / "manifest.json").string());
  // Each edit of the manifest is bad input (exit 2) naming what is wrong,
  // never an internal error, a read outside the dataset or a huge listing.
  const auto expect_refused = [&](nlohmann::json m, const std::string& found) {
    WriteJsonFileAtomic((out / "manifest.json").string(), m);
    const Result r = RunStride("dataset info " + Quote(out));
    EXPECT_EQ(r.code, 2) << found << ": " << r.output;
    EXPECT_NE(r.output.find(found), std::string::npos) << r.output;
  };
  nlohmann::json m = good;
  m.erase("chunks_planned");
  expect_refused(m, "chunks_planned");
  m = good;
  m["chunks_planned"] = 1e12;
  expect_refused(m, "chunks_planned");
  m = good;
  m["chunks"][0]["file"] = "../../../etc/passwd";
  expect_refused(m, "'file' must be");
  WriteJsonFileAtomic((out / "manifest.json").string(), good);
  EXPECT_EQ(RunStride("dataset info " + Quote(out)).code, 0);
}

}  // namespace
}  // namespace stride::datagen
