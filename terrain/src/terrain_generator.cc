#include "stride/terrain/terrain_generator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/core/random.h"

namespace stride::terrain {
namespace {

struct TypeName {
  TerrainType type;
  const char* name;
};
constexpr TypeName kTypeNames[] = {
    {TerrainType::kFlat, "flat"},
    {TerrainType::kSlope, "slope"},
    {TerrainType::kRough, "rough"},
    {TerrainType::kSteps, "steps"},
    {TerrainType::kStairs, "stairs"},
    {TerrainType::kObstacles, "obstacles"},
    {TerrainType::kRails, "rails"},
    {TerrainType::kGaps, "gaps"},
    {TerrainType::kPits, "pits"},
    {TerrainType::kWalls, "walls"},
    {TerrainType::kSteppingStones, "stepping_stones"},
    {TerrainType::kMixed, "mixed"},
    {TerrainType::kOverhangs, "overhangs"},
};

using Layer = HeightMap::Layer;

// The canvas every generator draws on: cell-centre coordinates in the map
// frame (centred on 0), the elevation to add to, the `forbidden` mask, and the
// `ceiling` (empty unless a generator draws overhangs).
struct Canvas {
  Canvas(int rows, int cols, double resolution)
      : rows(rows),
        cols(cols),
        resolution(resolution),
        height(Layer::Zero(rows, cols)),
        forbidden(Layer::Zero(rows, cols)) {
    x0 = -(rows - 1) * resolution / 2.0;
    y0 = -(cols - 1) * resolution / 2.0;
  }
  double X(int i) const { return x0 + i * resolution; }
  double Y(int j) const { return y0 + j * resolution; }
  double HalfX() const { return rows * resolution / 2.0; }
  double HalfY() const { return cols * resolution / 2.0; }

  // Calls f(i, j, x, y) for every cell.
  template <typename F>
  void ForEach(F&& f) {
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) f(i, j, X(i), Y(j));
  }

  // Calls f(i, j, u, v) for the cells inside the rectangle centred at (cx, cy)
  // with half sides (hu, hv) along the axes rotated by yaw; (u, v) are the
  // cell's coordinates in the rectangle's frame.
  template <typename F>
  void ForEachInRect(double cx, double cy, double yaw, double hu, double hv, F&& f) {
    const double c = std::cos(yaw), s = std::sin(yaw);
    const double ex = std::abs(c) * hu + std::abs(s) * hv;
    const double ey = std::abs(s) * hu + std::abs(c) * hv;
    const int i0 = std::max(0, static_cast<int>(std::floor((cx - ex - x0) / resolution)));
    const int i1 = std::min(rows - 1, static_cast<int>(std::ceil((cx + ex - x0) / resolution)));
    const int j0 = std::max(0, static_cast<int>(std::floor((cy - ey - y0) / resolution)));
    const int j1 = std::min(cols - 1, static_cast<int>(std::ceil((cy + ey - y0) / resolution)));
    for (int i = i0; i <= i1; ++i) {
      for (int j = j0; j <= j1; ++j) {
        const double dx = X(i) - cx, dy = Y(j) - cy;
        const double u = c * dx + s * dy, v = -s * dx + c * dy;
        if (std::abs(u) <= hu && std::abs(v) <= hv) f(i, j, u, v);
      }
    }
  }

