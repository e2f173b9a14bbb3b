#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench plan`: planning-time distribution (median, p95, max, per
/// stage and per status) over generated terrains of a chosen size, or a given
/// map, with shares of unknown cells, and random start-goal pairs; statuses,
/// their reasons, what stopped sampling, and the process's peak RSS.
void RegisterPlanBench(CLI::App& root);

}  // namespace stride::app
