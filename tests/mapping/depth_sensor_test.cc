// The simulated depth sensor: options and their errors, ray patterns,
// determinism, noise and dropout statistics, and `stride scan` as a user
// runs it.

#include "stride/mapping/depth_sensor.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>

#include "stride/core/config.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/npz.h"
#include "stride/terrain/terrain_generator.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;
using stride::Config;
using stride::mapping::DepthSensor;
using stride::mapping::DepthSensorOptions;
using stride::mapping::Scan;
using stride::mapping::SensorPose;
using stride::terrain::HeightMap;
using stride::testing::ErrorOf;

const std::string kSensors = std::string(STRIDE_SOURCE_DIR) + "/configs/sensors/";

DepthSensorOptions FromYaml(const std::string& yaml) {
  return DepthSensorOptions::FromConfig(Config::FromString(yaml, "s.yaml").Child("sensor"));
}

std::string Bytes(const Scan& scan) {
  std::string s(reinterpret_cast<const char*>(scan.cloud.points.data()),
                scan.cloud.points.size() * sizeof(Eigen::Vector3f));
  return s;
}

HeightMap Rough(std::uint64_t seed = 3) {
  return stride::terrain::GenerateTerrain(stride::terrain::TerrainOptions{},
                                          stride::terrain::TerrainType::kRough, 0.6, seed);
}

SensorPose Standing(const HeightMap& map, double x, double y, double yaw) {
  const stride::mapping::Raycaster caster(map);
  return {Vector3d(x, y, caster.GroundHeight({x, y}) + 0.6), yaw};
}

TEST(DepthSensorOptions, DefaultsAndShippedFilesValidate) {
  EXPECT_NO_THROW(DepthSensorOptions{}.Validate());
  const DepthSensorOptions cams = DepthSensorOptions::LoadFile(kSensors + "anymal_c_depth.yaml");
  ASSERT_EQ(cams.cameras.size(), 4u);
  EXPECT_FALSE(cams.has_lidar);
  EXPECT_EQ(cams.cameras[1].name, "back");
  EXPECT_DOUBLE_EQ(cams.min_range, 0.3);
  EXPECT_DOUBLE_EQ(cams.max_range, 6.0);
  const DepthSensorOptions dome = DepthSensorOptions::LoadFile(kSensors + "dome_lidar.yaml");
  EXPECT_TRUE(dome.cameras.empty());
  ASSERT_TRUE(dome.has_lidar);
  EXPECT_EQ(dome.lidar.channels, 32);
  EXPECT_EQ(dome.RayCount(), 32 * 720);
}

