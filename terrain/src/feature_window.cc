#include "stride/terrain/feature_window.h"

#include <cmath>

#include "stride/core/error.h"

namespace stride::terrain {
namespace {

// Nearest feature index along one axis for a start in cell `cell`.
int NearestFeature(int cell, int patch_size, int stride) {
  // Feature u is centred on cell s*u + (P - 1) / 2; solve for u and round,
  // with ties towards the lower index (ceil(x - 0.5)).
  const double u = (cell - (patch_size - 1) / 2.0) / stride;
  return static_cast<int>(std::ceil(u - 0.5));
}

}  // namespace

FeatureWindow FeatureWindowAt(const HeightMap& map, const Eigen::Vector2d& position, int patch_size,
                              int feature_stride) {
  if (patch_size < 1) STRIDE_THROW_INPUT("feature window: patch size must be >= 1, got " << patch_size);
  if (feature_stride < 1)
    STRIDE_THROW_INPUT("feature window: feature stride must be >= 1, got " << feature_stride);
  const CellIndex cell = map.CellAt(position);
  FeatureWindow w;
  w.size = patch_size;
  w.feature = {NearestFeature(cell.i, patch_size, feature_stride),
               NearestFeature(cell.j, patch_size, feature_stride)};
  w.first = {w.feature.i * feature_stride, w.feature.j * feature_stride};
  w.inside = w.first.i >= 0 && w.first.j >= 0 && w.first.i + patch_size <= map.rows() &&
             w.first.j + patch_size <= map.cols();
  return w;
}

int FeatureGridSize(int cells, int patch_size, int feature_stride) {
  if (cells < patch_size) return 0;
  return (cells - patch_size) / feature_stride + 1;
}

HeightMap::Layer ExtractPatch(const HeightMap& map, const FeatureWindow& window, double reference_height) {
  const HeightMap sub = map.SubMap(window.first, window.size, window.size);
  HeightMap::Layer patch = sub.elevation();
  patch.array() -= static_cast<float>(reference_height);
  return patch;
}

}  // namespace stride::terrain
