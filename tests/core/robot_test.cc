#include "stride/core/robot.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "test_util.h"

namespace stride {
namespace {

std::string DefaultText() {
  std::ifstream in(std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Parsed as if it were the default file, so its relative URDF path resolves.
RobotDescription Parse(const std::string& text) {
  return ParseRobot(
      Config::FromString(text, std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml"));
}

// The text with the first occurrence of `from` replaced by `to` (which must exist).
std::string Edit(const std::string& from, const std::string& to) {
  std::string t = DefaultText();
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) t.replace(at, from.size(), to);
  return t;
}

using stride::testing::ErrorOf;

TEST(Robot, DefaultFilePointsAtAnymalCAndAddsWhatAUrdfLacks) {
  const RobotDescription r =
      LoadRobot(std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml");
  EXPECT_EQ(r.name, "anymal_c");
  EXPECT_NE(r.urdf.find("anymal_c/urdf/anymal.urdf"), std::string::npos) << r.urdf;
  EXPECT_EQ(r.legs[0].name, "LF");
  EXPECT_EQ(r.legs[3].foot_link, "RH_FOOT");
  EXPECT_GT(r.foot_friction, 0.0);
  EXPECT_GT(r.drive.no_load_speed, 7.5);  // beyond the URDF's velocity limit
  EXPECT_GE(r.drive.rotor_inertia, 0.0);
  EXPECT_NEAR(r.standing_height, 0.52, 0.05);
  EXPECT_GT(r.gains.stance_kp, 0.0);
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg)
    EXPECT_LT(r.foot_boxes[leg].center.z(), -0.3);
}

TEST(Robot, MissingUrdfIsAnErrorNamingTheKeyAndFile) {
  const std::string msg = ErrorOf(
      [] { Parse(Edit("urdf: anymal_c/urdf/anymal.urdf", "urdf: anymal_c/urdf/nothing.urdf")); });
  EXPECT_NE(msg.find("anymal_c.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("nothing.urdf"), std::string::npos) << msg;
}

TEST(Robot, OutOfRangeDriveValueIsAnError) {
  const std::string msg =
      ErrorOf([] { Parse(Edit("no_load_speed: 15.0", "no_load_speed: -3.0")); });
  EXPECT_NE(msg.find("drive.no_load_speed"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-3"), std::string::npos) << msg;
}

TEST(Robot, MissingRequiredValueIsAnError) {
  const std::string msg = ErrorOf([] { Parse(Edit("foot_friction: 0.8", "")); });
  EXPECT_NE(msg.find("foot_friction"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
}

TEST(Robot, UnknownKeyIsAnError) {
  const std::string msg =
      ErrorOf([] { Parse(Edit("  max_speed: 0.6", "  max_sped: 0.6\n  max_speed: 0.6")); });
  EXPECT_NE(msg.find("limits.max_sped"), std::string::npos) << msg;
}

TEST(Robot, LegsMustBeFourWithDistinctNamesAndFeet) {
  const std::string three = ErrorOf([] {
    Parse(Edit("  - {name: RH, foot_link: RH_FOOT, stand_joints: [0.0, -0.4, 0.8]}\n", ""));
  });
  EXPECT_NE(three.find("legs"), std::string::npos) << three;
  EXPECT_NE(three.find("4"), std::string::npos) << three;
  const std::string twice = ErrorOf(
      [] { Parse(Edit("{name: RH, foot_link: RH_FOOT", "{name: RH, foot_link: LH_FOOT")); });
  EXPECT_NE(twice.find("legs[3].foot_link"), std::string::npos) << twice;
}

TEST(Robot, UnreadableFileIsAnError) { EXPECT_THROW(LoadRobot("no/such/robot.yaml"), InputError); }

}  // namespace
}  // namespace stride
