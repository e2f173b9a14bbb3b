#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench plan`: planning-time distribution (median, p95, max, per
/// stage) over generated terrains and random start-goal pairs.
void RegisterPlanBench(CLI::App& root);

}  // namespace stride::app
