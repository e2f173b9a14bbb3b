#include "stride/mapping/raycast.h"

#include <algorithm>
#include <cmath>

#include "stride/core/error.h"

namespace stride::mapping {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Longest ray: a finite cap keeps z(t) finite for vertical rays, which no
// box clip bounds.
constexpr double kMaxRange = 1e6;

// A ray in grid coordinates: u = (x - origin.x) / resolution (+ a shift),
// v likewise, z in m; t is m along the unit direction.
struct Line {
  double u0, v0, z0;
  double du, dv, dz;
  double inv_du, inv_dv;  // 1/du, 1/dv; +-inf when 0
  double U(double t) const { return u0 + du * t; }
  double V(double t) const { return v0 + dv * t; }
  double Z(double t) const { return z0 + dz * t; }
};

Line Shifted(const Line& l, double shift) {
  Line s = l;
  s.u0 += shift;
  s.v0 += shift;
  return s;
}

// Clips [*t0, *t1] to the part of the line over the box [0, nu] x [0, nv].
bool ClipToBox(const Line& l, int nu, int nv, double* t0, double* t1) {
  auto clip = [&](double p0, double d, double inv, double n) {
    if (d == 0.0) return p0 >= 0.0 && p0 <= n;
    double a = (0.0 - p0) * inv, b = (n - p0) * inv;
    if (a > b) std::swap(a, b);
    *t0 = std::max(*t0, a);
    *t1 = std::min(*t1, b);
    return true;
  };
  if (!clip(l.u0, l.du, l.inv_du, nu) || !clip(l.v0, l.dv, l.inv_dv, nv)) return false;
  return *t0 <= *t1;
}

// First t in [ta, tb] where the line is in the ground solid over quad (i, j)
// (corners (i, j), (i+1, j), (i, j+1), (i+1, j+1)); +inf if none. The
// segment must lie over the quad. On each triangle the surface is a plane,
// so the height above it is linear in t: its sign at the two ends of the
// part of the segment over one triangle decides, and the crossing is exact.
double GroundQuadHit(const float* elevation, int cols, int i, int j, const Line& l, double ta,
                     double tb) {
  const float* r0 = elevation + static_cast<std::ptrdiff_t>(i) * cols + j;
  const float* r1 = r0 + cols;
  const double h00 = r0[0], h01 = r0[1], h10 = r1[0], h11 = r1[1];
  if (std::isnan(h00 + h01 + h10 + h11)) return kInf;
  const double a0 = l.u0 - i, b0 = l.v0 - j;  // local coordinates at t = 0
  // Lower triangle (a >= b): corners (i,j), (i+1,j), (i+1,j+1);
  // upper (a < b): (i,j), (i+1,j+1), (i,j+1). Each surface as h00 + ka a + kb b.
  const double g0 = a0 - b0, dg = l.du - l.dv;
  double split = kInf;
  if (dg != 0.0) {
    const double ts = -g0 / dg;
    if (ts > ta && ts < tb) split = ts;
  }
  double p = ta;
  for (int piece = 0; piece < 2; ++piece) {
    const double q = piece == 0 ? std::min(split, tb) : tb;
    const bool lower = g0 + dg * (0.5 * (p + q)) >= 0.0;
    const double ka = lower ? h10 - h00 : h11 - h01;
    const double kb = lower ? h11 - h10 : h01 - h00;
    // f(t) = ray height - surface height, linear in t.
    const double f0 = l.z0 - (h00 + ka * a0 + kb * b0);
    const double f1 = l.dz - (ka * l.du + kb * l.dv);
    const double fp = f0 + f1 * p;
    if (fp <= 0.0) return p;
    const double fq = f0 + f1 * q;
    if (fq <= 0.0) return p + (q - p) * (fp / (fp - fq));
    if (q >= tb) break;
    p = q;
  }
  return kInf;
}

// First t in [ta, tb] where the line is at or above a ceiling underside c; +inf if none.
double CeilingCellHit(float c, const Line& l, double ta, double tb) {
  if (std::isnan(c)) return kInf;
  if (l.Z(ta) >= c) return ta;
  if (l.dz <= 0.0 || l.Z(tb) < c) return kInf;
  return std::clamp((c - l.z0) / l.dz, ta, tb);
}

// Max (ground) or min (ceiling) pyramid over a rows x cols base.
Raycaster::Pyramid BuildPyramid(std::vector<float> base, int rows, int cols, bool take_max) {
  Raycaster::Pyramid p;
  p.levels.push_back(std::move(base));
  p.rows.push_back(rows);
  p.cols.push_back(cols);
  while (p.rows.back() > 1 || p.cols.back() > 1) {
    const int r = p.rows.back(), c = p.cols.back();
    const int nr = (r + 1) / 2, nc = (c + 1) / 2;
    const std::vector<float>& fine = p.levels.back();
    std::vector<float> coarse(static_cast<std::size_t>(nr) * nc);
    for (int I = 0; I < nr; ++I)
      for (int J = 0; J < nc; ++J) {
        float v = take_max ? -std::numeric_limits<float>::infinity()
                           : std::numeric_limits<float>::infinity();
        for (int di = 0; di < 2; ++di)
          for (int dj = 0; dj < 2; ++dj) {
            const int i = 2 * I + di, j = 2 * J + dj;
            if (i >= r || j >= c) continue;
            const float f = fine[static_cast<std::size_t>(i) * c + j];
            v = take_max ? std::max(v, f) : std::min(v, f);
          }
        coarse[static_cast<std::size_t>(I) * nc + J] = v;
      }
    p.levels.push_back(std::move(coarse));
    p.rows.push_back(nr);
    p.cols.push_back(nc);
  }
  return p;
}

// Exit time of cell c (of side `size` in grid units) along one axis.
inline double ExitTime(int c, double size, double p0, double d, double inv) {
  if (d > 0.0) return ((c + 1) * size - p0) * inv;
  if (d < 0.0) return (c * size - p0) * inv;
  return kInf;
}

// Hierarchical walk over a pyramid (Tevs et al., "Maximum Mipmaps for Fast,
// Accurate, and Scalable Dynamic Height Field Rendering", 2008): at each
// level, a block the segment passes wholly above (ground) or below (ceiling)
// is skipped; otherwise the walk descends, and in a level-0 cell `leaf`
// does the exact test. After each step into a new parent block it climbs
// one level. Children are chosen by comparing t with the time the ray
// crosses the block's middle, computed with the same expression as exit
// times, so the walk never steps back into a cell it has left.
template <bool kCeiling, class Leaf>
double Walk(const Raycaster::Pyramid& pyramid, const Line& l, double t0, double t1,
            const Leaf& leaf) {
  const int top = static_cast<int>(pyramid.levels.size()) - 1;
  const int su = l.du > 0.0 ? 1 : -1, sv = l.dv > 0.0 ? 1 : -1;
  int level = top, ci = 0, cj = 0;
  double t = t0;
  // Each step moves forward by one cell of some level: a generous bound
  // guards the loop against any rounding surprise.
  long budget = 8L * (pyramid.rows[0] + pyramid.cols[0] + 4) * (top + 1);
  while (budget-- > 0) {
    const double size = static_cast<double>(1 << level);
    const double tu = ExitTime(ci, size, l.u0, l.du, l.inv_du);
    const double tv = ExitTime(cj, size, l.v0, l.dv, l.inv_dv);
    const double te = std::max(t, std::min(tu, tv));
    const double tb = std::min(te, t1);
    const float value =
        pyramid.levels[level][static_cast<std::size_t>(ci) * pyramid.cols[level] + cj];
    const double za = l.Z(t), zb = l.Z(tb);
    const bool skip = kCeiling ? std::max(za, zb) < value : std::min(za, zb) > value;
    if (!skip) {
      if (level > 0) {
        --level;
        const double half = static_cast<double>(1 << level);
        int ni = 2 * ci, nj = 2 * cj;
        // The ray is in the second child along an axis once it has crossed the middle.
        if (l.du > 0.0   ? t >= ExitTime(ni, half, l.u0, l.du, l.inv_du)
            : l.du < 0.0 ? t < ExitTime(ni + 1, half, l.u0, l.du, l.inv_du)
                         : l.u0 >= (ni + 1) * half)
          ++ni;
        if (l.dv > 0.0   ? t >= ExitTime(nj, half, l.v0, l.dv, l.inv_dv)
            : l.dv < 0.0 ? t < ExitTime(nj + 1, half, l.v0, l.dv, l.inv_dv)
                         : l.v0 >= (nj + 1) * half)
          ++nj;
        ci = std::min(ni, pyramid.rows[level] - 1);
        cj = std::min(nj, pyramid.cols[level] - 1);
        continue;
      }
      const double hit = leaf(ci, cj, t, tb);
      if (hit <= t1) return hit;
    }
    if (te >= t1) return kInf;
    const int pi = ci >> 1, pj = cj >> 1;
    if (tu <= tv)
      ci += su;
    else
      cj += sv;
    if (ci < 0 || cj < 0 || ci >= pyramid.rows[level] || cj >= pyramid.cols[level]) return kInf;
    t = te;
    if (level < top && ((ci >> 1) != pi || (cj >> 1) != pj)) {
      ++level;
      ci >>= 1;
      cj >>= 1;
    }
  }
  STRIDE_DCHECK(false);
  return kInf;
}

// Amanatides & Woo, "A Fast Voxel Traversal Algorithm for Ray Tracing"
// (1987), in 2-D: every cell of an nu x nv grid the segment crosses, in order.
template <class Leaf>
double PlainDda(int nu, int nv, const Line& l, double t0, double t1, const Leaf& leaf) {
  int i = std::clamp(static_cast<int>(std::floor(l.U(t0))), 0, nu - 1);
  int j = std::clamp(static_cast<int>(std::floor(l.V(t0))), 0, nv - 1);
  const int su = l.du > 0.0 ? 1 : -1, sv = l.dv > 0.0 ? 1 : -1;
  double tmax_u = ExitTime(i, 1.0, l.u0, l.du, l.inv_du);
  double tmax_v = ExitTime(j, 1.0, l.v0, l.dv, l.inv_dv);
  const double delta_u = std::abs(l.inv_du), delta_v = std::abs(l.inv_dv);
  double t = t0;
  for (;;) {
    const double te = std::max(t, std::min(tmax_u, tmax_v));
    const double hit = leaf(i, j, t, std::min(te, t1));
    if (hit <= t1) return hit;
    if (te >= t1) return kInf;
    if (tmax_u <= tmax_v) {
      i += su;
      tmax_u += delta_u;
    } else {
      j += sv;
      tmax_v += delta_v;
    }
    if (i < 0 || j < 0 || i >= nu || j >= nv) return kInf;
    t = te;
  }
}

}  // namespace

