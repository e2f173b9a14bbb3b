#pragma once

// A work queue over threads, for jobs of many independent items (dataset
// samples, benchmark courses).

#include <cstddef>
#include <functional>

namespace stride {

/// Calls body(thread, k) once for every k in [0, n), in increasing order of
/// start, on min(threads, n) threads; `thread` in [0, threads) says which, so
/// a body can keep per-thread state. The first exception a body throws stops
/// the threads from starting further items and is rethrown once all have
/// finished their current one. threads < 1 counts as 1.
void ParallelFor(std::size_t n, int threads,
                 const std::function<void(int thread, std::size_t k)>& body);

}  // namespace stride
