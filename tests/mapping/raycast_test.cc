// The ray caster against analytic surfaces (planes, a ramp, steps, a box, a
// ridge, a ceiling slab), against a brute-force test of every triangle of a
// small map, and the fast caster against its plain-DDA peer on generated
// terrain.

#include "stride/mapping/raycast.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "stride/core/random.h"
#include "stride/terrain/terrain_generator.h"

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using stride::RandomStream;
using stride::mapping::HitKind;
using stride::mapping::kCeilingLayer;
using stride::mapping::Raycaster;
using stride::mapping::RayHit;
using stride::terrain::HeightMap;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Both casters, so every analytic case checks the two.
std::array<RayHit, 2> CastBoth(const Raycaster& caster, const Vector3d& o, const Vector3d& d,
                               double range) {
  return {caster.Cast(o, d, range), caster.CastPlainDda(o, d, range)};
}

void ExpectHit(const Raycaster& caster, const Vector3d& o, const Vector3d& d, double range,
               HitKind kind, double distance, double tolerance, const std::string& what) {
  for (const RayHit& h : CastBoth(caster, o, d, range)) {
    ASSERT_EQ(h.kind, kind) << what << ": got " << stride::mapping::HitKindName(h.kind) << " at "
                            << h.distance;
    EXPECT_NEAR(h.distance, distance, tolerance) << what;
    EXPECT_LT((h.point - (o + distance * d.normalized())).norm(), 2 * tolerance + 1e-12) << what;
  }
}

void ExpectMiss(const Raycaster& caster, const Vector3d& o, const Vector3d& d, double range,
                const std::string& what) {
  for (const RayHit& h : CastBoth(caster, o, d, range)) {
    EXPECT_EQ(h.kind, HitKind::kMiss)
        << what << ": hit " << stride::mapping::HitKindName(h.kind) << " at " << h.distance;
    EXPECT_TRUE(std::isinf(h.distance)) << what;
    EXPECT_TRUE(std::isnan(h.point.x())) << what;
  }
}

Vector3d RandomUnit(RandomStream& rng) {
  for (;;) {
    const Vector3d v{rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1)};
    const double n = v.norm();
    if (n > 0.1 && n <= 1.0) return v / n;
  }
}

// The quads' area: [origin, origin + (n - 1) res] along each axis.
bool OverQuads(const HeightMap& map, const Vector3d& p) {
  const double u = (p.x() - map.origin().x()) / map.resolution();
  const double v = (p.y() - map.origin().y()) / map.resolution();
  return u >= 0 && v >= 0 && u <= map.rows() - 1 && v <= map.cols() - 1;
}

TEST(Raycast, FlatPlaneExactForRandomRays) {
  const double h = 0.7;
  HeightMap map(60, 50, 0.1, {-3.0, 2.0}, static_cast<float>(h));
  const Raycaster caster(map);
  RandomStream rng(1);
  int hits = 0, misses = 0;
  for (int k = 0; k < 5000; ++k) {
    const Vector3d o{rng.Uniform(-3.0, 2.9), rng.Uniform(2.0, 6.9), h + rng.Uniform(0.01, 3.0)};
    const Vector3d d = RandomUnit(rng);
    const double range = rng.Uniform(0.5, 12.0);
    // A downward ray meets the plane at t = (z0 - h) / -dz; the hit counts
    // where it lies over the quads (the area is convex: the ray stays over it).
    const double t = d.z() < 0 ? (o.z() - h) / -d.z() : kNaN;
    if (t <= range && OverQuads(map, o + t * d)) {
      ExpectHit(caster, o, d, range, HitKind::kGround, t, 1e-6, "ray " + std::to_string(k));
      ++hits;
    } else {
      ExpectMiss(caster, o, d, range, "ray " + std::to_string(k));
      ++misses;
    }
  }
  EXPECT_GT(hits, 800);  // both kinds well represented among the 5000
  EXPECT_GT(misses, 800);
}

