#pragma once

// A simulated depth sensor on a height map: the point cloud a robot's depth
// cameras or dome lidar would give at one base pose (configs/sensors/*.yaml),
// for the mapper (paper, "Height Map Processing") to turn back into a map.
//
// Frames: the base pose is a position in the map frame (m, z up) and a yaw
// (rad, counter-clockwise from +x); the sensor is level with the map (no roll
// or pitch of the base). Every ray of one sensor starts at one point, the
// sensor origin = base position + Rz(yaw) * mount, so the cloud has a single
// origin the mapper can cast rays back from (virtual surfaces).
//
// A ray's return: the first hit of the ground or the ceiling (raycast.h)
// within max_range; then, with the ray's own random stream, dropout (the
// return is lost with a probability) and Gaussian range noise with a
// standard deviation of stddev + stddev_per_metre * range; a (noisy) range
// outside [min_range, max_range] gives no point. The stream of ray k is
// RandomStream(seed, {k}): the same (map, options, pose, seed) gives the same
// cloud, whatever the thread count.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "stride/mapping/point_cloud.h"
#include "stride/mapping/raycast.h"
#include "stride/terrain/height_map.h"

namespace stride {
class Config;
}

namespace stride::mapping {

/// What rays a sensor casts, its range and its noise.
struct DepthSensorOptions {
  /// A pinhole depth camera: a width x height grid of rays over its fields
  /// of view (subsampled from the real resolution: a map at 4 cm needs no
  /// more).
  struct Camera {
    std::string name{"front"};  ///< for messages
    /// rad, (-pi, pi]; optical axis about the base's z axis, CCW from the base's +x.
    double yaw{0.0};
    /// rad, [-pi/2, pi/2]; tilt of the optical axis, positive down (a
    /// right-handed rotation about the camera's y axis after the yaw).
    double pitch{0.5236};
    /// rad, (0, 3]; full horizontal and vertical fields of view (Intel
    /// RealSense D435 depth: 87 x 58 deg). Pinhole: below pi.
    double horizontal_fov{1.5184};
    double vertical_fov{1.0123};
    /// [1, 4096]; rays across and down (D435's 848 x 480 at every 8th pixel).
    int width{106};
    int height{60};
  };
  /// A spinning lidar: `channels` rings between min and max elevation, each
  /// of `azimuth_steps` rays over 360 deg, starting at the base's +x.
  struct Lidar {
    int channels{32};               ///< [1, 1024]
    double min_elevation{-0.1745};  ///< rad, [-pi/2, pi/2]; -10 deg
    double max_elevation{1.3963};   ///< rad, [min_elevation, pi/2]; +80 deg
    int azimuth_steps{720};         ///< [1, 100000]; 0.5 deg
  };
  struct Noise {
    /// m, [0, 1]; range noise standard deviation at any range.
    double stddev{0.0};
    /// [0, 0.5]; added standard deviation per metre of range.
    double stddev_per_metre{0.0};
    /// [0, 1); probability that a return is lost.
    double dropout{0.0};
  };

  /// m, each in [-5, 5]; the sensor origin in the base frame.
  std::array<double, 3> mount{0.0, 0.0, 0.0};
  /// m, [0, 1000); returns nearer than this give no point.
  double min_range{0.3};
  /// m, (min_range, 1000]; rays are cast this far.
  double max_range{6.0};
  Noise noise;
  /// The ray pattern: every camera, then the lidar if `has_lidar`. The
  /// default is one forward camera tilted down, D435-like.
  std::vector<Camera> cameras{Camera{}};
  bool has_lidar{false};
  Lidar lidar;

  /// Reads a `sensor` section; keys absent keep their defaults. A section
  /// with `cameras` or `lidar` sets the whole pattern: the cameras listed
  /// (none if the key is absent) and the lidar if present.
  /// @throws InputError naming the key on unknown keys, wrong types and
  ///         values out of range (Validate's checks included).
  static DepthSensorOptions FromConfig(const Config& sensor_section);
  /// Loads the `sensor` section of a YAML file (its only top-level key).
  /// @throws InputError as FromConfig, or if the file cannot be read.
  static DepthSensorOptions LoadFile(const std::string& path);
  /// @throws InputError naming the field, its value and the bound broken, or
  ///         if the pattern has no ray or more than 16 M.
  void Validate() const;

  /// Rays per scan.
  std::int64_t RayCount() const;
  /// The unit ray directions in the base frame, in ray-index order: each
  /// camera row by row from the top, left to right; then the lidar channel
  /// by channel from the lowest, azimuth CCW from +x.
  std::vector<Eigen::Vector3d> RayDirections() const;
};

/// Where the robot's base is (map frame): the sensor's mount is relative to it.
struct SensorPose {
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< m; z is the base height
  double yaw{0.0};                                    ///< rad
};

/// What became of a scan's rays: rays = ground + ceiling + misses +
/// dropouts + out_of_range; points = ground + ceiling.
struct ScanCounts {
  std::int64_t rays{0};
  std::int64_t ground{0};        ///< points on the ground
  std::int64_t ceiling{0};       ///< points on the ceiling
  std::int64_t misses{0};        ///< no hit within max_range
  std::int64_t dropouts{0};      ///< hits lost to dropout
  std::int64_t out_of_range{0};  ///< hits whose noisy range left [min_range, max_range]
};

struct Scan {
  PointCloud cloud;                                 ///< map frame, in ray-index order
  Eigen::Vector3d origin{Eigen::Vector3d::Zero()};  ///< sensor origin, map frame
  ScanCounts counts;
};

/// The sensor origin of a pose: position + Rz(yaw) * mount.
Eigen::Vector3d SensorOrigin(const DepthSensorOptions& options, const SensorPose& pose);

/// A sensor on one map, for many scans: holds the ray caster (its pyramids)
/// and the ray pattern. Simulate is const and thread-safe.
class DepthSensor {
 public:
  /// @throws InputError if the options do not validate.
  DepthSensor(const terrain::HeightMap& map, DepthSensorOptions options);

  /// One scan. `threads` (>= 1) only splits the work; the cloud is the same.
  /// @throws InputError if the pose is not finite, the base position or the
  ///         sensor origin is outside the map's area, or the sensor origin
  ///         lies inside the ground or the ceiling (base height too low).
  Scan Simulate(const SensorPose& pose, std::uint64_t seed, int threads = 1) const;

  const Raycaster& caster() const { return caster_; }
  const DepthSensorOptions& options() const { return options_; }

 private:
  terrain::HeightMap::Layer::Index rows_{0}, cols_{0};
  double resolution_{1.0};
  Eigen::Vector2d map_origin_{0.0, 0.0};
  DepthSensorOptions options_;
  Raycaster caster_;
  std::vector<Eigen::Vector3d> directions_;  ///< base frame
};

/// One scan with a sensor built for it (see DepthSensor).
/// @throws InputError as DepthSensor and DepthSensor::Simulate.
Scan SimulateScan(const terrain::HeightMap& map, const DepthSensorOptions& options,
                  const SensorPose& pose, std::uint64_t seed, int threads = 1);

}  // namespace stride::mapping
