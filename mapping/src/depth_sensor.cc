#include "stride/mapping/depth_sensor.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/core/parallel.h"
#include "stride/core/random.h"

namespace stride::mapping {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr std::int64_t kMaxRays = 16'000'000;  // a scan's buffers stay under ~0.5 GB
constexpr double kMaxFov = 3.0;                // rad; a pinhole's field of view must stay below pi

DepthSensorOptions::Camera ReadCamera(const Config& c, std::size_t index) {
  DepthSensorOptions::Camera cam;
  cam.name = "camera" + std::to_string(index);
  c.Read("name", &cam.name);
  c.Read("yaw", &cam.yaw, -kPi, kPi);
  c.Read("pitch", &cam.pitch, -kPi / 2, kPi / 2);
  c.Read("horizontal_fov", &cam.horizontal_fov, 0.0, kMaxFov);
  c.Read("vertical_fov", &cam.vertical_fov, 0.0, kMaxFov);
  c.Read("width", &cam.width, 1, 4096);
  c.Read("height", &cam.height, 1, 4096);
  c.RejectUnknownKeys();
  return cam;
}

}  // namespace

DepthSensorOptions DepthSensorOptions::FromConfig(const Config& s) {
  DepthSensorOptions o;
  s.Read("mount", &o.mount, -5.0, 5.0);
  s.Read("min_range", &o.min_range, 0.0, 1000.0);
  s.Read("max_range", &o.max_range, 0.0, 1000.0);
  {
    const Config n = s.ChildOrEmpty("noise");
    n.Read("stddev", &o.noise.stddev, 0.0, 1.0);
    n.Read("stddev_per_metre", &o.noise.stddev_per_metre, 0.0, 0.5);
    n.Read("dropout", &o.noise.dropout, 0.0, 1.0);
    n.RejectUnknownKeys();
  }
  if (s.Has("cameras") || s.Has("lidar")) {
    o.cameras.clear();
    o.has_lidar = false;
  }
  if (s.Has("cameras")) {
    const std::vector<Config> list = s.ChildList("cameras");
    for (std::size_t k = 0; k < list.size(); ++k) o.cameras.push_back(ReadCamera(list[k], k));
  }
  if (s.Has("lidar")) {
    const Config l = s.Child("lidar");
    o.has_lidar = true;
    l.Read("channels", &o.lidar.channels, 1, 1024);
    l.Read("min_elevation", &o.lidar.min_elevation, -kPi / 2, kPi / 2);
    l.Read("max_elevation", &o.lidar.max_elevation, -kPi / 2, kPi / 2);
    l.Read("azimuth_steps", &o.lidar.azimuth_steps, 1, 100000);
    l.RejectUnknownKeys();
  }
  s.RejectUnknownKeys();
  try {
    o.Validate();
  } catch (const InputError& e) {
    STRIDE_THROW_INPUT(s.source() << ": " << e.what());
  }
  return o;
}

DepthSensorOptions DepthSensorOptions::LoadFile(const std::string& path) {
  const Config root = Config::LoadFile(path);
  const DepthSensorOptions o = FromConfig(root.Child("sensor"));
  root.RejectUnknownKeys();
  return o;
}

