#include "stride/terrain/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "stride/core/atomic_file.h"
#include "stride/core/error.h"

namespace stride::terrain {
namespace {

const cv::Scalar kText(30, 30, 30);
const cv::Vec3b kCeilingEdge(0, 140, 255);  // orange (BGR): the outline of a ceiling
constexpr int kMargin = 6;                  // pixels left of (and, without a title, above) the map
constexpr int kTitleHeight = 26;            // pixels above the map with a title

std::string Metres(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f m", v);
  return buf;
}

}  // namespace

cv::Mat RenderHeightMap(const HeightMap& map, const RenderOptions& options) {
  const int rows = map.rows(), cols = map.cols();
  const auto& h = map.elevation();
  const auto [lo_f, hi_f] = map.ElevationRange();
  const bool any_known = !std::isnan(lo_f);
  double lo = any_known ? lo_f : 0.0, hi = any_known ? hi_f : 1.0;
  if (hi - lo < 1e-6) {
    lo -= 0.5;
    hi += 0.5;
  }
  const int scale = RenderScale(map, options);

  // Height in [0, 255] for the colour map; hill shading from the gradient
  // (light from the upper left of the picture, 45 degrees up).
  const int W = rows, H = cols;  // picture width along x (i), height along y (j)
  cv::Mat grey(H, W, CV_8UC1), shade(H, W, CV_32FC1);
  const double res = map.resolution();
  const double lx = -std::cos(M_PI / 4) * std::cos(M_PI / 4),
               ly = std::cos(M_PI / 4) * std::cos(M_PI / 4);
  const double lz = std::sin(M_PI / 4);
  const auto at = [&](int i, int j) {
    i = std::clamp(i, 0, rows - 1);
    j = std::clamp(j, 0, cols - 1);
    return h(i, j);
  };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const int py = H - 1 - j, px = i;
      const float v = h(i, j);
      grey.at<uchar>(py, px) =
          std::isnan(v) ? 0 : cv::saturate_cast<uchar>(255.0 * (v - lo) / (hi - lo));
      double gx = (at(i + 1, j) - at(i - 1, j)) / (2 * res);
      double gy = (at(i, j + 1) - at(i, j - 1)) / (2 * res);
      if (!std::isfinite(gx)) gx = 0;
      if (!std::isfinite(gy)) gy = 0;
      const double n = std::sqrt(gx * gx + gy * gy + 1);
      const double lambert = (-gx * lx - gy * ly + lz) / n;
      shade.at<float>(py, px) = static_cast<float>(0.45 + 0.55 * std::clamp(lambert, 0.0, 1.0));
    }
  }
  cv::Mat colour;
  cv::applyColorMap(grey, colour, cv::COLORMAP_VIRIDIS);
  const bool hatch = options.mark_unsteppable && map.HasLayer("steppable");
  const HeightMap::Layer* ceiling =
      options.mark_ceiling && map.HasLayer("ceiling") ? &map.layer("ceiling") : nullptr;
  cv::Mat lut;  // the colour of each of the 256 height levels
  if (ceiling) {
    cv::Mat levels(1, 256, CV_8UC1);
    for (int k = 0; k < 256; ++k) levels.at<uchar>(0, k) = static_cast<uchar>(k);
    cv::applyColorMap(levels, lut, cv::COLORMAP_VIRIDIS);
  }
  const auto roofed = [&](int i, int j) {
    return ceiling && i >= 0 && j >= 0 && i < rows && j < cols && !std::isnan((*ceiling)(i, j));
  };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const int py = H - 1 - j, px = i;
      cv::Vec3b& c = colour.at<cv::Vec3b>(py, px);
      if (std::isnan(h(i, j))) {
        c = ((i / 2 + j / 2) % 2) ? cv::Vec3b(255, 0, 255) : cv::Vec3b(0, 0, 0);
        continue;
      }
      const float s = shade.at<float>(py, px);
      for (int k = 0; k < 3; ++k) c[k] = cv::saturate_cast<uchar>(c[k] * s);
      // Under a ceiling: the ground seen through a pale roof, striped in the
      // colour of the roof's underside height (same scale as the ground).
      if (roofed(i, j)) {
        for (int k = 0; k < 3; ++k) c[k] = cv::saturate_cast<uchar>(0.45 * c[k] + 0.55 * 255);
        if ((i - j + 6000) % 6 < 2) {
          const double z = 255.0 * ((*ceiling)(i, j) - lo) / (hi - lo);
          c = lut.at<cv::Vec3b>(0, cv::saturate_cast<uchar>(z));
        }
      }
      if (hatch && map.layer("steppable")(i, j) == 0.0f &&
          ((i + j) % 4 == 0 || (i - j + 4000) % 4 == 0))
        c = cv::Vec3b(40, 40, 220);
      // The roof's edge: a roofed cell beside an open one (not the map's border).
      const bool edge =
          roofed(i, j) && ((i > 0 && !roofed(i - 1, j)) || (i + 1 < rows && !roofed(i + 1, j)) ||
                           (j > 0 && !roofed(i, j - 1)) || (j + 1 < cols && !roofed(i, j + 1)));
      if (edge) c = kCeilingEdge;
    }
  }
  cv::Mat big;
  cv::resize(colour, big, cv::Size(W * scale, H * scale), 0, 0, cv::INTER_NEAREST);

  // Canvas: title above, axes label below, colour bar on the right.
  const int top = options.title.empty() ? kMargin : kTitleHeight, bottom = 26;
  const int bar = options.colour_bar ? 90 : 0;
  cv::Mat out(big.rows + top + bottom, big.cols + 12 + bar, CV_8UC3, cv::Scalar(255, 255, 255));
  big.copyTo(out(cv::Rect(kMargin, top, big.cols, big.rows)));
  if (!options.title.empty())
    cv::putText(out, options.title, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1,
                cv::LINE_AA);
  // Scale bar: 1 m (or the map's width if smaller).
  const double bar_m = std::min(1.0, rows * res);
  const int bar_px = static_cast<int>(std::lround(bar_m / res * scale));
  const int by = top + big.rows + 14;
  cv::line(out, cv::Point(6, by), cv::Point(6 + bar_px, by), kText, 2);
  char label[64];
  std::snprintf(label, sizeof(label), "%.2g m   x right, y up", bar_m);
  cv::putText(out, label, cv::Point(12 + bar_px, by + 5), cv::FONT_HERSHEY_SIMPLEX, 0.4, kText, 1,
              cv::LINE_AA);
  if (options.colour_bar) {
    const int x0 = 6 + big.cols + 10, bh = std::max(40, big.rows - 20), y0 = top + 10;
    cv::Mat ramp(bh, 1, CV_8UC1);
    for (int r = 0; r < bh; ++r)
      ramp.at<uchar>(r, 0) = cv::saturate_cast<uchar>(255.0 * (bh - 1 - r) / (bh - 1));
    cv::Mat ramp_colour;
    cv::applyColorMap(ramp, ramp_colour, cv::COLORMAP_VIRIDIS);
    cv::resize(ramp_colour, ramp_colour, cv::Size(14, bh), 0, 0, cv::INTER_NEAREST);
    ramp_colour.copyTo(out(cv::Rect(x0, y0, 14, bh)));
    cv::rectangle(out, cv::Rect(x0, y0, 14, bh), kText, 1);
    for (int t = 0; t <= 4; ++t) {
      const double v = hi - (hi - lo) * t / 4.0;
      const int y = y0 + (bh - 1) * t / 4;
      cv::line(out, cv::Point(x0 + 14, y), cv::Point(x0 + 18, y), kText, 1);
      cv::putText(out, Metres(v), cv::Point(x0 + 20, y + 4), cv::FONT_HERSHEY_SIMPLEX, 0.35, kText,
                  1, cv::LINE_AA);
    }
  }
  return out;
}

