// The feedforward's lead (issue #20, item 5; docs/lead.md) and the leader-speed
// sweep (item 6; camtrack-simulate --scenario speed-sweep), in the host closed
// loop of platform_linux/sim/simulation.* (controller, estimator, simulated
// drives with their servo lag, scripted leader).
//
// The best-fit time shift of a run, as measured here: for every recorded cycle
// k from `from_s` on, x_k and z_k are the lens position and the view direction
// (the camera's z axis) of the forward kinematics of the drives' ACTUAL joint
// positions at t_k (after the servo lag), and
//     e_k(s) = angle between z_k and leader(t_k - s) - x_k,
//     J(s)   = sqrt(mean_k e_k(s)^2)
// (leader(t) the scripted, true leader position).  The shift s* is the s on
// the grid -20 ms, -19.95 ms, ..., +20 ms (0.05 ms steps) with the smallest
// J(s); it must not lie on the grid's edge.  s* > 0: the camera lags, it looks
// where the leader was s* ago; s* < 0: it leads by -s*.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include "sim/simulation.hpp"
#include "sim/speed_sweep.hpp"

using namespace camtrack;

namespace {

struct Shift {
    double s = 0;             ///< best-fit time shift, s
    double rms_deg = 0;       ///< J(s*), deg
    double rms_zero_deg = 0;  ///< J(0), deg: the plain rms view error over the same cycles
    bool interior = false;    ///< s* not on the grid's edge
};

Shift best_fit_shift(const sim::SimResult& r, const sim::Scenario& sc, const RobotModel& model, double from_s) {
    struct View {
        double t;
        Vec3 x, z;
    };
    std::vector<View> views;
    for (const sim::Sample& smp : r.recorder.samples()) {
        if (smp.t < from_s) continue;
        Kinematics k;
        forward_kinematics(model, smp.q, k);
        views.push_back({smp.t, k.x, k.R.col(2)});
    }
    REQUIRE(views.size() > 100);
    const auto J = [&](double s) {
        double sum = 0;
        for (const View& v : views) {
            const Vec3 d = sc.leader(v.t - s) - v.x;
            const double e = std::atan2(v.z.cross(d).norm(), v.z.dot(d));
            sum += e * e;
        }
        return std::sqrt(sum / static_cast<double>(views.size())) * 180.0 / kPi;
    };
    const int n = 400;  // +-20 ms in 0.05 ms steps
    const double step = 0.00005;
    Shift best;
    best.rms_deg = 1e300;
    for (int i = -n; i <= n; ++i) {
        const double s = i * step;
        const double j = J(s);
        if (j < best.rms_deg) {
            best.rms_deg = j;
            best.s = s;
            best.interior = i > -n && i < n;
        }
    }
    best.rms_zero_deg = J(0.0);
    return best;
}

/// The closed loop on scenario `s` with options `o`, and its best-fit shift from from_s on.
Shift shift_of(const sim::Scenario& s, const sim::SimOptions& o, double from_s) {
    sim::SimResult r;
    std::string err;
    REQUIRE(sim::run(s, o, r, err));
    CHECK(r.invariants_ok);
    const Shift sh = best_fit_shift(r, s, o.model, from_s);
    CHECK(sh.interior);
    return sh;
}

sim::Scenario circle(double speed_mps, sim::CirclePath& c) {
    c = sim::CirclePath{};
    c.speed_mps = speed_mps;
    return sim::circle_scenario(c);
}

}  // namespace

TEST_CASE("the feedforward's lead defaults to the simulated drives' servo lag", "[lead]") {
    CHECK(EstimatorParams{}.lead_s == sim::DriveParams{}.servo_tau_s);
    CHECK(sim::SimOptions{}.estimator.lead_s == 0.006);
    CHECK(sim::SimOptions{}.drives.servo_tau_s == 0.006);
}

