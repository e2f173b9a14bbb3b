#include "stride/planner/map_processing.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

#include "stride/core/error.h"
#include "stride/mapping/layers.h"

namespace stride::planner {
namespace {

using Layer = terrain::HeightMap::Layer;

cv::Mat Disc(double radius_m, double resolution) {
  const int r = std::max(0, static_cast<int>(std::lround(radius_m / resolution)));
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
}

// Gauss-Seidel sweeps over the free cells of each pyramid level, from the
// coarsest to the finest (cascadic multigrid): each level starts from the
// coarser level's solution, so a few sweeps make it near-harmonic.
constexpr int kSweepsPerLevel = 8, kMaxSweeps = 128;  // twice as many a level coarser

using Grid = terrain::HeightMap::Layer;

// Sweeps of Laplace's equation, u = mean of the neighbours inside the grid,
// over the cells `free` (row, column) of `v`.
void Relax(Grid* v, const std::vector<std::pair<int, int>>& free, int sweeps) {
  const int rows = static_cast<int>(v->rows()), cols = static_cast<int>(v->cols());
  float* d = v->data();
  for (int sweep = 0; sweep < sweeps; ++sweep)
    for (const auto& [i, j] : free) {
      const int index = i * cols + j;
      float sum = 0.0f, n = 0.0f;
      if (i > 0) sum += d[index - cols], n += 1.0f;
      if (i + 1 < rows) sum += d[index + cols], n += 1.0f;
      if (j > 0) sum += d[index - 1], n += 1.0f;
      if (j + 1 < cols) sum += d[index + 1], n += 1.0f;
      d[index] = sum / n;
    }
}

}  // namespace

int FillUnknownHeights(terrain::HeightMap::Layer* elevation) {
  Grid& h = *elevation;
  const int rows = static_cast<int>(h.rows()), cols = static_cast<int>(h.cols());
  int unknown = 0;
  for (int k = 0; k < rows * cols; ++k) unknown += std::isnan(h.data()[k]) ? 1 : 0;
  if (unknown == 0) return 0;
  if (unknown == rows * cols) STRIDE_THROW_INPUT("map processing: every cell of the map is unknown (NaN)");

  // Pull: level k+1 holds the weighted means of 2 x 2 blocks of level k. Its
  // weight is the share of known area, saturating at 1; a cell of weight 0
  // knows nothing.
  std::vector<Grid> value, weight;
  value.reserve(40);  // levels: about log2 of the larger side
  weight.reserve(40);
  value.emplace_back(rows, cols);
  weight.emplace_back(rows, cols);
  for (int k = 0; k < rows * cols; ++k) {
    const bool known = !std::isnan(h.data()[k]);
    value[0].data()[k] = known ? h.data()[k] : 0.0f;
    weight[0].data()[k] = known ? 1.0f : 0.0f;
  }
  while (value.back().rows() > 1 || value.back().cols() > 1) {
    const Grid& v = value.back();
    const Grid& w = weight.back();
    const int r = static_cast<int>(v.rows()), c = static_cast<int>(v.cols());
    Grid v2 = Grid::Zero((r + 1) / 2, (c + 1) / 2), w2 = Grid::Zero((r + 1) / 2, (c + 1) / 2);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) {
        w2(i / 2, j / 2) += w(i, j);
        v2(i / 2, j / 2) += w(i, j) * v(i, j);
      }
    for (int k = 0; k < v2.size(); ++k) {
      if (w2.data()[k] > 0.0f) v2.data()[k] /= w2.data()[k];
      w2.data()[k] = std::min(1.0f, w2.data()[k]);
    }
    value.push_back(std::move(v2));
    weight.push_back(std::move(w2));
  }
  // Push, coarse to fine: a cell of weight w < 1 takes the share 1 - w of
  // its value from the coarser level, interpolated bilinearly at its centre;
  // then the cells that knew nothing are relaxed towards harmonic.
  std::vector<std::pair<int, int>> free;
  for (int k = static_cast<int>(value.size()) - 2; k >= 0; --k) {
    const Grid& coarse = value[k + 1];
    const int rc = static_cast<int>(coarse.rows()), cc = static_cast<int>(coarse.cols());
    Grid& v = value[k];
    const Grid& w = weight[k];
    const int r = static_cast<int>(v.rows()), c = static_cast<int>(v.cols());
    free.clear();
    for (int i = 0; i < r; ++i) {
      // Fine cell centres in coarse cell coordinates.
      const float y = std::clamp(0.5f * static_cast<float>(i) - 0.25f, 0.0f, rc - 1.0f);
      const int i0 = std::min(static_cast<int>(y), rc - 1), i1 = std::min(i0 + 1, rc - 1);
      const float fy = y - static_cast<float>(i0);
      for (int j = 0; j < c; ++j) {
        const float wij = w(i, j);
        if (wij >= 1.0f) continue;
        const float x = std::clamp(0.5f * static_cast<float>(j) - 0.25f, 0.0f, cc - 1.0f);
        const int j0 = std::min(static_cast<int>(x), cc - 1), j1 = std::min(j0 + 1, cc - 1);
        const float fx = x - static_cast<float>(j0);
        const float up = (1 - fy) * ((1 - fx) * coarse(i0, j0) + fx * coarse(i0, j1)) +
                         fy * ((1 - fx) * coarse(i1, j0) + fx * coarse(i1, j1));
        v(i, j) = wij * v(i, j) + (1.0f - wij) * up;
        if (wij == 0.0f) free.emplace_back(i, j);
      }
    }
    Relax(&v, free, std::min(kMaxSweeps, kSweepsPerLevel << std::min(k, 8)));
  }
  for (int k = 0; k < rows * cols; ++k)
    if (std::isnan(h.data()[k])) h.data()[k] = value[0].data()[k];
  return unknown;
}

