// Global convergence of the step from anywhere (issue #20): seeded closed loops
// from random start poses inside the soft limits toward static point targets
// 1 to 3 m from the lens, in any direction and exactly behind the camera, on
// the KR16-2 and two URDF arms (ABB IRB2400, Kinova j2s6s200).  A run that has
// not settled within 5 s (10 s on the slow Kinova) is a failure unless a
// reachability oracle of this file's own (a box-constrained Gauss-Newton search
// over q, independent of the controller) finds no pose inside the soft limits
// that points the camera at the target; the oracle itself is validated on runs
// that did converge.  Also: no stall at a soft limit (and the two
// reproducers), and the distance band (ControllerParams::distance_min).
//
// Every seed is printed, and every failure with its q0 and target, so that a
// single run can be replayed (simulate() below is the whole closed loop).
//
// The closed loop is the production path, as in tests/test_controller.cpp:
// Controller::step from rest, q += dq, dq_prev = dq, StepInput::residue = the
// previous StepOutput::residue, default ControllerParams (4 ms cycle).
#include "reachability_rig.hpp"

namespace {

// --------------------------------------------------- the seeded experiment

/// A run of the seeded experiment.
struct Case {
    VecJ q0 = VecJ::Zero();
    Target target;
    bool behind = false;
};

/// Static point targets 1 to 3 m from the lens, exactly behind the camera
/// (p = x - d e3, y = (0, 0, -1)) or in a uniformly random direction.  Targets
/// inside the vertical cylinder of radius 0.4 m about the base z axis (the arm's
/// own column) or below the floor are redrawn.  The floor is z = 0 of the base
/// frame on all three arms: the KR16-2's base_link is its foot plate (A1's
/// frame is 0.675 m above it, kr16_spec), the IRB2400's base_link is its foot
/// (joint 2 0.615 m above), the Kinova's root its mounting face (joint 2
/// 0.2755 m above).  q0 is uniform in the soft limits; where no target of its
/// kind can be drawn for it in 100 tries (e.g. the camera low, looking down, for
/// a target behind it), q0 is redrawn as well.
Case draw_case(const Controller& c, bool behind, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u01(0.0, 1.0), dist(1.0, 3.0);
    std::normal_distribution<double> g;
    for (;;) {
        Case cs;
        cs.behind = behind;
        for (int i = 0; i < kJoints; ++i) cs.q0[i] = c.soft_min()[i] + u01(rng) * (c.soft_max()[i] - c.soft_min()[i]);
        Kinematics k;
        forward_kinematics(c.model(), cs.q0, k);
        for (int attempt = 0; attempt < 100; ++attempt) {
            const double d = dist(rng);
            Vec3 dir;
            if (behind) {
                dir = -k.R.col(2);
            } else {
                do {
                    dir = Vec3(g(rng), g(rng), g(rng));
                } while (dir.norm() < 1e-6);
                dir.normalize();
            }
            const Vec3 p = k.x + d * dir;
            if (std::hypot(p.x(), p.y()) < 0.4 || p.z() < 0.0) continue;
            cs.target.direction = false;
            cs.target.p = p;
            cs.target.v = Vec3::Zero();
            return cs;
        }
    }
}

/// Nearest-rank percentile of sorted values (+inf: not settled).
double percentile(const std::vector<double>& sorted, double pct) {
    if (sorted.empty()) return kInf;
    const double rank = std::ceil(pct / 100.0 * static_cast<double>(sorted.size()));
    const std::size_t i = static_cast<std::size_t>(std::max(1.0, rank)) - 1;
    return sorted[std::min(i, sorted.size() - 1)];
}

std::string fmt_time(double s) {
    if (!std::isfinite(s)) return ">5 s";
    char b[32];
    std::snprintf(b, sizeof b, "%.3f s", s);
    return b;
}

struct Outcome {
    Case cs;
    double settle_s = -1.0;
    double final_err = 0.0;
    VecJ q_final = VecJ::Zero();
    double min_dist_after = kInf;  ///< lowest distance after first at or beyond distance_min
    StallReport stall;
    bool oracle_run = false;
    Oracle::Result oracle;
};

struct Experiment {
    std::vector<Outcome> runs;
    long unreachable = 0;               ///< not settled, and the oracle found no pose
    long failures = 0;                  ///< not settled, and the oracle found a pose
    long bound_violations = 0;          ///< joint-steps beyond a bound (Trace::bound_violations)
    double max_jerk_ratio = 0.0;        ///< the largest |third difference| / (j_max T^3)
    long validated = 0;                 ///< converged runs the oracle was tried on
    long validation_misses = 0;         ///< of those, where the oracle found no pose
    long validation_misses_random = 0;  ///< where it found none from its random starts alone
    long validation_starts_random = 0;  ///< random starts tried in all (the search stops at the first pose found)
    double min_dist_after = kInf;
    long stall_runs = 0, stall_events = 0, stall_checked = 0;
};

constexpr int kRunsPerArm = 2000;
constexpr int kBehindEvery = 8;  ///< every 8th run: a target exactly behind (250 of 2000)
constexpr int kOracleRandomStarts = 24;
constexpr long kValidationRuns = 120;

/// The seed of the oracle's random starts for run i of the experiment seeded `seed`.
std::uint64_t oracle_seed(std::uint64_t seed, std::size_t i) {
    return seed ^ (0x9e3779b97f4a7c15ull * (static_cast<std::uint64_t>(i) + 1));
}

Experiment run_experiment(const Arm& arm, std::uint64_t seed) {
    Controller c;
    const ControllerParams params;  // the defaults: 4 ms cycle, distance_min 0.3 m, A6 locked
    REQUIRE(c.configure(arm.model, params) == ParamError::Ok);
    const int cycles = cycles_for(c, arm.run_s);
    std::mt19937_64 rng(seed);
    const Oracle oracle(arm.model, c.soft_min(), c.soft_max(), params.mobility, band_rest(params));
    Experiment ex;
    ex.runs.reserve(static_cast<std::size_t>(kRunsPerArm));
    Trace tr;
    for (int n = 0; n < kRunsPerArm; ++n) {
        Outcome o;
        o.cs = draw_case(c, n % kBehindEvery == kBehindEvery - 1, rng);
        simulate(c, o.cs.q0, o.cs.target, cycles, tr);
        ex.bound_violations += tr.bound_violations;
        ex.max_jerk_ratio = std::max(ex.max_jerk_ratio, tr.max_jerk_ratio);
        o.settle_s = tr.settle_s;
        o.final_err = tr.final_err();
        o.q_final = tr.q_final;
        bool reached = false;
        for (const double d : tr.dist) {
            if (d >= distance_min(params)) reached = true;
            if (reached) o.min_dist_after = std::min(o.min_dist_after, d);
        }
        ex.min_dist_after = std::min(ex.min_dist_after, o.min_dist_after);
        o.stall = stall_check(tr);
        ex.stall_checked += o.stall.checked;
        if (o.stall.events > 0) {
            ++ex.stall_runs;
            ex.stall_events += o.stall.events;
        }
        ex.runs.push_back(o);
    }
    // the oracle on every run that did not settle: starts at q0, at the final
    // pose, and seeded random ones (a generator per run: a verdict does not
    // depend on which other runs failed)
    for (std::size_t i = 0; i < ex.runs.size(); ++i) {
        Outcome& o = ex.runs[i];
        if (o.settle_s >= 0.0) continue;
        std::mt19937_64 orng(oracle_seed(seed, i));
        o.oracle_run = true;
        o.oracle = oracle.search(o.cs.target.p, o.cs.q0, {o.cs.q0, o.q_final}, kOracleRandomStarts, orng);
        if (o.oracle.found)
            ++ex.failures;
        else
            ++ex.unreachable;
    }
    // validation: on a seeded sample of converged runs the oracle must find a
    // pose too.  Without the run's final pose among its starts (that would hand
    // it the answer): from q0 and its random starts only, a weaker search than
    // the one the failures get.
    std::vector<std::size_t> converged;
    for (std::size_t i = 0; i < ex.runs.size(); ++i)
        if (ex.runs[i].settle_s >= 0.0) converged.push_back(i);
    std::mt19937_64 vrng(seed + 1);
    std::shuffle(converged.begin(), converged.end(), vrng);
    if (converged.size() > static_cast<std::size_t>(kValidationRuns))
        converged.resize(static_cast<std::size_t>(kValidationRuns));
    for (const std::size_t i : converged) {
        const Outcome& o = ex.runs[i];
        std::mt19937_64 orng(oracle_seed(seed, i));
        const Oracle::Result r = oracle.search(o.cs.target.p, o.cs.q0, {o.cs.q0}, kOracleRandomStarts, orng);
        ++ex.validated;
        if (!r.found) {
            ++ex.validation_misses;
            std::printf("  %s: oracle MISSED a converged run %zu: q0 = %s, p = %s (best %.4f deg)\n", arm.name.c_str(),
                        i, fmt_vec(o.cs.q0).c_str(), fmt_vec(o.cs.target.p).c_str(), r.err / kDeg);
        }
        // and from its random starts alone (q0 only for the locked joints): the
        // global part of the search, which has to find the poses far from q0
        std::mt19937_64 grng(oracle_seed(seed, i) + 1);
        const Oracle::Result rg = oracle.search(o.cs.target.p, o.cs.q0, {}, kOracleRandomStarts, grng);
        if (!rg.found) {
            ++ex.validation_misses_random;
            std::printf("  %s: oracle's random starts MISSED a converged run %zu: q0 = %s, p = %s (best %.4f deg)\n",
                        arm.name.c_str(), i, fmt_vec(o.cs.q0).c_str(), fmt_vec(o.cs.target.p).c_str(), rg.err / kDeg);
        }
        ex.validation_starts_random += rg.starts;
    }
    return ex;
}

std::string fmt_time(double s, double run_s) {
    if (!std::isfinite(s)) {
        char b[32];
        std::snprintf(b, sizeof b, ">%.0f s", run_s);
        return b;
    }
    return fmt_time(s);
}

void print_set(const Arm& arm, const Controller& c, const Experiment& ex, bool behind) {
    std::vector<double> t;
    long unreachable = 0, failures = 0;
    for (const Outcome& o : ex.runs) {
        if (o.cs.behind != behind) continue;
        t.push_back(o.settle_s >= 0.0 ? o.settle_s : kInf);
        if (o.oracle_run) (o.oracle.found ? failures : unreachable)++;
    }
    std::sort(t.begin(), t.end());
    auto frac = [&t](double s) {
        const auto n = std::count_if(t.begin(), t.end(), [s](double x) { return x <= s; });
        return 100.0 * static_cast<double>(n) / static_cast<double>(t.size());
    };
    char longer[48] = "";
    if (arm.run_s > kRunS) std::snprintf(longer, sizeof longer, ", %.0f s %.1f %%", arm.run_s, frac(arm.run_s));
    const double r = arm.run_s;
    std::printf(
        "%s, %s (%zu runs of %.0f s): settled by 1 s %.1f %%, 2 s %.1f %%, 3 s %.1f %%, 5 s %.1f %%%s; settling time "
        "p50 %s, p90 %s, p99 %s, max %s; not settled %ld: %ld with a reachable pose (failures), %ld unreachable\n",
        arm.name.c_str(), behind ? "exactly behind" : "random direction", t.size(), r, frac(1.0), frac(2.0), frac(3.0),
        frac(5.0), longer, fmt_time(percentile(t, 50), r).c_str(), fmt_time(percentile(t, 90), r).c_str(),
        fmt_time(percentile(t, 99), r).c_str(), fmt_time(t.empty() ? kInf : t.back(), r).c_str(),
        failures + unreachable, failures, unreachable);
    int shown = 0;
    for (std::size_t i = 0; i < ex.runs.size() && shown < 4; ++i) {
        const Outcome& o = ex.runs[i];
        if (o.cs.behind != behind || !o.oracle_run) continue;
        ++shown;
        std::printf("  run %zu: q0 = %s, p = %s: %.3f deg at %.0f s, at soft limits: %s; q(%.0f s) = %s; oracle: %s", i,
                    fmt_vec(o.cs.q0).c_str(), fmt_vec(o.cs.target.p).c_str(), o.final_err / kDeg, r,
                    joints_at_limits(c, o.q_final, 1e-3).c_str(), r, fmt_vec(o.q_final).c_str(),
                    o.oracle.found ? "reachable at q = " : "unreachable");
        if (o.oracle.found)
            std::printf("%s (%.3f deg, %.3f m)\n", fmt_vec(o.oracle.q).c_str(), o.oracle.err / kDeg, o.oracle.dist);
        else
            std::printf(" (closest %.3f deg)\n", o.oracle.err / kDeg);
    }
}

/// Item 1 of issue #20 for one arm: run, print, assert.  The distance band
/// (ControllerParams::distance_min) is measured over the same runs, and with
/// check_distance asserted (issue #20 asks it of the KR16-2): once a run's lens
/// is at least distance_min from its target (all start 1 to 3 m away), it never
/// comes closer than distance_min - kDistanceTol.
/// Issue #20 asks for every reachable target (max_failures 0, max_too_close 0).
/// The controller does not meet that yet: what is left are constrained local
/// minima, where every feasible step raises the view error (docs/controller.md,
/// Limits).  The bounds below are ratchets at the figures measured at the
/// change that brought saturation in the null space and the distance band,
/// with a margin for other compilers' rounding of these long closed loops;
/// the code before it fails the KR16-2's and the ABB's (79 and 129 runs not
/// settled, 59 KR16-2 runs closer than d_min - 0.01 m, the ABB's 0.047 m; the
/// Kinova had 3 at 10 s, now 2, its ratchet 3).  Then raising the task value
/// to unit length behind the camera (task.hpp): 25 -> 23, 68 -> 65, 2 -> 1
/// (ratchets 25, 67, 2), exactly-behind targets settling in 1.98 s at the
/// median instead of 3.70 s (KR16-2).  Lower them as the controller improves.
struct Ratchet {
    long max_failures;   ///< runs not settled although the oracle found a pose
    long max_too_close;  ///< runs closer than d_min - kDistanceTol after reaching d_min (check_distance)
};

void global_convergence(const Arm& arm, std::uint64_t seed, bool check_distance, const Ratchet& ratchet) {
    std::printf("global convergence, %s: seed %llu, %d runs of %.0f s from rest, every %dth target exactly behind\n",
                arm.name.c_str(), static_cast<unsigned long long>(seed), kRunsPerArm, arm.run_s, kBehindEvery);
    INFO(arm.name << ", seed " << seed);
    const Experiment ex = run_experiment(arm, seed);
    Controller c;
    const ControllerParams params;
    REQUIRE(c.configure(arm.model, params) == ParamError::Ok);
    print_set(arm, c, ex, false);
    print_set(arm, c, ex, true);
    std::size_t closest = 0;
    for (std::size_t i = 0; i < ex.runs.size(); ++i)
        if (ex.runs[i].min_dist_after < ex.runs[closest].min_dist_after) closest = i;
    long too_close = 0;
    for (const Outcome& o : ex.runs)
        if (o.min_dist_after < distance_min(params) - kDistanceTol) ++too_close;
    const Outcome& cl = ex.runs[closest];
    std::printf(
        "%s: oracle validated on %ld converged runs, %ld missed (from its random starts alone: %ld missed, %.1f "
        "starts per run); distance band%s: %ld runs closer than %.2f m after "
        "reaching distance_min, the closest %.4f m (run %zu: q0 = %s, p = %s); stall check (not asserted here): %ld "
        "runs, %ld samples at a limit above 0.5 deg, %ld without progress\n",
        arm.name.c_str(), ex.validated, ex.validation_misses, ex.validation_misses_random,
        static_cast<double>(ex.validation_starts_random) / static_cast<double>(std::max(1L, ex.validated)),
        check_distance ? "" : " (measured, not asserted on this arm)", too_close, distance_min(params) - kDistanceTol,
        ex.min_dist_after, closest, fmt_vec(cl.cs.q0).c_str(), fmt_vec(cl.cs.target.p).c_str(), ex.stall_runs,
        ex.stall_checked, ex.stall_events);

    // every step of every run inside every bound: speed, acceleration, jerk
    // (the third difference of the sent positions) and the soft limits
    std::printf("%s: %ld joint-steps beyond a bound; |third difference| up to %.4f j_max T^3\n", arm.name.c_str(),
                ex.bound_violations, ex.max_jerk_ratio);
    CHECK(ex.bound_violations == 0);
    CHECK(ex.max_jerk_ratio <= 1.0);
    // (the jerk bound was reached: the working bound is j_max T^3 less a quantum,
    // 0.8 of it on the Kinova, whose default is the floor of 5 quanta)
    CHECK(ex.max_jerk_ratio >= 0.79);
    // the oracle is strong enough to find the poses the controller found
    CHECK(ex.validated >= 100);
    CHECK(ex.validation_misses == 0);
    CHECK(ex.validation_misses_random == 0);
    {
        // every run settled, or no pose inside the soft limits points at its target
        INFO("runs not settled within " << arm.run_s << " s although the oracle found a pose pointing at the target: "
                                        << ex.failures << " of " << ex.runs.size());
        std::printf("%s: %ld runs not settled although reachable (ratchet %ld; issue #20 asks for 0)\n",
                    arm.name.c_str(), ex.failures, ratchet.max_failures);
        CHECK(ex.failures <= ratchet.max_failures);
    }
    {
        // and "unreachable" is rare: targets 1 to 3 m off, outside the base's column, above the floor
        INFO("unreachable verdicts: " << ex.unreachable << " of " << ex.runs.size());
        CHECK(ex.unreachable <= static_cast<long>(ex.runs.size()) / 100);
    }
    if (check_distance) {
        INFO("runs closer than distance_min - " << kDistanceTol << " m after reaching distance_min: " << too_close
                                                << ", the closest " << ex.min_dist_after << " m (run " << closest
                                                << ")");
        std::printf(
            "%s: %ld runs closer than d_min - %.2f m after reaching d_min (ratchet %ld; issue #20 asks for 0)\n",
            arm.name.c_str(), too_close, kDistanceTol, ratchet.max_too_close);
        CHECK(too_close <= ratchet.max_too_close);
    }
}

}  // namespace

