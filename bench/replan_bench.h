#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench replan`: per-update time of Planner::Replan on a
/// robot-centred map scrolling as the robot walks, against a cold query on
/// the same map in the same run.
void RegisterReplanBench(CLI::App& root);

}  // namespace stride::app
