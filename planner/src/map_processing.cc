#include "stride/planner/map_processing.h"

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "stride/core/error.h"

namespace stride::planner {
namespace {

using Layer = terrain::HeightMap::Layer;

cv::Mat Disc(double radius_m, double resolution) {
  const int r = std::max(0, static_cast<int>(std::lround(radius_m / resolution)));
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
}

}  // namespace

void MapProcessingOptions::Validate() const {
  const auto check = [](double v, const char* name) {
    if (!(v >= 0.0) || !std::isfinite(v)) STRIDE_THROW_INPUT("planner.map." << name << ": expected a number >= 0, got " << v);
  };
  check(hole_size, "hole_size");
  check(safety_margin, "safety_margin");
  check(drop_height, "drop_height");
  check(min_island, "min_island");
}

terrain::HeightMap ProcessMap(const terrain::HeightMap& input, const MapProcessingOptions& o) {
  o.Validate();
  const int rows = input.rows(), cols = input.cols();
  const double res = input.resolution();
  terrain::HeightMap out = input;

  // 1. Unknown cells: inpainted (OpenCV Telea) so the map pass sees a full map.
  cv::Mat unknown(rows, cols, CV_8UC1);
  int known = 0;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      if (std::isinf(input.elevation()(i, j)))
        STRIDE_THROW_INPUT("map processing: elevation cell (" << i << ", " << j << ") is " << input.elevation()(i, j)
                                                              << "; heights must be finite, or NaN for unknown");
      const bool nan = std::isnan(input.elevation()(i, j));
      unknown.at<uchar>(i, j) = nan ? 255 : 0;
      known += !nan;
    }
  if (known == 0) STRIDE_THROW_INPUT("map processing: every cell of the map is unknown (NaN)");
  if (known < rows * cols) {
    // OpenCV 4.6's Telea inpainting returns garbage for CV_32F input; heights
    // go through CV_16U instead (at most range / 65535 of rounding: 0.06 mm
    // on a 4 m range).
    const auto [lo, hi] = input.ElevationRange();
    const double scale = hi > lo ? 65535.0 / (hi - lo) : 0.0;
    cv::Mat h(rows, cols, CV_16UC1);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        const float v = input.elevation()(i, j);
        h.at<std::uint16_t>(i, j) = std::isnan(v) ? 0 : cv::saturate_cast<std::uint16_t>((v - lo) * scale);
      }
    cv::Mat filled;
    cv::inpaint(h, unknown, filled, 3.0, cv::INPAINT_TELEA);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j)
        if (unknown.at<uchar>(i, j))
          out.elevation()(i, j) = static_cast<float>(lo + (scale > 0 ? filled.at<std::uint16_t>(i, j) / scale : 0.0));
  }
  Layer unknown_layer(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) unknown_layer(i, j) = unknown.at<uchar>(i, j) ? 1.0f : 0.0f;

  // 2. Foothold: the map's ground truth when it has one, else geometry.
  Layer base = input.HasLayer("steppable") ? input.layer("steppable")
                                           : terrain::ComputeSteppable(input, o.geometric);
  cv::Mat steppable(rows, cols, CV_8UC1);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      steppable.at<uchar>(i, j) = (base(i, j) != 0.0f && !unknown.at<uchar>(i, j)) ? 255 : 0;

  // 3. Close small holes: dilate, then erode by the same radius.
  const cv::Mat close = Disc(o.hole_size / 2, res);
  cv::Mat closed;
  cv::morphologyEx(steppable, closed, cv::MORPH_CLOSE, close, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);

  // 4. Safety margin around dangerous drops only: unsteppable cells lying
  //    more than drop_height below the highest steppable ground near them
  //    (wall tops are not steppable, so walls get no margin).
  const cv::Mat margin = Disc(o.safety_margin, res);
  cv::Mat h(rows, cols, CV_32FC1), ground(rows, cols, CV_32FC1), local_max;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      h.at<float>(i, j) = out.elevation()(i, j);
      ground.at<float>(i, j) = closed.at<uchar>(i, j) ? out.elevation()(i, j) : -1e30f;
    }
  cv::dilate(ground, local_max, margin, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::Mat danger(rows, cols, CV_8UC1, cv::Scalar(0));
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      if (!closed.at<uchar>(i, j) && local_max.at<float>(i, j) - h.at<float>(i, j) > o.drop_height)
        danger.at<uchar>(i, j) = 255;
  cv::Mat near_danger;
  cv::dilate(danger, near_danger, margin, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat safe = closed & ~near_danger & ~unknown;

  // 5. Tiny steppable islands removed.
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(safe, labels, stats, centroids, 4, CV_32S);
  const double min_cells = std::pow(o.min_island / res, 2);
  Layer foothold(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const int l = labels.at<int>(i, j);
      foothold(i, j) = (l > 0 && l < n && stats.at<int>(l, cv::CC_STAT_AREA) >= min_cells) ? 1.0f : 0.0f;
    }
  out.SetLayer("foothold", foothold);
  out.SetLayer("unknown", unknown_layer);
  return out;
}

}  // namespace stride::planner
