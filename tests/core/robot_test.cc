#include "stride/core/robot.h"

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride {
namespace {

std::string DefaultText() {
  std::ifstream in(std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

RobotDescription Parse(const std::string& text) {
  return ParseRobot(Config::FromString(text, "robot.yaml"));
}

// The text with the first occurrence of `from` replaced by `to` (which must exist).
std::string Edit(const std::string& from, const std::string& to) {
  std::string t = DefaultText();
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) t.replace(at, from.size(), to);
  return t;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Robot, DefaultFileDescribesAnAnymalSizedQuadruped) {
  const RobotDescription r =
      LoadRobot(std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml");
  EXPECT_EQ(r.name, "anymal_c");
  EXPECT_GE(r.TotalMass(), 45.0);
  EXPECT_LE(r.TotalMass(), 55.0);
  EXPECT_NEAR(r.base_size.x(), 0.6, 0.1);
  EXPECT_NEAR(r.base_size.y(), 0.3, 0.05);
  EXPECT_NEAR(r.base_size.z(), 0.2, 0.05);
  EXPECT_NEAR(r.standing_height, 0.5, 0.05);
  for (int j = 0; j < 3; ++j) {
    EXPECT_LT(r.joint(j).lower, r.joint(j).upper);
    EXPECT_EQ(r.joint(j).torque, 80.0);
  }
  EXPECT_EQ(r.legs[0].name, "LF");
  EXPECT_GT(r.legs[0].side(), 0);
  EXPECT_TRUE(r.legs[0].front());
  EXPECT_LT(r.legs[3].side(), 0);
  EXPECT_FALSE(r.legs[3].front());
  EXPECT_GT(r.foot_friction, 0.0);
  // The reachability boxes: torso contains the base, feet under the hips.
  EXPECT_GE(r.torso_box.size.x(), r.base_size.x());
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    EXPECT_NEAR(r.foot_boxes[leg].center.x(), r.legs[leg].hip_position.x(), 0.1);
    EXPECT_LT(r.foot_boxes[leg].center.z(), -0.3);
  }
}

TEST(Robot, MissingLinkIsAnErrorNamingIt) {
  const std::string msg =
      ErrorOf([] { Parse(Edit("    shank: {mass: 0.8, length: 0.32, radius: 0.025}", "")); });
  EXPECT_NE(msg.find("robot.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("leg.links.shank"), std::string::npos) << msg;
}

TEST(Robot, NegativeMassIsAnError) {
  const std::string msg = ErrorOf([] { Parse(Edit("mass: 30.0", "mass: -3.0")); });
  EXPECT_NE(msg.find("base.mass"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-3"), std::string::npos) << msg;
  const std::string thigh = ErrorOf([] { Parse(Edit("thigh: {mass: 2.0", "thigh: {mass: 0")); });
  EXPECT_NE(thigh.find("leg.links.thigh.mass"), std::string::npos) << thigh;
}

TEST(Robot, ReversedJointLimitsAreAnError) {
  const std::string msg = ErrorOf(
      [] { Parse(Edit("kfe: {lower: -2.6, upper: -0.05", "kfe: {lower: -0.05, upper: -2.6")); });
  EXPECT_NE(msg.find("leg.joints.kfe"), std::string::npos) << msg;
  EXPECT_NE(msg.find("reversed"), std::string::npos) << msg;
}

TEST(Robot, MissingRequiredValueIsAnError) {
  const std::string msg = ErrorOf([] { Parse(Edit("  foot_friction: 0.8", "")); });
  EXPECT_NE(msg.find("leg.foot_friction"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
}

TEST(Robot, UnknownKeyIsAnError) {
  const std::string msg =
      ErrorOf([] { Parse(Edit("  max_speed: 0.6", "  max_sped: 0.6\n  max_speed: 0.6")); });
  EXPECT_NE(msg.find("limits.max_sped"), std::string::npos) << msg;
}

TEST(Robot, LegsMustBeFourInDistinctQuadrants) {
  const std::string three =
      ErrorOf([] { Parse(Edit("  - {name: RH, hip_position: [-0.28, -0.12, 0.0]}\n", "")); });
  EXPECT_NE(three.find("legs"), std::string::npos) << three;
  EXPECT_NE(three.find("4"), std::string::npos) << three;
  const std::string twice = ErrorOf([] {
    Parse(Edit("{name: RH, hip_position: [-0.28, -0.12, 0.0]}",
               "{name: RH, hip_position: [-0.28, 0.12, 0.0]}"));
  });
  EXPECT_NE(twice.find("legs[3].hip_position"), std::string::npos) << twice;
}

TEST(Robot, UnreachableStandingHeightIsAnError) {
  const std::string msg =
      ErrorOf([] { Parse(Edit("standing_height: 0.5", "standing_height: 0.9")); });
  EXPECT_NE(msg.find("limits.standing_height"), std::string::npos) << msg;
}

TEST(Robot, UnreadableFileIsAnError) { EXPECT_THROW(LoadRobot("no/such/robot.yaml"), InputError); }

}  // namespace
}  // namespace stride
