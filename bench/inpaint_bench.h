#pragma once

#include <CLI/CLI.hpp>

namespace stride::app {

/// `stride bench inpaint`: filling unknown cells (planner::FillUnknownHeights)
/// on maps with scattered and block-shaped unknown regions, against OpenCV's
/// Telea inpainting on the same maps in the same run.
void RegisterInpaintBench(CLI::App& root);

}  // namespace stride::app
