#include "stride/core/robot.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <system_error>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride {
namespace {

// Smallest accepted positive value: "positive" with a margin against 0 typed as 1e-300.
constexpr double kTiny = 1e-6;

void Require(const Config& c, std::string_view key) {
  if (!c.Has(key)) STRIDE_THROW_INPUT(c.Where(key) << ": missing (required)");
}

void ReadRequired(const Config& c, std::string_view key, double* v, double min, double max) {
  Require(c, key);
  c.Read(key, v, min, max);
}

Eigen::Vector3d ReadVector(const Config& c, std::string_view key, double min, double max) {
  std::array<double, 3> a{};
  Require(c, key);
  c.Read(key, &a, min, max);
  return {a[0], a[1], a[2]};
}

BoxDescription ReadBox(const Config& c) {
  BoxDescription b;
  b.center = ReadVector(c, "center", -10.0, 10.0);
  b.size = ReadVector(c, "size", kTiny, 10.0);
  c.RejectUnknownKeys();
  return b;
}

}  // namespace

RobotDescription ParseRobot(const Config& config) {
  RobotDescription r;
  r.source = config.source();
  Require(config, "name");
  config.Read("name", &r.name);

  Require(config, "urdf");
  config.Read("urdf", &r.urdf);
  std::filesystem::path urdf(r.urdf);
  if (urdf.is_relative()) urdf = std::filesystem::path(r.source).parent_path() / urdf;
  r.urdf = urdf.lexically_normal().string();
  // The error_code overload: a name the file system refuses (too long, bad
  // bytes) is a bad input like a missing file, not a filesystem_error.
  std::error_code ec;
  if (!std::filesystem::is_regular_file(urdf, ec))
    STRIDE_THROW_INPUT(config.Where("urdf") << ": no such file: " << r.urdf
                                            << (ec ? " (" + ec.message() + ")" : std::string()));

  const std::vector<Config> legs = config.ChildList("legs");
  if (legs.size() != RobotDescription::kLegs)
    STRIDE_THROW_INPUT(config.Where("legs")
                       << ": expected " << RobotDescription::kLegs << " legs, got " << legs.size());
  std::set<std::string> names, feet;
  for (std::size_t i = 0; i < legs.size(); ++i) {
    LegDescription& l = r.legs[i];
    Require(legs[i], "name");
    legs[i].Read("name", &l.name);
    Require(legs[i], "foot_link");
    legs[i].Read("foot_link", &l.foot_link);
    l.stand_joints = ReadVector(legs[i], "stand_joints", -2 * M_PI, 2 * M_PI);
    legs[i].RejectUnknownKeys();
    if (!names.insert(l.name).second)
      STRIDE_THROW_INPUT(legs[i].Where("name") << ": duplicate leg name '" << l.name << "'");
    if (!feet.insert(l.foot_link).second)
      STRIDE_THROW_INPUT(legs[i].Where("foot_link")
                         << ": link '" << l.foot_link << "' is the foot of two legs");
  }

  ReadRequired(config, "foot_friction", &r.foot_friction, 0.0, 10.0);

  const Config drive = config.Child("drive");
  ReadRequired(drive, "no_load_speed", &r.drive.no_load_speed, kTiny, 1000.0);
  ReadRequired(drive, "rotor_inertia", &r.drive.rotor_inertia, 0.0, 10.0);
  drive.RejectUnknownKeys();

  const Config gains = config.Child("gains");
  ReadRequired(gains, "stance_kp", &r.gains.stance_kp, kTiny, 2000.0);
  ReadRequired(gains, "stance_kd", &r.gains.stance_kd, 0.0, 2000.0);
  ReadRequired(gains, "swing_kp", &r.gains.swing_kp, kTiny, 2000.0);
  ReadRequired(gains, "swing_kd", &r.gains.swing_kd, 0.0, 2000.0);
  gains.RejectUnknownKeys();

  const Config limits = config.Child("limits");
  ReadRequired(limits, "standing_height", &r.standing_height, kTiny, 10.0);
  ReadRequired(limits, "max_speed", &r.max_speed, kTiny, 10.0);
  ReadRequired(limits, "max_yaw_rate", &r.max_yaw_rate, kTiny, 20.0);
  limits.RejectUnknownKeys();

  const Config reach = config.Child("reachability");
  r.torso_box = ReadBox(reach.Child("torso"));
  const std::vector<Config> boxes = reach.ChildList("feet");
  if (boxes.size() != RobotDescription::kLegs)
    STRIDE_THROW_INPUT(reach.Where("feet") << ": expected one box per leg ("
                                           << RobotDescription::kLegs << "), got " << boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) r.foot_boxes[i] = ReadBox(boxes[i]);
  reach.RejectUnknownKeys();

  config.RejectUnknownKeys();
  return r;
}

RobotDescription LoadRobot(const std::string& path) { return ParseRobot(Config::LoadFile(path)); }

}  // namespace stride
