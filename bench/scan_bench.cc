// `stride bench scan`: how many rays per second one core casts with the
// pyramid ray caster (mapping::Raycaster::Cast) and with its plain-DDA peer
// (CastPlainDda) on the same rays in the same run, and whether both give the
// same hits. Terrains: generated rough, stairs and obstacles (8 m at 4 cm,
// the paper's map), and the rough one under a ceiling; sensors: the shipped
// files (ANYmal C's depth cameras, a dome lidar), at random standing poses.

#include "scan_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/mapping/depth_sensor.h"
#include "stride/mapping/raycast.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

struct ScanBenchArgs {
  std::string sensors{"configs/sensors/anymal_c_depth.yaml,configs/sensors/dome_lidar.yaml"};
  double difficulty{0.7};
  int poses{8};
  int repeats{5};
  std::uint64_t seed{1};
  bool json{false};
};

struct Terrain {
  std::string name;
  terrain::HeightMap map;
};

// One sensor's rays at several poses, in the map frame.
struct RaySet {
  std::vector<Eigen::Vector3d> origins;  // one per ray (a pose's origin, repeated)
  std::vector<Eigen::Vector3d> directions;
  double max_range{0.0};
};

std::vector<std::string> SplitList(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::string BaseName(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
  const std::size_t dot = name.rfind('.');
  return dot == std::string::npos ? name : name.substr(0, dot);
}

// Random standing poses in the inner 6 m x 6 m: base 0.6 m above the ground.
RaySet MakeRays(const mapping::Raycaster& caster, const mapping::DepthSensorOptions& sensor,
                int poses, RandomStream rng) {
  RaySet set;
  set.max_range = sensor.max_range;
  const std::vector<Eigen::Vector3d> pattern = sensor.RayDirections();
  for (int p = 0; p < poses; ++p) {
    const double x = rng.Uniform(-3.0, 3.0), y = rng.Uniform(-3.0, 3.0);
    const double yaw = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    mapping::SensorPose pose{{x, y, caster.GroundHeight({x, y}) + 0.6}, yaw};
    const Eigen::Vector3d origin = mapping::SensorOrigin(sensor, pose);
    const double c = std::cos(yaw), s = std::sin(yaw);
    for (const Eigen::Vector3d& d : pattern) {
      set.origins.push_back(origin);
      set.directions.emplace_back(c * d.x() - s * d.y(), s * d.x() + c * d.y(), d.z());
    }
  }
  return set;
}

template <class CastFn>
double TimeCasts(const RaySet& rays, const CastFn& cast, std::vector<mapping::RayHit>* hits) {
  const double begin = ThreadCpuSeconds();
  for (std::size_t k = 0; k < rays.origins.size(); ++k)
    (*hits)[k] = cast(rays.origins[k], rays.directions[k], rays.max_range);
  return ThreadCpuSeconds() - begin;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void Run(const ScanBenchArgs& a) {
  if (!(a.difficulty >= 0.0 && a.difficulty <= 1.0))
    STRIDE_THROW_INPUT("--difficulty: expected a number in [0, 1], got " << a.difficulty);
  if (a.poses < 1 || a.poses > 1000)
    STRIDE_THROW_INPUT("--poses: expected 1 to 1000, got " << a.poses);
  if (a.repeats < 1 || a.repeats > 100)
    STRIDE_THROW_INPUT("--repeats: expected 1 to 100, got " << a.repeats);
  const std::vector<std::string> files = SplitList(a.sensors);
  if (files.empty())
    STRIDE_THROW_INPUT("--sensors: expected a comma-separated list of sensor files");
  std::vector<mapping::DepthSensorOptions> sensors;
  for (const std::string& f : files) sensors.push_back(mapping::DepthSensorOptions::LoadFile(f));

  const terrain::TerrainOptions terrain_options;  // 8 m x 8 m at 4 cm
  std::vector<Terrain> terrains;
  using terrain::TerrainType;
  for (const TerrainType t : {TerrainType::kRough, TerrainType::kStairs, TerrainType::kObstacles})
    terrains.push_back({terrain::TerrainTypeName(t),
                        terrain::GenerateTerrain(terrain_options, t, a.difficulty, a.seed)});
  {
    // The rough map under a ceiling: 1 to 1.6 m above the ground over a third
    // of 1 m x 1.6 m blocks, so upward rays meet undersides and sides.
    terrain::HeightMap roofed = terrains[0].map;
    auto& c =
        roofed.AddLayer(mapping::kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
    RandomStream rng(a.seed, {99});
    for (int i = 0; i < roofed.rows(); ++i)
      for (int j = 0; j < roofed.cols(); ++j)
        if ((i / 25 + j / 40) % 3 == 0)
          c(i, j) = roofed.elevation()(i, j) + static_cast<float>(rng.Uniform(1.0, 1.6));
    terrains.push_back({"rough+ceiling", std::move(roofed)});
  }

  const bool tty = !a.json && isatty(fileno(stderr));
  nlohmann::json rows = nlohmann::json::array();
  double sink = 0.0;
  std::int64_t all_rays = 0;
  double all_fast = 0.0, all_dda = 0.0;
  for (std::size_t t = 0; t < terrains.size(); ++t) {
    const double build_begin = ThreadCpuSeconds();
    const mapping::Raycaster caster(terrains[t].map);
    const double build_s = ThreadCpuSeconds() - build_begin;
    for (std::size_t s = 0; s < sensors.size(); ++s) {
      if (tty)
        std::fprintf(stderr, "\rbench scan: %s, %s ...          ", terrains[t].name.c_str(),
                     files[s].c_str());
      const RaySet rays = MakeRays(caster, sensors[s], a.poses, RandomStream(a.seed, {t, s}));
      const std::size_t n = rays.origins.size();
      std::vector<mapping::RayHit> fast(n), plain(n);
      std::vector<double> fast_s, plain_s;
      for (int r = 0; r < a.repeats; ++r) {
        // Alternate the order so neither caster always runs on a warmer cache.
        const auto f = [&] {
          fast_s.push_back(TimeCasts(
              rays, [&](auto&&... x) { return caster.Cast(x...); }, &fast));
        };
        const auto p = [&] {
          plain_s.push_back(TimeCasts(
              rays, [&](auto&&... x) { return caster.CastPlainDda(x...); }, &plain));
        };
        if (r % 2 == 0)
          f(), p();
        else
          p(), f();
      }
      std::int64_t mismatched = 0, hits = 0;
      double max_diff = 0.0;
      for (std::size_t k = 0; k < n; ++k) {
        if (fast[k].kind != plain[k].kind) {
          ++mismatched;
          continue;
        }
        if (!fast[k].hit()) continue;
        ++hits;
        sink += fast[k].distance;
        max_diff = std::max(max_diff, std::abs(fast[k].distance - plain[k].distance));
      }
      const double tf = Median(fast_s), tp = Median(plain_s);
      all_rays += static_cast<std::int64_t>(n);
      all_fast += tf;
      all_dda += tp;
      rows.push_back({{"terrain", terrains[t].name},
                      {"sensor", BaseName(files[s])},
                      {"rays", n},
                      {"hit_fraction", static_cast<double>(hits) / static_cast<double>(n)},
                      {"build_s", build_s},
                      {"fast_rays_per_s", n / tf},
                      {"dda_rays_per_s", n / tp},
                      {"speedup", tp / tf},
                      {"kind_mismatches", mismatched},
                      {"max_distance_diff_m", max_diff}});
    }
  }
  if (tty) std::fprintf(stderr, "\r%80s\r", "");
  const nlohmann::json out = {{"cpu", CpuModel()},
                              {"difficulty", a.difficulty},
                              {"poses", a.poses},
                              {"repeats", a.repeats},
                              {"fast_rays_per_s", all_rays / all_fast},
                              {"dda_rays_per_s", all_rays / all_dda},
                              {"speedup", all_dda / all_fast},
                              {"cases", rows},
                              {"checksum", sink}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf(
      "ray casting on 8 m x 8 m maps at 4 cm (difficulty %.2g), %d poses per case, CPU %s\n",
      a.difficulty, a.poses, CpuModel().c_str());
  std::printf("  %-14s %-16s %8s %6s %12s %12s %8s %10s %12s\n", "terrain", "sensor", "rays",
              "hits", "pyramid M/s", "DDA M/s", "speedup", "mismatch", "max diff m");
  for (const auto& r : rows)
    std::printf("  %-14s %-16s %8lld %5.0f%% %12.2f %12.2f %7.1fx %10lld %12.2e\n",
                r["terrain"].get<std::string>().c_str(), r["sensor"].get<std::string>().c_str(),
                static_cast<long long>(r["rays"].get<std::int64_t>()),
                100 * r["hit_fraction"].get<double>(), 1e-6 * r["fast_rays_per_s"].get<double>(),
                1e-6 * r["dda_rays_per_s"].get<double>(), r["speedup"].get<double>(),
                static_cast<long long>(r["kind_mismatches"].get<std::int64_t>()),
                r["max_distance_diff_m"].get<double>());
  std::printf(
      "  all: pyramid %.2f M rays/s per core, plain DDA %.2f M rays/s per core, speedup %.1fx\n",
      1e-6 * all_rays / all_fast, 1e-6 * all_rays / all_dda, all_dda / all_fast);
  // Both casters are single-threaded: thread CPU time leaves out waits for a core.
  std::printf(
      "(one thread, thread CPU time, median of %d runs; mismatch: rays the casters give different "
      "kinds "
      "of hit; max diff: largest distance difference of the other rays' hits)\n",
      a.repeats);
}

}  // namespace

void RegisterScanBench(CLI::App& root) {
  auto a = std::make_shared<ScanBenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "scan",
      "Ray casting for the simulated depth sensor: pyramids against a plain DDA in the same run");
  cmd->add_option("--sensors", a->sensors, "Sensor files, comma-separated")->capture_default_str();
  cmd->add_option("--difficulty", a->difficulty, "Terrain difficulty, [0, 1]")
      ->capture_default_str();
  cmd->add_option("--poses", a->poses, "Random standing poses per terrain and sensor")
      ->capture_default_str();
  cmd->add_option("--repeats", a->repeats, "Runs of each caster (median)")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the terrains and poses")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
