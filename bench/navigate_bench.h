#pragma once

#include <CLI/CLI.hpp>

#include "stride/datagen/path_follower.h"

namespace stride::app {

/// `stride bench navigate`: every planner on the same generated courses, each
/// plan walked in the simulation with pushes (navigation/course_bench.h).
void RegisterNavigateBench(CLI::App& root);

/// The path follower's flags (--lookahead, --curvature-gain, --search-ahead),
/// shared by `stride navigate` and `stride bench navigate`.
void AddFollowerOptions(CLI::App* cmd, datagen::PathFollowerOptions* follower);

}  // namespace stride::app
