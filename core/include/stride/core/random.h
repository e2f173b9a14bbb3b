#pragma once

// Seeded random streams.
//
// Every random draw in stride comes from a RandomStream seeded from a global
// seed and the index path of the item it belongs to (terrain, sample, trial),
// never from time or thread id. The generator (xoshiro256**) and every
// distribution here are written out, not taken from <random>, whose
// distributions differ between standard libraries: the same seed gives the
// same bytes on every platform.

#include <cstdint>
#include <initializer_list>

namespace stride {

class RandomStream {
 public:
  /// A stream for item `path` (e.g. {terrain_index, sample_index}) under `seed`.
  explicit RandomStream(std::uint64_t seed, std::initializer_list<std::uint64_t> path = {});

  /// An independent child stream, e.g. one per trial of a sample.
  RandomStream Fork(std::uint64_t index) const;

  std::uint64_t NextU64();
  /// Uniform in [0, 1), 53 random bits.
  double Uniform();
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [lo, hi] (inclusive), unbiased.
  std::int64_t UniformInt(std::int64_t lo, std::int64_t hi);
  /// Standard normal (Box–Muller, no cached second value, so draws stay aligned).
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  /// True with probability p.
  bool Bernoulli(double p) { return Uniform() < p; }
  /// +1 or -1 with equal probability.
  double Sign() { return (NextU64() >> 63) ? 1.0 : -1.0; }

 private:
  std::uint64_t s_[4];
};

/// SplitMix64 finaliser: a bijective 64-bit mix, used to derive seeds.
std::uint64_t MixSeed(std::uint64_t x);

}  // namespace stride