TEST(Raycast, RampIsItsPlane) {
  // Heights at the cell centres on a plane: the triangle surface is the plane.
  const double a = 0.3, b = 0.25, c = -0.4;  // z = a + b x + c y
  HeightMap map(80, 70, 0.05, {1.0, -1.0});
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j) {
      const Vector2d p = map.CellCenter({i, j});
      map.elevation()(i, j) = static_cast<float>(a + b * p.x() + c * p.y());
    }
  const Raycaster caster(map);
  RandomStream rng(2);
  int hits = 0;
  for (int k = 0; k < 5000; ++k) {
    const double x = rng.Uniform(1.0, 4.9), y = rng.Uniform(-1.0, 2.4);
    EXPECT_NEAR(caster.GroundHeight({x, y}), a + b * x + c * y, 1e-6);
    const Vector3d o(x, y, a + b * x + c * y + rng.Uniform(0.05, 2.0));
    const Vector3d d = RandomUnit(rng);
    // Solve z0 + dz t = a + b (x0 + dx t) + c (y0 + dy t).
    const double closing = b * d.x() + c * d.y() - d.z();
    if (closing < 0.05) continue;  // grazing or moving away: the float heights blur the distance
    const double t = (o.z() - a - b * o.x() - c * o.y()) / closing;
    if (t <= 10.0 && OverQuads(map, o + t * d)) {
      ExpectHit(caster, o, d, 10.0, HitKind::kGround, t, 1e-4, "ray " + std::to_string(k));
      ++hits;
    } else {
      ExpectMiss(caster, o, d, 10.0, "ray " + std::to_string(k));
    }
  }
  EXPECT_GT(hits, 1000);
}

TEST(Raycast, StepRiserAndBoxObstacle) {
  const double r = 0.04;
  HeightMap map(100, 100, r);  // origin 0: centre (i, j) at (i r, j r)
  for (int i = 50; i < 100; ++i)
    for (int j = 0; j < 100; ++j)
      map.elevation()(i, j) = 0.5f;  // a step up at x between 49 r and 50 r
  for (int i = 10; i <= 20; ++i)
    for (int j = 60; j <= 70; ++j) map.elevation()(i, j) = 0.4f;  // a box
  const Raycaster caster(map);
  // The riser is the triangles' face between the centres 49 and 50: at
  // height z it stands at x = (49 + z / 0.5) r.
  ExpectHit(caster, {1.0, 1.0, 0.25}, {1, 0, 0}, 5.0, HitKind::kGround, 49.5 * r - 1.0, 1e-6,
            "riser middle");
  ExpectHit(caster, {1.0, 1.0, 0.1}, {1, 0, 0}, 5.0, HitKind::kGround, 49.2 * r - 1.0, 1e-6,
            "riser foot");
  ExpectMiss(caster, {1.0, 1.0, 0.25}, {1, 0, 0}, 49.5 * r - 1.0 - 1e-6, "riser beyond range");
  ExpectHit(caster, {1.0, 1.0, 0.25}, {1, 0, 0}, 49.5 * r - 1.0, HitKind::kGround, 49.5 * r - 1.0,
            1e-6, "riser at exactly max range");
  // Over the step top: a horizontal ray above it leaves the map.
  ExpectMiss(caster, {1.0, 1.0, 0.6}, {1, 0, 0}, 10.0, "over the step");
  // Box: side face from x = 9 r (height 0) to 10 r (0.4), top at 0.4.
  ExpectHit(caster, {0.05, 65 * r, 0.2}, {1, 0, 0}, 5.0, HitKind::kGround, 9.5 * r - 0.05, 1e-6,
            "box side");
  ExpectHit(caster, {15 * r + 0.013, 65 * r - 0.007, 1.4}, {0, 0, -1}, 5.0, HitKind::kGround, 1.0,
            1e-6, "box top");
  // From above the box top, slanting down onto it.
  const Vector3d d = Vector3d(1, 0.5, -2).normalized();
  const Vector3d o(12 * r, 62 * r, 0.4 + 2 * 0.1);
  ExpectHit(caster, o, d, 5.0, HitKind::kGround, 0.2 / -d.z(), 1e-6, "box top slanted");
}

TEST(Raycast, RayJustAboveARidgePassesAndHitsTheGroundBehind) {
  const double r = 0.05;
  HeightMap map(120, 40, r);
  for (int j = 0; j < 40; ++j) map.elevation()(30, j) = 1.0f;  // ridge line at x = 30 r = 1.5
  const Raycaster caster(map);
  // A ray from (0.2, ., 1.6) that crosses x = 1.5 at z = 1 + eps, then
  // reaches z = 0 at x = 0.2 + 1.6 / s (s = slope): far behind the ridge.
  for (const double eps : {1e-3, 1e-5}) {
    const double s = (1.6 - 1.0 - eps) / (1.5 - 0.2);
    const Vector3d d = Vector3d(1, 0, -s).normalized();
    const Vector3d o(0.2, 1.0, 1.6);
    const double t = 1.6 / -d.z();
    ASSERT_GT(o.x() + t * d.x(), 31 * r);
    ExpectHit(caster, o, d, 10.0, HitKind::kGround, t, 1e-6, "eps " + std::to_string(eps));
    // Just below the ridge top instead: it hits the ridge's near face.
    const double s2 = (1.6 - 1.0 + eps) / (1.5 - 0.2);
    const RayHit h = caster.Cast(o, Vector3d(1, 0, -s2), 10.0);
    ASSERT_EQ(h.kind, HitKind::kGround);
    EXPECT_LT(h.point.x(), 1.5);
    EXPECT_GT(h.point.x(), 1.5 - r);
  }
  // Touching the ridge top exactly counts as a hit (the solid is closed).
  ExpectHit(caster, {0.2, 1.0, 1.0}, {1, 0, 0}, 10.0, HitKind::kGround, 1.3, 1e-9,
            "touching the ridge");
}