void DepthSensorOptions::Validate() const {
  for (int k = 0; k < 3; ++k)
    if (!(std::abs(mount[k]) <= 5.0))
      STRIDE_THROW_INPUT("sensor.mount[" << k << "]: expected a number in [-5, 5] m, got "
                                         << mount[k]);
  if (!(min_range >= 0.0 && min_range < 1000.0))
    STRIDE_THROW_INPUT("sensor.min_range: expected a number in [0, 1000) m, got " << min_range);
  if (!(max_range > min_range && max_range <= 1000.0))
    STRIDE_THROW_INPUT("sensor.max_range: expected a number in (min_range = "
                       << min_range << ", 1000] m, got " << max_range);
  if (!(noise.stddev >= 0.0 && noise.stddev <= 1.0))
    STRIDE_THROW_INPUT("sensor.noise.stddev: expected a number in [0, 1] m, got " << noise.stddev);
  if (!(noise.stddev_per_metre >= 0.0 && noise.stddev_per_metre <= 0.5))
    STRIDE_THROW_INPUT("sensor.noise.stddev_per_metre: expected a number in [0, 0.5], got "
                       << noise.stddev_per_metre);
  if (!(noise.dropout >= 0.0 && noise.dropout < 1.0))
    STRIDE_THROW_INPUT("sensor.noise.dropout: expected a probability in [0, 1), got "
                       << noise.dropout << " (1 would lose every return)");
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const Camera& c = cameras[k];
    const std::string at = "sensor.cameras[" + std::to_string(k) + "] (" + c.name + ").";
    if (!(std::abs(c.yaw) <= kPi))
      STRIDE_THROW_INPUT(at << "yaw: expected a number in [-pi, pi] rad, got " << c.yaw);
    if (!(std::abs(c.pitch) <= kPi / 2))
      STRIDE_THROW_INPUT(at << "pitch: expected a number in [-pi/2, pi/2] rad, got " << c.pitch);
    if (!(c.horizontal_fov > 0.0 && c.horizontal_fov <= kMaxFov))
      STRIDE_THROW_INPUT(at << "horizontal_fov: expected a number in (0, 3] rad (a pinhole's field "
                               "of view is below pi), got "
                            << c.horizontal_fov);
    if (!(c.vertical_fov > 0.0 && c.vertical_fov <= kMaxFov))
      STRIDE_THROW_INPUT(
          at << "vertical_fov: expected a number in (0, 3] rad (a pinhole's field of "
                "view is below pi), got "
             << c.vertical_fov);
    if (c.width < 1 || c.width > 4096)
      STRIDE_THROW_INPUT(at << "width: expected 1 to 4096 rays, got " << c.width);
    if (c.height < 1 || c.height > 4096)
      STRIDE_THROW_INPUT(at << "height: expected 1 to 4096 rays, got " << c.height);
  }
  if (has_lidar) {
    if (lidar.channels < 1 || lidar.channels > 1024)
      STRIDE_THROW_INPUT("sensor.lidar.channels: expected 1 to 1024, got " << lidar.channels);
    if (!(std::abs(lidar.min_elevation) <= kPi / 2))
      STRIDE_THROW_INPUT("sensor.lidar.min_elevation: expected a number in [-pi/2, pi/2] rad, got "
                         << lidar.min_elevation);
    if (!(lidar.max_elevation >= lidar.min_elevation && lidar.max_elevation <= kPi / 2))
      STRIDE_THROW_INPUT("sensor.lidar.max_elevation: expected a number in [min_elevation = "
                         << lidar.min_elevation << ", pi/2] rad, got " << lidar.max_elevation);
    if (lidar.azimuth_steps < 1 || lidar.azimuth_steps > 100000)
      STRIDE_THROW_INPUT("sensor.lidar.azimuth_steps: expected 1 to 100000, got "
                         << lidar.azimuth_steps);
  }
  const std::int64_t n = RayCount();
  if (n < 1) STRIDE_THROW_INPUT("sensor: no rays: expected at least one camera or a lidar");
  if (n > kMaxRays)
    STRIDE_THROW_INPUT("sensor: " << n << " rays per scan; expected at most " << kMaxRays
                                  << " (fewer cameras' rays or lidar steps)");
}

std::int64_t DepthSensorOptions::RayCount() const {
  std::int64_t n = 0;
  for (const Camera& c : cameras) n += static_cast<std::int64_t>(c.width) * c.height;
  if (has_lidar) n += static_cast<std::int64_t>(lidar.channels) * lidar.azimuth_steps;
  return n;
}

std::vector<Eigen::Vector3d> DepthSensorOptions::RayDirections() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(static_cast<std::size_t>(std::max<std::int64_t>(RayCount(), 0)));
  for (const Camera& c : cameras) {
    // Camera frame: x along the optical axis, y left, z up; pixel centres
    // on the image plane at unit distance.
    const double cy = std::cos(c.yaw), sy = std::sin(c.yaw);
    const double cp = std::cos(c.pitch), sp = std::sin(c.pitch);
    Eigen::Matrix3d rz, ry;
    rz << cy, -sy, 0, sy, cy, 0, 0, 0, 1;
    ry << cp, 0, sp, 0, 1, 0, -sp, 0, cp;  // positive pitch turns +x towards -z
    const Eigen::Matrix3d r = rz * ry;
    const double tx = std::tan(0.5 * c.horizontal_fov), tz = std::tan(0.5 * c.vertical_fov);
    for (int row = 0; row < c.height; ++row) {
      const double up = tz * (1.0 - 2.0 * (row + 0.5) / c.height);
      for (int col = 0; col < c.width; ++col) {
        const double right = tx * (2.0 * (col + 0.5) / c.width - 1.0);
        out.push_back(r * Eigen::Vector3d(1.0, -right, up).normalized());
      }
    }
  }
  if (has_lidar) {
    for (int k = 0; k < lidar.channels; ++k) {
      const double el = lidar.channels == 1
                            ? lidar.min_elevation
                            : lidar.min_elevation + (lidar.max_elevation - lidar.min_elevation) *
                                                        k / (lidar.channels - 1);
      const double ce = std::cos(el), se = std::sin(el);
      for (int a = 0; a < lidar.azimuth_steps; ++a) {
        const double az = 2.0 * kPi * a / lidar.azimuth_steps;
        out.emplace_back(ce * std::cos(az), ce * std::sin(az), se);
      }
    }
  }
  return out;
}

Eigen::Vector3d SensorOrigin(const DepthSensorOptions& options, const SensorPose& pose) {
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  const auto& m = options.mount;
  return pose.position + Eigen::Vector3d(c * m[0] - s * m[1], s * m[0] + c * m[1], m[2]);
}

namespace {
DepthSensorOptions Validated(DepthSensorOptions options) {
  options.Validate();
  return options;
}
}  // namespace

