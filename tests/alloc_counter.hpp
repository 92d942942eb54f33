// A counting replacement of every global allocation function (malloc, calloc,
// realloc, aligned_alloc, posix_memalign, memalign and every operator new,
// aligned and nothrow included).  Linked into a test executable, it counts
// every heap allocation of the process (under AddressSanitizer through ASan's
// allocation hook instead: ASan owns the allocator); a test reads alloc_count() before and
// after the code it checks.  (Eigen's EIGEN_RUNTIME_NO_MALLOC guard is an
// eigen_assert: with NDEBUG, as in every Release build, it checks nothing.
// This counter is what makes the no-heap tests fail when code allocates.)
#pragma once

namespace camtrack::test {
/// Heap allocations since the process started (all threads).
long alloc_count();
}  // namespace camtrack::test