int RenderScale(const HeightMap& map, const RenderOptions& options) {
  return options.scale > 0 ? options.scale : std::max(1, 400 / std::max(map.rows(), map.cols()));
}

Eigen::Vector2d MapToPixel(const HeightMap& map, const RenderOptions& options,
                           const Eigen::Vector2d& position) {
  const double scale = RenderScale(map, options);
  const double top = options.title.empty() ? kMargin : kTitleHeight;
  const double u = (position.x() - map.origin().x()) / map.resolution() + 0.5;
  const double v = (position.y() - map.origin().y()) / map.resolution() + 0.5;
  return {kMargin + u * scale, top + (map.cols() - v) * scale};
}

cv::Mat TileImages(const std::vector<cv::Mat>& images, int columns, int gap) {
  STRIDE_CHECK(columns >= 1);
  if (images.empty()) return cv::Mat(1, 1, CV_8UC3, cv::Scalar(255, 255, 255));
  int cell_w = 0, cell_h = 0;
  for (const auto& im : images) {
    cell_w = std::max(cell_w, im.cols);
    cell_h = std::max(cell_h, im.rows);
  }
  const int n = static_cast<int>(images.size());
  const int grid_rows = (n + columns - 1) / columns;
  const int grid_cols = std::min(columns, n);
  cv::Mat out(grid_rows * (cell_h + gap) + gap, grid_cols * (cell_w + gap) + gap, CV_8UC3,
              cv::Scalar(255, 255, 255));
  for (int k = 0; k < n; ++k) {
    const int r = k / columns, c = k % columns;
    images[k].copyTo(out(cv::Rect(gap + c * (cell_w + gap), gap + r * (cell_h + gap),
                                  images[k].cols, images[k].rows)));
  }
  return out;
}

void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes)) STRIDE_THROW_INPUT(path << ": could not encode PNG");
  WriteFileAtomically(path, bytes.data(), bytes.size());
}

void SaveHeightMapPng(const HeightMap& map, const std::string& path, const RenderOptions& options) {
  WritePng(path, RenderHeightMap(map, options));
}

}  // namespace stride::terrain
