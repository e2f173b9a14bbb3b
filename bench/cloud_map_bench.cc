// `stride bench from-cloud`: how long mapping one scan takes (issue goal: 100 000
// points into a 200 x 200 map at 4 cm in <= 20 ms on one core, virtual surfaces
// included). The scan: rays from a sensor 0.5 m above a rough terrain
// (terrain::GenerateTerrain) to where they first meet it. Peers in the same run:
// the same pipeline without rays (no upper bounds, no overhang rule), and a
// brute-force fill of the upper bounds that samples each ray every 1/8 cell.

#include "cloud_map_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <vector>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/mapping/cloud_mapper.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

using terrain::HeightMap;

struct CloudBenchArgs {
  int points{100'000};
  int size{200};
  int repeats{7};
  double difficulty{0.6};
  std::uint64_t seed{1};
  bool json{false};
};

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Where a ray from `origin` along `dir` first meets the terrain (marched in
// 1 cm steps, then bisected), or false if it leaves the map or passes 6 m.
bool Hit(const HeightMap& map, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
         Eigen::Vector3d* point) {
  constexpr double kStep = 0.01, kRange = 6.0;
  double before = 0.0;
  for (double s = kStep; s <= kRange; s += kStep) {
    const Eigen::Vector3d p = origin + s * dir;
    const double ground = map.HeightAt(p.head<2>());
    if (std::isnan(ground)) return false;
    if (p.z() > ground) {
      before = s;
      continue;
    }
    double lo = before, hi = s;
    for (int k = 0; k < 20; ++k) {
      const double mid = 0.5 * (lo + hi);
      const Eigen::Vector3d q = origin + mid * dir;
      (q.z() > map.HeightAt(q.head<2>()) ? lo : hi) = mid;
    }
    *point = origin + hi * dir;
    return true;
  }
  return false;
}

// The upper bounds by sampling: each ray every 1/8 cell, every sample outside
// the end point's cell lowers its cell's bound to the sample's height.
std::vector<float> BruteForceBounds(const HeightMap& map, const mapping::PointCloud& cloud,
                                    const Eigen::Vector3d& origin) {
  const int rows = map.rows(), cols = map.cols();
  std::vector<float> upper(static_cast<std::size_t>(rows) * cols, kNaN);
  const double res = map.resolution();
  for (const Eigen::Vector3f& q : cloud.points) {
    const Eigen::Vector3d p = q.cast<double>();
    const terrain::CellIndex end = map.CellAt(p.head<2>());
    const double length = (p.head<2>() - origin.head<2>()).norm();
    const int n = static_cast<int>(std::ceil(length / (res / 8)));
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector3d s = origin + (p - origin) * (n ? double(k) / n : 0.0);
      const terrain::CellIndex c = map.CellAt(s.head<2>());
      if (c == end) break;  // a straight ray stays in the end cell once in it
      if (!map.IsInside(c)) continue;
      float& u = upper[static_cast<std::size_t>(c.i) * cols + c.j];
      if (std::isnan(u) || s.z() < u) u = static_cast<float>(s.z());
    }
  }
  return upper;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void Run(const CloudBenchArgs& a) {
  if (a.points < 1 || a.points > 10'000'000)
    STRIDE_THROW_INPUT("--points: expected 1 to 10000000, got " << a.points);
  if (a.size < 20 || a.size > 4000)
    STRIDE_THROW_INPUT("--size: expected 20 to 4000 cells, got " << a.size);
  if (a.repeats < 1) STRIDE_THROW_INPUT("--repeats: expected >= 1, got " << a.repeats);
  if (!(a.difficulty >= 0 && a.difficulty <= 1))
    STRIDE_THROW_INPUT("--difficulty: expected a number in [0, 1], got " << a.difficulty);
  const bool tty = !a.json && isatty(fileno(stderr));

  terrain::TerrainOptions topt;
  topt.resolution = 0.04;
  topt.size = {a.size * topt.resolution, a.size * topt.resolution};
  const HeightMap ground =
      terrain::GenerateTerrain(topt, terrain::TerrainType::kRough, a.difficulty, a.seed);
  const Eigen::Vector3d origin(0.0, 0.0, ground.HeightAt(Eigen::Vector2d(0.0, 0.0)) + 0.5);

  // The scan: azimuth uniform, pitch uniform from 60 deg down to level, as a
  // spinning lidar's rings; misses (off the map, beyond 6 m) are drawn again.
  if (tty) std::fprintf(stderr, "bench from-cloud: scanning the terrain ...");
  RandomStream rng(a.seed, {0});
  mapping::PointCloud cloud;
  cloud.points.reserve(a.points);
  std::int64_t draws = 0;
  while (static_cast<int>(cloud.size()) < a.points) {
    if (++draws > 50LL * a.points) STRIDE_THROW_INPUT("the synthetic scan misses the terrain");
    const double yaw = rng.Uniform(-std::numbers::pi, std::numbers::pi);
    const double pitch = rng.Uniform(-std::numbers::pi / 3, 0.0);
    const Eigen::Vector3d dir(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                              std::sin(pitch));
    Eigen::Vector3d p;
    if (Hit(ground, origin, dir, &p)) cloud.points.push_back(p.cast<float>());
  }
  if (tty) std::fprintf(stderr, "\r%60s\r", "");

  const mapping::MapGeometry geometry{ground.rows(), ground.cols(), ground.resolution(),
                                      ground.origin()};
  const std::vector<mapping::ScanView> scans = {{cloud, origin}};
  mapping::CloudMapperOptions full;
  mapping::CloudMapperOptions no_rays = full;
  no_rays.virtual_surfaces.enabled = false;
  no_rays.overhang.enabled = false;

  std::vector<double> t_full, t_plain, t_brute;
  mapping::CloudMapStats stats;
  HeightMap map(1, 1, 1.0);
  std::vector<float> brute;
  for (int r = 0; r < a.repeats; ++r) {
    if (tty) std::fprintf(stderr, "\rbench from-cloud: run %d of %d ...", r + 1, a.repeats);
    double t = ThreadCpuSeconds();
    map = mapping::MapPointClouds(scans, full, geometry, &stats);
    t_full.push_back(ThreadCpuSeconds() - t);
    t = ThreadCpuSeconds();
    const HeightMap plain = mapping::MapPointClouds(scans, no_rays, geometry);
    t_plain.push_back(ThreadCpuSeconds() - t);
    t = ThreadCpuSeconds();
    brute = BruteForceBounds(ground, cloud, origin);
    t_brute.push_back(ThreadCpuSeconds() - t);
  }
  if (tty) std::fprintf(stderr, "\r%60s\r", "");

  // Agreement: the exact bound is the lowest height of the ray in each cell,
  // so it lies at or below every sample's; by how much, at most slope / 8 cells.
  const auto& exact = map.layer(mapping::kUpperBoundLayer);
  std::size_t both = 0, below = 0, only_exact = 0, only_brute = 0;
  double worst = 0;
  for (std::size_t c = 0; c < brute.size(); ++c) {
    const float e = exact.data()[c], b = brute[c];
    if (std::isnan(e) != std::isnan(b)) {
      (std::isnan(b) ? only_exact : only_brute)++;
      continue;
    }
    if (std::isnan(e)) continue;
    ++both;
    if (e <= b + 1e-5f) ++below;
    worst = std::max(worst, double{b - e});
  }

  const double full_ms = 1e3 * Median(t_full), plain_ms = 1e3 * Median(t_plain),
               brute_ms = 1e3 * Median(t_brute);
  const double rays_ms = std::max(full_ms - plain_ms, 1e-6);
  const nlohmann::json out = {{"cpu", CpuModel()},
                              {"points", cloud.size()},
                              {"rows", map.rows()},
                              {"cols", map.cols()},
                              {"resolution", map.resolution()},
                              {"repeats", a.repeats},
                              {"full_ms", full_ms},
                              {"no_rays_ms", plain_ms},
                              {"rays_ms", rays_ms},
                              {"brute_force_bounds_ms", brute_ms},
                              {"full_over_no_rays", full_ms / plain_ms},
                              {"brute_over_rays", brute_ms / rays_ms},
                              {"kept", stats.kept},
                              {"ceiling_filtered", stats.ceiling_filtered},
                              {"overhang_dropped", stats.overhang_dropped},
                              {"observed_cells", stats.observed_cells},
                              {"bounded_cells", stats.bounded_cells},
                              {"virtual_cells", stats.virtual_cells},
                              {"agreement",
                               {{"cells_both", both},
                                {"exact_at_or_below_samples", below},
                                {"only_exact", only_exact},
                                {"only_brute", only_brute},
                                {"largest_gap_m", worst}}}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf(
      "mapping one scan: %zu points (rough terrain, sensor 0.5 m up) into %d x %d cells at %.2g m, "
      "CPU %s\n",
      cloud.size(), map.rows(), map.cols(), map.resolution(), CpuModel().c_str());
  std::printf("  %-44s %8.2f ms per map\n", "full pipeline (filters, rays, layers)", full_ms);
  std::printf("  %-44s %8.2f ms per map   full / this: %.2fx\n", "peer: same without rays",
              plain_ms, full_ms / plain_ms);
  std::printf("  %-44s %8.2f ms           (full - peer)\n", "the rays (exact grid traversal)",
              rays_ms);
  std::printf("  %-44s %8.2f ms           this / rays: %.1fx\n",
              "peer: brute-force bounds, 1/8-cell samples", brute_ms, brute_ms / rays_ms);
  std::printf(
      "  kept %zu, ceiling-filtered %zu, overhang-dropped %zu; %zu cells observed, %zu bounded, "
      "%zu virtual\n",
      stats.kept, stats.ceiling_filtered, stats.overhang_dropped, stats.observed_cells,
      stats.bounded_cells, stats.virtual_cells);
  std::printf(
      "  bounds: exact <= samples in %zu of %zu cells (largest gap %.4f m); only exact %zu, only "
      "samples %zu\n",
      below, both, worst, only_exact, only_brute);
  std::printf("(thread CPU time, median of %d runs; goal: full pipeline <= 20 ms)\n", a.repeats);
}

}  // namespace

void RegisterCloudMapBench(CLI::App& root) {
  auto a = std::make_shared<CloudBenchArgs>();
  CLI::App* cmd =
      BenchCommand(root).add_subcommand("from-cloud",
                                        "Mapping one synthetic scan: full pipeline, against no "
                                        "rays and brute-force upper bounds in the same run");
  cmd->add_option("--points", a->points, "Points in the scan")->capture_default_str();
  cmd->add_option("--size", a->size, "Map side, cells (4 cm)")->capture_default_str();
  cmd->add_option("--repeats", a->repeats, "Runs of each (median)")->capture_default_str();
  cmd->add_option("--difficulty", a->difficulty, "Roughness of the terrain, [0, 1]")
      ->capture_default_str();
  cmd->add_option("--seed", a->seed, "Terrain and scan seed")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