TEST(DepthSensorOptions, ErrorsNameTheKey) {
  const auto error = [](const std::string& yaml) { return ErrorOf([&] { FromYaml(yaml); }); };
  std::string e = error("sensor:\n  cameras:\n    - name: a\n      fov: 1.0\n");
  EXPECT_NE(e.find("sensor.cameras[0].fov"), std::string::npos) << e;
  e = error("sensor:\n  noise:\n    dropout: 1.5\n");
  EXPECT_NE(e.find("sensor.noise.dropout"), std::string::npos) << e;
  e = error("sensor:\n  noise:\n    dropout: 1.0\n");  // in the read bounds, refused by Validate
  EXPECT_NE(e.find("sensor.noise.dropout"), std::string::npos) << e;
  EXPECT_NE(e.find("s.yaml"), std::string::npos) << e;
  e = error("sensor:\n  min_range: 2.0\n  max_range: 1.0\n");
  EXPECT_NE(e.find("sensor.max_range"), std::string::npos) << e;
  e = error("sensor:\n  lidar:\n    channels: 0\n");
  EXPECT_NE(e.find("sensor.lidar.channels"), std::string::npos) << e;
  e = error("sensor:\n  lidar:\n    min_elevation: 0.5\n    max_elevation: 0.2\n");
  EXPECT_NE(e.find("sensor.lidar.max_elevation"), std::string::npos) << e;
  e = error("sensor:\n  cameras:\n    - width: 10\n      horizontal_fov: 0\n");
  EXPECT_NE(e.find("horizontal_fov"), std::string::npos) << e;
  e = error("sensor:\n  cameras: []\n");
  EXPECT_NE(e.find("no rays"), std::string::npos) << e;
  e = error("sensor:\n  mount: [0, 0]\n");
  EXPECT_NE(e.find("sensor.mount"), std::string::npos) << e;
  e = error("sensor:\n  range: [0.1, 2]\n");
  EXPECT_NE(e.find("sensor.range"), std::string::npos) << e;
  e = ErrorOf([] {
    std::ofstream(fs::temp_directory_path() / "stride_sensor_top.yaml")
        << "sensor: {}\nsensors: {}\n";
    DepthSensorOptions::LoadFile((fs::temp_directory_path() / "stride_sensor_top.yaml").string());
  });
  EXPECT_NE(e.find("sensors"), std::string::npos) << e;
  // A file with only the lidar has no cameras (the default camera is dropped).
  const DepthSensorOptions lidar =
      FromYaml("sensor:\n  lidar:\n    channels: 4\n    azimuth_steps: 10\n");
  EXPECT_TRUE(lidar.cameras.empty());
  EXPECT_EQ(lidar.RayCount(), 40);
}

TEST(DepthSensorOptions, CameraCentreRayAlongItsYawAndPitch) {
  const DepthSensorOptions o = FromYaml(
      "sensor:\n  cameras:\n    - {name: front, yaw: 0.3, pitch: 0.5, horizontal_fov: 1.2, "
      "vertical_fov: 0.8,"
      " width: 5, height: 3}\n    - {name: side, yaw: -1.9, pitch: -0.2, width: 1, height: 1}\n");
  const std::vector<Vector3d> d = o.RayDirections();
  ASSERT_EQ(d.size(), 16u);
  const auto along = [](double yaw, double pitch) {
    return Vector3d(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                    -std::sin(pitch));
  };
  EXPECT_LT((d[1 * 5 + 2] - along(0.3, 0.5)).norm(), 1e-12);  // row 1, column 2: the centre
  EXPECT_LT((d[15] - along(-1.9, -0.2)).norm(), 1e-12);       // a 1 x 1 camera is its axis
  for (const Vector3d& v : d) EXPECT_NEAR(v.norm(), 1.0, 1e-12);
  // Row 0 is the top, column 0 the left: the top-left ray is above and left of the axis.
  const Eigen::Matrix3d to_camera =
      (Eigen::AngleAxisd(0.3, Vector3d::UnitZ()) * Eigen::AngleAxisd(0.5, Vector3d::UnitY()))
          .toRotationMatrix()
          .transpose();
  const Vector3d top_left = to_camera * d[0];
  EXPECT_GT(top_left.y(), 0.0);
  EXPECT_GT(top_left.z(), 0.0);
  // Pinhole grid: the outer columns' centres sit at (1 - 1/width) of the half field.
  EXPECT_NEAR(top_left.y() / top_left.x(), std::tan(0.6) * (1.0 - 1.0 / 5), 1e-12);
  EXPECT_NEAR(top_left.z() / top_left.x(), std::tan(0.4) * (1.0 - 1.0 / 3), 1e-12);
}

TEST(DepthSensorOptions, LidarRingsSpanTheElevationsOverAFullTurn) {
  const DepthSensorOptions o = FromYaml(
      "sensor:\n  lidar: {channels: 3, min_elevation: -0.2, max_elevation: 1.0, azimuth_steps: "
      "4}\n");
  const std::vector<Vector3d> d = o.RayDirections();
  ASSERT_EQ(d.size(), 12u);
  EXPECT_NEAR(std::asin(d[0].z()), -0.2, 1e-12);
  EXPECT_NEAR(std::asin(d[4].z()), 0.4, 1e-12);
  EXPECT_NEAR(std::asin(d[8].z()), 1.0, 1e-12);
  EXPECT_NEAR(std::atan2(d[1].y(), d[1].x()), std::numbers::pi / 2, 1e-12);
  EXPECT_GT(d[0].x(), 0.0);
  EXPECT_NEAR(d[0].y(), 0.0, 1e-12);
}

