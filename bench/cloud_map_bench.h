#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench from-cloud`: the cloud-to-map step (mapping::MapPointClouds)
/// on a synthetic scan of a rough terrain, against the same step without
/// rays and a brute-force upper-bound fill that samples each ray, in the same
/// run.
void RegisterCloudMapBench(CLI::App& root);

}  // namespace stride::app