void MapProcessingOptions::Validate() const {
  const auto check = [](double v, const char* name) {
    if (!(v >= 0.0) || !std::isfinite(v)) STRIDE_THROW_INPUT("planner.map." << name << ": expected a number >= 0, got " << v);
  };
  check(hole_size, "hole_size");
  check(safety_margin, "safety_margin");
  check(drop_height, "drop_height");
  check(min_island, "min_island");
  check(unknown_hole_size, "unknown_hole_size");
}

terrain::HeightMap ProcessMap(const terrain::HeightMap& given, const MapProcessingOptions& o) {
  o.Validate();
  const int rows = given.rows(), cols = given.cols();
  const double res = given.resolution();

  // 0. Virtual surfaces: unknown cells with a bound above the sensor take it.
  terrain::HeightMap out = given;
  Layer virtual_layer = Layer::Zero(rows, cols);
  if (o.virtual_surfaces && given.HasLayer(mapping::kVirtualSurfaceLayer)) {
    const Layer& v = given.layer(mapping::kVirtualSurfaceLayer);
    Layer& e = out.elevation();
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j)
        if (std::isnan(e(i, j)) && std::isfinite(v(i, j))) {
          e(i, j) = v(i, j);
          virtual_layer(i, j) = 1.0f;
        }
  }

  // 1. Unknown cells: filled so the map pass sees a full map.
  cv::Mat unknown(rows, cols, CV_8UC1);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const float v = out.elevation()(i, j);
      if (std::isinf(v))
        STRIDE_THROW_INPUT("map processing: elevation cell (" << i << ", " << j << ") is " << v
                                                              << "; heights must be finite, or NaN for unknown");
      unknown.at<uchar>(i, j) = std::isnan(v) ? 255 : 0;
    }
  FillUnknownHeights(&out.elevation());
  // Small holes of unknown cells (narrower than unknown_hole_size: the gaps
  // between a depth sensor's scan lines, a lost return) are closed: their
  // filled heights count as known. Larger unknown regions stay unknown:
  // filled for the cost network, never footholds (an occluded trench looks
  // like one).
  if (o.unknown_hole_size > 0) {
    cv::Mat known = ~unknown, known_closed;
    cv::morphologyEx(known, known_closed, cv::MORPH_CLOSE, Disc(o.unknown_hole_size / 2, res),
                     cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
    unknown &= ~known_closed;
  }
  Layer unknown_layer(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) unknown_layer(i, j) = unknown.at<uchar>(i, j) ? 1.0f : 0.0f;

  // 2. Foothold: the map's ground truth when it has one, else geometry (on the
  //    heights with small holes filled and large unknown regions unknown).
  terrain::HeightMap geometry(rows, cols, res, given.origin());
  geometry.elevation() = out.elevation();
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      if (unknown.at<uchar>(i, j))
        geometry.elevation()(i, j) = std::numeric_limits<float>::quiet_NaN();
  Layer base = given.HasLayer("steppable") ? given.layer("steppable")
                                           : terrain::ComputeSteppable(geometry, o.geometric);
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
  //    (wall tops are not steppable, so walls get no margin), and unknown
  //    regions.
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
  // Unknown regions too (paper, "Safety Threshold": a drop seen from a low
  // sensor is often only a hole in the map): feet keep the margin from them.
  if (o.margin_around_unknown) danger |= unknown;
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
  out.SetLayer("virtual", virtual_layer);
  return out;
}

}  // namespace stride::planner

