#include "stride/mapping/cloud_mapper.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "stride/core/config.h"
#include "stride/core/error.h"

namespace stride::mapping {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// The most cells a side: what a map file may hold (terrain/map_io.h).
constexpr double kMaxSide = 1 << 15;
// The finest cell, m: 0.1 mm, far below any sensor's noise; it keeps cell
// coordinates of points within 1e9 m inside the int64 range.
constexpr double kMinResolution = 1e-4;

// The grid in the continuous cell coordinates of the traversal: u = (x -
// origin.x) / resolution + 0.5, so that cell i covers u in [i, i + 1), as
// HeightMap::CellAt rounds.
struct Grid {
  int rows, cols;
  double ox, oy, inv_res;
  double U(double x) const { return (x - ox) * inv_res + 0.5; }
  double V(double y) const { return (y - oy) * inv_res + 0.5; }
};

// floor() for the cell coordinates, which CheckScans bounds far inside the
// int64 range; std::floor is a library call on baseline x86-64.
inline std::int64_t FloorToInt(double x) {
  const auto i = static_cast<std::int64_t>(x);
  return i - (x < static_cast<double>(i));
}

// Lowers the upper bounds of the cells a ray from `a` to `b` crosses before
// the cell of `b`, each to the ray's lowest height within it (the height at
// entry or exit: the ray is straight). With kTrack, `sensor_z` is recorded
// beside each bound it sets (scans from different heights). Amanatides &
// Woo, "A Fast Voxel Traversal Algorithm" (1987), on the ray clipped to the
// map, with the number of steps along each axis fixed by the first and last
// cells, so that rounding can never run it past the last one. (The choice of
// axis stays a branch: done with arithmetic on a 0/1 it puts a conversion and
// a multiply into the loop-carried chain and runs 1.7 times slower.)
template <bool kTrack>
void CastRay(const Grid& g, double ua, double va, double za, double ub, double vb, double zb,
             float sensor_z, float* upper, float* setter_z) noexcept {
  const std::int64_t eu = FloorToInt(ub), ev = FloorToInt(vb);
  if (eu == FloorToInt(ua) && ev == FloorToInt(va)) return;  // never leaves its first cell
  const double du = ub - ua, dv = vb - va, dz = zb - za;
  // Clip t in [0, 1] to the map's rectangle [0, rows) x [0, cols).
  double t0 = 0.0, t1 = 1.0;
  const auto clip = [&](double a, double d, double hi) {
    if (d == 0.0) return a >= 0.0 && a < hi;
    double lo_t = (0.0 - a) / d, hi_t = (hi - a) / d;
    if (d < 0.0) std::swap(lo_t, hi_t);
    t0 = std::max(t0, lo_t);
    t1 = std::min(t1, hi_t);
    return true;
  };
  if (!clip(ua, du, g.rows) || !clip(va, dv, g.cols) || !(t0 < t1)) return;
  const auto cell = [](double c, int n) {
    return static_cast<int>(std::clamp<std::int64_t>(FloorToInt(c), 0, n - 1));
  };
  const int i0 = cell(ua + t0 * du, g.rows), j0 = cell(va + t0 * dv, g.cols);
  const bool end_inside = eu >= 0 && eu < g.rows && ev >= 0 && ev < g.cols;
  const int i1 = end_inside ? static_cast<int>(eu) : cell(ua + t1 * du, g.rows);
  const int j1 = end_inside ? static_cast<int>(ev) : cell(va + t1 * dv, g.cols);

  const int si = i1 > i0 ? 1 : -1, sj = j1 > j0 ? 1 : -1;
  int ni = std::abs(i1 - i0), nj = std::abs(j1 - j0);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // t of the next border crossing along each axis, and between crossings; an
  // axis with no step left never wins (infinity). A step that rounding asks
  // for on an axis the ray runs along (d == 0) is taken at once.
  double t_next_u = kInf, t_step_u = 0.0, t_next_v = kInf, t_step_v = 0.0;
  if (ni > 0) {
    t_next_u = du != 0.0 ? ((si > 0 ? i0 + 1 : i0) - ua) / du : t0;
    t_step_u = du != 0.0 ? 1.0 / std::abs(du) : 0.0;
  }
  if (nj > 0) {
    t_next_v = dv != 0.0 ? ((sj > 0 ? j0 + 1 : j0) - va) / dv : t0;
    t_step_v = dv != 0.0 ? 1.0 / std::abs(dv) : 0.0;
  }
  const bool rising = dz >= 0.0;
  std::ptrdiff_t index = static_cast<std::ptrdiff_t>(i0) * g.cols + j0;
  const std::ptrdiff_t step_i = static_cast<std::ptrdiff_t>(si) * g.cols;
  double t_in = t0;
  const auto lower = [&](double t_out) {
    const float z = static_cast<float>(za + dz * (rising ? t_in : t_out));
    if constexpr (kTrack) {
      if (z < upper[index]) {
        upper[index] = z;
        setter_z[index] = sensor_z;
      }
    } else {
      upper[index] = std::min(upper[index], z);  // bounds start at +infinity
    }
  };
  for (int n = ni + nj; n > 0; --n) {
    const bool along_i = t_next_u < t_next_v;
    const double t_out = std::max(std::min(along_i ? t_next_u : t_next_v, t1), t_in);
    lower(t_out);
    if (along_i) {
      index += step_i;
      t_next_u = --ni > 0 ? t_next_u + t_step_u : kInf;
    } else {
      index += sj;
      t_next_v = --nj > 0 ? t_next_v + t_step_v : kInf;
    }
    t_in = t_out;
  }
  // The last cell: the end cell is not crossed; one outside the map means
  // the ray left through this cell.
  if (!end_inside) lower(t1);
}

// Sensor origins finite, and every coordinate within kMaxCoordinate m: far
// beyond any map, and small enough that no cell coordinate of the traversal
// or height along a ray can overflow.
constexpr double kMaxCoordinate = 1e9;

void CheckScans(const std::vector<ScanView>& scans) {
  for (std::size_t s = 0; s < scans.size(); ++s) {
    const Eigen::Vector3d& o = scans[s].origin;
    if (!o.allFinite() || o.cwiseAbs().maxCoeff() > kMaxCoordinate)
      STRIDE_THROW_INPUT("scan " << s << ": the sensor origin must be finite and within "
                                 << kMaxCoordinate << " m, got (" << o.x() << ", " << o.y() << ", "
                                 << o.z() << ")");
    const auto& points = scans[s].cloud.points;
    for (std::size_t k = 0; k < points.size(); ++k)
      if (!(points[k].cwiseAbs().maxCoeff() <= kMaxCoordinate))  // NaN fails too
        STRIDE_THROW_INPUT("scan " << s << ": point " << k << " (" << points[k].x() << ", "
                                   << points[k].y() << ", " << points[k].z()
                                   << ") is not finite or beyond " << kMaxCoordinate << " m");
  }
}

void CheckGeometry(const MapGeometry& m, const CloudMapperOptions& o) {
  if (m.rows < 1 || m.cols < 1)
    STRIDE_THROW_INPUT("map geometry: rows and cols must be >= 1, got " << m.rows << " x "
                                                                        << m.cols);
  if (!(m.resolution >= kMinResolution && m.resolution <= 10.0))
    STRIDE_THROW_INPUT("map geometry: resolution must be in ["
                       << kMinResolution << ", 10] m per cell, got " << m.resolution);
  if (!m.origin.allFinite() || m.origin.cwiseAbs().maxCoeff() > kMaxCoordinate)
    STRIDE_THROW_INPUT("map geometry: origin must be finite and within "
                       << kMaxCoordinate << " m, got (" << m.origin.x() << ", " << m.origin.y()
                       << ")");
  const double cells = static_cast<double>(m.rows) * m.cols;
  if (cells > static_cast<double>(o.max_cells) || m.rows > kMaxSide || m.cols > kMaxSide)
    STRIDE_THROW_INPUT("map geometry: " << m.rows << " x " << m.cols
                                        << " cells is more than max_cells (" << o.max_cells
                                        << ") or " << kMaxSide << " a side");
}

// True when the ceiling filter drops `p` of a scan taken from `origin`.
bool AboveCeiling(const CloudMapperOptions& o, const Eigen::Vector3d& origin,
                  const Eigen::Vector3f& p) {
  if (!o.ceiling_filter.enabled) return false;
  const double dx = p.x() - origin.x(), dy = p.y() - origin.y();
  const double d = std::sqrt(dx * dx + dy * dy);  // not hypot: this runs for every point
  const double robot_z = origin.z() - o.ceiling_filter.sensor_height_above_base;
  return p.z() - robot_z > o.CeilingThreshold(d);
}

}  // namespace