TEST_CASE("with the drives' 6 ms servo lag the camera neither leads nor lags: best-fit time shift within 1 ms",
          "[lead]") {
    const sim::SimOptions o;  // the defaults: lead_s and the drives' servo lag
    REQUIRE(o.drives.servo_tau_s == 0.006);
    std::printf(
        "lead_s %.4f s, servo lag %.4f s: best-fit time shift of the view error against the leader "
        "(> 0: the camera lags)\n",
        o.estimator.lead_s, o.drives.servo_tau_s);
    {
        // the gamepad leader of Fig. 5, from 1 s on (it starts at rest until 0.5 s)
        const sim::Scenario* s = sim::find_scenario("tracking");
        REQUIRE(s != nullptr);
        const Shift sh = shift_of(*s, o, 1.0);
        std::printf("  tracking: %+.2f ms (rms view error %.4f deg at it, %.4f deg unshifted)\n", sh.s * 1e3,
                    sh.rms_deg, sh.rms_zero_deg);
        CHECK(std::abs(sh.s) <= 0.001);
    }
    // the sweep's circle at constant speed, over the lap after the ramp; at 2 m/s
    // (centripetal 8 m/s^2) the line fit and the gain's response to the curvature
    // add 1.3 ms of lag to what the lead leaves (docs/lead.md): printed, bounded by 2 ms
    for (const double v : {0.1, 0.2, 0.5, 1.0, 1.5, 2.0}) {
        sim::CirclePath c;
        const sim::Scenario s = circle(v, c);
        const Shift sh = shift_of(s, o, c.steady_from_s());
        std::printf("  circle at %.1f m/s: %+.2f ms (rms view error %.4f deg at it, %.4f deg unshifted)\n", v,
                    sh.s * 1e3, sh.rms_deg, sh.rms_zero_deg);
        INFO("circle at " << v << " m/s: shift " << sh.s * 1e3 << " ms");
        CHECK(std::abs(sh.s) <= (v <= 1.5 ? 0.001 : 0.002));
    }
}

TEST_CASE("the shift follows the lead and the servo lag one for one", "[lead]") {
    // what the shift measures: 6 ms more lead makes the camera lead 6 ms more;
    // drives without servo lag (0.1 ms) make it lead by 5.9 ms more (the
    // commanded camera itself, lead_s ahead).  Differences of shifts: what the
    // lead leaves (the gain's and the estimator's few tenths of a ms) cancels.
    const sim::Scenario* s = sim::find_scenario("tracking");
    REQUIRE(s != nullptr);
    sim::SimOptions o;
    o.estimator.lead_s = 0.006;
    o.drives.servo_tau_s = 0.006;
    const Shift base = shift_of(*s, o, 1.0);
    o.estimator.lead_s = 0.012;
    const Shift more_lead = shift_of(*s, o, 1.0);
    o.estimator.lead_s = 0.006;
    o.drives.servo_tau_s = 0.0001;
    const Shift ideal = shift_of(*s, o, 1.0);
    std::printf("tracking: lead 6 ms, servo lag 6 ms: %+.2f ms; lead 12 ms: %+.2f ms; servo lag 0.1 ms: %+.2f ms\n",
                base.s * 1e3, more_lead.s * 1e3, ideal.s * 1e3);
    CHECK(std::abs((base.s - more_lead.s) - 0.006) <= 0.0005);
    CHECK(std::abs((base.s - ideal.s) - 0.0059) <= 0.0005);
}

TEST_CASE(
    "speed sweep: up to a 2 m/s leader the view error stays below 0.5 deg with feedforward, always "
    "smaller than without",
    "[lead][sweep]") {
    const sim::SweepOptions so;
    REQUIRE(so.speeds_mps.front() <= 0.1);
    REQUIRE(so.speeds_mps.back() >= 2.0);
    std::vector<sim::SweepRow> rows;
    std::string err;
    REQUIRE(sim::run_speed_sweep(so, sim::SimOptions{}, rows, err));
    REQUIRE(rows.size() == 2 * so.speeds_mps.size());
    std::printf(
        "speed sweep (0.5 m circle, the lap at constant speed): max / rms view error, deg\n"
        "  speed m/s | feedforward     | without\n");
    for (std::size_t i = 0; i < rows.size(); i += 2) {
        const sim::SweepRow &ff = rows[i], &paper = rows[i + 1];
        REQUIRE(ff.feedforward);
        REQUIRE_FALSE(paper.feedforward);
        REQUIRE(ff.speed_mps == paper.speed_mps);
        std::printf("  %9.1f | %.4f / %.4f | %.4f / %.4f\n", ff.speed_mps, ff.steady.max_error_deg,
                    ff.steady.rms_error_deg, paper.steady.max_error_deg, paper.steady.rms_error_deg);
        INFO("leader at " << ff.speed_mps << " m/s");
        CHECK(ff.steady.max_error_deg < 0.5);
        CHECK(ff.max_error_all_deg < 0.5);  // the ramp to speed included
        CHECK(ff.steady.max_error_deg < paper.steady.max_error_deg);
        CHECK(ff.steady.rms_error_deg < paper.steady.rms_error_deg);
        for (const sim::SweepRow* r : {&ff, &paper}) {
            // the KR16-2 follows the whole circle inside its limits, no limit binding,
            // the leader at a sensible distance from the lens
            CHECK(r->invariants_ok);
            CHECK(r->speed_scaled_cycles == 0);
            CHECK(r->steady.max_joint_speed_ratio < 1.0);
            CHECK(r->min_distance_m >= 1.4);
            CHECK(r->max_distance_m <= 2.6);
            CHECK(r->steady.cycles >= static_cast<long>(2 * kPi * so.path.radius_m / r->speed_mps / 0.004));
        }
    }
}