  int rows, cols;
  double resolution;
  double x0{0}, y0{0};
  Layer height;
  Layer forbidden;
  Layer ceiling;
};

double RandomYaw(RandomStream& rng) { return rng.Uniform(-std::numbers::pi, std::numbers::pi); }

// --- Fractal value noise -----------------------------------------------------

double LatticeValue(std::uint64_t key, int octave, std::int64_t ix, std::int64_t iy) {
  std::uint64_t h = MixSeed(key ^ MixSeed(static_cast<std::uint64_t>(octave) + 0x1234));
  h = MixSeed(h ^ static_cast<std::uint64_t>(ix));
  h = MixSeed(h ^ (static_cast<std::uint64_t>(iy) * 0x9e3779b97f4a7c15ULL));
  return static_cast<double>(h >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1)
}

double Fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

// Unit-RMS, zero-mean fractal noise over the canvas.
Layer FractalNoise(const Canvas& canvas, const TerrainOptions::Rough& o, RandomStream& rng) {
  const std::uint64_t key = rng.NextU64();
  const double yaw = RandomYaw(rng);  // rotate the lattice: no axis-aligned ridges
  const double c = std::cos(yaw), s = std::sin(yaw);
  Layer noise = Layer::Zero(canvas.rows, canvas.cols);
  double amplitude = 1.0, wavelength = o.wavelength;
  for (int octave = 0; octave < o.octaves; ++octave) {
    for (int i = 0; i < canvas.rows; ++i) {
      for (int j = 0; j < canvas.cols; ++j) {
        const double x = canvas.X(i), y = canvas.Y(j);
        const double u = (c * x + s * y) / wavelength + 1000.0;
        const double v = (-s * x + c * y) / wavelength + 1000.0;
        const double fu = std::floor(u), fv = std::floor(v);
        const auto iu = static_cast<std::int64_t>(fu), iv = static_cast<std::int64_t>(fv);
        const double a = Fade(u - fu), b = Fade(v - fv);
        const double v00 = LatticeValue(key, octave, iu, iv);
        const double v10 = LatticeValue(key, octave, iu + 1, iv);
        const double v01 = LatticeValue(key, octave, iu, iv + 1);
        const double v11 = LatticeValue(key, octave, iu + 1, iv + 1);
        const double value = (1 - a) * ((1 - b) * v00 + b * v01) + a * ((1 - b) * v10 + b * v11);
        noise(i, j) += static_cast<float>(amplitude * value);
      }
    }
    amplitude *= o.persistence;
    wavelength /= 2.0;
  }
  const double mean = noise.cast<double>().mean();
  noise.array() -= static_cast<float>(mean);
  const double rms = std::sqrt(noise.cast<double>().array().square().mean());
  if (rms > 0) noise /= static_cast<float>(rms);
  return noise;
}

// --- One generator per type ----------------------------------------------------
// Each adds its relief to canvas.height (and marks canvas.forbidden). Layout
// draws never depend on d.

void DrawSlope(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const bool pyramid = rng.Uniform() < o.slope.pyramid_probability;
  const double sign = rng.Sign();
  const double yaw = RandomYaw(rng);
  const double cx = rng.Uniform(-1.0, 1.0), cy = rng.Uniform(-1.0, 1.0);
  const double g = o.slope.gradient.At(d);
  const double c = std::cos(yaw), s = std::sin(yaw), half = o.slope.platform / 2.0;
  cv.ForEach([&](int i, int j, double x, double y) {
    const double u = c * (x - cx) + s * (y - cy), v = -s * (x - cx) + c * (y - cy);
    const double h = pyramid ? g * (half - std::max({std::abs(u), std::abs(v), half})) : g * u;
    cv.height(i, j) += static_cast<float>(sign * h);
  });
}

void DrawRough(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv, double scale) {
  const Layer noise = FractalNoise(cv, o.rough, rng);
  cv.height += noise * static_cast<float>(scale * o.rough.rms.At(d));
}

void DrawSteps(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double sign = rng.Sign();
  const double yaw = RandomYaw(rng);
  const double offset = rng.Uniform(-1.5, 1.5);
  const double h = sign * o.steps.height.At(d);
  const double c = std::cos(yaw), s = std::sin(yaw);
  cv.ForEach([&](int i, int j, double x, double y) {
    if (c * x + s * y > offset) cv.height(i, j) += static_cast<float>(h);
  });
}

void DrawStairs(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  // A square "pyramid" of flights around a central landing, rotated: walking
  // out from the landing goes down (sign +1) or up (sign -1) every flight.
  const double sign = rng.Sign();
  const double yaw = RandomYaw(rng);
  const double cx = rng.Uniform(-1.0, 1.0), cy = rng.Uniform(-1.0, 1.0);
  const double rise = o.stairs.step_height.At(d), tread = o.stairs.tread.At(d);
  const double half = o.stairs.platform / 2.0;
  const double c = std::cos(yaw), s = std::sin(yaw);
  cv.ForEach([&](int i, int j, double x, double y) {
    const double u = c * (x - cx) + s * (y - cy), v = -s * (x - cx) + c * (y - cy);
    const double r = std::max(std::abs(u), std::abs(v));
    int k = r <= half ? 0 : static_cast<int>(std::floor((r - half) / tread)) + 1;
    k = std::min(k, o.stairs.max_steps);
    cv.height(i, j) -= static_cast<float>(sign * rise * k);
  });
}

void DrawObstacles(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double top = o.obstacles.height.At(d);
  Layer relief = Layer::Zero(cv.rows, cv.cols);
  for (int k = 0; k < o.obstacles.count; ++k) {
    const double cx = rng.Uniform(-cv.HalfX(), cv.HalfX());
    const double cy = rng.Uniform(-cv.HalfY(), cv.HalfY());
    const double su = rng.Uniform(o.obstacles.size[0], o.obstacles.size[1]);
    const double sv = rng.Uniform(o.obstacles.size[0], o.obstacles.size[1]);
    const double yaw = RandomYaw(rng);
    const double fraction = rng.Uniform(0.5, 1.0);
    const bool sunk = rng.Uniform() < o.obstacles.negative_probability;
    const float h = static_cast<float>((sunk ? -1.0 : 1.0) * fraction * top);
    cv.ForEachInRect(cx, cy, yaw, su / 2, sv / 2, [&](int i, int j, double, double) {
      // Overlapping boxes: the largest magnitude wins (no stacking).
      if (std::abs(h) > std::abs(relief(i, j))) relief(i, j) = h;
    });
  }
  cv.height += relief;
}

void DrawRails(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double h = o.rails.height.At(d), half_width = o.rails.width / 2.0;
  Layer relief = Layer::Zero(cv.rows, cv.cols);
  for (int t = 0; t < o.rails.tracks; ++t) {
    const double yaw = RandomYaw(rng);
    const double offset = rng.Uniform(-2.5, 2.5);
    const double gauge = rng.Uniform(o.rails.gauge[0], o.rails.gauge[1]);
    const double c = std::cos(yaw), s = std::sin(yaw);
    cv.ForEach([&](int i, int j, double x, double y) {
      const double v = -s * x + c * y - offset;
      if (std::abs(v - gauge / 2) <= half_width || std::abs(v + gauge / 2) <= half_width)
        relief(i, j) = static_cast<float>(h);
    });
  }
  cv.height += relief;
}

void DrawGaps(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double yaw = RandomYaw(rng);
  const double start = rng.Uniform(-1.0, 1.0);
  std::vector<double> centres{0.0};
  for (int k = 1; k < o.gaps.count; ++k)
    centres.push_back(centres.back() + rng.Uniform(o.gaps.spacing[0], o.gaps.spacing[1]));
  const double shift = start - centres.back() / 2.0;
  const double half = o.gaps.width.At(d) / 2.0;
  const double c = std::cos(yaw), s = std::sin(yaw);
  cv.ForEach([&](int i, int j, double x, double y) {
    const double u = c * x + s * y - shift;
    for (double centre : centres) {
      if (std::abs(u - centre) <= half) {
        cv.height(i, j) -= static_cast<float>(o.gaps.depth);
        if (o.gaps.depth > o.steppable.deep_depth) cv.forbidden(i, j) = 1;
        break;
      }
    }
  });
}

void DrawPits(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double depth = o.pits.depth.At(d);
  Layer pit = Layer::Zero(cv.rows, cv.cols);
  for (int k = 0; k < o.pits.count; ++k) {
    const double cx = rng.Uniform(-cv.HalfX() + 0.5, cv.HalfX() - 0.5);
    const double cy = rng.Uniform(-cv.HalfY() + 0.5, cv.HalfY() - 0.5);
    const double su = rng.Uniform(o.pits.size[0], o.pits.size[1]);
    const double sv = rng.Uniform(o.pits.size[0], o.pits.size[1]);
    const double yaw = RandomYaw(rng);
    cv.ForEachInRect(cx, cy, yaw, su / 2, sv / 2,
                     [&](int i, int j, double, double) { pit(i, j) = 1; });
  }
  cv.height -= pit * static_cast<float>(depth);
  if (depth > o.steppable.deep_depth) cv.forbidden = cv.forbidden.cwiseMax(pit);
}

void DrawWalls(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  // Parallel walls across the map, each with one door that opens into a
  // short corridor (two side walls) as wide as the door.
  const double yaw = RandomYaw(rng);
  const double door = o.walls.door_width.At(d);
  const double t = o.walls.thickness / 2.0;
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double span = 2.0 * std::max(cv.HalfX(), cv.HalfY());
  Layer wall = Layer::Zero(cv.rows, cv.cols);
  for (int k = 0; k < o.walls.count; ++k) {
    const double along =
        (k - (o.walls.count - 1) / 2.0) * (span / (o.walls.count + 1)) + rng.Uniform(-0.3, 0.3);
    const double door_at = rng.Uniform(-2.0, 2.0);
    const double corridor = rng.Uniform(0.6, 1.2);  // length of the side walls
    cv.ForEach([&](int i, int j, double x, double y) {
      const double u = c * x + s * y - along, v = -s * x + c * y - door_at;
      const bool main_wall = std::abs(u) <= t && std::abs(v) > door / 2;
      const bool side_wall =
          std::abs(u) <= corridor / 2 && std::abs(std::abs(v) - door / 2 - t) <= t;
      if (main_wall || side_wall) wall(i, j) = 1;
    });
  }
  cv.height += wall * static_cast<float>(o.walls.height);
  cv.forbidden = cv.forbidden.cwiseMax(wall);
}

void DrawSteppingStones(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const double yaw = RandomYaw(rng);
  const double phase_u = rng.Uniform(), phase_v = rng.Uniform();
  const std::uint64_t key = rng.NextU64();
  const double size = o.stepping_stones.stone_size.At(d), gap = o.stepping_stones.gap.At(d);
  const double jitter = o.stepping_stones.height_jitter.At(d);
  const double pitch = size + gap;
  const double c = std::cos(yaw), s = std::sin(yaw);
  cv.ForEach([&](int i, int j, double x, double y) {
    const double u = (c * x + s * y) / pitch + phase_u, v = (-s * x + c * y) / pitch + phase_v;
    const double fu = std::floor(u), fv = std::floor(v);
    const double ru = (u - fu) * pitch, rv = (v - fv) * pitch;
    if (ru <= size && rv <= size) {
      const double unit =
          LatticeValue(key, 0, static_cast<std::int64_t>(fu), static_cast<std::int64_t>(fv));
      cv.height(i, j) += static_cast<float>(jitter * unit);
    } else {
      cv.height(i, j) -= static_cast<float>(o.stepping_stones.depth);
      if (o.stepping_stones.depth > o.steppable.deep_depth) cv.forbidden(i, j) = 1;
    }
  });
}

void Draw(TerrainType type, const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv);

void DrawMixed(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  // Rough ground at half the rough type's amplitude, plus a few distinct
  // feature types drawn on top of it.
  RandomStream base = rng.Fork(0);
  DrawRough(o, d, base, cv, 0.5);
  std::vector<TerrainType> pool = {
      TerrainType::kSlope, TerrainType::kSteps, TerrainType::kStairs, TerrainType::kObstacles,
      TerrainType::kRails, TerrainType::kGaps,  TerrainType::kPits,   TerrainType::kWalls};
  const int n = std::min<int>(o.mixed.components, static_cast<int>(pool.size()));
  for (int k = 0; k < n; ++k) {
    const auto pick =
        static_cast<std::size_t>(rng.UniformInt(k, static_cast<std::int64_t>(pool.size()) - 1));
    std::swap(pool[k], pool[pick]);
    RandomStream part = rng.Fork(static_cast<std::uint64_t>(k) + 1);
    Draw(pool[k], o, d, part, cv);
  }
}

// --- Overhangs -------------------------------------------------------------------
// Tunnels, slabs and ramps, one per strip across the map (all strips parallel,
// at a drawn yaw, in a drawn order), so that with the default counts no
// feature's walls stand under another's roof. Where they do (more features
// than fit), the wall wins: a cell whose ceiling is not above its ground
// loses the ceiling (it is solid from the ground up).

enum class OverhangKind { kTunnel, kSlab, kRamp };

// The highest ground cell among those `inside` picks in the rectangle, or NaN.
template <typename F>
double HighestGround(Canvas& cv, double cx, double cy, double yaw, double hu, double hv,
                     F&& inside) {
  double top = -std::numeric_limits<double>::infinity();
  cv.ForEachInRect(cx, cy, yaw, hu, hv, [&](int i, int j, double u, double v) {
    if (inside(u, v)) top = std::max(top, static_cast<double>(cv.height(i, j)));
  });
  return std::isfinite(top) ? top : std::numeric_limits<double>::quiet_NaN();
}

void DrawOverhangs(const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  const TerrainOptions::Overhangs& oh = o.overhangs;
  RandomStream base = rng.Fork(0);
  const Layer noise = FractalNoise(cv, o.rough, base);
  cv.height += noise * static_cast<float>(oh.ground_rms.At(d));

  std::vector<OverhangKind> kinds;
  kinds.insert(kinds.end(), oh.tunnels.count, OverhangKind::kTunnel);
  kinds.insert(kinds.end(), oh.slabs.count, OverhangKind::kSlab);
  kinds.insert(kinds.end(), oh.ramps.count, OverhangKind::kRamp);
  const int n = static_cast<int>(kinds.size());
  for (int k = 0; k + 1 < n; ++k)
    std::swap(kinds[k], kinds[static_cast<std::size_t>(rng.UniformInt(k, n - 1))]);
  const double yaw = RandomYaw(rng);
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double pitch = 2.0 * std::max(cv.HalfX(), cv.HalfY()) / std::max(n, 1);
  const double t = oh.wall_thickness;
  constexpr float kOpen = std::numeric_limits<float>::quiet_NaN();
  constexpr float kNoWall = -std::numeric_limits<float>::infinity();
  Layer ceiling = Layer::Constant(cv.rows, cv.cols, kOpen);
  Layer wall_top = Layer::Constant(cv.rows, cv.cols, kNoWall);
  const auto roof = [&](int i, int j, double underside) {
    const auto z = static_cast<float>(underside);
    if (std::isnan(ceiling(i, j)) || z < ceiling(i, j)) ceiling(i, j) = z;
  };
  const auto wall = [&](int i, int j, double underside) {
    wall_top(i, j) = std::max(wall_top(i, j), static_cast<float>(underside + oh.roof_thickness));
  };

  for (int k = 0; k < n; ++k) {
    // Layout draws, the same at every d: length, position along the strip,
    // and which side the slab juts out to or which end the ramp rises to.
    const double across = (k - (n - 1) / 2.0) * pitch;
    const auto& length = kinds[k] == OverhangKind::kTunnel ? oh.tunnels.length
                         : kinds[k] == OverhangKind::kSlab ? oh.slabs.length
                                                           : oh.ramps.length;
    const double hu = rng.Uniform(length[0], length[1]) / 2.0;
    const double along = rng.Uniform(-1.0, 1.0);
    const double side = rng.Sign();
    const double depth =
        kinds[k] == OverhangKind::kSlab ? rng.Uniform(oh.slabs.depth[0], oh.slabs.depth[1]) : 0.0;
    const double cx = c * along - s * across, cy = s * along + c * across;

    switch (kinds[k]) {
      case OverhangKind::kTunnel: {
        const double half = oh.tunnels.width.At(d) / 2.0;
        const auto passage = [&](double, double v) { return std::abs(v) <= half; };
        const double floor = HighestGround(cv, cx, cy, yaw, hu, half + t, passage);
        if (std::isnan(floor)) break;
        const double underside = floor + oh.tunnels.clearance.At(d);
        cv.ForEachInRect(cx, cy, yaw, hu, half + t, [&](int i, int j, double u, double v) {
          passage(u, v) ? roof(i, j, underside) : wall(i, j, underside);
        });
        break;
      }
      case OverhangKind::kSlab: {
        // The wall on one side of the strip, the ledge over the rest of it.
        const double hv = (t + depth) / 2.0;
        const auto ledge = [&](double, double v) { return side * v > t - hv; };
        const double floor = HighestGround(cv, cx, cy, yaw, hu, hv, ledge);
        if (std::isnan(floor)) break;
        const double underside = floor + oh.slabs.clearance.At(d);
        cv.ForEachInRect(cx, cy, yaw, hu, hv, [&](int i, int j, double u, double v) {
          ledge(u, v) ? roof(i, j, underside) : wall(i, j, underside);
        });
        break;
      }
      case OverhangKind::kRamp: {
        const double half = oh.ramps.width.At(d) / 2.0;
        const auto passage = [&](double, double v) { return std::abs(v) <= half; };
        const double floor = HighestGround(cv, cx, cy, yaw, hu, half + t, passage);
        if (std::isnan(floor)) break;
        const double low = oh.ramps.low_clearance.At(d), high = oh.ramps.high_clearance.At(d);
        cv.ForEachInRect(cx, cy, yaw, hu, half + t, [&](int i, int j, double u, double v) {
          const double rise = std::clamp(side * u / (2.0 * hu) + 0.5, 0.0, 1.0);
          const double underside = floor + low + (high - low) * rise;
          passage(u, v) ? roof(i, j, underside) : wall(i, j, underside);
        });
        break;
      }
    }
  }

  for (int i = 0; i < cv.rows; ++i) {
    for (int j = 0; j < cv.cols; ++j) {
      if (wall_top(i, j) != kNoWall) {
        cv.height(i, j) = std::max(cv.height(i, j), wall_top(i, j));
        cv.forbidden(i, j) = 1;  // wall tops, as in the walls type
      }
      if (!(ceiling(i, j) > cv.height(i, j))) ceiling(i, j) = kOpen;
    }
  }
  cv.ceiling = std::move(ceiling);
}

void Draw(TerrainType type, const TerrainOptions& o, double d, RandomStream& rng, Canvas& cv) {
  switch (type) {
    case TerrainType::kFlat:
      return;
    case TerrainType::kSlope:
      return DrawSlope(o, d, rng, cv);
    case TerrainType::kRough:
      return DrawRough(o, d, rng, cv, 1.0);
    case TerrainType::kSteps:
      return DrawSteps(o, d, rng, cv);
    case TerrainType::kStairs:
      return DrawStairs(o, d, rng, cv);
    case TerrainType::kObstacles:
      return DrawObstacles(o, d, rng, cv);
    case TerrainType::kRails:
      return DrawRails(o, d, rng, cv);
    case TerrainType::kGaps:
      return DrawGaps(o, d, rng, cv);
    case TerrainType::kPits:
      return DrawPits(o, d, rng, cv);
    case TerrainType::kWalls:
      return DrawWalls(o, d, rng, cv);
    case TerrainType::kSteppingStones:
      return DrawSteppingStones(o, d, rng, cv);
    case TerrainType::kMixed:
      return DrawMixed(o, d, rng, cv);
    case TerrainType::kOverhangs:
      return DrawOverhangs(o, d, rng, cv);
  }
}

// --- Options -------------------------------------------------------------------

void ReadRamp(const Config& c, const char* key, Ramp* ramp, double min, double max) {
  std::array<double, 2> v{ramp->at0, ramp->at1};
  c.Read(key, &v, min, max);
  ramp->at0 = v[0];
  ramp->at1 = v[1];
}

void ReadRange(const Config& c, const char* key, std::array<double, 2>* range, double min,
               double max) {
  c.Read(key, range, min, max);
  if ((*range)[0] > (*range)[1])
    STRIDE_THROW_INPUT(c.Where(key) << ": expected [low, high] with low <= high, got ["
                                    << (*range)[0] << ", " << (*range)[1] << "]");
}

}  // namespace

