#include "plan_picture.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace stride::app {
namespace {

// Colours of the query markers (BGR), drawn whatever the status.
const cv::Scalar kStartColour(60, 200, 60), kGoalColour(200, 40, 200);

}  // namespace

cv::Mat DrawPlan(const terrain::HeightMap& map, const planner::PlanResult& r,
                 const planner::Pose2D& start, const std::vector<planner::Pose2D>& goals,
                 const std::string& title, terrain::RenderOptions* options) {
  terrain::HeightMap shown = map;
  shown.SetLayer("steppable", r.foothold);  // hatch what is not a foothold
  terrain::RenderOptions& o = *options;
  o = terrain::RenderOptions{};
  o.scale = std::max(2, 800 / std::max(map.rows(), map.cols()));
  o.title = title;
  cv::Mat im = terrain::RenderHeightMap(shown, o);
  const auto px = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d q = terrain::MapToPixel(shown, o, p.head<2>());
    return cv::Point(static_cast<int>(q.x()), static_cast<int>(q.y()));
  };
  // Graph: each undirected pair once, coloured by the larger risk (green 0 -> red 1).
  for (std::size_t e = 0; e + 1 < r.graph_edges.size(); e += 2) {
    const float risk = std::max(r.graph_risk[e], r.graph_risk[e + 1]);
    const cv::Scalar colour(40, 255 * (1 - risk), 255 * risk);
    cv::line(im, px(r.vertices[r.graph_edges[e][0]]), px(r.vertices[r.graph_edges[e][1]]), colour,
             1, cv::LINE_AA);
  }
  for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
    cv::line(im, px(r.path[k].position), px(r.path[k + 1].position), cv::Scalar(255, 255, 255), 4,
             cv::LINE_AA);
  for (std::size_t k = 0; k + 1 < r.path.size(); ++k)
    cv::line(im, px(r.path[k].position), px(r.path[k + 1].position), cv::Scalar(200, 60, 20), 2,
             cv::LINE_AA);
  for (const auto& p : r.path) {
    const cv::Point c = px(p.position);
    const cv::Point h(c.x + static_cast<int>(10 * std::cos(p.yaw)),
                      c.y - static_cast<int>(10 * std::sin(p.yaw)));
    cv::arrowedLine(im, c, h, cv::Scalar(200, 60, 20), 2, cv::LINE_AA, 0, 0.4);
  }
  // Start and goal as asked (the path's ends may be snapped poses; a failed
  // plan has no path but still needs them to be read).
  const auto marker = [&](const planner::Pose2D& q, const cv::Scalar& colour) {
    const cv::Point c = px(Eigen::Vector3d(q.x, q.y, 0));
    const cv::Point h(c.x + static_cast<int>(14 * std::cos(q.yaw)),
                      c.y - static_cast<int>(14 * std::sin(q.yaw)));
    cv::circle(im, c, 7, cv::Scalar(255, 255, 255), 4, cv::LINE_AA);
    cv::circle(im, c, 7, colour, 2, cv::LINE_AA);
    cv::arrowedLine(im, c, h, colour, 2, cv::LINE_AA, 0, 0.4);
  };
  for (const auto& g : goals) marker(g, kGoalColour);
  marker(start, kStartColour);
  return im;
}

}  // namespace stride::app
