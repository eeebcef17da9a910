// Storage for large working arrays (lookup tables, decoder grids, render buffers) on transparent
// huge pages where the system has them: first touch of such an array then takes a few page faults
// instead of one per 4 KB, which on some machines costs as much as filling it.
#pragma once

#include <cstddef>
#include <memory>
#include <new>
#include <type_traits>
#include <vector>

namespace gonio {

// Advice only: asks for huge pages over the whole 2 MB pages inside [p, p + bytes) (Linux);
// elsewhere, or where transparent huge pages are off, nothing changes.
void request_huge_pages(const void* p, std::size_t bytes);

namespace detail {
void* huge_page_allocate(std::size_t bytes);
void huge_page_free(void* p) noexcept;
}  // namespace detail

// Allocator for std::vector: 64-byte aligned; blocks of 1 MB and more are rounded up to whole
// 2 MB pages, aligned to them and advised for huge pages.
template <class T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) {}
  T* allocate(std::size_t n) {
    if (n > static_cast<std::size_t>(-1) / sizeof(T) / 2) throw std::bad_array_new_length();
    return static_cast<T*>(detail::huge_page_allocate(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t) noexcept { detail::huge_page_free(p); }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const {
    return true;
  }
};

template <class T>
using HugePageVector = std::vector<T, HugePageAllocator<T>>;

// Uninitialised storage for n values (a decoder's working grids), from the ordinary heap so that
// a process decoding again reuses it, with huge pages requested over its whole 2 MB pages.
template <class T>
std::unique_ptr<T[]> huge_page_buffer(std::size_t n) {
  static_assert(std::is_trivially_default_constructible_v<T>);
  std::unique_ptr<T[]> b(new T[n]);
  request_huge_pages(b.get(), n * sizeof(T));
  return b;
}

}  // namespace gonio