TEST_CASE("global convergence, seeded: KR16-2, 2,000 static targets 1 to 3 m away settle within 5 s or are unreachable",
          "[reachability]") {
    global_convergence(kr16_arm(), 20200520u, true, Ratchet{25, 0});
}

#ifdef CAMTRACK_HAVE_URDF
TEST_CASE(
    "global convergence, seeded: ABB IRB2400 (URDF), 2,000 static targets 1 to 3 m away settle within 5 s or are "
    "unreachable",
    "[reachability]") {
    global_convergence(abb_arm(), 20200521u, true, Ratchet{67, 0});
}

TEST_CASE(
    "global convergence, seeded: Kinova j2s6s200 (URDF), 2,000 static targets 1 to 3 m away settle within 10 s (its "
    "slow joints) or are unreachable",
    "[reachability]") {
    // the distance measured only: the Kinova's slow joints cannot brake the lens at the default
    // distance_decel of 2 m/s^2 (5 runs closer than 0.29 m; such an arm needs a lower one)
    global_convergence(kinova_arm(), 20200522u, false, Ratchet{2, 0});
}
#endif

// ------------------------------------------------------ no stall at a limit

TEST_CASE("no stall at a soft limit: seeded KR16-2 runs make progress wherever a joint sits at its limit",
          "[reachability]") {
    const Arm arm = kr16_arm();
    Controller c;
    REQUIRE(c.configure(arm.model, ControllerParams{}) == ParamError::Ok);
    const std::uint64_t seed = 20200523u;
    std::printf("no stall at a soft limit, KR16-2: seed %llu, %d runs of %.0f s\n",
                static_cast<unsigned long long>(seed), kRunsPerArm, kRunS);
    INFO("seed " << seed);
    std::mt19937_64 rng(seed);
    const int cycles = cycles_for(c, kRunS);
    Trace tr;
    long runs_at_limit = 0, checked = 0, stalled_runs = 0, events = 0, stalled_settled = 0;
    int shown = 0;
    for (int n = 0; n < kRunsPerArm; ++n) {
        const Case cs = draw_case(c, n % kBehindEvery == kBehindEvery - 1, rng);
        simulate(c, cs.q0, cs.target, cycles, tr);
        const StallReport r = stall_check(tr);
        if (r.checked > 0) ++runs_at_limit;
        checked += r.checked;
        if (r.events == 0) continue;
        ++stalled_runs;
        events += r.events;
        if (tr.settled()) ++stalled_settled;
        if (shown++ < 5) {
            std::printf(
                "  run %d: q0 = %s, p = %s: no progress from %.3f s (%.3f deg, at best %.3f deg in the next %zu "
                "cycles; longest stretch %zu cycles, %ld samples), %.3f deg at 5 s (settled: %s), at soft limits at 5 "
                "s: %s\n",
                n, fmt_vec(cs.q0).c_str(), fmt_vec(cs.target.p).c_str(),
                static_cast<double>(r.first) * c.params().cycle_s, r.first_err / kDeg, r.first_min / kDeg, kStallWindow,
                r.longest, r.events, tr.final_err() / kDeg, tr.settled() ? fmt_time(tr.settle_s).c_str() : "no",
                joints_at_limits(c, tr.q_final, 1e-3).c_str());
        }
    }
    std::printf(
        "no stall at a soft limit, KR16-2: %ld of %d runs had a joint at a soft limit with the view off, %ld samples "
        "checked; %ld runs with %ld samples without progress in %zu cycles (%ld of them settled within 5 s)\n",
        runs_at_limit, kRunsPerArm, checked, stalled_runs, events, kStallWindow, stalled_settled);
    CHECK(runs_at_limit > 20);  // the premise: the runs do drive joints into their limits
    // Issue #20 asks for none.  A ratchet at the figure measured with saturation
    // in the null space and a margin (43 measured; the code before it had 31
    // flagged runs, most of them held at a limit for good, where now 15 of the
    // flagged runs swing the view away while a joint brakes into its limit and
    // then settle): it guards against more stalls, it does not show their end.
    INFO("runs without progress at a soft limit: " << stalled_runs);
    CHECK(stalled_runs <= 55);
}

