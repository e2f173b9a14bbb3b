#pragma once

// The picture of a plan (`stride plan --png`, and under the executed runs of
// `stride navigate --png`): the map with its foothold layer hatched, the graph
// coloured by risk, the path with its headings, and the query's start and goals.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stride/planner/planner.h"
#include "stride/terrain/height_map.h"
#include "stride/terrain/render.h"

namespace stride::app {

/// Renders the plan; `options` gets the render options used, for drawing on
/// top with terrain::MapToPixel.
cv::Mat DrawPlan(const terrain::HeightMap& map, const planner::PlanResult& plan,
                 const planner::Pose2D& start, const std::vector<planner::Pose2D>& goals,
                 const std::string& title, terrain::RenderOptions* options);

}  // namespace stride::app
