// A counting global operator new/delete for the no-allocation test of the board driver:
// every heap allocation and free this thread makes while counting() is on is counted.
#include <cstdlib>
#include <new>

namespace dt {
thread_local bool g_counting = false;
thread_local long g_allocs = 0, g_frees = 0;
void counting(bool on) { g_counting = on; }
long allocs() { return g_allocs; }
long frees() { return g_frees; }
}  // namespace dt

namespace {
void* take(std::size_t n) {
  if (dt::g_counting) ++dt::g_allocs;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void give(void* p) noexcept {
  if (p && dt::g_counting) ++dt::g_frees;
  std::free(p);
}
}  // namespace

void* operator new(std::size_t n) { return take(n); }
void* operator new[](std::size_t n) { return take(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  if (dt::g_counting) ++dt::g_allocs;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  if (dt::g_counting) ++dt::g_allocs;
  return std::malloc(n ? n : 1);
}
void operator delete(void* p) noexcept { give(p); }
void operator delete[](void* p) noexcept { give(p); }
void operator delete(void* p, std::size_t) noexcept { give(p); }
void operator delete[](void* p, std::size_t) noexcept { give(p); }
