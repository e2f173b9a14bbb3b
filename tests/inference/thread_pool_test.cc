// The engine's persistent thread pool: every index once, nested and
// concurrent parallel loops, slot-indexed ranges.

#include "thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace stride::inference {
namespace {

TEST(ThreadPoolTest, EveryIndexRunsOnceWhateverTheThreadCount) {
  for (int threads : {1, 2, 3, 8}) {
    for (std::int64_t n : {0, 1, 7, 64, 1000, 100003}) {
      std::vector<std::atomic<int>> hits(n);
      ParallelFor(threads, n, 16, [&](std::int64_t b, std::int64_t e) {
        EXPECT_EQ(b % 16, 0);
        for (std::int64_t i = b; i < e; ++i) hits[i].fetch_add(1);
      });
      for (std::int64_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << threads << " " << n;
    }
  }
}

TEST(ThreadPoolTest, IndexedRangesAreContiguousAndOnePerSlot) {
  std::vector<std::atomic<int>> slot_uses(4);
  std::vector<std::atomic<int>> hits(1000);
  ParallelForIndexed(4, 1000, 10, [&](std::int64_t b, std::int64_t e, int k) {
    ASSERT_LT(k, 4);
    slot_uses[k].fetch_add(1);
    for (std::int64_t i = b; i < e; ++i) hits[i].fetch_add(1);
  });
  for (auto& s : slot_uses) EXPECT_EQ(s.load(), 1);
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

// Each thread takes its own contiguous group of tasks first (consecutive
// layers then read what the same core wrote): the caller's group is the
// first. Task 4, the first of the worker's group, waits until task 0 has
// run, so whether or not the worker is awake, only the caller can run task 0.
TEST(ThreadPoolTest, TheCallerTakesTheFirstGroupFirst) {
  for (int round = 0; round < 20; ++round) {
    std::atomic<bool> first_done{false};
    std::vector<std::thread::id> ran(8);
    ParallelFor(2, 8, 1, [&](std::int64_t b, std::int64_t e) {
      for (std::int64_t i = b; i < e; ++i) {
        if (i == 4)
          while (!first_done.load()) std::this_thread::yield();
        ran[i] = std::this_thread::get_id();
        if (i == 0) first_done = true;
      }
    });
    EXPECT_EQ(ran[0], std::this_thread::get_id()) << "round " << round;
  }
}

TEST(ThreadPoolTest, NestedAndConcurrentLoopsFinish) {
  std::atomic<std::int64_t> sum{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c)
    callers.emplace_back([&] {
      for (int r = 0; r < 50; ++r)
        ParallelFor(2, 64, 1, [&](std::int64_t b, std::int64_t e) {
          for (std::int64_t i = b; i < e; ++i)
            ParallelFor(2, 10, 1, [&](std::int64_t b2, std::int64_t e2) { sum += e2 - b2; });
        });
    });
  for (auto& t : callers) t.join();
  EXPECT_EQ(sum.load(), 4 * 50 * 64 * 10);
}

}  // namespace
}  // namespace stride::inference