const char* HitKindName(HitKind kind) {
  switch (kind) {
    case HitKind::kGround:
      return "ground";
    case HitKind::kCeiling:
      return "ceiling";
    case HitKind::kMiss:
      break;
  }
  return "miss";
}

struct Raycaster::GridRay {
  Eigen::Vector3d origin, direction;  // map frame; direction unit
  double max_range;
  Line line;  // u = (x - origin.x) / resolution: quad (i, j) spans [i, i+1] x [j, j+1]
};

Raycaster::Raycaster(const terrain::HeightMap& map)
    : rows_(map.rows()), cols_(map.cols()), resolution_(map.resolution()), origin_(map.origin()) {
  const auto& e = map.elevation();
  elevation_.assign(e.data(), e.data() + e.size());
  // Ground: one value per quad, the max of its four corners (the triangles
  // lie below it), -inf where a corner is unknown (no ground there).
  const int qr = std::max(rows_ - 1, 1), qc = std::max(cols_ - 1, 1);
  std::vector<float> quads(static_cast<std::size_t>(qr) * qc,
                           -std::numeric_limits<float>::infinity());
  for (int i = 0; i + 1 < rows_; ++i)
    for (int j = 0; j + 1 < cols_; ++j) {
      const float a = e(i, j), b = e(i + 1, j), c = e(i, j + 1), d = e(i + 1, j + 1);
      if (std::isnan(a) || std::isnan(b) || std::isnan(c) || std::isnan(d)) continue;
      quads[static_cast<std::size_t>(i) * qc + j] = std::max(std::max(a, b), std::max(c, d));
    }
  ground_ = BuildPyramid(std::move(quads), qr, qc, true);
  has_ceiling_ = map.HasLayer(kCeilingLayer);
  if (has_ceiling_) {
    const auto& c = map.layer(kCeilingLayer);
    ceiling_.assign(c.data(), c.data() + c.size());
    std::vector<float> cells(ceiling_.size());
    for (std::size_t k = 0; k < cells.size(); ++k)
      cells[k] = std::isnan(ceiling_[k]) ? std::numeric_limits<float>::infinity() : ceiling_[k];
    ceiling_pyramid_ = BuildPyramid(std::move(cells), rows_, cols_, false);
  }
}

