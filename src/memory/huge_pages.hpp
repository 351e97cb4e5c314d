// Memory for the large tables that a frame reads at random (the shape predictor's 65 MB of
// leaf vectors, the transfer's per-pixel tables): backed by transparent huge pages where the
// kernel offers them (its "madvise" or "always" mode). With 4 KB pages nearly every such read
// also misses the TLB; with 2 MB pages a table needs a few dozen entries.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace persona {

inline constexpr std::size_t kHugePage = std::size_t(2) << 20;
inline constexpr std::size_t kHugePageFrom = kHugePage / 2;  // smaller blocks: operator new

/// A std::allocator that places blocks of half a huge page or more on whole huge pages
/// (2 MB-aligned, advised MADV_HUGEPAGE; a kernel without them gives ordinary pages) and
/// smaller ones where operator new does.
template <class T>
struct HugePageAllocator {
  using value_type = T;

  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kHugePageFrom) return static_cast<T*>(::operator new(bytes));
    const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* p = std::aligned_alloc(kHugePage, rounded);
    if (!p) throw std::bad_alloc();
    madvise(p, rounded, MADV_HUGEPAGE);  // advice only: refused, the pages are ordinary ones
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) {
    if (n * sizeof(T) < kHugePageFrom)
      ::operator delete(p);
    else
      std::free(p);
  }

  template <class U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
  template <class U>
  bool operator!=(const HugePageAllocator<U>&) const {
    return false;
  }
};

/// A vector on huge pages (see HugePageAllocator).
template <class T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

}  // namespace persona