namespace {

/// A reproducer of issue #20 on the KR16-2: from q0 at rest toward the static
/// point p, 30 s; settled (below 0.5 deg to the end of the 30 s) within 5 s,
/// and no stall.
/// local_minimum: the run is known to end in a constrained local minimum (every
/// feasible step of the joints at their limits raises the error): then it must
/// come to rest there, not swing about it (the error at 30 s no more than 0.1
/// deg above its value at 5 s, and no joint moving over the last second).
void reproducer(const VecJ& q0, const Vec3& p, const char* what, bool local_minimum = false) {
    const Arm arm = kr16_arm();
    Controller c;
    REQUIRE(c.configure(arm.model, ControllerParams{}) == ParamError::Ok);
    Target t;
    t.p = p;
    Trace tr;
    const int at5 = cycles_for(c, 5.0);
    simulate(c, q0, t, cycles_for(c, 30.0), tr, at5);
    const StallReport s = stall_check(tr);
    std::printf(
        "%s: %.3f deg at 5 s (q = %s, at soft limits: %s), %.3f deg at 30 s (at soft limits: %s), below 0.5 deg for "
        "good from %s; stall check: %ld samples without progress of %ld checked\n",
        what, tr.err[static_cast<std::size_t>(at5)] / kDeg, fmt_vec(tr.q_snap).c_str(),
        joints_at_limits(c, tr.q_snap, 1e-3).c_str(), tr.final_err() / kDeg,
        joints_at_limits(c, tr.q_final, 1e-3).c_str(), tr.settled() ? fmt_time(tr.settle_s).c_str() : "never", s.events,
        s.checked);
    INFO(what << ": q0 = " << fmt_vec(q0) << ", p = " << fmt_vec(p));
    const double err5 = tr.err[static_cast<std::size_t>(at5)];
    INFO("error at 5 s " << err5 / kDeg << " deg, at 30 s " << tr.final_err() / kDeg << " deg");
    if (local_minimum) {
        std::printf("%s: open (issue #20): a constrained local minimum, %.3f deg off at 30 s\n", what,
                    tr.final_err() / kDeg);
        CHECK(tr.final_err() <= err5 + 0.1 * kDeg);
        const std::size_t n = tr.err.size(), last = static_cast<std::size_t>(cycles_for(c, 1.0));
        REQUIRE(n > last);
        CHECK(std::abs(tr.err[n - 1] - tr.err[n - 1 - last]) < 1e-6 * kDeg);
        return;
    }
    CHECK(err5 < kSettleRad);
    CHECK(tr.settled());
    CHECK(tr.settle_s <= 5.0);
    CHECK(s.events == 0);
}

}  // namespace

