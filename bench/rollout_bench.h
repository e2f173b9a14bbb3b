#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench rollout`: physics speed (steps/s, real-time factor per core,
/// one and two threads, flat and rough ground, with the CPU model and issue
/// 12's targets) and, with --acceptance, issue 12's acceptance table.
void RegisterRolloutBench(CLI::App& root);

}  // namespace stride::app
