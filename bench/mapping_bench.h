#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench mapping`: planning on what the robot sees. Terrains with
/// slopes, drops and overhangs are sensed from the start pose by a simulated
/// depth sensor (mapping/depth_sensor.h), mapped (mapping/cloud_mapper.h) and
/// planned on with the learned cost, in three pipelines measured in the same
/// run: the ground-truth map; the sensed map with inpainting only (no ceiling
/// filter, no overhang rule, no virtual surfaces); and the default pipeline
/// (virtual surfaces, the rising ceiling-point filter and the overhang rule).
/// It reports queries solved, paths that are not valid on the ground truth
/// (false-free), paths ending within the safety margin of a drop, how far
/// ahead each could plan, and three fixed cases of the paper's "Height Map
/// Processing": a tunnel, a 20 degree incline and a 1 m cliff.
void RegisterMappingBench(CLI::App& root);

}  // namespace stride::app
