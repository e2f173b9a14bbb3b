#include "stride/datagen/terrain_perception.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stride::datagen {

using Layer = terrain::HeightMap::Layer;

namespace {
// A previous foothold is kept unless another costs this much less (about
// a cell's distance more from the nominal spot).
constexpr double kHysteresis = 0.25;
// m: SelectFoothold looks this far ahead of the nominal spot for a step up,
// ground this much higher than a spot behind.
constexpr double kStepAhead = 0.15;
constexpr double kStepRise = 0.05;
}  // namespace

TerrainPerception::TerrainPerception(const terrain::HeightMap& map) : map_(map) {
  const int rows = map.rows(), cols = map.cols();
  const Layer& h = map.elevation();
  const double res = map.resolution();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // Edges: a second difference along x or y above kEdgeCurvature, or a
  // known cell beside an unknown one (the rim of what is seen).
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> edge(rows, cols);
  edge.setZero();
  gx_ = Layer::Zero(rows, cols);
  gy_ = Layer::Zero(rows, cols);
  slope_ = Layer::Constant(rows, cols, nan);
  const auto at = [&](int i, int j) {
    i = std::clamp(i, 0, rows - 1);
    j = std::clamp(j, 0, cols - 1);
    return h(i, j);
  };
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const float c = h(i, j);
      if (std::isnan(c)) continue;
      const float xm = at(i - 1, j), xp = at(i + 1, j), ym = at(i, j - 1), yp = at(i, j + 1);
      if (std::isnan(xm) || std::isnan(xp) || std::isnan(ym) || std::isnan(yp)) {
        edge(i, j) = 1;
        continue;
      }
      // At the map border the clamped neighbour is the cell itself: a
      // one-sided difference, and no false edge.
      if (std::abs(xp - 2.0f * c + xm) > kEdgeCurvature ||
          std::abs(yp - 2.0f * c + ym) > kEdgeCurvature)
        edge(i, j) = 1;
      const int ni = (i > 0) + (i < rows - 1), nj = (j > 0) + (j < cols - 1);
      gx_(i, j) = ni > 0 ? static_cast<float>((xp - xm) / (ni * res)) : 0.0f;
      gy_(i, j) = nj > 0 ? static_cast<float>((yp - ym) / (nj * res)) : 0.0f;
      slope_(i, j) = static_cast<float>(std::atan(std::hypot(gx_(i, j), gy_(i, j))));
    }
  // Clearance: distance to the nearest edge cell centre within the range
  // (a brute-force disc; the range is a few cells). Unknown cells have 0.
  const int reach = static_cast<int>(std::ceil(kClearanceRange / res));
  std::vector<std::pair<int, int>> disc;  // offsets sorted by distance
  for (int a = -reach; a <= reach; ++a)
    for (int b = -reach; b <= reach; ++b)
      if (std::hypot(a, b) * res <= kClearanceRange) disc.emplace_back(a, b);
  std::sort(disc.begin(), disc.end(), [](const auto& p, const auto& q) {
    return p.first * p.first + p.second * p.second < q.first * q.first + q.second * q.second;
  });
  clearance_ = Layer::Constant(rows, cols, static_cast<float>(kClearanceRange));
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      if (std::isnan(h(i, j))) {
        clearance_(i, j) = 0.0f;
        continue;
      }
      for (const auto& [a, b] : disc) {
        const int u = i + a, v = j + b;
        if (u < 0 || v < 0 || u >= rows || v >= cols || !edge(u, v)) continue;
        clearance_(i, j) = static_cast<float>(std::min(kClearanceRange, std::hypot(a, b) * res));
        break;
      }
    }
}

bool TerrainPerception::Cell(const Eigen::Vector2d& xy, int* i, int* j) const {
  const auto index = map_.IndexAt(xy);
  if (!index) return false;
  *i = index->i;
  *j = index->j;
  return true;
}

double TerrainPerception::Height(const Eigen::Vector2d& xy) const { return map_.HeightAt(xy); }

double TerrainPerception::MaxHeight(const Eigen::Vector2d& xy, double radius) const {
  const double res = map_.resolution();
  const terrain::CellIndex c = map_.CellAt(xy);
  const int reach = static_cast<int>(std::ceil(radius / res));
  const double limit = radius + 0.5 * res;
  double best = -std::numeric_limits<double>::infinity();
  for (int a = -reach; a <= reach; ++a)
    for (int b = -reach; b <= reach; ++b) {
      const terrain::CellIndex n{c.i + a, c.j + b};
      if (!map_.IsInside(n)) continue;
      if ((map_.CellCenter(n) - xy).norm() > limit) continue;
      const float z = map_.At(n);
      if (!std::isnan(z)) best = std::max(best, static_cast<double>(z));
    }
  return std::isfinite(best) ? best : std::numeric_limits<double>::quiet_NaN();
}

double TerrainPerception::Clearance(const Eigen::Vector2d& xy) const {
  int i, j;
  return Cell(xy, &i, &j) ? clearance_(i, j) : 0.0;
}

double TerrainPerception::Slope(const Eigen::Vector2d& xy) const {
  int i, j;
  return Cell(xy, &i, &j) ? slope_(i, j) : std::numeric_limits<double>::quiet_NaN();
}

Eigen::Vector3d TerrainPerception::Normal(const Eigen::Vector2d& xy) const {
  int i, j;
  if (!Cell(xy, &i, &j) || std::isnan(slope_(i, j))) return Eigen::Vector3d::UnitZ();
  return Eigen::Vector3d(-gx_(i, j), -gy_(i, j), 1.0).normalized();
}