DepthSensor::DepthSensor(const terrain::HeightMap& map, DepthSensorOptions options)
    : rows_(map.rows()),
      cols_(map.cols()),
      resolution_(map.resolution()),
      map_origin_(map.origin()),
      options_(Validated(std::move(options))),
      caster_(map),
      directions_(options_.RayDirections()) {}

Scan DepthSensor::Simulate(const SensorPose& pose, std::uint64_t seed, int threads) const {
  if (!pose.position.allFinite() || !std::isfinite(pose.yaw))
    STRIDE_THROW_INPUT("sensor pose: expected finite numbers, got position ("
                       << pose.position.transpose() << "), yaw " << pose.yaw);
  // The map's area: the union of its cell squares.
  const auto inside = [&](const Eigen::Vector3d& p) {
    const double u = (p.x() - map_origin_.x()) / resolution_ + 0.5,
                 v = (p.y() - map_origin_.y()) / resolution_ + 0.5;
    return u >= 0.0 && u < static_cast<double>(rows_) && v >= 0.0 && v < static_cast<double>(cols_);
  };
  const double half = 0.5 * resolution_;
  const auto area = [&] {
    std::ostringstream s;
    s << "x in [" << map_origin_.x() - half << ", " << map_origin_.x() + (rows_ - 0.5) * resolution_
      << "), y in [" << map_origin_.y() - half << ", "
      << map_origin_.y() + (cols_ - 0.5) * resolution_ << ")";
    return s.str();
  };
  if (!inside(pose.position))
    STRIDE_THROW_INPUT("sensor pose: base position ("
                       << pose.position.x() << ", " << pose.position.y() << ") is outside the map ("
                       << area() << ")");
  Scan scan;
  scan.origin = SensorOrigin(options_, pose);
  if (!inside(scan.origin))
    STRIDE_THROW_INPUT("sensor pose: the sensor origin ("
                       << scan.origin.x() << ", " << scan.origin.y() << ") is outside the map ("
                       << area() << ")");
  if (caster_.InsideSolid(scan.origin)) {
    const double g = caster_.GroundHeight(scan.origin.head<2>());
    if (scan.origin.z() <= g)
      STRIDE_THROW_INPUT("sensor pose: the sensor origin is at z = "
                         << scan.origin.z() << " m, at or below the ground (" << g
                         << " m there): the pose's z is the base height in the map frame");
    STRIDE_THROW_INPUT("sensor pose: the sensor origin is at z = "
                       << scan.origin.z() << " m, inside the ceiling (its underside is at "
                       << caster_.CeilingHeight(scan.origin.head<2>()) << " m there)");
  }

  const std::size_t n = directions_.size();
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  // Per ray: the point (NaN when none) and what became of it; then compacted
  // in ray order, so threads never change the cloud.
  std::vector<Eigen::Vector3f> points(n);
  std::vector<std::uint8_t> fate(n);  // 0 miss, 1 ground, 2 ceiling, 3 dropout, 4 out of range
  constexpr std::size_t kBlock = 4096;
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  const DepthSensorOptions::Noise& noise = options_.noise;
  ParallelFor(blocks, std::max(threads, 1), [&](int, std::size_t b) {
    const std::size_t end = std::min(n, (b + 1) * kBlock);
    for (std::size_t k = b * kBlock; k < end; ++k) {
      const Eigen::Vector3d& d0 = directions_[k];
      const Eigen::Vector3d d(c * d0.x() - s * d0.y(), s * d0.x() + c * d0.y(), d0.z());
      const RayHit hit = caster_.Cast(scan.origin, d, options_.max_range);
      if (!hit.hit()) {
        fate[k] = 0;
        continue;
      }
      RandomStream rng(seed, {static_cast<std::uint64_t>(k)});
      if (rng.Bernoulli(noise.dropout)) {
        fate[k] = 3;
        continue;
      }
      const double range =
          hit.distance + (noise.stddev + noise.stddev_per_metre * hit.distance) * rng.Normal();
      if (!(range >= options_.min_range && range <= options_.max_range)) {
        fate[k] = 4;
        continue;
      }
      fate[k] = hit.kind == HitKind::kGround ? 1 : 2;
      points[k] = (scan.origin + range * d).cast<float>();
    }
  });

  ScanCounts& counts = scan.counts;
  counts.rays = static_cast<std::int64_t>(n);
  for (std::size_t k = 0; k < n; ++k) {
    switch (fate[k]) {
      case 0:
        ++counts.misses;
        break;
      case 1:
        ++counts.ground;
        break;
      case 2:
        ++counts.ceiling;
        break;
      case 3:
        ++counts.dropouts;
        break;
      default:
        ++counts.out_of_range;
        break;
    }
  }
  scan.cloud.points.reserve(static_cast<std::size_t>(counts.ground + counts.ceiling));
  for (std::size_t k = 0; k < n; ++k)
    if (fate[k] == 1 || fate[k] == 2) scan.cloud.points.push_back(points[k]);
  return scan;
}

Scan SimulateScan(const terrain::HeightMap& map, const DepthSensorOptions& options,
                  const SensorPose& pose, std::uint64_t seed, int threads) {
  return DepthSensor(map, options).Simulate(pose, seed, threads);
}

}  // namespace stride::mapping
