// CostModel::UpdateFeatures: the map pass of a scrolled, partly changed map
// from the features of the previous one (cost_model.h). A replanner's
// robot-centred map moves by a few cells per update; the features whose
// window saw the same heights move with it, and only the rest run through
// the network, on crops of the map.
//
// Why crops give the whole map's features: the network is unpadded, so the
// value of every layer at index u depends on input cells [offset + S_l * u,
// + rf_l) only (S_l, rf_l: that layer's stride and receptive field). A crop
// whose first cell is a multiple of the feature stride S is a multiple of
// every S_l too (each divides S), so every layer of the crop computes a
// subset of the whole map's values from the same inputs, in the same order
// of operations: the same bits for direct convolutions. (An FFT convolution
// tiles from the corner of the image it is given; a crop's tiles hold other
// cells, so its rounding, not its value, differs.)

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <vector>

#include "graph.h"
#include "stride/core/error.h"
#include "stride/inference/cost_model.h"

namespace stride::inference {
namespace {

// Half-open ranges of feature indices: [u0, u1) x [v0, v1).
struct FeatureRect {
  std::int64_t u0{0}, v0{0}, u1{0}, v1{0};
};

std::int64_t FloorDiv(std::int64_t a, std::int64_t b) {  // b > 0
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}

std::int64_t CeilDiv(std::int64_t a, std::int64_t b) { return -FloorDiv(-a, b); }

// The map cells a crop needs for its features: the windows of its first to
// its last feature, per axis.
std::int64_t CropSide(std::int64_t features, int stride, int window) {
  return window + stride * (features - 1);
}

// The work of a crop's map pass, in input cells (every layer's work is about
// proportional to them).
double CropCost(const FeatureRect& r, int stride, int window) {
  return static_cast<double>(CropSide(r.u1 - r.u0, stride, window)) *
         static_cast<double>(CropSide(r.v1 - r.v0, stride, window));
}

FeatureRect Bounds(const FeatureRect& a, const FeatureRect& b) {
  return {std::min(a.u0, b.u0), std::min(a.v0, b.v0), std::max(a.u1, b.u1), std::max(a.v1, b.v1)};
}

// More changed rectangles than this are taken as their bounding box: the
// greedy merge below is quadratic in their number per merge.
constexpr std::size_t kMaxChangedRects = 64;

// Merges rectangles while one crop over two costs no more than the two
// (neighbours, overlaps, one inside another): each crop pays for a margin of
// window - stride cells on every side, so near rectangles are cheaper as one.
void MergeRects(std::vector<FeatureRect>& rects, int stride, int window) {
  bool merged = true;
  while (merged) {
    merged = false;
    for (std::size_t i = 0; i < rects.size() && !merged; ++i)
      for (std::size_t j = i + 1; j < rects.size(); ++j) {
        const FeatureRect both = Bounds(rects[i], rects[j]);
        if (CropCost(both, stride, window) <=
            CropCost(rects[i], stride, window) + CropCost(rects[j], stride, window)) {
          rects[i] = both;
          rects.erase(rects.begin() + static_cast<std::ptrdiff_t>(j));
          merged = true;
          break;
        }
      }
  }
}

}  // namespace

void CostModel::UpdateFeatures(const MapView& map, float reference, int shift_rows, int shift_cols,
                               const std::vector<CellRect>& changed, FeatureMap* features,
                               Workspace* workspace) const {
  const Impl& m = *impl_;
  if (features == nullptr) STRIDE_THROW_INPUT("UpdateFeatures: 'features' is null");
  CheckMapInput(m, map, reference);
  for (std::size_t k = 0; k < changed.size(); ++k) {
    const CellRect& r = changed[k];
    if (r.rows < 0 || r.cols < 0)
      STRIDE_THROW_INPUT("UpdateFeatures: 'changed' rectangle " << k << " has a negative size ("
                                                                << r.rows << " x " << r.cols
                                                                << " cells)");
    if (r.row0 < 0 || r.col0 < 0 || std::int64_t{r.row0} + r.rows > map.rows ||
        std::int64_t{r.col0} + r.cols > map.cols)
      STRIDE_THROW_INPUT("UpdateFeatures: 'changed' rectangle "
                         << k << " (cells [" << r.row0 << ", " << std::int64_t{r.row0} + r.rows
                         << ") x [" << r.col0 << ", " << std::int64_t{r.col0} + r.cols
                         << ")) is not inside the " << map.rows << " x " << map.cols << " map");
  }
  std::optional<Workspace> local;  // one for all the crops, where the caller gave none
  Workspace* ws = workspace != nullptr ? workspace : &local.emplace();
  const CellRect whole{0, 0, map.rows, map.cols};

  // What can be reused. A padded network (offset != 0: padding is the only
  // way to a window starting before the map) sees the map's border in its
  // border features; a crop has other borders. Without padding the feature
  // grid of a rows x cols map is (rows - window) / stride + 1 per axis.
  const int s = m.stride, p = m.rf;
  const std::int64_t fr = (map.rows - p) / s + 1, fc = (map.cols - p) / s + 1;
  FeatureMap& f = *features;
  const bool reusable = m.offset == 0 && shift_rows % s == 0 && shift_cols % s == 0 &&
                        f.channels == m.info.feature_channels && f.stride == s && f.window == p &&
                        f.offset == m.offset && f.rows == fr && f.cols == fc &&
                        f.values.size() == static_cast<std::size_t>(f.channels) * f.rows * f.cols &&
                        std::abs(f.resolution - map.resolution) <= 1e-9 * map.resolution;
  if (!reusable) {
    MapPass(map, reference, whole, features, ws);
    return;
  }
  // New feature u shows old feature u + du: kept are u in [ku0, ku1).
  const std::int64_t du = shift_rows / s, dv = shift_cols / s;
  const std::int64_t ku0 = std::max<std::int64_t>(0, -du), ku1 = std::min(fr, fr - du);
  const std::int64_t kv0 = std::max<std::int64_t>(0, -dv), kv1 = std::min(fc, fc - dv);
  if (ku0 >= ku1 || kv0 >= kv1) {  // moved past the whole map
    MapPass(map, reference, whole, features, ws);
    return;
  }

  // Features to recompute: the new ground (rows outside [ku0, ku1), then
  // the columns outside [kv0, kv1) of the kept rows, so they do not
  // overlap), and every feature whose window meets a changed rectangle.
  std::vector<FeatureRect> rects;
  if (ku0 > 0) rects.push_back({0, 0, ku0, fc});
  if (ku1 < fr) rects.push_back({ku1, 0, fr, fc});
  if (kv0 > 0) rects.push_back({ku0, 0, ku1, kv0});
  if (kv1 < fc) rects.push_back({ku0, kv1, ku1, fc});
  std::vector<FeatureRect> touched;
  for (const CellRect& r : changed) {
    if (r.rows == 0 || r.cols == 0) continue;
    // Window [s*u, s*u + p) meets cells [a, b) iff s*u < b and s*u + p > a.
    const FeatureRect t{std::max<std::int64_t>(0, FloorDiv(std::int64_t{r.row0} - p, s) + 1),
                        std::max<std::int64_t>(0, FloorDiv(std::int64_t{r.col0} - p, s) + 1),
                        std::min(fr, CeilDiv(std::int64_t{r.row0} + r.rows, s)),
                        std::min(fc, CeilDiv(std::int64_t{r.col0} + r.cols, s))};
    if (t.u0 < t.u1 && t.v0 < t.v1) touched.push_back(t);
  }
  if (touched.size() > kMaxChangedRects) {
    FeatureRect box = touched[0];
    for (const FeatureRect& t : touched) box = Bounds(box, t);
    touched.assign(1, box);
  }
  rects.insert(rects.end(), touched.begin(), touched.end());
  MergeRects(rects, s, p);
  double cost = 0.0;
  for (const FeatureRect& r : rects) cost += CropCost(r, s, p);
  if (cost >= static_cast<double>(map.rows) * map.cols) {  // crops cost a whole pass
    MapPass(map, reference, whole, features, ws);
    return;
  }

  // Move the kept features, in an order that reads every source before it
  // is overwritten (rows towards the shift's side first; memmove within a row).
  if (du != 0 || dv != 0) {
    const std::size_t plane = static_cast<std::size_t>(fr) * fc;
    const std::size_t bytes = sizeof(float) * static_cast<std::size_t>(kv1 - kv0);
    for (int c = 0; c < f.channels; ++c) {
      float* base = f.values.data() + c * plane;
      for (std::int64_t k = 0; k < ku1 - ku0; ++k) {
        const std::int64_t u = du >= 0 ? ku0 + k : ku1 - 1 - k;
        std::memmove(base + u * fc + kv0, base + (u + du) * fc + kv0 + dv, bytes);
      }
    }
  }

  // Recompute the rest, crop by crop, and paste.
  FeatureMap& part = ws->impl().crop;
  for (const FeatureRect& r : rects) {
    const CellRect crop{static_cast<int>(s * r.u0), static_cast<int>(s * r.v0),
                        static_cast<int>(CropSide(r.u1 - r.u0, s, p)),
                        static_cast<int>(CropSide(r.v1 - r.v0, s, p))};
    MapPass(map, reference, crop, &part, ws);
    STRIDE_CHECK(part.channels == f.channels && part.rows == r.u1 - r.u0 &&
                 part.cols == r.v1 - r.v0);
    const std::size_t plane = static_cast<std::size_t>(fr) * fc;
    const std::size_t part_plane = static_cast<std::size_t>(part.rows) * part.cols;
    for (int c = 0; c < f.channels; ++c)
      for (int i = 0; i < part.rows; ++i)
        std::memcpy(f.values.data() + c * plane + (r.u0 + i) * fc + r.v0,
                    part.values.data() + c * part_plane + static_cast<std::size_t>(i) * part.cols,
                    sizeof(float) * part.cols);
  }
  f.resolution = map.resolution;
  f.origin_x = map.origin_x, f.origin_y = map.origin_y;
}

}  // namespace stride::inference
