// A counting global operator new/delete for the real-time allocation test: every heap
// allocation and free made by a thread increments that thread's counters (thread_local, so a
// thread reads its own without a lock; the clock thread reads them from its on_tick).
#include <cstdlib>
#include <new>

namespace alloc_test {
thread_local long g_allocs = 0;
thread_local long g_frees = 0;
long allocs() { return g_allocs; }
long frees() { return g_frees; }
}  // namespace alloc_test

namespace {
void* counted(std::size_t n) {
  ++alloc_test::g_allocs;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void counted_free(void* p) {
  if (p) ++alloc_test::g_frees;
  std::free(p);
}
}  // namespace

void* operator new(std::size_t n) { return counted(n); }
void* operator new[](std::size_t n) { return counted(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++alloc_test::g_allocs;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  ++alloc_test::g_allocs;
  return std::malloc(n ? n : 1);
}
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