TEST(DepthSensor, OriginIsMountRotatedByYawAndPointsLieOnTheGround) {
  const float h = 0.4f;
  const HeightMap map(200, 200, 0.04, {-4.0, -4.0}, h);
  DepthSensorOptions o = DepthSensorOptions::LoadFile(kSensors + "anymal_c_depth.yaml");
  o.mount = {0.3, 0.1, 0.15};
  o.noise = {};
  const SensorPose pose{{0.5, -0.2, 1.0}, std::numbers::pi / 2};
  const Scan scan = DepthSensor(map, o).Simulate(pose, 1);
  EXPECT_LT((scan.origin - Vector3d(0.5 - 0.1, -0.2 + 0.3, 1.15)).norm(), 1e-12);
  EXPECT_EQ(scan.counts.rays, o.RayCount());
  EXPECT_EQ(scan.counts.rays, scan.counts.ground + scan.counts.ceiling + scan.counts.misses +
                                  scan.counts.dropouts + scan.counts.out_of_range);
  EXPECT_EQ(static_cast<std::int64_t>(scan.cloud.size()), scan.counts.ground + scan.counts.ceiling);
  EXPECT_GT(scan.counts.ground, o.RayCount() / 2);
  EXPECT_EQ(scan.counts.ceiling, 0);
  EXPECT_EQ(scan.counts.dropouts, 0);
  for (const Eigen::Vector3f& p : scan.cloud.points) {
    EXPECT_NEAR(p.z(), h, 1e-5);
    const double range = (p.cast<double>() - scan.origin).norm();
    EXPECT_GE(range, o.min_range - 1e-5);
    EXPECT_LE(range, o.max_range + 1e-5);
  }
  // The front camera (first rays) looks along the base's yaw: +y here.
  double mean_y = 0;
  for (int k = 0; k < 50; ++k) mean_y += scan.cloud.points[k].y() - scan.origin.y();
  EXPECT_GT(mean_y / 50, 0.5);
}

TEST(DepthSensor, SameSeedSameBytesWhateverTheThreads) {
  const HeightMap map = Rough();
  const DepthSensorOptions o = DepthSensorOptions::LoadFile(kSensors + "anymal_c_depth.yaml");
  const DepthSensor sensor(map, o);
  const SensorPose pose = Standing(map, 0.3, -0.8, 0.7);
  const Scan a = sensor.Simulate(pose, 42, 1);
  const Scan b = sensor.Simulate(pose, 42, 3);
  const Scan c = stride::mapping::SimulateScan(map, o, pose, 42);
  ASSERT_GT(a.cloud.size(), 1000u);
  EXPECT_EQ(Bytes(a), Bytes(b));
  EXPECT_EQ(Bytes(a), Bytes(c));
  // Another seed: other noise and dropouts on the same rays.
  const Scan d = sensor.Simulate(pose, 43, 1);
  EXPECT_NE(Bytes(a), Bytes(d));
  EXPECT_NE(a.counts.dropouts, 0);
  EXPECT_EQ(a.counts.misses, d.counts.misses);  // the geometry does not depend on the seed
}

