#include "stride/core/random.h"

#include <cmath>
#include <numbers>

#include "stride/core/error.h"

namespace stride {
namespace {
inline std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
}  // namespace

std::uint64_t MixSeed(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

RandomStream::RandomStream(std::uint64_t seed, std::initializer_list<std::uint64_t> path) {
  std::uint64_t h = MixSeed(seed ^ 0x5354524944450000ULL);  // "STRIDE"
  for (std::uint64_t p : path) h = MixSeed(h ^ MixSeed(p + 0x632be59bd9b4e019ULL));
  for (auto& s : s_) {
    h = MixSeed(h);
    s = h;
  }
  if ((s_[0] | s_[1] | s_[2] | s_[3]) == 0) s_[0] = 1;  // xoshiro's one forbidden state
}

RandomStream RandomStream::Fork(std::uint64_t index) const {
  RandomStream child = *this;
  std::uint64_t h =
      MixSeed(s_[0] ^ MixSeed(s_[3] + index)) ^ MixSeed(index + 0x2545f4914f6cdd1dULL);
  for (auto& s : child.s_) {
    h = MixSeed(h);
    s ^= h;
  }
  if ((child.s_[0] | child.s_[1] | child.s_[2] | child.s_[3]) == 0) child.s_[0] = 1;
  return child;
}

std::uint64_t RandomStream::NextU64() {
  const std::uint64_t result = Rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = Rotl(s_[3], 45);
  return result;
}

double RandomStream::Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }

std::int64_t RandomStream::UniformInt(std::int64_t lo, std::int64_t hi) {
  STRIDE_CHECK(lo <= hi);
  const std::uint64_t span = static_cast<std::uint64_t>(hi) - static_cast<std::uint64_t>(lo);
  if (span == ~0ULL) return static_cast<std::int64_t>(NextU64());
  const std::uint64_t n = span + 1;
  // Rejection sampling on the top of the range keeps the draw unbiased.
  const std::uint64_t limit = ~0ULL - (~0ULL % n);
  std::uint64_t x;
  do {
    x = NextU64();
  } while (x >= limit);
  return lo + static_cast<std::int64_t>(x % n);
}

double RandomStream::Normal() {
  double u1 = Uniform();
  const double u2 = Uniform();
  if (u1 < 1e-300) u1 = 1e-300;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace stride
