#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench rollout`: physics speed (steps/s, real-time factor, one and
/// two threads, flat and rough ground) and, with --acceptance, the issue's
/// acceptance table.
void RegisterRolloutBench(CLI::App& root);

}  // namespace stride::app
