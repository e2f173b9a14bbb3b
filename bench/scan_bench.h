#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench scan`: the ray caster (mapping::Raycaster::Cast, pyramids)
/// against its plain-DDA peer (CastPlainDda) on the same rays in the same
/// run: generated terrains, the shipped sensors, rays per second per core,
/// the ratio, and how far the two casters' hits differ.
void RegisterScanBench(CLI::App& root);

}  // namespace stride::app
