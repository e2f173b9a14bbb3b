#include "thread_pool.h"

#include <chrono>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace stride::inference {
namespace {

// Set on pool workers and on a caller while its job runs: a parallel loop
// inside a task runs inline.
thread_local bool in_pool = false;

inline void Pause() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// How long a worker spins for the next job before it sleeps: the gaps between
// the parallel regions of one map pass are a few microseconds; between map
// passes the worker sleeps and costs nothing.
constexpr auto kSpin = std::chrono::microseconds(50);

}  // namespace

ThreadPool& ThreadPool::Shared() {
  // Never destroyed: workers may still be parked at exit.
  static ThreadPool* pool = new ThreadPool;
  return *pool;
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    generation_.fetch_add(1, std::memory_order_release);
  }
  wake_.notify_all();
  for (std::thread& w : workers_) w.join();
}

void ThreadPool::Grow(int workers) {
  while (static_cast<int>(workers_.size()) < workers) {
    const int seat = static_cast<int>(workers_.size()) + 1;  // the caller has seat 0
    workers_.emplace_back([this, seat] { Work(seat); });
  }
}

int ThreadPool::ClaimIn(int group, std::uint32_t generation, int end) {
  std::atomic<std::uint64_t>& ticket = tickets_[group].value;
  std::uint64_t t = ticket.load(std::memory_order_acquire);
  while (static_cast<std::uint32_t>(t >> 32) == generation &&
         static_cast<int>(t & 0xffffffffu) < end) {
    if (ticket.compare_exchange_weak(t, t + 1, std::memory_order_acq_rel))
      return static_cast<int>(t & 0xffffffffu);
  }
  return -1;
}

void ThreadPool::Drain(int seat, std::uint32_t generation, int tasks, int threads,
                       void (*task)(void*, int), void* context) {
  for (int i = 0; i < threads; ++i) {
    const int group = (seat + i) % threads;
    const int end = static_cast<int>(static_cast<std::int64_t>(tasks) * (group + 1) / threads);
    for (int k; (k = ClaimIn(group, generation, end)) >= 0;) {
      task(context, k);
      remaining_.fetch_sub(1, std::memory_order_acq_rel);
    }
  }
}

void ThreadPool::Work(int seat) {
  in_pool = true;
  std::uint32_t seen = generation_.load(std::memory_order_acquire);
  for (;;) {
    // Spin, then sleep, until a new job is published.
    const auto spin_until = std::chrono::steady_clock::now() + kSpin;
    int polls = 0;
    while (generation_.load(std::memory_order_acquire) == seen) {
      Pause();
      if (++polls % 64 == 0 && std::chrono::steady_clock::now() > spin_until) {
        std::unique_lock<std::mutex> lock(mutex_);
        ++sleeping_;
        wake_.wait(lock, [&] { return generation_.load(std::memory_order_relaxed) != seen; });
        --sleeping_;
        break;
      }
    }
    std::uint32_t generation;
    void (*task)(void*, int);
    void* context;
    int tasks, threads;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) return;
      generation = generation_.load(std::memory_order_relaxed);
      task = task_, context = context_, tasks = tasks_, threads = threads_;
    }
    seen = generation;
    // Only as many threads as the caller asked for take part.
    if (seat < threads) Drain(seat, generation, tasks, threads, task, context);
  }
}

void ThreadPool::Run(int threads, int tasks, void (*task)(void*, int), void* context) {
  std::unique_lock<std::mutex> owner(owner_, std::defer_lock);
  threads = std::min({threads, tasks, kMaxThreads});
  if (threads <= 1 || in_pool || !owner.try_lock()) {
    for (int k = 0; k < tasks; ++k) task(context, k);
    return;
  }
  Grow(threads - 1);
  std::uint32_t generation;
  bool notify;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation = generation_.load(std::memory_order_relaxed) + 1;
    task_ = task, context_ = context, tasks_ = tasks, threads_ = threads;
    remaining_.store(tasks, std::memory_order_relaxed);
    for (int g = 0; g < threads; ++g) {
      const auto begin = static_cast<std::uint64_t>(static_cast<std::int64_t>(tasks) * g / threads);
      tickets_[g].value.store(static_cast<std::uint64_t>(generation) << 32 | begin,
                              std::memory_order_release);
    }
    generation_.store(generation, std::memory_order_release);
    notify = sleeping_ > 0;
  }
  if (notify) wake_.notify_all();
  in_pool = true;
  // The caller works too: on a busy machine it may finish the job alone.
  Drain(0, generation, tasks, threads, task, context);
  for (int polls = 0; remaining_.load(std::memory_order_acquire) > 0; ++polls) {
    if (polls < 512) {
      Pause();
    } else {
      std::this_thread::yield();
    }
  }
  in_pool = false;
}

}  // namespace stride::inference