namespace stride::planner {
namespace {

// The input cells (index, weight) under a tent filter of half-width
// `support` input cells centred at input coordinate `u`, clipped to [0, n).
std::vector<std::pair<int, float>> TentTaps(double u, double support, int n) {
  std::vector<std::pair<int, float>> taps;
  for (int i = std::max(0, static_cast<int>(std::ceil(u - support)));
       i <= std::min(n - 1, static_cast<int>(std::floor(u + support))); ++i) {
    const double w = 1.0 - std::abs(i - u) / support;
    if (w > 0) taps.emplace_back(i, static_cast<float>(w));
  }
  return taps;
}

// The input cells whose square overlaps an output cell centred at input
// coordinate `u` and `half` input cells wide on each side.
std::pair<int, int> Overlap(double u, double half, int n) {
  return {std::max(0, static_cast<int>(std::floor(u - half + 0.5 + 1e-9))),
          std::min(n - 1, static_cast<int>(std::ceil(u + half - 0.5 - 1e-9)))};
}

}  // namespace

terrain::HeightMap ResampleMap(const terrain::HeightMap& input, double resolution) {
  if (!(resolution > 0) || !std::isfinite(resolution))
    STRIDE_THROW_INPUT("resample: resolution must be a number > 0 (m per cell), got "
                       << resolution);
  const double r0 = input.resolution(), ratio = resolution / r0;
  const int rows = std::max(1, static_cast<int>(std::lround(input.rows() / ratio)));
  const int cols = std::max(1, static_cast<int>(std::lround(input.cols() / ratio)));
  // The first output cell's lower edge is the input's.
  const Eigen::Vector2d origin = input.origin() + Eigen::Vector2d::Constant((resolution - r0) / 2);
  terrain::HeightMap out(rows, cols, resolution, origin);
  // Output cell k's centre in input cell coordinates.
  const auto at_input = [&](int k) { return (k + 0.5) * ratio - 0.5; };
  const double support = std::max(1.0, ratio);
  std::vector<std::vector<std::pair<int, float>>> row_taps(rows), col_taps(cols);
  for (int i = 0; i < rows; ++i) row_taps[i] = TentTaps(at_input(i), support, input.rows());
  for (int j = 0; j < cols; ++j) col_taps[j] = TentTaps(at_input(j), support, input.cols());

  const auto resample = [&](const Layer& in) {
    const bool mask = (in.array() == 0.0f || in.array() == 1.0f).all();
    Layer o(rows, cols);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        float sum = 0.0f, weight = 0.0f;
        for (const auto& [a, wa] : row_taps[i])
          for (const auto& [b, wb] : col_taps[j]) {
            const float v = in(a, b);
            if (std::isnan(v)) continue;
            sum += wa * wb * v;
            weight += wa * wb;
          }
        const float mean = weight > 0 ? sum / weight : std::numeric_limits<float>::quiet_NaN();
        o(i, j) = mask ? (mean >= 0.5f ? 1.0f : 0.0f) : mean;
      }
    return o;
  };
  const auto lowest = [&](const Layer& in) {
    Layer o(rows, cols);
    for (int i = 0; i < rows; ++i) {
      const auto [a0, a1] = Overlap(at_input(i), ratio / 2, input.rows());
      for (int j = 0; j < cols; ++j) {
        const auto [b0, b1] = Overlap(at_input(j), ratio / 2, input.cols());
        float low = std::numeric_limits<float>::quiet_NaN();
        for (int a = a0; a <= a1; ++a)
          for (int b = b0; b <= b1; ++b)
            if (!std::isnan(in(a, b)) && !(in(a, b) >= low)) low = in(a, b);
        o(i, j) = low;
      }
    }
    return o;
  };
  out.elevation() = resample(input.elevation());
  for (const auto& name : input.LayerNames())
    out.SetLayer(name, name == mapping::kCeilingLayer ? lowest(input.layer(name))
                                                      : resample(input.layer(name)));
  return out;
}

}  // namespace stride::planner
