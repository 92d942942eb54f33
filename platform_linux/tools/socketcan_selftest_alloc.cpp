// The allocation counter of camtrack-socketcan-selftest: every global operator
// new counts.  A translation unit of its own: in socketcan_selftest.cpp, with
// Catch2's implementation, GCC inlines Catch2's new-expressions next to this
// operator delete and reports a (false) -Wmismatched-new-delete.
#include <atomic>
#include <cstdlib>
#include <new>

namespace camtrack::selftest {
unsigned long alloc_count();
}

namespace {
std::atomic<unsigned long> g_allocs{0};
}

unsigned long camtrack::selftest::alloc_count() { return g_allocs.load(); }

void* operator new(std::size_t n) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(n ? n : 1)) return p;
    throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
