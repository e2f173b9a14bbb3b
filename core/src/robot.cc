#include "stride/core/robot.h"

#include <cmath>
#include <limits>
#include <set>
#include <utility>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride {
namespace {

// Smallest accepted mass / length: "positive" with a margin against 0 typed as 1e-300.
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

LinkDescription ReadLink(const Config& links, std::string_view key) {
  const Config c = links.Child(key);  // a missing link is an error here
  LinkDescription l;
  ReadRequired(c, "mass", &l.mass, kTiny, 1000.0);
  ReadRequired(c, "length", &l.length, kTiny, 10.0);
  ReadRequired(c, "radius", &l.radius, kTiny, 10.0);
  c.RejectUnknownKeys();
  return l;
}

JointDescription ReadJoint(const Config& joints, std::string_view key) {
  const Config c = joints.Child(key);
  JointDescription j;
  ReadRequired(c, "lower", &j.lower, -2 * M_PI, 2 * M_PI);
  ReadRequired(c, "upper", &j.upper, -2 * M_PI, 2 * M_PI);
  ReadRequired(c, "velocity", &j.velocity, kTiny, 1000.0);
  ReadRequired(c, "torque", &j.torque, kTiny, 10000.0);
  if (!(j.lower < j.upper))
    STRIDE_THROW_INPUT(c.Where() << ": joint limits reversed or empty: lower " << j.lower
                                 << " rad must be < upper " << j.upper << " rad");
  c.RejectUnknownKeys();
  return j;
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

  const Config base = config.Child("base");
  ReadRequired(base, "mass", &r.base_mass, kTiny, 1000.0);
  r.base_size = ReadVector(base, "size", kTiny, 10.0);
  base.RejectUnknownKeys();

  const Config leg = config.Child("leg");
  const Config links = leg.Child("links");
  r.hip = ReadLink(links, "hip");
  r.thigh = ReadLink(links, "thigh");
  r.shank = ReadLink(links, "shank");
  links.RejectUnknownKeys();
  ReadRequired(leg, "foot_radius", &r.foot_radius, kTiny, 1.0);
  ReadRequired(leg, "foot_friction", &r.foot_friction, 0.0, 10.0);
  const Config joints = leg.Child("joints");
  r.haa = ReadJoint(joints, "haa");
  r.hfe = ReadJoint(joints, "hfe");
  r.kfe = ReadJoint(joints, "kfe");
  joints.RejectUnknownKeys();
  leg.RejectUnknownKeys();

  const std::vector<Config> legs = config.ChildList("legs");
  if (legs.size() != RobotDescription::kLegs)
    STRIDE_THROW_INPUT(config.Where("legs")
                       << ": expected " << RobotDescription::kLegs << " legs, got " << legs.size());
  std::set<std::pair<bool, bool>> quadrants;
  std::set<std::string> names;
  for (std::size_t i = 0; i < legs.size(); ++i) {
    LegPlacement& p = r.legs[i];
    Require(legs[i], "name");
    legs[i].Read("name", &p.name);
    p.hip_position = ReadVector(legs[i], "hip_position", -10.0, 10.0);
    legs[i].RejectUnknownKeys();
    if (!names.insert(p.name).second)
      STRIDE_THROW_INPUT(legs[i].Where("name") << ": duplicate leg name '" << p.name << "'");
    if (p.hip_position.x() == 0.0 || p.hip_position.y() == 0.0 ||
        !quadrants.insert({p.front(), p.side() > 0}).second)
      STRIDE_THROW_INPUT(legs[i].Where("hip_position")
                         << ": the four hips must lie one in each quadrant of the base "
                            "(x != 0, y != 0, distinct signs)");
  }

  const Config limits = config.Child("limits");
  ReadRequired(limits, "standing_height", &r.standing_height, kTiny, 10.0);
  ReadRequired(limits, "max_speed", &r.max_speed, kTiny, 10.0);
  ReadRequired(limits, "max_yaw_rate", &r.max_yaw_rate, kTiny, 20.0);
  limits.RejectUnknownKeys();
  // The standing foot must be reachable with a bent knee.
  const double leg_reach = r.thigh.length + r.shank.length;
  for (const LegPlacement& p : r.legs) {
    const double needed = r.standing_height + p.hip_position.z() - r.foot_radius;
    if (!(needed > 0.2 * leg_reach && needed < 0.98 * leg_reach))
      STRIDE_THROW_INPUT(limits.Where("standing_height")
                         << ": " << r.standing_height << " m puts the foot of leg " << p.name << " "
                         << needed << " m below its hip; the leg reaches " << 0.2 * leg_reach
                         << " to " << 0.98 * leg_reach << " m");
  }

  const Config reach = config.Child("reachability");
  r.torso_box = ReadBox(reach.Child("torso"));
  const std::vector<Config> feet = reach.ChildList("feet");
  if (feet.size() != RobotDescription::kLegs)
    STRIDE_THROW_INPUT(reach.Where("feet") << ": expected one box per leg ("
                                           << RobotDescription::kLegs << "), got " << feet.size());
  for (std::size_t i = 0; i < feet.size(); ++i) r.foot_boxes[i] = ReadBox(feet[i]);
  reach.RejectUnknownKeys();

  config.RejectUnknownKeys();
  return r;
}

RobotDescription LoadRobot(const std::string& path) { return ParseRobot(Config::LoadFile(path)); }

}  // namespace stride
