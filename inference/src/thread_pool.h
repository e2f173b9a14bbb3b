#pragma once

// A persistent pool of worker threads for the engine's parallel loops.
//
// Starting threads for every parallel region cost ~20-60 us each, dozens of
// times per map pass; the pool's workers live for the process, spin briefly
// on a generation counter after a job (so back-to-back regions start in
// well under a microsecond) and then sleep on a condition variable.
//
// One caller at a time owns the pool: a second thread that calls Run while
// another's job is in flight, or a call from inside a job, runs its tasks on
// its own thread. Results never depend on which thread runs a task.
//
// A job's tasks fall into one contiguous group per thread; the caller and
// each worker take their own group's tasks first, then help the others.
// Consecutive layers of a map pass split their pixels alike, so a thread
// mostly reads what it wrote itself, from its own core's cache: with tasks
// taken first come first served, a 200 x 200 map pass ran 1.1-1.3 times
// faster on two threads than on one (2 cores of an AMD EPYC, each layer's
// inputs in the other core's L2), where the multiply-adds alone scale 2x.

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace stride::inference {

class ThreadPool {
 public:
  /// The process's pool; workers are started on first need.
  static ThreadPool& Shared();

  ThreadPool() = default;
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Runs task(context, k) for every k in [0, tasks) on up to `threads`
  /// threads, the caller's included; returns when all have finished.
  /// Tasks must not throw.
  void Run(int threads, int tasks, void (*task)(void* context, int k), void* context);

 private:
  void Work(int seat);
  void Grow(int workers);
  // Claims a task of job `generation` in group `group`, whose tasks end at
  // `end` (from the caller's view of the job); -1 when none is left there (or
  // the job is over).
  int ClaimIn(int group, std::uint32_t generation, int end);
  // Runs tasks of job `generation`, seat's group first, until none is left.
  void Drain(int seat, std::uint32_t generation, int tasks, int threads, void (*task)(void*, int),
             void* context);

  std::mutex mutex_;  // guards the job's fields below and the sleep
  std::condition_variable wake_;
  std::vector<std::thread> workers_;
  bool stop_{false};
  int sleeping_{0};
  void (*task_)(void*, int){nullptr};
  void* context_{nullptr};
  int tasks_{0};
  int threads_{0};  // of the current job: its groups
  // Per group (a thread of the job): (generation << 32) | next task index.
  // A claim names its job, so a worker late for one job can never take a
  // task of the next.
  static constexpr int kMaxThreads = 256;
  struct alignas(64) Ticket {  // a cache line each: the threads claim at once
    std::atomic<std::uint64_t> value{0};
  };
  Ticket tickets_[kMaxThreads];
  std::atomic<std::uint32_t> generation_{0};
  std::atomic<int> remaining_{0};  // tasks of the current job not yet finished
  std::mutex owner_;               // held by the caller whose job is in flight
};

/// fn(begin, end, k) over [0, n) split into `threads` contiguous ranges whose
/// boundaries are multiples of `grain`; range k is given to exactly one call,
/// so k may index per-thread scratch.
template <typename Fn>
void ParallelForIndexed(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  const std::int64_t chunks = (n + grain - 1) / grain;
  const int t = static_cast<int>(std::min<std::int64_t>(threads, chunks));
  if (t <= 1) {
    if (n > 0) fn(std::int64_t{0}, n, 0);
    return;
  }
  struct Context {
    const Fn* fn;
    std::int64_t n, grain, chunks;
    int t;
  } context{&fn, n, grain, chunks, t};
  ThreadPool::Shared().Run(
      t, t,
      [](void* p, int k) {
        const Context& c = *static_cast<const Context*>(p);
        const std::int64_t b = c.chunks * k / c.t * c.grain;
        const std::int64_t e = std::min(c.n, c.chunks * (k + 1) / c.t * c.grain);
        (*c.fn)(b, e, k);
      },
      &context);
}

/// fn(begin, end) over [0, n) in ranges whose boundaries are multiples of
/// `grain`, on up to `threads` threads. Split into a few ranges per thread, so
/// a thread that another process slows down does not hold the others up.
template <typename Fn>
void ParallelFor(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  const std::int64_t chunks = (n + grain - 1) / grain;
  if (threads <= 1 || chunks <= 1) {
    if (n > 0) fn(std::int64_t{0}, n);
    return;
  }
  const int tasks = static_cast<int>(std::min<std::int64_t>(4 * threads, chunks));
  struct Context {
    const Fn* fn;
    std::int64_t n, grain, chunks;
    int tasks;
  } context{&fn, n, grain, chunks, tasks};
  ThreadPool::Shared().Run(
      threads, tasks,
      [](void* p, int k) {
        const Context& c = *static_cast<const Context*>(p);
        const std::int64_t b = c.chunks * k / c.tasks * c.grain;
        const std::int64_t e = std::min(c.n, c.chunks * (k + 1) / c.tasks * c.grain);
        (*c.fn)(b, e);
      },
      &context);
}

}  // namespace stride::inference
