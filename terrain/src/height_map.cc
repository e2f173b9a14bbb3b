#include "stride/terrain/height_map.h"

#include <cmath>
#include <limits>

#include "stride/core/error.h"

namespace stride::terrain {

HeightMap::HeightMap(int rows, int cols, double resolution, const Eigen::Vector2d& origin,
                     float fill)
    : resolution_(resolution), origin_(origin) {
  if (rows < 1 || cols < 1)
    STRIDE_THROW_INPUT("height map: size must be at least 1 x 1 cells, got " << rows << " x "
                                                                             << cols);
  if (!(resolution > 0.0) || !std::isfinite(resolution))
    STRIDE_THROW_INPUT("height map: resolution must be a finite number > 0 m, got " << resolution);
  if (!origin.allFinite())
    STRIDE_THROW_INPUT("height map: origin must be finite, got (" << origin.x() << ", "
                                                                  << origin.y() << ")");
  elevation_.setConstant(rows, cols, fill);
}

bool HeightMap::HasLayer(const std::string& name) const {
  return name == kElevation || layers_.count(name) > 0;
}

HeightMap::Layer& HeightMap::layer(const std::string& name) {
  return const_cast<Layer&>(static_cast<const HeightMap&>(*this).layer(name));
}

const HeightMap::Layer& HeightMap::layer(const std::string& name) const {
  if (name == kElevation) return elevation_;
  const auto it = layers_.find(name);
  if (it == layers_.end()) {
    std::string names = kElevation;
    for (const auto& [n, _] : layers_) names += ", " + n;
    STRIDE_THROW_INPUT("height map has no layer '" << name << "' (layers: " << names << ")");
  }
  return it->second;
}

HeightMap::Layer& HeightMap::AddLayer(const std::string& name, float fill) {
  if (name.empty() || name == kElevation)
    STRIDE_THROW_INPUT("height map: cannot add a layer named '" << name << "'");
  Layer& l = layers_[name];
  l.setConstant(rows(), cols(), fill);
  return l;
}

void HeightMap::SetLayer(const std::string& name, Layer values) {
  if (name.empty()) STRIDE_THROW_INPUT("height map: a layer needs a name");
  CheckShape(name, values);
  if (name == kElevation) {
    elevation_ = std::move(values);
  } else {
    layers_[name] = std::move(values);
  }
}

void HeightMap::CheckShape(const std::string& name, const Layer& values) const {
  if (values.rows() != rows() || values.cols() != cols())
    STRIDE_THROW_INPUT("height map: layer '" << name << "' has shape " << values.rows() << " x "
                                             << values.cols() << ", the map is " << rows() << " x "
                                             << cols());
}

std::vector<std::string> HeightMap::LayerNames() const {
  std::vector<std::string> names;
  for (const auto& [n, _] : layers_) names.push_back(n);
  return names;
}

CellIndex HeightMap::CellAt(const Eigen::Vector2d& position) const {
  const double fi = std::floor((position.x() - origin_.x()) / resolution_ + 0.5);
  const double fj = std::floor((position.y() - origin_.y()) / resolution_ + 0.5);
  // Clamp before the cast so that far-away or non-finite points cannot overflow int.
  constexpr double kLimit = 1e9;
  const auto to_int = [](double v) {
    if (!(v > -kLimit)) return static_cast<int>(-kLimit);
    if (!(v < kLimit)) return static_cast<int>(kLimit);
    return static_cast<int>(v);
  };
  return {to_int(fi), to_int(fj)};
}

std::optional<CellIndex> HeightMap::IndexAt(const Eigen::Vector2d& position) const {
  if (!position.allFinite()) return std::nullopt;
  const CellIndex c = CellAt(position);
  if (!IsInside(c)) return std::nullopt;
  return c;
}

double HeightMap::Interpolate(const Eigen::Vector2d& position, const Layer& values) const {
  CheckShape("interpolated", values);
  if (!Contains(position)) return std::numeric_limits<double>::quiet_NaN();
  // Continuous index, clamped to the grid of centres (border band uses border values).
  const double u = std::clamp((position.x() - origin_.x()) / resolution_, 0.0, rows() - 1.0);
  const double v = std::clamp((position.y() - origin_.y()) / resolution_, 0.0, cols() - 1.0);
  const int i0 = std::min(static_cast<int>(u), rows() - 1);
  const int j0 = std::min(static_cast<int>(v), cols() - 1);
  const int i1 = std::min(i0 + 1, rows() - 1);
  const int j1 = std::min(j0 + 1, cols() - 1);
  const double a = u - i0;
  const double b = v - j0;
  double sum = 0.0;
  const double w[4] = {(1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b};
  const float h[4] = {values(i0, j0), values(i0, j1), values(i1, j0), values(i1, j1)};
  for (int k = 0; k < 4; ++k) {
    if (w[k] == 0.0) continue;
    if (std::isnan(h[k])) return std::numeric_limits<double>::quiet_NaN();
    sum += w[k] * h[k];
  }
  return sum;
}

HeightMap HeightMap::SubMap(const CellIndex& first, int sub_rows, int sub_cols) const {
  if (sub_rows < 1 || sub_cols < 1)
    STRIDE_THROW_INPUT("height map: a sub-map needs at least 1 x 1 cells, got " << sub_rows << " x "
                                                                                << sub_cols);
  HeightMap out(sub_rows, sub_cols, resolution_, CellCenter(first),
                std::numeric_limits<float>::quiet_NaN());
  const auto copy = [&](const Layer& src, Layer& dst) {
    dst.setConstant(sub_rows, sub_cols, std::numeric_limits<float>::quiet_NaN());
    const int i_begin = std::max(0, -first.i), i_end = std::min(sub_rows, rows() - first.i);
    const int j_begin = std::max(0, -first.j), j_end = std::min(sub_cols, cols() - first.j);
    if (i_begin >= i_end || j_begin >= j_end) return;
    dst.block(i_begin, j_begin, i_end - i_begin, j_end - j_begin) =
        src.block(first.i + i_begin, first.j + j_begin, i_end - i_begin, j_end - j_begin);
  };
  copy(elevation_, out.elevation_);
  for (const auto& [name, values] : layers_) copy(values, out.layers_[name]);
  return out;
}

std::pair<float, float> HeightMap::ElevationRange() const {
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (Eigen::Index k = 0; k < elevation_.size(); ++k) {
    const float h = elevation_.data()[k];
    if (std::isnan(h)) continue;
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  if (lo > hi)
    return {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::quiet_NaN()};
  return {lo, hi};
}

}  // namespace stride::terrain