bool TerrainPerception::Acceptable(const Eigen::Vector2d& xy, double ground,
                                   const FootholdRule& rule, double* cost) const {
  int i, j;
  if (!Cell(xy, &i, &j)) return false;
  const double z = map_.At({i, j});
  if (std::isnan(z) || std::isnan(slope_(i, j))) return false;
  const double clearance = clearance_(i, j);
  if (clearance < rule.min_clearance || slope_(i, j) > rule.max_slope) return false;
  if (z > ground + rule.max_rise || z < ground - rule.max_drop) return false;
  if (rule.shin.squaredNorm() > 0.0) {
    const double shin = MaxHeight(xy + rule.shin, 0.5 * map_.resolution());
    if (shin > z + rule.shin_rise) return false;
  }
  if (cost) {
    const double near_edge =
        std::max(0.0, (rule.good_clearance - clearance) /
                          std::max(1e-6, rule.good_clearance - rule.min_clearance));
    *cost = near_edge + 0.5 * slope_(i, j) / rule.max_slope;
  }
  return true;
}

TerrainPerception::Foothold TerrainPerception::SelectFoothold(
    const Eigen::Vector2d& nominal, double ground, const Eigen::Vector2d& centre,
    double max_offset, const FootholdRule& rule,
    const std::optional<Eigen::Vector2d>& previous) const {
  Foothold best;
  best.xy = nominal;
  best.z = Height(nominal);
  best.cost = std::numeric_limits<double>::infinity();
  const double res = map_.resolution();
  const terrain::CellIndex c = map_.CellAt(nominal);
  const int reach = static_cast<int>(std::ceil(rule.search_radius / res));
  const double inv_scale = 1.0 / rule.distance_scale;
  // (distance / distance_scale)^2; a spot behind the nominal one, more than
  // kStepRise below the ground kStepAhead ahead of it, stretched
  // (FootholdRule::travel).
  const double ahead = rule.travel.squaredNorm() > 0.0
                           ? MaxHeight(nominal + kStepAhead * rule.travel, 0.5 * res)
                           : std::numeric_limits<double>::quiet_NaN();
  const auto distance_cost = [&](const Eigen::Vector2d& xy) {
    Eigen::Vector2d offset = xy - nominal;
    const double along = offset.dot(rule.travel);
    if (along < 0.0 && Height(xy) + kStepRise < ahead)  // false for NaN
      offset += (rule.behind_weight - 1.0) * along * rule.travel;
    const double d = offset.norm() * inv_scale;
    return d * d;
  };
  // The nominal spot itself when it is acceptable (no snapping to cell
  // centres on even ground), then every cell centre in the disc.
  const auto consider = [&](const Eigen::Vector2d& xy) {
    if ((xy - centre).norm() > max_offset) return;
    double cost;
    if (!Acceptable(xy, ground, rule, &cost)) return;
    cost += distance_cost(xy);
    if (cost < best.cost) {
      best.cost = cost;
      best.xy = xy;
      best.acceptable = true;
    }
  };
  consider(nominal);
  // An acceptable nominal spot is taken as it is: the foot follows the
  // Raibert target continuously on even ground.
  if (best.acceptable) {
    best.z = Height(best.xy);
    return best;
  }
  for (int a = -reach; a <= reach; ++a)
    for (int b = -reach; b <= reach; ++b) {
      const terrain::CellIndex n{c.i + a, c.j + b};
      if (!map_.IsInside(n)) continue;
      const Eigen::Vector2d xy = map_.CellCenter(n);
      if ((xy - nominal).norm() > rule.search_radius) continue;
      consider(xy);
    }
  // Hysteresis: keep the previous foothold unless the best is clearly better.
  if (previous && best.acceptable) {
    double cost;
    if ((*previous - nominal).norm() <= rule.search_radius &&
        (*previous - centre).norm() <= max_offset && Acceptable(*previous, ground, rule, &cost)) {
      cost += distance_cost(*previous);
      if (cost <= best.cost + kHysteresis) {
        best.cost = cost;
        best.xy = *previous;
      }
    }
  }
  if (best.acceptable) best.z = Height(best.xy);
  return best;
}

double TerrainPerception::RiseAhead(const Eigen::Vector2d& xy, double ground,
                                    const Eigen::Vector2d& direction, double ahead) const {
  const double step = 0.5 * map_.resolution();
  const int n = static_cast<int>(std::ceil(std::max(0.0, ahead) / step));
  double rise = 0.0;
  for (int k = 0; k <= n; ++k) {
    const double h = Height(xy + std::min(ahead, k * step) * direction);
    if (h - ground > rise) rise = h - ground;  // false for NaN
  }
  return rise;
}

double TerrainPerception::Hardness(const Eigen::Vector2d& xy, double heading, double ground,
                                   double ahead, double half_width) const {
  const Eigen::Vector2d forward(std::cos(heading), std::sin(heading));
  const Eigen::Vector2d left(-forward.y(), forward.x());
  const double step = 2.0 * map_.resolution();
  int samples = 0, edges = 0;
  double worst = 0.0;
  for (double u = 0.0; u <= ahead + 1e-9; u += step)
    for (double v = -half_width; v <= half_width + 1e-9; v += step) {
      const Eigen::Vector2d p = xy + u * forward + v * left;
      int i, j;
      if (!Cell(p, &i, &j)) continue;
      ++samples;
      const float z = map_.At({i, j});
      if (std::isnan(z)) {
        ++edges;
        continue;
      }
      if (clearance_(i, j) < 0.5 * kClearanceRange) ++edges;
      worst = std::max(worst, std::abs(z - ground) / 0.3);
      if (!std::isnan(slope_(i, j))) worst = std::max(worst, slope_(i, j) / 0.6);
    }
  if (samples == 0) return 0.0;
  return std::min(1.0, std::max(worst, 3.0 * edges / samples));
}

}  // namespace stride::datagen
