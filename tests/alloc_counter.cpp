// See alloc_counter.hpp.  glibc's __libc_* entry points do the real work (under
// AddressSanitizer: ASan's allocation hook counts, below).
#include "alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> g_allocs{0};
inline void count() { g_allocs.fetch_add(1, std::memory_order_relaxed); }
}  // namespace

long camtrack::test::alloc_count() { return g_allocs.load(std::memory_order_relaxed); }

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CAMTRACK_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define CAMTRACK_ASAN 1
#endif

#ifdef CAMTRACK_ASAN
// Under AddressSanitizer the allocator is ASan's: replacing malloc and friends
// would bypass it (and crash: ASan's free would get glibc's blocks).  ASan calls
// a hook on every allocation it makes, whatever the function (malloc, calloc,
// realloc, aligned_alloc, posix_memalign, every operator new): count there.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void on_malloc(const volatile void*, std::size_t) { count(); }
void on_free(const volatile void*) {}
const int g_hooks_installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace
#else

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);

void* malloc(std::size_t n) {
    count();
    return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
    count();
    return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
    count();
    return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
    count();
    return __libc_memalign(align, n);
}
void* memalign(std::size_t align, std::size_t n) {
    count();
    return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
    count();
    if (align < sizeof(void*) || (align & (align - 1)) != 0) return EINVAL;
    void* p = __libc_memalign(align, n);
    if (!p) return ENOMEM;
    *out = p;
    return 0;
}
}

namespace {
void* checked(void* p) {
    if (!p) throw std::bad_alloc();
    return p;
}
void* plain(std::size_t n) {
    count();
    return __libc_malloc(n ? n : 1);
}
void* aligned(std::size_t n, std::align_val_t a) {
    count();
    return __libc_memalign(static_cast<std::size_t>(a), n ? n : 1);
}
}  // namespace

void* operator new(std::size_t n) { return checked(plain(n)); }
void* operator new[](std::size_t n) { return checked(plain(n)); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return plain(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return plain(n); }
void* operator new(std::size_t n, std::align_val_t a) { return checked(aligned(n, a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return checked(aligned(n, a)); }
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept { return aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept { return aligned(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
#endif  // CAMTRACK_ASAN