bool Raycaster::Setup(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                      double max_range, GridRay* ray) const noexcept {
  const double n = direction.norm();
  if (!(n > 0.0) || !std::isfinite(n) || !origin.allFinite() || !(max_range >= 0.0)) return false;
  ray->origin = origin;
  ray->direction = direction / n;
  ray->max_range = std::min(max_range, kMaxRange);
  Line& l = ray->line;
  l.u0 = (origin.x() - origin_.x()) / resolution_;
  l.v0 = (origin.y() - origin_.y()) / resolution_;
  l.z0 = origin.z();
  l.du = ray->direction.x() / resolution_;
  l.dv = ray->direction.y() / resolution_;
  l.dz = ray->direction.z();
  l.inv_du = 1.0 / l.du;  // +-inf for 0: ExitTime and the clip never use it then
  l.inv_dv = 1.0 / l.dv;
  return true;
}

RayHit Raycaster::Finish(const GridRay& ray, double ground_t, double ceiling_t) const noexcept {
  RayHit hit;
  if (ground_t <= ceiling_t && ground_t <= ray.max_range) {
    hit.kind = HitKind::kGround;
    hit.distance = ground_t;
  } else if (ceiling_t <= ray.max_range) {
    hit.kind = HitKind::kCeiling;
    hit.distance = ceiling_t;
  } else {
    return hit;
  }
  hit.point = ray.origin + hit.distance * ray.direction;
  return hit;
}

