#include "tests/bench/allocation_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

// In a file of their own so that no caller inlines them: GCC 12 would then pair the
// malloc and the free across the inlined bodies and warn of a mismatched new/delete.
namespace {
std::atomic<uint64_t> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t /*size*/) noexcept {
  std::free(p);
}

namespace ostd::bench {

uint64_t allocations_so_far() {
  return g_allocations.load(std::memory_order_relaxed);
}

}  // namespace ostd::bench
