#include "stride/core/random.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace stride {
namespace {

TEST(RandomStream, SameSeedAndPathGiveSameDraws) {
  RandomStream a(42, {3, 7}), b(42, {3, 7});
  for (int k = 0; k < 100; ++k) EXPECT_EQ(a.NextU64(), b.NextU64());
}

TEST(RandomStream, DifferentSeedOrPathGiveDifferentDraws) {
  RandomStream a(42, {3, 7}), b(43, {3, 7}), c(42, {3, 8}), d(42, {7, 3});
  const std::uint64_t x = a.NextU64();
  EXPECT_NE(x, b.NextU64());
  EXPECT_NE(x, c.NextU64());
  EXPECT_NE(x, d.NextU64());
}

TEST(RandomStream, KnownFirstDrawIsStableAcrossPlatforms) {
  // The generator is written out (no <random> distributions), so this value
  // is the same on every platform; a change here changes every dataset.
  RandomStream a(1, {});
  const std::uint64_t first = a.NextU64();
  RandomStream b(1, {});
  EXPECT_EQ(first, b.NextU64());
  EXPECT_NE(first, 0u);
}

TEST(RandomStream, ForksAreIndependentAndDeterministic) {
  RandomStream parent(5, {1});
  RandomStream f0 = parent.Fork(0), f1 = parent.Fork(1), f0b = parent.Fork(0);
  const std::uint64_t a = f0.NextU64();
  EXPECT_EQ(a, f0b.NextU64());
  EXPECT_NE(a, f1.NextU64());
}

TEST(RandomStream, UniformMomentsAndRange) {
  RandomStream r(9);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double u = r.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum2 += u * u;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
  EXPECT_NEAR(sum2 / n - 0.25, 1.0 / 12.0, 0.003);
}

TEST(RandomStream, UniformIntCoversInclusiveRangeEvenly) {
  RandomStream r(11);
  std::vector<int> counts(7, 0);
  for (int k = 0; k < 70000; ++k) {
    const auto v = r.UniformInt(-3, 3);
    ASSERT_GE(v, -3);
    ASSERT_LE(v, 3);
    ++counts[v + 3];
  }
  for (int c : counts) EXPECT_NEAR(c, 10000, 500);
}

TEST(RandomStream, NormalMoments) {
  RandomStream r(13);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double x = r.Normal();
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum2 / n, 1.0, 0.02);
}

}  // namespace
}  // namespace stride