RayHit Raycaster::Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                       double max_range) const noexcept {
  GridRay ray;
  if (!Setup(origin, direction, max_range, &ray)) return {};
  const Line& l = ray.line;
  double ground_t = kInf;
  double t0 = 0.0, t1 = ray.max_range;
  if (rows_ > 1 && cols_ > 1 && ClipToBox(l, rows_ - 1, cols_ - 1, &t0, &t1)) {
    ground_t = Walk<false>(ground_, l, t0, t1, [&](int i, int j, double ta, double tb) {
      return GroundQuadHit(elevation_.data(), cols_, i, j, l, ta, tb);
    });
  }
  double ceiling_t = kInf;
  if (has_ceiling_) {
    // Cell squares: cell i spans [i - 1/2, i + 1/2] in u, so shift by half a cell.
    const Line c = Shifted(l, 0.5);
    t0 = 0.0;
    t1 = std::min(ray.max_range, ground_t);  // only a nearer ceiling matters
    if (ClipToBox(c, rows_, cols_, &t0, &t1))
      ceiling_t = Walk<true>(ceiling_pyramid_, c, t0, t1, [&](int i, int j, double ta, double tb) {
        return CeilingCellHit(ceiling_[static_cast<std::size_t>(i) * cols_ + j], c, ta, tb);
      });
  }
  return Finish(ray, ground_t, ceiling_t);
}

