// The control step and the estimator allocate nothing: a counting replacement
// of every allocation function (alloc_counter.cpp: malloc and friends, every
// operator new, aligned included) must read zero across many steps.  (Eigen's
// runtime guard, EIGEN_RUNTIME_NO_MALLOC with set_is_malloc_allowed(false), is
// also on here, but it is an eigen_assert: in a Release build (NDEBUG) it
// checks nothing, so the counter is the test.)  The whole Follower::cycle, in
// every state and fault, is counted the same way in the random-fault test
// (test_invariants.cpp).
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <random>

#include "camtrack/controller.hpp"
#include "camtrack/estimator.hpp"
#include "alloc_counter.hpp"

using camtrack::test::alloc_count;

using namespace camtrack;

namespace {
// the pointers escape through here, so the compiler cannot elide an allocation
void* volatile g_sink;
template <typename P>
P* keep(P* p) {
    g_sink = p;
    return p;
}
}  // namespace

TEST_CASE("the counting allocator sees every kind of allocation (the probe works)", "[noheap]") {
    struct alignas(64) Wide {
        double v[8];
    };
    // counts first, checks after (a failed CHECK allocates for its message)
    long n[10];
    const long before = alloc_count();
    int* p = keep(new int(3));
    n[0] = alloc_count() - before;
    int* a = keep(new int[4]);
    n[1] = alloc_count() - before;
    Wide* w = keep(new Wide());  // aligned new (std::align_val_t)
    n[2] = alloc_count() - before;
    int* nt = keep(new (std::nothrow) int(4));
    n[3] = alloc_count() - before;
    void* m = keep(std::malloc(64));
    void* c = keep(std::calloc(4, 16));
    m = keep(std::realloc(m, 128));
    n[4] = alloc_count() - before;
    void* al = keep(std::aligned_alloc(64, 128));
    n[5] = alloc_count() - before;
    void* pm = nullptr;
    const int pm_rc = posix_memalign(&pm, 64, 128);
    keep(pm);
    n[6] = alloc_count() - before;
    {
        // Eigen's own aligned allocation (a dynamic-size matrix)
        Eigen::MatrixXd d(8, 8);
        keep(d.data());
        n[7] = alloc_count() - before;
    }
    CHECK(n[0] == 1);
    CHECK(n[1] == 2);
    CHECK(n[2] == 3);
    CHECK(n[3] == 4);
    CHECK(n[4] == 7);
    CHECK(n[5] == 8);
    CHECK(pm_rc == 0);
    CHECK(n[6] == 9);
    CHECK(n[7] == 10);
    CHECK(reinterpret_cast<std::uintptr_t>(w) % 64 == 0);
    CHECK(reinterpret_cast<std::uintptr_t>(al) % 64 == 0);
    CHECK(reinterpret_cast<std::uintptr_t>(pm) % 64 == 0);
    delete p;
    delete[] a;
    delete w;
    delete nt;
    std::free(m);
    std::free(c);
    std::free(al);
    std::free(pm);
}

TEST_CASE("the control step and the leader estimator allocate nothing", "[noheap]") {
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
    const long before = alloc_count();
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
        in.ddq_prev = out.dq - in.dq_prev;
        in.dq_prev = out.dq;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    CHECK(alloc_count() - before == 0);
}