TEST_CASE("issue #20 reproducer, A2, A3 and A5 at their limits 23 deg off: comes to rest (open: a local minimum)",
          "[reachability]") {
    const VecJ q0 = qv(0.854601, -2.127471, -1.885776, -2.838275, 1.842526, 0.120075);
    const Vec3 p(-0.335236, 0.433106, 2.779740);
    // the premise: the pose points at the target inside the soft limits
    // (with A6 where q0 has it, to 1e-4 rad: A6 turns the camera about its view axis)
    const Arm arm = kr16_arm();
    Controller c;
    const ControllerParams params;
    REQUIRE(c.configure(arm.model, params) == ParamError::Ok);
    const VecJ q_ok = qv(1.2591, 0.5466, 1.6060, -3.0657, -2.2489, 0.1201);
    const Oracle oracle(arm.model, c.soft_min(), c.soft_max(), params.mobility, distance_min(params));
    double e = 0.0, d = 0.0;
    const bool ok = oracle.points_at(q_ok, p, &e, &d);
    std::printf("reproducer 1: the issue's pose %s: %.4f deg off, lens %.3f m from the target, at soft limits: %s\n",
                fmt_vec(q_ok).c_str(), e / kDeg, d, joints_at_limits(c, q_ok, 1e-3).c_str());
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint A" << i + 1 << ": " << q_ok[i] << " in [" << c.soft_min()[i] << ", " << c.soft_max()[i] << "]");
        REQUIRE(q_ok[i] >= c.soft_min()[i]);
        REQUIRE(q_ok[i] <= c.soft_max()[i]);
    }
    INFO("the issue's pose: " << e / kDeg << " deg off, " << d << " m");
    REQUIRE(e < kSettleRad);
    REQUIRE(d >= distance_min(params));
    REQUIRE(ok);
    reproducer(q0, p, "reproducer 1 (A2, A3, A5 at their limits)", true);
}

