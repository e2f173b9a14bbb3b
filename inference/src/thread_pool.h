#pragma once

// Parallel loops of the engine: [0, n) split into contiguous ranges.

#include <algorithm>
#include <cstdint>
#include <thread>
#include <utility>
#include <vector>

namespace stride::inference {

// Runs fn(begin, end) over [0, n) split into `threads` contiguous ranges whose
// boundaries are multiples of `grain`.
// fn(begin, end, k) runs on thread k of at most `threads`.
template <typename Fn>
void ParallelForIndexed(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  const std::int64_t chunks = (n + grain - 1) / grain;
  const int t = static_cast<int>(std::min<std::int64_t>(threads, chunks));
  if (t <= 1) {
    if (n > 0) fn(std::int64_t{0}, n, 0);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(t - 1);
  auto range = [&](int k) {
    const std::int64_t b = chunks * k / t * grain;
    const std::int64_t e = std::min(n, chunks * (k + 1) / t * grain);
    return std::pair<std::int64_t, std::int64_t>{b, e};
  };
  for (int k = 1; k < t; ++k) {
    const std::pair<std::int64_t, std::int64_t> r = range(k);
    pool.emplace_back([&fn, r, k] { fn(r.first, r.second, k); });
  }
  const auto [b0, e0] = range(0);
  fn(b0, e0, 0);
  for (std::thread& th : pool) th.join();
}

template <typename Fn>
void ParallelFor(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  ParallelForIndexed(threads, n, grain, [&fn](std::int64_t b, std::int64_t e, int) { fn(b, e); });
}

}  // namespace stride::inference