TEST(DepthSensor, DropoutFractionAndRangeNoiseAsConfigured) {
  const double h = 0.0;
  const HeightMap map(300, 300, 0.04, {-6.0, -6.0}, static_cast<float>(h));
  DepthSensorOptions o = FromYaml(
      "sensor:\n  min_range: 0.0\n  max_range: 20.0\n  noise: {stddev: 0.01, stddev_per_metre: "
      "0.02, dropout: 0.2}\n"
      "  cameras:\n    - {yaw: 0, pitch: 1.5707963, horizontal_fov: 0.2, vertical_fov: 0.2, width: "
      "300, height: 300}\n");
  const SensorPose pose{{0.0, 0.0, 2.0}, 0.0};  // straight down from 2 m
  const Scan scan = DepthSensor(map, o).Simulate(pose, 7, 2);
  const double hits = static_cast<double>(scan.counts.rays - scan.counts.misses);
  ASSERT_EQ(scan.counts.misses, 0);
  ASSERT_EQ(scan.counts.out_of_range, 0);
  // 90 000 Bernoulli(0.2) draws: the standard error is 0.0013.
  EXPECT_NEAR(scan.counts.dropouts / hits, 0.2, 0.007);
  // Noise along the ray: the normalised range error (measured - true) / sigma is N(0, 1).
  double sum = 0, sum2 = 0;
  for (const Eigen::Vector3f& p : scan.cloud.points) {
    const Vector3d d = p.cast<double>() - scan.origin;
    const double measured = d.norm();
    const double truth = (scan.origin.z() - h) / (-d.z() / measured);
    const double z = (measured - truth) / (0.01 + 0.02 * truth);
    sum += z;
    sum2 += z * z;
  }
  const double n = static_cast<double>(scan.cloud.size());
  EXPECT_NEAR(sum / n, 0.0, 0.02);
  EXPECT_NEAR(std::sqrt(sum2 / n), 1.0, 0.02);
}

TEST(DepthSensor, DomeLidarSeesTheCeiling) {
  HeightMap map(200, 200, 0.04, {-4.0, -4.0}, 0.0f);
  auto& c = map.AddLayer(stride::mapping::kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < 200; ++i)
    for (int j = 120; j < 160; ++j) c(i, j) = 1.5f;  // a roof over y in [0.78, 2.38]
  const Scan scan = stride::mapping::SimulateScan(
      map, DepthSensorOptions::LoadFile(kSensors + "dome_lidar.yaml"), {{0.0, 0.0, 0.1}, 0.0}, 1);
  EXPECT_GT(scan.counts.ceiling, 500);
  EXPECT_GT(scan.counts.ground, 500);
  EXPECT_GT(scan.counts.misses, 500);  // open sky
}

TEST(DepthSensor, BadPosesAreInputErrors) {
  const HeightMap map(100, 100, 0.04, {0.0, 0.0}, 0.5f);
  const DepthSensor sensor(map, DepthSensorOptions{});
  std::string e = ErrorOf([&] { sensor.Simulate({{5.0, 1.0, 1.0}, 0.0}, 1); });
  EXPECT_NE(e.find("outside the map"), std::string::npos) << e;
  e = ErrorOf([&] { sensor.Simulate({{1.0, 1.0, 0.2}, 0.0}, 1); });
  EXPECT_NE(e.find("below the ground"), std::string::npos) << e;
  e = ErrorOf([&] { sensor.Simulate({{1.0, 1.0, std::nan("")}, 0.0}, 1); });
  EXPECT_NE(e.find("finite"), std::string::npos) << e;
  DepthSensorOptions far;
  far.mount = {4.5, 0.0, 0.0};
  e = ErrorOf([&] { DepthSensor(map, far).Simulate({{1.0, 1.0, 1.0}, 0.0}, 1); });
  EXPECT_NE(e.find("sensor origin"), std::string::npos) << e;
  DepthSensorOptions bad;
  bad.max_range = -1;
  e = ErrorOf([&] { DepthSensor(map, bad); });
  EXPECT_NE(e.find("sensor.max_range"), std::string::npos) << e;
}

// --- `stride scan` ----------------------------------------------------------

class ScanCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_scan_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    stride::terrain::SaveHeightMap(HeightMap(200, 200, 0.04, {-4.0, -4.0}, 0.2f), P("flat.npz"));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  std::string Read(const std::string& name) const {
    std::ifstream in(P(name), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  }
  fs::path dir_;
};

TEST_F(ScanCli, WritesTheCloudAndPrintsTheOriginAndCounts) {
  const std::string base = "scan --map " + P("flat.npz") +
                           " --pose 0.5,-1,0.8,1.5707963 --sensor " + kSensors +
                           "anymal_c_depth.yaml --seed 3 --out ";
  stride::testing::CommandResult r = stride::testing::RunStride(base + P("a.npy"));
  ASSERT_EQ(r.code, 0) << r.output;
  // The origin: base + Rz(yaw) * mount (0, 0, 0.1), ready for --origin.
  EXPECT_NE(r.output.find("0.500000,-1.000000,0.900000"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ground"), std::string::npos) << r.output;
  r = stride::testing::RunStride(base + P("b.npy") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_NEAR(j["origin"][2].get<double>(), 0.9, 1e-9);
  EXPECT_EQ(j["counts"]["rays"].get<int>(), 4 * 106 * 60);
  const auto npy = stride::terrain::ReadNpy(P("b.npy"));
  ASSERT_EQ(npy.shape.size(), 2u);
  EXPECT_EQ(npy.shape[1], 3u);
  EXPECT_EQ(static_cast<std::int64_t>(npy.shape[0]), j["points"].get<std::int64_t>());
  EXPECT_EQ(static_cast<std::int64_t>(npy.shape[0]),
            j["counts"]["ground"].get<std::int64_t>() + j["counts"]["ceiling"].get<std::int64_t>());
  const std::vector<float> xyz = npy.ToFloats();
  for (std::size_t k = 2; k < xyz.size(); k += 3) ASSERT_NEAR(xyz[k], 0.2f, 0.5f);
  EXPECT_EQ(Read("a.npy"), Read("b.npy"));  // same seed, same bytes
}

TEST_F(ScanCli, BadInputExitsTwoWithOneMessage) {
  const std::string sensor = " --sensor " + kSensors + "dome_lidar.yaml";
  const std::string out = " --out " + P("c.npy");
  const auto run = [&](const std::string& args) {
    return stride::testing::RunStride("scan " + args);
  };
  stride::testing::CommandResult r =
      run("--map " + P("missing.npz") + " --pose 0,0,1,0" + sensor + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("missing.npz"), std::string::npos) << r.output;
  r = run("--map " + P("flat.npz") + " --pose 0,0,1" + sensor + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--pose"), std::string::npos) << r.output;
  r = run("--map " + P("flat.npz") + " --pose 0,0,1,nan" + sensor + out);
  EXPECT_EQ(r.code, 2) << r.output;
  r = run("--map " + P("flat.npz") + " --pose 9,0,1,0" + sensor + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("outside the map"), std::string::npos) << r.output;
  r = run("--map " + P("flat.npz") + " --pose 0,0,-0.2,0" + sensor + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("below the ground"), std::string::npos) << r.output;
  std::ofstream(P("typo.yaml")) << "sensor:\n  max_rnage: 5\n";
  r = run("--map " + P("flat.npz") + " --pose 0,0,1,0 --sensor " + P("typo.yaml") + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("sensor.max_rnage"), std::string::npos) << r.output;
  std::ofstream(P("range.yaml")) << "sensor:\n  noise:\n    dropout: 3\n";
  r = run("--map " + P("flat.npz") + " --pose 0,0,1,0 --sensor " + P("range.yaml") + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("sensor.noise.dropout"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(P("c.npy")));
  r = run("--pose 0,0,1,0" + sensor + out);  // no --map
  EXPECT_EQ(r.code, 2);
  r = run("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("map frame"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("base height"), std::string::npos) << r.output;
}

}  // namespace