double CloudMapperOptions::CeilingThreshold(double d) const {
  const auto& c = ceiling_filter;
  return std::min(c.max_height, c.offset + c.slope * std::max(d - c.dead_zone, 0.0));
}

void CloudMapperOptions::Validate() const {
  const auto in = [](double v, double lo, double hi, bool open_lo, const char* name) {
    if (!std::isfinite(v) || v > hi || (open_lo ? !(v > lo) : !(v >= lo)))
      STRIDE_THROW_INPUT("mapping." << name << ": expected a number in " << (open_lo ? "(" : "[")
                                    << lo << ", " << hi << "], got " << v);
  };
  in(resolution, kMinResolution, 10.0, false, "resolution");
  if (max_cells < 1 || max_cells > 1'000'000'000)
    STRIDE_THROW_INPUT("mapping.max_cells: expected an integer in [1, 1000000000], got "
                       << max_cells);
  in(ceiling_filter.dead_zone, 0.0, 100.0, false, "ceiling_filter.dead_zone");
  in(ceiling_filter.slope, 0.0, 10.0, false, "ceiling_filter.slope");
  in(ceiling_filter.offset, 0.0, 10.0, false, "ceiling_filter.offset");
  in(ceiling_filter.max_height, 0.0, 100.0, false, "ceiling_filter.max_height");
  in(ceiling_filter.sensor_height_above_base, -10.0, 10.0, false,
     "ceiling_filter.sensor_height_above_base");
  in(overhang.tolerance, 0.0, 10.0, false, "overhang.tolerance");
}

CloudMapperOptions CloudMapperOptions::FromConfig(const Config& c) {
  CloudMapperOptions o;
  c.Read("resolution", &o.resolution, kMinResolution, 10.0);
  c.Read("max_cells", &o.max_cells, 1, 1'000'000'000);
  {
    const Config f = c.ChildOrEmpty("ceiling_filter");
    f.Read("enabled", &o.ceiling_filter.enabled);
    f.Read("dead_zone", &o.ceiling_filter.dead_zone, 0.0, 100.0);
    f.Read("slope", &o.ceiling_filter.slope, 0.0, 10.0);
    f.Read("offset", &o.ceiling_filter.offset, 0.0, 10.0);
    f.Read("max_height", &o.ceiling_filter.max_height, 0.0, 100.0);
    f.Read("sensor_height_above_base", &o.ceiling_filter.sensor_height_above_base, -10.0, 10.0);
    f.RejectUnknownKeys();
  }
  {
    const Config v = c.ChildOrEmpty("virtual_surfaces");
    v.Read("enabled", &o.virtual_surfaces.enabled);
    v.RejectUnknownKeys();
  }
  {
    const Config h = c.ChildOrEmpty("overhang");
    h.Read("enabled", &o.overhang.enabled);
    h.Read("tolerance", &o.overhang.tolerance, 0.0, 10.0);
    h.RejectUnknownKeys();
  }
  c.Read("ceiling_layer", &o.ceiling_layer);
  c.RejectUnknownKeys();
  o.Validate();
  return o;
}

CloudMapperOptions CloudMapperOptions::LoadFile(const std::string& path) {
  const Config root = Config::LoadFile(path);
  CloudMapperOptions o = FromConfig(root.Child("mapping"));
  root.RejectUnknownKeys();
  return o;
}

namespace {

// BoundingGeometry without the checks of its input.
MapGeometry Bounding(const std::vector<ScanView>& scans, const CloudMapperOptions& options) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double lo_x = kInf, lo_y = kInf, hi_x = -kInf, hi_y = -kInf;
  std::size_t total = 0;
  for (const ScanView& scan : scans) {
    total += scan.cloud.size();
    for (const Eigen::Vector3f& p : scan.cloud.points) {
      if (AboveCeiling(options, scan.origin, p)) continue;
      lo_x = std::min(lo_x, double{p.x()});
      hi_x = std::max(hi_x, double{p.x()});
      lo_y = std::min(lo_y, double{p.y()});
      hi_y = std::max(hi_y, double{p.y()});
    }
  }
  if (!(lo_x <= hi_x)) {
    if (total == 0) STRIDE_THROW_INPUT("no point to map: the scans are empty");
    STRIDE_THROW_INPUT("no point to map: the ceiling filter drops all "
                       << total
                       << " points (is the sensor origin right? the filter can be switched off)");
  }
  const double res = options.resolution;
  const double rows = std::floor((hi_x - lo_x) / res) + 1,
               cols = std::floor((hi_y - lo_y) / res) + 1;
  if (rows * cols > static_cast<double>(options.max_cells) || rows > kMaxSide || cols > kMaxSide)
    STRIDE_THROW_INPUT("the points span " << (hi_x - lo_x) << " x " << (hi_y - lo_y) << " m: at "
                                          << res << " m that is " << rows << " x " << cols
                                          << " cells, more than max_cells (" << options.max_cells
                                          << ") or " << kMaxSide
                                          << " a side; use a coarser resolution or crop the cloud");
  MapGeometry g;
  g.rows = static_cast<int>(rows);
  g.cols = static_cast<int>(cols);
  g.resolution = res;
  g.origin = {lo_x + 0.5 * res, lo_y + 0.5 * res};
  return g;
}

}  // namespace

MapGeometry BoundingGeometry(const std::vector<ScanView>& scans,
                             const CloudMapperOptions& options) {
  options.Validate();
  CheckScans(scans);
  return Bounding(scans, options);
}

terrain::HeightMap MapPointClouds(const std::vector<ScanView>& scans,
                                  const CloudMapperOptions& options,
                                  const std::optional<MapGeometry>& geometry,
                                  CloudMapStats* stats_out) {
  options.Validate();
  CheckScans(scans);
  const bool bounded = !geometry.has_value();
  const MapGeometry geo = bounded ? Bounding(scans, options) : *geometry;
  CheckGeometry(geo, options);

  terrain::HeightMap map(geo.rows, geo.cols, geo.resolution, geo.origin, kNaN);
  const Grid grid{geo.rows, geo.cols, geo.origin.x(), geo.origin.y(), 1.0 / geo.resolution};
  const std::size_t cells = static_cast<std::size_t>(geo.rows) * geo.cols;
  CloudMapStats stats;

  // Rays first: the overhang rule needs every bound before it can judge a point.
  // Bounds start at +infinity (one comparison per cell crossed) and become
  // NaN where no ray crossed. Which sensor height set a bound matters only
  // when the scans' origins differ in height.
  const bool rays = options.virtual_surfaces.enabled || options.overhang.enabled;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  bool one_height = true;
  for (const ScanView& scan : scans) one_height &= scan.origin.z() == scans.front().origin.z();
  std::vector<float> upper(rays ? cells : 0, kInf);
  std::vector<float> setter_z(rays && !one_height ? cells : 0, kNaN);
  for (const ScanView& scan : scans) {
    stats.points += scan.cloud.size();
    if (!rays) continue;
    const double ua = grid.U(scan.origin.x()), va = grid.V(scan.origin.y()), za = scan.origin.z();
    const float sensor_z = static_cast<float>(za);
    for (const Eigen::Vector3f& p : scan.cloud.points) {
      if (one_height)
        CastRay<false>(grid, ua, va, za, grid.U(p.x()), grid.V(p.y()), p.z(), sensor_z,
                       upper.data(), nullptr);
      else
        CastRay<true>(grid, ua, va, za, grid.U(p.x()), grid.V(p.y()), p.z(), sensor_z, upper.data(),
                      setter_z.data());
    }
    stats.rays += scan.cloud.size();
  }
  for (float& u : upper)
    if (u == kInf) u = kNaN;
  const float single_z = scans.empty() ? kNaN : static_cast<float>(scans.front().origin.z());

  // Then the points, in one pass. The variance is accumulated about a
  // reference height per cell (its first point's), so that the sums of z and
  // z^2 do not cancel: z is metres from that point, not from the map's zero.
  float* top = map.elevation().data();
  float* count = map.AddLayer(kCountLayer, 0.0f).data();
  float* reference = map.AddLayer(kVarianceLayer, kNaN).data();  // the variance at the end
  std::vector<double> sum(cells, 0.0), sum_squares(cells, 0.0);
  // The lowest point each cell lost to either filter: the underside of what
  // hangs over it (the `ceiling` layer).
  std::vector<float> lowest_dropped(options.ceiling_layer ? cells : 0, kInf);
  for (const ScanView& scan : scans) {
    for (const Eigen::Vector3f& p : scan.cloud.points) {
      const bool above_ceiling = AboveCeiling(options, scan.origin, p);
      std::int64_t i = FloorToInt(grid.U(p.x())), j = FloorToInt(grid.V(p.y()));
      if (bounded) {
        // Every point the filter keeps is inside by construction; rounding at
        // the border may put it a cell out (and a filtered one further).
        if (above_ceiling && (i < 0 || i >= geo.rows || j < 0 || j >= geo.cols)) {
          ++stats.ceiling_filtered;
          continue;
        }
        i = std::clamp<std::int64_t>(i, 0, geo.rows - 1);
        j = std::clamp<std::int64_t>(j, 0, geo.cols - 1);
      } else if (i < 0 || i >= geo.rows || j < 0 || j >= geo.cols) {
        ++(above_ceiling ? stats.ceiling_filtered : stats.outside_map);
        continue;
      }
      const std::size_t c = static_cast<std::size_t>(i) * geo.cols + j;
      if (above_ceiling) {
        ++stats.ceiling_filtered;
        if (options.ceiling_layer) lowest_dropped[c] = std::min(lowest_dropped[c], p.z());
        continue;
      }
      if (options.overhang.enabled && p.z() > upper[c] + options.overhang.tolerance) {
        ++stats.overhang_dropped;  // NaN bound: the comparison is false, the point is kept
        if (options.ceiling_layer) lowest_dropped[c] = std::min(lowest_dropped[c], p.z());
        continue;
      }
      ++stats.kept;
      if (count[c] == 0.0f) top[c] = reference[c] = p.z();
      top[c] = std::max(top[c], p.z());
      const double d = double{p.z()} - reference[c];
      sum[c] += d;
      sum_squares[c] += d * d;
      count[c] += 1.0f;  // exact: a float counts to 2^24, more points than a cell gets
    }
  }

  float* observed = map.AddLayer(kObservedLayer, 0.0f).data();
  for (std::size_t c = 0; c < cells; ++c) {
    if (count[c] == 0.0f) continue;  // elevation and variance stay NaN
    observed[c] = 1.0f;
    const double n = count[c], mean = sum[c] / n;
    reference[c] = static_cast<float>(std::max(sum_squares[c] / n - mean * mean, 0.0));
    ++stats.observed_cells;
  }
  if (options.ceiling_layer) {
    // Only above the cell's ground: a dropped point at or below the kept top
    // (a wall's face cut by the filter) hangs over nothing.
    float* ceiling = map.AddLayer(kCeilingLayer, kNaN).data();
    for (std::size_t c = 0; c < cells; ++c)
      if (lowest_dropped[c] != kInf && !(lowest_dropped[c] <= top[c])) {
        ceiling[c] = lowest_dropped[c];
        ++stats.ceiling_cells;
      }
  }
  if (options.virtual_surfaces.enabled) {
    terrain::HeightMap::Layer& bound = map.AddLayer(kUpperBoundLayer, kNaN);
    terrain::HeightMap::Layer& virtual_surface = map.AddLayer(kVirtualSurfaceLayer, kNaN);
    for (std::size_t c = 0; c < cells; ++c) {
      if (std::isnan(upper[c])) continue;
      bound.data()[c] = upper[c];
      ++stats.bounded_cells;
      if (count[c] == 0.0f && upper[c] > (one_height ? single_z : setter_z[c])) {
        virtual_surface.data()[c] = upper[c];
        ++stats.virtual_cells;
      }
    }
  }
  if (stats_out) *stats_out = stats;
  return map;
}

}  // namespace stride::mapping