TEST(Raycast, LeavingTheMapOrTheQuadsMisses) {
  const double r = 0.1;
  HeightMap map(20, 20, r, {0.0, 0.0}, 0.5f);
  const Raycaster caster(map);
  ExpectMiss(caster, {1.0, 1.0, 0.8}, {1, 0.3, 0.0}, 100.0, "horizontal above");
  ExpectMiss(caster, {1.0, 1.0, 0.8}, {1, 0, 0.01}, 100.0, "rising");
  // Down into the half-cell border band and beyond the map: no ground.
  ExpectMiss(caster, {-0.03, 1.0, 0.8}, {0, 0, -1}, 100.0, "border band");
  ExpectMiss(caster, {1.0, 19 * r + 0.02, 0.8}, {0, 0, -1}, 100.0, "border band, far side");
  ExpectMiss(caster, {-1.0, 1.0, 0.8}, {0, 0, -1}, 100.0, "beyond the map");
  // A down-slanting ray that leaves the quads before reaching the plane.
  ExpectMiss(caster, {1.0, 1.0, 0.8}, Vector3d(1, 0, -0.3).normalized(), 100.0, "leaves first");
  // From outside, below the surface: the solid's side at the first centre.
  ExpectHit(caster, {-1.0, 1.0, 0.2}, {1, 0, 0}, 100.0, HitKind::kGround, 1.0, 1e-9,
            "side of the solid");
  // Starting below the surface: a hit at distance 0, at the origin.
  ExpectHit(caster, {1.0, 1.0, 0.3}, {0, 0, 1}, 100.0, HitKind::kGround, 0.0, 0.0, "start inside");
  EXPECT_TRUE(caster.InsideSolid({1.0, 1.0, 0.5}));
  EXPECT_FALSE(caster.InsideSolid({1.0, 1.0, 0.5001}));
  // Degenerate rays miss.
  ExpectMiss(caster, {1.0, 1.0, 0.8}, {0, 0, 0}, 100.0, "zero direction");
  ExpectMiss(caster, {1.0, kNaN, 0.8}, {0, 0, -1}, 100.0, "NaN origin");
  ExpectMiss(caster, {1.0, 1.0, 0.8}, {0, 0, -1}, -1.0, "negative range");
  // A one-row map has no quads, so no ground.
  const Raycaster thin(HeightMap(1, 20, r, {0.0, 0.0}, 0.5f));
  ExpectMiss(thin, {0.0, 1.0, 0.8}, {0, 0, -1}, 100.0, "one row");
}

TEST(Raycast, UnknownCornerRemovesTheQuad) {
  HeightMap map(20, 20, 0.1, {0.0, 0.0}, 0.0f);
  map.elevation()(10, 10) = std::numeric_limits<float>::quiet_NaN();
  const Raycaster caster(map);
  // The four quads around the unknown centre have no ground ...
  ExpectMiss(caster, {0.95, 0.95, 0.5}, {0, 0, -1}, 10.0, "quad (9, 9)");
  ExpectMiss(caster, {1.05, 1.04, 0.5}, {0, 0, -1}, 10.0, "quad (10, 10)");
  EXPECT_TRUE(std::isnan(caster.GroundHeight({1.05, 0.95})));
  // ... the others have.
  ExpectHit(caster, {1.25, 1.05, 0.5}, {0, 0, -1}, 10.0, HitKind::kGround, 0.5, 1e-9,
            "quad (12, 10)");
  // Below the surface, a ray from the hole hits the hole's side.
  ExpectHit(caster, {1.0, 1.0, -0.1}, {1, 0, 0}, 10.0, HitKind::kGround, 0.1, 1e-9, "hole's side");
}

