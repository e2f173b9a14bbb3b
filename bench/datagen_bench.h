#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench datagen`: labelled samples per second of the dataset job on
/// the shipped defaults, one thread against two, in the same run.
void RegisterDatagenBench(CLI::App& root);

}  // namespace stride::app