const std::vector<TerrainType>& AllTerrainTypes() {
  static const std::vector<TerrainType> all = [] {
    std::vector<TerrainType> v;
    for (const auto& t : kTypeNames) v.push_back(t.type);
    return v;
  }();
  return all;
}

const std::vector<TerrainType>& GroundTerrainTypes() {
  static const std::vector<TerrainType> ground = [] {
    std::vector<TerrainType> v;
    for (TerrainType t : AllTerrainTypes())
      if (t != TerrainType::kOverhangs) v.push_back(t);
    return v;
  }();
  return ground;
}

const char* TerrainTypeName(TerrainType type) {
  for (const auto& t : kTypeNames)
    if (t.type == type) return t.name;
  return "unknown";
}

std::optional<TerrainType> ParseTerrainType(const std::string& name) {
  for (const auto& t : kTypeNames)
    if (name == t.name) return t.type;
  return std::nullopt;
}

std::string TerrainTypeList() {
  std::string s;
  for (const auto& t : kTypeNames) s += (s.empty() ? "" : ", ") + std::string(t.name);
  return s;
}

std::vector<TerrainType> ParseTerrainTypes(const std::string& list, const std::string& what) {
  std::vector<TerrainType> types;
  std::size_t begin = 0;
  while (begin <= list.size()) {
    const std::size_t end = std::min(list.find(',', begin), list.size());
    const std::string name = list.substr(begin, end - begin);
    const auto type = ParseTerrainType(name);
    if (!type)
      STRIDE_THROW_INPUT(what << ": unknown terrain type '" << name << "' (expected "
                              << TerrainTypeList() << ")");
    types.push_back(*type);
    begin = end + 1;
  }
  return types;
}