HeightMap WithSlab(HeightMap map, double underside) {
  HeightMap::Layer& c = map.AddLayer(kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
  for (int i = 40; i <= 60; ++i)
    for (int j = 0; j < map.cols(); ++j) c(i, j) = static_cast<float>(underside);
  return map;
}

TEST(Raycast, CeilingSlabFromBelowAndARayPassingUnderIt) {
  const double r = 0.04;
  // Floor at 0; slab over the cell squares i = 40..60: x in [39.5 r, 60.5 r] = [1.58, 2.42].
  const Raycaster caster(WithSlab(HeightMap(100, 30, r), 1.0));
  ASSERT_TRUE(caster.has_ceiling());
  ExpectHit(caster, {2.0, 0.5, 0.6}, {0, 0, 1}, 5.0, HitKind::kCeiling, 0.4, 1e-9, "straight up");
  const Vector3d up = Vector3d(1, 0.2, 0.5).normalized();
  const Vector3d o(1.5, 0.3, 0.7);
  const double t = 0.3 / up.z();
  ASSERT_GT(o.x() + t * up.x(), 1.58);
  ExpectHit(caster, o, up, 5.0, HitKind::kCeiling, t, 1e-9, "slanting up onto the underside");
  // The column's side: solid from 1.0 upward, starting at x = 1.58.
  ExpectHit(caster, {0.5, 0.5, 1.3}, {1, 0, 0}, 5.0, HitKind::kCeiling, 1.08, 1e-9,
            "side of the slab");
  // Under it: from (0.5, 0.9) down to the floor at x = 0.5 + 0.9 / s beyond the slab.
  const double s = 0.9 / 2.4;
  const Vector3d d = Vector3d(1, 0, -s).normalized();
  ExpectHit(caster, {0.5, 0.5, 0.9}, d, 10.0, HitKind::kGround, 0.9 / -d.z(), 1e-9,
            "under the slab");
  // Open sky beside the slab.
  ExpectMiss(caster, {0.5, 0.5, 0.9}, {0, 0, 1}, 10.0, "open sky");
  // Starting inside the slab: distance 0, ceiling.
  ExpectHit(caster, {2.0, 0.5, 1.2}, {0, 0, -1}, 5.0, HitKind::kCeiling, 0.0, 0.0, "start inside");
  EXPECT_DOUBLE_EQ(caster.CeilingHeight({2.0, 0.5}), 1.0);
  EXPECT_TRUE(std::isnan(caster.CeilingHeight({1.0, 0.5})));
}

// Möller & Trumbore, "Fast, Minimum Storage Ray/Triangle Intersection" (1997).
std::optional<double> RayTriangle(const Vector3d& o, const Vector3d& d, const Vector3d& a,
                                  const Vector3d& b, const Vector3d& c) {
  const Vector3d e1 = b - a, e2 = c - a, p = d.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-14) return std::nullopt;
  const Vector3d s = o - a;
  const double u = s.dot(p) / det;
  if (u < 0 || u > 1) return std::nullopt;
  const Vector3d q = s.cross(e1);
  const double v = d.dot(q) / det;
  if (v < 0 || u + v > 1) return std::nullopt;
  const double t = e2.dot(q) / det;
  if (t < 0) return std::nullopt;
  return t;
}

TEST(Raycast, EqualsBruteForceOverEveryTriangle) {
  HeightMap map(14, 11, 0.1, {0.3, -0.2});
  RandomStream rng(3);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      map.elevation()(i, j) = static_cast<float>(rng.Uniform(0.0, 0.6));
  const Raycaster caster(map);
  const auto corner = [&](int i, int j) {
    const Vector2d p = map.CellCenter({i, j});
    return Vector3d(p.x(), p.y(), map.elevation()(i, j));
  };
  int hits = 0;
  for (int k = 0; k < 3000; ++k) {
    // From above the highest point, over the quads: the first triangle crossed is the hit.
    const Vector3d o{rng.Uniform(0.3, 1.6), rng.Uniform(-0.2, 0.8), rng.Uniform(0.61, 1.5)};
    Vector3d d = RandomUnit(rng);
    if (k % 4 != 0) d.z() = -std::abs(d.z());  // mostly down: most rays hit
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i + 1 < map.rows(); ++i)
      for (int j = 0; j + 1 < map.cols(); ++j) {
        for (const auto& t :
             {RayTriangle(o, d, corner(i, j), corner(i + 1, j), corner(i + 1, j + 1)),
              RayTriangle(o, d, corner(i, j), corner(i + 1, j + 1), corner(i, j + 1))})
          if (t) best = std::min(best, *t);
      }
    if (std::isinf(best)) {
      ExpectMiss(caster, o, d, 10.0, "ray " + std::to_string(k));
    } else {
      ExpectHit(caster, o, d, 10.0, HitKind::kGround, best, 1e-6, "ray " + std::to_string(k));
      ++hits;
    }
  }
  EXPECT_GT(hits, 500);
}

