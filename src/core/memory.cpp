// Huge-page storage for large working arrays (see gonio/core/memory.hpp).
#include "gonio/core/memory.hpp"

#include <cstdint>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace gonio {

namespace {
constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kHugeFrom = std::size_t{1} << 20;
}  // namespace

void request_huge_pages([[maybe_unused]] const void* p, [[maybe_unused]] std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t lo = (begin + kHugePage - 1) & ~(std::uintptr_t{kHugePage} - 1);
  const std::uintptr_t hi = (begin + bytes) & ~(std::uintptr_t{kHugePage} - 1);
  if (hi > lo) (void)::madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);
#endif
}

namespace detail {

void* huge_page_allocate(std::size_t bytes) {
  const std::size_t align = bytes >= kHugeFrom ? kHugePage : 64;
  const std::size_t rounded = bytes == 0 ? align : (bytes + align - 1) / align * align;
  if (rounded < bytes) throw std::bad_alloc();
  void* p = std::aligned_alloc(align, rounded);
  if (!p) throw std::bad_alloc();
  if (align == kHugePage) request_huge_pages(p, rounded);
  return p;
}

void huge_page_free(void* p) noexcept {
  std::free(p);
}

}  // namespace detail

}  // namespace gonio
