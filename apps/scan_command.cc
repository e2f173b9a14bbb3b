// `stride scan`: the point cloud a simulated depth sensor (cameras or a dome
// lidar, configs/sensors/*.yaml) gives at one base pose on a map; and
// `stride bench scan`, the ray caster's benchmark (bench/scan_bench.cc).

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "../bench/scan_bench.h"
#include "commands.h"
#include "stride/core/error.h"
#include "stride/mapping/depth_sensor.h"
#include "stride/mapping/point_cloud.h"
#include "stride/terrain/map_io.h"

namespace stride::app {
namespace {

struct ScanArgs {
  std::string map;
  std::string pose;
  std::string sensor;
  std::string out;
  std::uint64_t seed{0};
  int threads{1};
  bool json{false};
};

// "x,y,z,yaw": four finite numbers.
mapping::SensorPose ParseSensorPose(const std::string& text) {
  double v[4] = {};
  std::stringstream in(text);
  std::string item;
  int n = 0;
  const auto fail = [&] {
    STRIDE_THROW_INPUT("--pose: expected x,y,z,yaw (four finite numbers: m, m, m, rad), got '"
                       << text << "'");
  };
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (n >= 4 || item.empty() || end != item.c_str() + item.size() || !std::isfinite(x)) fail();
    v[n++] = x;
  }
  if (n != 4) fail();
  return {Eigen::Vector3d(v[0], v[1], v[2]), v[3]};
}

void Run(const ScanArgs& a) {
  if (a.out.size() < 4 || a.out.compare(a.out.size() - 4, 4, ".npy") != 0)
    STRIDE_THROW_INPUT("--out: expected a path ending in .npy, got '" << a.out << "'");
  if (a.threads < 1 || a.threads > 1024)
    STRIDE_THROW_INPUT("--threads: expected 1 to 1024, got " << a.threads);
  const mapping::SensorPose pose = ParseSensorPose(a.pose);
  const mapping::DepthSensorOptions options = mapping::DepthSensorOptions::LoadFile(a.sensor);
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  mapping::Scan scan;
  try {
    scan = mapping::DepthSensor(map, options).Simulate(pose, a.seed, a.threads);
  } catch (const InputError& e) {
    STRIDE_THROW_INPUT("--pose " << a.pose << " on " << a.map << ": " << e.what());
  }
  mapping::SavePointCloudNpy(scan.cloud, a.out);

  const mapping::ScanCounts& c = scan.counts;
  char origin[128];
  std::snprintf(origin, sizeof(origin), "%.6f,%.6f,%.6f", scan.origin.x(), scan.origin.y(),
                scan.origin.z());
  if (a.json) {
    PrintJson({{"map", a.map},
               {"sensor", a.sensor},
               {"pose", {pose.position.x(), pose.position.y(), pose.position.z(), pose.yaw}},
               {"seed", a.seed},
               {"origin", {scan.origin.x(), scan.origin.y(), scan.origin.z()}},
               {"origin_text", origin},
               {"points", scan.cloud.size()},
               {"counts",
                {{"rays", c.rays},
                 {"ground", c.ground},
                 {"ceiling", c.ceiling},
                 {"misses", c.misses},
                 {"dropouts", c.dropouts},
                 {"out_of_range", c.out_of_range}}},
               {"out", a.out}});
    return;
  }
  std::printf("sensor origin: %s\n", origin);
  std::printf("%zu points -> %s\n", scan.cloud.size(), a.out.c_str());
  std::printf(
      "rays %lld: ground %lld, ceiling %lld, misses %lld, dropouts %lld, out of range %lld\n",
      static_cast<long long>(c.rays), static_cast<long long>(c.ground),
      static_cast<long long>(c.ceiling), static_cast<long long>(c.misses),
      static_cast<long long>(c.dropouts), static_cast<long long>(c.out_of_range));
}

}  // namespace

void RegisterScanCommands(CLI::App& root) {
  auto a = std::make_shared<ScanArgs>();
  CLI::App* cmd = root.add_subcommand(
      "scan", "Simulate a depth sensor at one pose on a map: its point cloud as .npy");
  cmd->add_option("--map", a->map,
                  "Map file (.npz; an optional 'ceiling' layer is the underside of overhangs)")
      ->required();
  cmd->add_option("--pose", a->pose,
                  "Base pose x,y,z,yaw in the map frame (m, m, m, rad); z is the base height, not "
                  "above ground")
      ->required();
  cmd->add_option("--sensor", a->sensor, "Sensor file (configs/sensors/*.yaml)")->required();
  cmd->add_option("--out", a->out, "Point cloud to write (.npy, float32 N x 3, map frame)")
      ->required();
  cmd->add_option("--seed", a->seed, "Seed of the range noise and dropouts")->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads (the cloud is the same for any count)")
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the origin and counts as JSON");
  cmd->footer(
      "Frames: the pose is the robot's base in the map frame (right-handed, z up, yaw CCW from "
      "+x);\n"
      "z is the base height in the map frame. The sensor is level with the map; every ray starts "
      "at\n"
      "the sensor origin = base position + Rz(yaw) * mount (the sensor file's mount, base frame).\n"
      "The cloud's points are in the map frame. The printed origin (x,y,z) is what\n"
      "`stride map from-cloud --origin` takes.\n"
      "Example:\n"
      "  stride terrain --type rough --seed 1 --out t.npz\n"
      "  stride scan --map t.npz --pose 0,0,0.8,0 --sensor configs/sensors/anymal_c_depth.yaml "
      "--out cloud.npy");
  cmd->callback([a] { Run(*a); });
  RegisterScanBench(root);
}

}  // namespace stride::app