// Random rays from above the terrain, as a sensor casts them: the fast
// caster and its DDA peer agree on the kind and the distance.
void ExpectCastersAgree(const HeightMap& map, std::uint64_t seed, int rays) {
  const Raycaster caster(map);
  RandomStream rng(seed);
  int ground = 0, ceiling = 0;
  double worst = 0;
  const Vector2d lo = map.CellCenter({0, 0}), hi = map.CellCenter({map.rows() - 1, map.cols() - 1});
  for (int k = 0; k < rays; ++k) {
    const Vector2d xy{rng.Uniform(lo.x(), hi.x()), rng.Uniform(lo.y(), hi.y())};
    const double g = caster.GroundHeight(xy);
    const Vector3d o(xy.x(), xy.y(), g + rng.Uniform(0.05, 1.0));
    const Vector3d d = RandomUnit(rng);
    const RayHit a = caster.Cast(o, d, 10.0), b = caster.CastPlainDda(o, d, 10.0);
    ASSERT_EQ(a.kind, b.kind) << "ray " << k << " from " << o.transpose() << " along "
                              << d.transpose() << ": " << a.distance << " vs " << b.distance;
    if (a.hit()) worst = std::max(worst, std::abs(a.distance - b.distance));
    ground += a.kind == HitKind::kGround;
    ceiling += a.kind == HitKind::kCeiling;
  }
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(ground, rays / 4);
  if (map.HasLayer(kCeilingLayer)) {
    EXPECT_GT(ceiling, rays / 50);
  }
}

TEST(Raycast, FastEqualsPlainDdaOnGeneratedTerrain) {
  const stride::terrain::TerrainOptions options;  // 8 m at 4 cm
  using stride::terrain::TerrainType;
  for (const TerrainType type :
       {TerrainType::kRough, TerrainType::kStairs, TerrainType::kObstacles}) {
    SCOPED_TRACE(stride::terrain::TerrainTypeName(type));
    const HeightMap map = stride::terrain::GenerateTerrain(options, type, 0.8, 5);
    ExpectCastersAgree(map, 7, 20000);
    // With a ceiling: slabs at random heights above the ground over a third of the cells.
    HeightMap roofed = map;
    HeightMap::Layer& c = roofed.AddLayer(kCeilingLayer, std::numeric_limits<float>::quiet_NaN());
    RandomStream rng(11);
    for (int i = 0; i < map.rows(); ++i)
      for (int j = 0; j < map.cols(); ++j)
        if ((i / 25 + j / 40) % 3 == 0)
          c(i, j) = map.elevation()(i, j) + static_cast<float>(rng.Uniform(0.8, 1.5));
    ExpectCastersAgree(roofed, 8, 20000);
  }
}

TEST(Raycast, FastEqualsPlainDdaWithUnknownCellsAndOddSizes) {
  HeightMap map(37, 53, 0.07, {-1.0, 0.5});
  RandomStream rng(13);
  for (int i = 0; i < map.rows(); ++i)
    for (int j = 0; j < map.cols(); ++j)
      map.elevation()(i, j) =
          rng.Bernoulli(0.05)
              ? std::numeric_limits<float>::quiet_NaN()
              : static_cast<float>(0.3 * std::sin(0.3 * i) + 0.2 * std::cos(0.2 * j));
  const Raycaster caster(map);
  int agree = 0;
  for (int k = 0; k < 20000; ++k) {
    // From anywhere, also below the surface and outside the map.
    const Vector3d o{rng.Uniform(-1.5, 2.0), rng.Uniform(0.0, 4.5), rng.Uniform(-0.6, 1.0)};
    const Vector3d d = RandomUnit(rng);
    const RayHit a = caster.Cast(o, d, 6.0), b = caster.CastPlainDda(o, d, 6.0);
    ASSERT_EQ(a.kind, b.kind) << "ray " << k;
    if (a.hit()) {
      EXPECT_NEAR(a.distance, b.distance, 1e-4) << "ray " << k;
    }
    agree += a.hit();
  }
  EXPECT_GT(agree, 5000);
}

}  // namespace
