// The control step allocates nothing: Eigen's runtime guard forbids it, and a
// counting global operator new / malloc must read zero across many steps.
#include <catch2/catch.hpp>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <random>

#include "camtrack/controller.hpp"
#include "camtrack/estimator.hpp"

namespace {
std::atomic<long> g_allocs{0};
}

extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* malloc(std::size_t n) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t a, std::size_t b) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, std::size_t n) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    return __libc_realloc(p, n);
}
void* operator new(std::size_t n) {
    g_allocs.fetch_add(1, std::memory_order_relaxed);
    void* p = __libc_malloc(n ? n : 1);
    if (!p) throw std::bad_alloc();
    return p;
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace camtrack;

TEST_CASE("the counting allocator sees allocations (the probe works)", "[noheap]") {
    const long before = g_allocs.load();
    int* p = new int(3);
    void* m = std::malloc(64);
    CHECK(g_allocs.load() - before == 2);
    delete p;
    std::free(m);
}

TEST_CASE("the control step allocates nothing", "[noheap]") {
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    Controller c;
    REQUIRE(c.configure(m, ControllerParams{}) == ParamError::Ok);
    ControllerParams other;
    other.task = TaskKind::InertialStereographic;
    Controller c2;
    REQUIRE(c2.configure(m, other) == ParamError::Ok);
    LeaderEstimator est;
    est.configure(EstimatorParams{});
    std::mt19937_64 rng(99u);
    std::printf("noheap seed 99\n");
    std::normal_distribution<double> g;
    StepInput in;
    in.q << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    const long before = g_allocs.load();
    Eigen::internal::set_is_malloc_allowed(false);
    double t = 0;
    for (int n = 0; n < 20000; ++n) {
        t += 0.004;
        const Vec3 p(1.5 + 0.3 * g(rng), 0.4 * g(rng), 1.0 + 0.2 * g(rng));
        est.push(t, p);
        est.estimate(t + 0.01, in.target.p, in.target.v);
        StepOutput out;
        (n % 2 ? c : c2).step(in, out);
        in.q += out.dq;
        in.dq_prev = out.dq;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    CHECK(g_allocs.load() - before == 0);
}