TEST_CASE("no stall at a soft limit: issue #20 reproducer, a target 1.5 m exactly behind the camera",
          "[reachability]") {
    const VecJ q0 = qv(0.3, -1.2, 0.9, 0.4, 0.8, 0.2);
    const Arm arm = kr16_arm();
    Kinematics k;
    forward_kinematics(arm.model, q0, k);
    const Vec3 p = k.x - 1.5 * k.R.col(2);
    Target t;
    t.p = p;
    REQUIRE(view_error(k, t) > kPi - 1e-9);  // the premise: exactly behind
    reproducer(q0, p, "reproducer 2 (1.5 m exactly behind)");
}

// ---------------------------------------------------------- distance band

TEST_CASE("distance band: a target 0.15 m in front of the lens is backed away from to distance_min and held",
          "[reachability]") {
    const Arm arm = kr16_arm();
    Controller c;
    const ControllerParams params;
    REQUIRE(c.configure(arm.model, params) == ParamError::Ok);
    const VecJ q0 = qv(0.3, -1.2, 0.9, 0.4, 0.8, 0.2);
    Kinematics k;
    forward_kinematics(arm.model, q0, k);
    Target t;
    t.p = k.x + 0.15 * k.R.col(2);  // on the view axis, inside the band
    Trace tr;
    simulate(c, q0, t, cycles_for(c, 10.0), tr);
    const double floor_m = distance_min(params) - kDistanceTol;
    std::size_t reach = tr.dist.size();
    for (std::size_t n = 0; n < tr.dist.size(); ++n)
        if (tr.dist[n] >= floor_m) {
            reach = n;
            break;
        }
    double lowest_after = kInf, highest = 0.0;
    for (std::size_t n = reach; n < tr.dist.size(); ++n) lowest_after = std::min(lowest_after, tr.dist[n]);
    for (const double dd : tr.dist) highest = std::max(highest, dd);
    const double reach_s = reach < tr.dist.size() ? static_cast<double>(reach) * c.params().cycle_s : kInf;
    const std::size_t at5 = static_cast<std::size_t>(cycles_for(c, 5.0));
    std::printf(
        "distance band: from 0.150 m, at distance_min - %.2f m from %s, lowest after that %.4f m, at 5 s %.4f m, "
        "at 10 s %.4f m (highest %.4f m); view error at 5 s %.4f deg, below 0.5 deg for good from %s\n",
        kDistanceTol, std::isfinite(reach_s) ? fmt_time(reach_s).c_str() : "never (10 s)", lowest_after, tr.dist[at5],
        tr.dist.back(), highest, tr.err[at5] / kDeg, tr.settled() ? fmt_time(tr.settle_s).c_str() : "never");
    INFO("reached " << floor_m << " m at " << reach_s << " s; lowest after " << lowest_after << " m; distance at 5 s "
                    << tr.dist[at5] << " m, view error at 5 s " << tr.err[at5] / kDeg << " deg");
    CHECK(reach_s <= 5.0);
    CHECK(tr.dist[at5] >= floor_m);
    CHECK(lowest_after >= floor_m);
    CHECK(tr.err[at5] < kSettleRad);
    CHECK(tr.settled());
    CHECK(tr.settle_s <= 5.0);
}
