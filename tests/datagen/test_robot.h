#pragma once

// The default robot of the repository, for tests.

#include <string>

#include "stride/core/robot.h"
#include "stride/datagen/robot_model.h"

namespace stride::datagen::testing {

inline std::string DefaultRobotPath() {
  return std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c.yaml";
}

inline const RobotDescription& DefaultRobot() {
  static const RobotDescription robot = LoadRobot(DefaultRobotPath());
  return robot;
}

inline const RobotModel& DefaultModel() {
  static const RobotModel model = LoadRobotModel(DefaultRobot());
  return model;
}

}  // namespace stride::datagen::testing
