#include "stride/terrain/footprint.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stride::terrain {

FootprintStats SampleFootprint(const HeightMap& map, const Footprint& f, const HeightMap::Layer* mask) {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  FootprintStats s;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo, hi_masked = -lo;
  const double c = std::cos(f.yaw), sn = std::sin(f.yaw);
  const double ex = std::abs(c) * f.half_size.x() + std::abs(sn) * f.half_size.y();
  const double ey = std::abs(sn) * f.half_size.x() + std::abs(c) * f.half_size.y();
  const CellIndex a = map.CellAt(f.center - Eigen::Vector2d(ex, ey));
  const CellIndex b = map.CellAt(f.center + Eigen::Vector2d(ex, ey));
  const auto visit = [&](int i, int j) {
    if (!map.IsInside({i, j})) {
      ++s.unknown;
      return;
    }
    ++s.cells;
    const float h = map.elevation()(i, j);
    if (std::isnan(h)) {
      ++s.unknown;
      return;
    }
    lo = std::min(lo, h);
    hi = std::max(hi, h);
    if (mask && (*mask)(i, j) != 0.0f) {
      ++s.masked;
      hi_masked = std::max(hi_masked, h);
    }
  };
  int visited = 0;
  for (int i = a.i; i <= b.i; ++i) {
    for (int j = a.j; j <= b.j; ++j) {
      const Eigen::Vector2d d = map.CellCenter({i, j}) - f.center;
      const double u = c * d.x() + sn * d.y(), v = -sn * d.x() + c * d.y();
      if (std::abs(u) <= f.half_size.x() + 1e-9 && std::abs(v) <= f.half_size.y() + 1e-9) {
        visit(i, j);
        ++visited;
      }
    }
  }
  if (visited == 0) {
    const CellIndex centre = map.CellAt(f.center);
    visit(centre.i, centre.j);
  }
  s.min_height = lo <= hi ? lo : kNaN;
  s.max_height = lo <= hi ? hi : kNaN;
  s.max_height_masked = s.masked > 0 ? hi_masked : kNaN;
  return s;
}

}  // namespace stride::terrain