TerrainOptions TerrainOptions::FromConfig(const Config& t) {
  TerrainOptions o;
  const Config map = t.ChildOrEmpty("map");
  map.Read("resolution", &o.resolution, 0.005, 1.0);
  map.Read("size", &o.size, 0.2, 200.0);
  map.RejectUnknownKeys();

  const Config st = t.ChildOrEmpty("steppable");
  st.Read("max_slope", &o.steppable.max_slope, 0.0, std::numbers::pi / 2);
  st.Read("edge_height", &o.steppable.edge_height, 0.0, 10.0);
  st.Read("edge_margin", &o.steppable.edge_margin, 0.0, 2.0);
  st.Read("deep_depth", &o.steppable.deep_depth, 0.0, 10.0);
  st.RejectUnknownKeys();

  const Config types = t.ChildOrEmpty("types");
  types.ChildOrEmpty("flat").RejectUnknownKeys();  // flat has no parameters
  {
    const Config c = types.ChildOrEmpty("slope");
    ReadRamp(c, "gradient", &o.slope.gradient, 0.0, 5.0);
    c.Read("pyramid_probability", &o.slope.pyramid_probability, 0.0, 1.0);
    c.Read("platform", &o.slope.platform, 0.0, 20.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("rough");
    ReadRamp(c, "rms", &o.rough.rms, 0.0, 2.0);
    c.Read("wavelength", &o.rough.wavelength, 0.01, 100.0);
    c.Read("octaves", &o.rough.octaves, 1, 12);
    c.Read("persistence", &o.rough.persistence, 0.0, 1.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("steps");
    ReadRamp(c, "height", &o.steps.height, 0.0, 5.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("stairs");
    ReadRamp(c, "step_height", &o.stairs.step_height, 0.0, 1.0);
    ReadRamp(c, "tread", &o.stairs.tread, 0.05, 5.0);
    c.Read("max_steps", &o.stairs.max_steps, 1, 100);
    c.Read("platform", &o.stairs.platform, 0.0, 20.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("obstacles");
    ReadRamp(c, "height", &o.obstacles.height, 0.0, 5.0);
    c.Read("count", &o.obstacles.count, 0, 10000);
    ReadRange(c, "size", &o.obstacles.size, 0.01, 50.0);
    c.Read("negative_probability", &o.obstacles.negative_probability, 0.0, 1.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("rails");
    ReadRamp(c, "height", &o.rails.height, 0.0, 2.0);
    c.Read("width", &o.rails.width, 0.01, 2.0);
    ReadRange(c, "gauge", &o.rails.gauge, 0.05, 10.0);
    c.Read("tracks", &o.rails.tracks, 0, 100);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("gaps");
    ReadRamp(c, "width", &o.gaps.width, 0.0, 10.0);
    c.Read("depth", &o.gaps.depth, 0.0, 10.0);
    c.Read("count", &o.gaps.count, 1, 100);
    ReadRange(c, "spacing", &o.gaps.spacing, 0.1, 50.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("pits");
    ReadRamp(c, "depth", &o.pits.depth, 0.0, 10.0);
    c.Read("count", &o.pits.count, 0, 10000);
    ReadRange(c, "size", &o.pits.size, 0.01, 50.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("walls");
    ReadRamp(c, "door_width", &o.walls.door_width, 0.0, 20.0);
    c.Read("height", &o.walls.height, 0.0, 20.0);
    c.Read("thickness", &o.walls.thickness, 0.01, 5.0);
    c.Read("count", &o.walls.count, 0, 100);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("stepping_stones");
    ReadRamp(c, "stone_size", &o.stepping_stones.stone_size, 0.02, 20.0);
    ReadRamp(c, "gap", &o.stepping_stones.gap, 0.0, 10.0);
    ReadRamp(c, "height_jitter", &o.stepping_stones.height_jitter, 0.0, 5.0);
    c.Read("depth", &o.stepping_stones.depth, 0.0, 10.0);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("mixed");
    c.Read("components", &o.mixed.components, 0, 8);
    c.RejectUnknownKeys();
  }
  {
    const Config c = types.ChildOrEmpty("overhangs");
    auto& oh = o.overhangs;
    ReadRamp(c, "ground_rms", &oh.ground_rms, 0.0, 1.0);
    c.Read("wall_thickness", &oh.wall_thickness, 0.01, 5.0);
    c.Read("roof_thickness", &oh.roof_thickness, 0.0, 20.0);
    {
      const Config u = c.ChildOrEmpty("tunnels");
      u.Read("count", &oh.tunnels.count, 0, 100);
      ReadRamp(u, "clearance", &oh.tunnels.clearance, 0.05, 20.0);
      ReadRamp(u, "width", &oh.tunnels.width, 0.05, 20.0);
      ReadRange(u, "length", &oh.tunnels.length, 0.05, 200.0);
      u.RejectUnknownKeys();
    }
    {
      const Config u = c.ChildOrEmpty("slabs");
      u.Read("count", &oh.slabs.count, 0, 100);
      ReadRamp(u, "clearance", &oh.slabs.clearance, 0.05, 20.0);
      ReadRange(u, "depth", &oh.slabs.depth, 0.05, 20.0);
      ReadRange(u, "length", &oh.slabs.length, 0.05, 200.0);
      u.RejectUnknownKeys();
    }
    {
      const Config u = c.ChildOrEmpty("ramps");
      u.Read("count", &oh.ramps.count, 0, 100);
      ReadRamp(u, "low_clearance", &oh.ramps.low_clearance, 0.05, 20.0);
      ReadRamp(u, "high_clearance", &oh.ramps.high_clearance, 0.05, 20.0);
      ReadRamp(u, "width", &oh.ramps.width, 0.05, 20.0);
      ReadRange(u, "length", &oh.ramps.length, 0.05, 200.0);
      u.RejectUnknownKeys();
    }
    c.RejectUnknownKeys();
  }
  types.RejectUnknownKeys();
  t.RejectUnknownKeys();
  o.Validate();
  return o;
}

TerrainOptions TerrainOptions::LoadFile(const std::string& path) {
  const Config root = Config::LoadFile(path);
  const TerrainOptions o = FromConfig(root.Child("terrain"));
  root.RejectUnknownKeys();
  return o;
}

void TerrainOptions::Validate() const {
  if (!(resolution > 0.0) || !std::isfinite(resolution))
    STRIDE_THROW_INPUT("terrain.map.resolution: expected a number > 0, got " << resolution);
  for (int k = 0; k < 2; ++k) {
    const double cells = size[k] / resolution;
    if (cells < 4 || cells > 20000)
      STRIDE_THROW_INPUT("terrain.map.size[" << k << "]: " << size[k] << " m at " << resolution
                                             << " m per cell gives " << cells
                                             << " cells; expected 4 to 20000");
  }
  if (stairs.tread.at0 <= 0 || stairs.tread.at1 <= 0)
    STRIDE_THROW_INPUT("terrain.types.stairs.tread: expected values > 0");
  if (stepping_stones.stone_size.at0 <= 0 || stepping_stones.stone_size.at1 <= 0)
    STRIDE_THROW_INPUT("terrain.types.stepping_stones.stone_size: expected values > 0");

  // Overhangs: a ceiling must lie above the ground, and every piece must have a size.
  const std::string oh = "terrain.types.overhangs.";
  const auto positive_ramp = [&](const Ramp& r, const std::string& key) {
    if (!(r.at0 > 0 && r.at1 > 0 && std::isfinite(r.at0) && std::isfinite(r.at1)))
      STRIDE_THROW_INPUT(oh << key << ": expected values > 0, got [" << r.at0 << ", " << r.at1
                            << "]");
  };
  const auto positive_range = [&](const std::array<double, 2>& r, const std::string& key) {
    if (!(r[0] > 0 && r[0] <= r[1] && std::isfinite(r[1])))
      STRIDE_THROW_INPUT(oh << key << ": expected [low, high] with 0 < low <= high, got [" << r[0]
                            << ", " << r[1] << "]");
  };
  const auto count = [&](int n, const std::string& key) {
    if (n < 0) STRIDE_THROW_INPUT(oh << key << ": expected a count >= 0, got " << n);
  };
  if (!(overhangs.ground_rms.at0 >= 0 && overhangs.ground_rms.at1 >= 0))
    STRIDE_THROW_INPUT(oh << "ground_rms: expected values >= 0");
  if (!(overhangs.wall_thickness > 0))
    STRIDE_THROW_INPUT(oh << "wall_thickness: expected > 0, got " << overhangs.wall_thickness);
  if (!(overhangs.roof_thickness >= 0))
    STRIDE_THROW_INPUT(oh << "roof_thickness: expected >= 0, got " << overhangs.roof_thickness);
  count(overhangs.tunnels.count, "tunnels.count");
  positive_ramp(overhangs.tunnels.clearance, "tunnels.clearance");
  positive_ramp(overhangs.tunnels.width, "tunnels.width");
  positive_range(overhangs.tunnels.length, "tunnels.length");
  count(overhangs.slabs.count, "slabs.count");
  positive_ramp(overhangs.slabs.clearance, "slabs.clearance");
  positive_range(overhangs.slabs.depth, "slabs.depth");
  positive_range(overhangs.slabs.length, "slabs.length");
  count(overhangs.ramps.count, "ramps.count");
  positive_ramp(overhangs.ramps.low_clearance, "ramps.low_clearance");
  positive_ramp(overhangs.ramps.high_clearance, "ramps.high_clearance");
  positive_ramp(overhangs.ramps.width, "ramps.width");
  positive_range(overhangs.ramps.length, "ramps.length");
  const Ramp& low = overhangs.ramps.low_clearance;
  const Ramp& high = overhangs.ramps.high_clearance;
  if (high.at0 < low.at0 || high.at1 < low.at1)
    STRIDE_THROW_INPUT(oh << "ramps.high_clearance: expected >= low_clearance at d = 0 and d = 1, "
                             "got ["
                          << high.at0 << ", " << high.at1 << "] against [" << low.at0 << ", "
                          << low.at1 << "]");
}

HeightMap GenerateTerrain(const TerrainOptions& options, TerrainType type, double difficulty,
                          std::uint64_t seed) {
  if (!std::isfinite(difficulty) || difficulty < 0.0 || difficulty > 1.0)
    STRIDE_THROW_INPUT("difficulty must be a number in [0, 1], got " << difficulty);
  options.Validate();
  const int rows = static_cast<int>(std::lround(options.size[0] / options.resolution));
  const int cols = static_cast<int>(std::lround(options.size[1] / options.resolution));
  Canvas canvas(rows, cols, options.resolution);
  RandomStream rng(seed, {static_cast<std::uint64_t>(type)});
  Draw(type, options, difficulty, rng, canvas);

  HeightMap map(rows, cols, options.resolution, {canvas.x0, canvas.y0});
  map.elevation() = canvas.height;
  map.SetLayer("steppable", ComputeSteppable(map, options.steppable, &canvas.forbidden));
  if (canvas.ceiling.size() > 0) map.SetLayer("ceiling", std::move(canvas.ceiling));
  return map;
}

HeightMap::Layer ComputeSteppable(const HeightMap& map, const SteppableOptions& o,
                                  const HeightMap::Layer* forbidden) {
  const int rows = map.rows(), cols = map.cols();
  if (forbidden && (forbidden->rows() != rows || forbidden->cols() != cols))
    STRIDE_THROW_INPUT("steppable: the forbidden layer is " << forbidden->rows() << " x " << forbidden->cols()
                                                            << ", the map " << rows << " x " << cols);
  const Layer& h = map.elevation();
  const double res = map.resolution();
  const double max_gradient = std::tan(std::min(o.max_slope, std::numbers::pi / 2 - 1e-9));
  Layer steppable = Layer::Ones(rows, cols);
  Layer edge = Layer::Zero(rows, cols);

  const auto value = [&](int i, int j) { return h(i, j); };
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const float c = value(i, j);
      if (std::isnan(c) || (forbidden && (*forbidden)(i, j) != 0.0f)) {
        steppable(i, j) = 0;
        continue;
      }
      // Gradient by central differences, one-sided at borders and next to NaN.
      const auto derivative = [&](int di, int dj) {
        const int ia = i - di, ja = j - dj, ib = i + di, jb = j + dj;
        const bool has_a = ia >= 0 && ja >= 0 && !std::isnan(value(ia, ja));
        const bool has_b = ib < rows && jb < cols && !std::isnan(value(ib, jb));
        if (has_a && has_b) return (value(ib, jb) - value(ia, ja)) / (2 * res);
        if (has_b) return (value(ib, jb) - c) / res;
        if (has_a) return (c - value(ia, ja)) / res;
        return 0.0;
      };
      const double gx = derivative(1, 0), gy = derivative(0, 1);
      if (std::hypot(gx, gy) > max_gradient) steppable(i, j) = 0;
      // A vertical edge: a jump to a 4-neighbour larger than edge_height.
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int a = i + di[k], b = j + dj[k];
        if (a < 0 || b < 0 || a >= rows || b >= cols) continue;
        const float n = value(a, b);
        if (!std::isnan(n) && std::abs(n - c) > o.edge_height) edge(i, j) = 1;
      }
    }
  }
  // Cells within edge_margin of an edge cell (a disc, at least the 4-neighbours).
  const int r = std::max(1, static_cast<int>(std::lround(o.edge_margin / res)));
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      if (edge(i, j) == 0) continue;
      for (int a = std::max(0, i - r); a <= std::min(rows - 1, i + r); ++a)
        for (int b = std::max(0, j - r); b <= std::min(cols - 1, j + r); ++b)
          if ((a - i) * (a - i) + (b - j) * (b - j) <= r * r) steppable(a, b) = 0;
    }
  }
  return steppable;
}

TerrainChoice ChooseTerrain(const std::string& type, double difficulty, std::uint64_t seed) {
  // Both draws are made whatever is given, so giving one never changes the other.
  RandomStream pick(seed, {0x7e77a1});
  // Drawn among the ground types only: the list (and so every seed's draw) is
  // the same as before overhangs were added.
  const auto& all = GroundTerrainTypes();
  const std::size_t drawn =
      static_cast<std::size_t>(pick.UniformInt(0, static_cast<std::int64_t>(all.size()) - 1));
  const double drawn_difficulty = pick.Uniform();
  TerrainChoice choice;
  if (type.empty()) {
    choice.type = all[drawn];
  } else {
    const auto parsed = ParseTerrainType(type);
    if (!parsed)
      STRIDE_THROW_INPUT("type: unknown terrain type '" << type << "' (expected one of "
                                                        << TerrainTypeList() << ")");
    choice.type = *parsed;
  }
  choice.difficulty = std::isnan(difficulty) ? drawn_difficulty : difficulty;
  if (!(choice.difficulty >= 0.0 && choice.difficulty <= 1.0))
    STRIDE_THROW_INPUT("difficulty: expected a number in [0, 1], got " << difficulty);
  return choice;
}

}  // namespace stride::terrain
