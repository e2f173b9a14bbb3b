#pragma once

// The default robot of the repository, for tests.

#include <string>

#include "stride/core/robot.h"

namespace stride::datagen::testing {

inline std::string DefaultRobotPath() {
  return std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml";
}

inline const RobotDescription& DefaultRobot() {
  static const RobotDescription robot = LoadRobot(DefaultRobotPath());
  return robot;
}

}  // namespace stride::datagen::testing
