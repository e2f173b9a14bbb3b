// The fast height-field query against Bullet's own: the same triangles, the
// same vertices bit for bit, in the same order (height_field_shape.h).

#include "../../datagen/src/height_field_shape.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace stride::datagen {
namespace {

struct Triangle {
  float v[9];
  int part, index;
  bool operator==(const Triangle& o) const {
    return std::memcmp(v, o.v, sizeof v) == 0 && part == o.part && index == o.index;
  }
};

class Recorder final : public btTriangleCallback {
 public:
  void processTriangle(btVector3* t, int part, int index) override {
    Triangle r{};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) r.v[3 * i + k] = t[i][k];
    r.part = part;
    r.index = index;
    triangles.push_back(r);
  }
  std::vector<Triangle> triangles;
};

// Heights with steps, spikes and flat stretches, so that boxes fall above,
// below and across blocks.
std::vector<float> Relief(int width, int length, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> h(static_cast<std::size_t>(width) * length);
  for (int y = 0; y < length; ++y)
    for (int x = 0; x < width; ++x) {
      float z = 0.3f * std::sin(0.2f * x) + (x > width / 2 ? 0.25f : 0.f);
      if (u(rng) < 0.02f) z += 0.5f * u(rng);
      if (y < length / 4) z = 0.1f;
      h[static_cast<std::size_t>(y) * width + x] = z;
    }
  return h;
}

void ExpectSameAsBullet(const HeightFieldShape& shape, std::mt19937& rng, double extent, int boxes,
                        int* nonempty) {
  btVector3 lo, hi;
  btTransform identity;
  identity.setIdentity();
  shape.getAabb(identity, lo, hi);
  std::uniform_real_distribution<float> ux(lo.x() - 0.2f, hi.x() + 0.2f),
      uy(lo.y() - 0.2f, hi.y() + 0.2f), uz(lo.z() - 0.3f, hi.z() + 0.3f), us(0.f, float(extent));
  for (int i = 0; i < boxes; ++i) {
    const btVector3 c(ux(rng), uy(rng), uz(rng));
    const btVector3 half(us(rng), us(rng), 0.5f * us(rng));
    Recorder fast, bullet;
    shape.processAllTriangles(&fast, c - half, c + half);
    shape.ProcessAllTrianglesBullet(&bullet, c - half, c + half);
    ASSERT_EQ(fast.triangles.size(), bullet.triangles.size()) << "box " << i;
    for (std::size_t t = 0; t < fast.triangles.size(); ++t)
      ASSERT_TRUE(fast.triangles[t] == bullet.triangles[t]) << "box " << i << ", triangle " << t;
    *nonempty += !bullet.triangles.empty();
  }
}

TEST(HeightFieldShape, GivesBulletsTrianglesBitForBitInBulletsOrder) {
  std::mt19937 rng(7);
  // Odd sizes (partial blocks at the far edges), a grid scaled as stride's
  // 4 cm maps are, and one in grid units.
  // Box half-sizes up to `extent`: 10 cells, as a robot's base on a 4 cm grid.
  for (const auto& [w, l, scale, extent] :
       {std::tuple{61, 47, 0.04f, 0.4}, std::tuple{17, 9, 1.f, 3.0},
        std::tuple{200, 200, 0.04f, 0.4}}) {
    const std::vector<float> h = Relief(w, l, rng);
    const auto [mn, mx] = std::minmax_element(h.begin(), h.end());
    HeightFieldShape shape(w, l, h.data(), *mn - 0.05f, *mx + 0.05f);
    shape.setLocalScaling(btVector3(scale, scale, 1.f));
    int nonempty = 0;
    ExpectSameAsBullet(shape, rng, extent, 400, &nonempty);
    // Boxes that get triangles, and boxes that do not, both tested.
    EXPECT_GT(nonempty, 40) << w << "x" << l;
    EXPECT_LT(nonempty, 360) << w << "x" << l;
  }
}

TEST(HeightFieldShape, FlatFieldAndBoxesOffTheGridAgree) {
  std::mt19937 rng(11);
  const std::vector<float> h(33 * 33, 0.5f);
  HeightFieldShape shape(33, 33, h.data(), 0.45f, 0.55f);
  shape.setLocalScaling(btVector3(0.05f, 0.05f, 1.f));
  int nonempty = 0;
  ExpectSameAsBullet(shape, rng, 1.5, 300, &nonempty);
  EXPECT_GT(nonempty, 0);
}

TEST(HeightFieldShape, OtherSubdivisionsFallBackToBullet) {
  std::mt19937 rng(3);
  const std::vector<float> h = Relief(25, 19, rng);
  HeightFieldShape shape(25, 19, h.data(), -1.f, 1.f);
  shape.setUseDiamondSubdivision(true);
  int nonempty = 0;
  ExpectSameAsBullet(shape, rng, 4.0, 200, &nonempty);
  EXPECT_GT(nonempty, 0);
}

}  // namespace
}  // namespace stride::datagen
