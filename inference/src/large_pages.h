#pragma once

// An allocator for the map pass's large buffers (hundreds of MB on a 40 m
// map): blocks of 2 MiB and more are 2 MiB aligned and, on Linux, marked for
// transparent huge pages. A first map pass then takes a page fault per 2 MiB
// instead of per 4 KiB; where faults are slow (a virtual machine) the first
// pass of a 1000 x 1000 map spent more time in them than in its convolutions.
// Smaller blocks come from operator new.

#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace stride::inference {

template <typename T>
struct LargePageAllocator {
  using value_type = T;
  static constexpr std::size_t kPage = std::size_t{2} << 20;

  LargePageAllocator() = default;
  template <typename U>
  LargePageAllocator(const LargePageAllocator<U>&) noexcept {}  // NOLINT: rebinding

  static std::size_t Rounded(std::size_t n) { return (n * sizeof(T) + kPage - 1) / kPage * kPage; }

  T* allocate(std::size_t n) {
    if (n > static_cast<std::size_t>(-1) / sizeof(T) / 2) throw std::bad_alloc();
    if (n * sizeof(T) < kPage) return static_cast<T*>(::operator new(n * sizeof(T)));
    void* p = std::aligned_alloc(kPage, Rounded(n));
    if (p == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    madvise(p, Rounded(n), MADV_HUGEPAGE);  // advice only: its failure changes nothing
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < kPage) {
      ::operator delete(p);
    } else {
      std::free(p);
    }
  }
  template <typename U>
  bool operator==(const LargePageAllocator<U>&) const noexcept {
    return true;
  }
};

}  // namespace stride::inference