RayHit Raycaster::CastPlainDda(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                               double max_range) const noexcept {
  GridRay ray;
  if (!Setup(origin, direction, max_range, &ray)) return {};
  const Line& l = ray.line;
  double ground_t = kInf;
  double t0 = 0.0, t1 = ray.max_range;
  if (rows_ > 1 && cols_ > 1 && ClipToBox(l, rows_ - 1, cols_ - 1, &t0, &t1)) {
    ground_t = PlainDda(rows_ - 1, cols_ - 1, l, t0, t1, [&](int i, int j, double ta, double tb) {
      return GroundQuadHit(elevation_.data(), cols_, i, j, l, ta, tb);
    });
  }
  double ceiling_t = kInf;
  if (has_ceiling_) {
    const Line c = Shifted(l, 0.5);
    t0 = 0.0;
    t1 = ray.max_range;
    if (ClipToBox(c, rows_, cols_, &t0, &t1))
      ceiling_t = PlainDda(rows_, cols_, c, t0, t1, [&](int i, int j, double ta, double tb) {
        return CeilingCellHit(ceiling_[static_cast<std::size_t>(i) * cols_ + j], c, ta, tb);
      });
  }
  return Finish(ray, ground_t, ceiling_t);
}

double Raycaster::GroundHeight(const Eigen::Vector2d& xy) const noexcept {
  const double u = (xy.x() - origin_.x()) / resolution_, v = (xy.y() - origin_.y()) / resolution_;
  if (rows_ < 2 || cols_ < 2 || !(u >= 0.0 && u <= rows_ - 1 && v >= 0.0 && v <= cols_ - 1))
    return std::numeric_limits<double>::quiet_NaN();
  const int i = std::min(static_cast<int>(u), rows_ - 2),
            j = std::min(static_cast<int>(v), cols_ - 2);
  const double a = u - i, b = v - j;
  const float* r0 = elevation_.data() + static_cast<std::ptrdiff_t>(i) * cols_ + j;
  const float* r1 = r0 + cols_;
  const double h00 = r0[0], h01 = r0[1], h10 = r1[0], h11 = r1[1];
  if (std::isnan(h00 + h01 + h10 + h11)) return std::numeric_limits<double>::quiet_NaN();
  return a >= b ? h00 + a * (h10 - h00) + b * (h11 - h10) : h00 + a * (h11 - h01) + b * (h01 - h00);
}

double Raycaster::CeilingHeight(const Eigen::Vector2d& xy) const noexcept {
  if (!has_ceiling_) return std::numeric_limits<double>::quiet_NaN();
  const double u = (xy.x() - origin_.x()) / resolution_ + 0.5,
               v = (xy.y() - origin_.y()) / resolution_ + 0.5;
  if (!(u >= 0.0 && u <= rows_ && v >= 0.0 && v <= cols_))
    return std::numeric_limits<double>::quiet_NaN();
  const int i = std::min(static_cast<int>(u), rows_ - 1),
            j = std::min(static_cast<int>(v), cols_ - 1);
  return ceiling_[static_cast<std::size_t>(i) * cols_ + j];
}

bool Raycaster::InsideSolid(const Eigen::Vector3d& p) const noexcept {
  const Eigen::Vector2d xy = p.head<2>();
  return p.z() <= GroundHeight(xy) || p.z() >= CeilingHeight(xy);
}

}  // namespace stride::mapping
