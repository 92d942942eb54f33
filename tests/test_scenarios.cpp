// The paper's experiments and the claims of section III, in the host simulation.
#include <catch2/catch.hpp>

#include "sim/simulation.hpp"

using namespace camtrack;

namespace {

sim::SimResult run(const std::string& name, bool feedforward = true, bool override_task = false,
                   TaskKind task = TaskKind::Stereographic) {
    const sim::Scenario* s = sim::find_scenario(name);
    REQUIRE(s != nullptr);
    sim::SimOptions o;
    o.estimator.feedforward = feedforward;
    o.task_override = override_task;
    o.params.task = task;
    sim::SimResult r;
    std::string err;
    REQUIRE(sim::run(*s, o, r, err));
    CHECK(r.invariants_ok);
    return r;
}

double error_at(const sim::SimResult& r, double t) {
    for (const sim::Sample& s : r.recorder.samples())
        if (s.t >= t) return s.angle_error_deg;
    return r.recorder.samples().back().angle_error_deg;
}

}  // namespace

TEST_CASE("approach (Fig. 4): from at least 170 deg the error falls below 0.5 deg and stays", "[scenario]") {
    const sim::SimResult r = run("approach");
    CHECK(r.recorder.samples().front().angle_error_deg >= 170.0);
    REQUIRE(r.summary.settle_time_s > 0.0);
    CHECK(r.summary.settle_time_s < 5.0);
    CHECK(r.summary.final_error_deg < 0.5);
    CHECK(r.summary.max_joint_speed_ratio <= 1.0);
    // the summary's settle time means what it says
    for (const sim::Sample& s : r.recorder.samples())
        if (s.t >= r.summary.settle_time_s) REQUIRE(s.angle_error_deg < 0.5);
    // a graceful transient: once within 5 deg it never swings out again (no overshoot)
    bool inside = false;
    for (const sim::Sample& s : r.recorder.samples()) {
        if (s.angle_error_deg < 5.0) inside = true;
        if (inside) REQUIRE(s.angle_error_deg < 5.0);
    }
}

TEST_CASE("tracking (Fig. 5): within 1 deg without feedforward, 5 times smaller with it", "[scenario]") {
    const sim::SimResult paper = run("tracking", false);
    const sim::SimResult ff = run("tracking", true);
    // the leader is the one the issue asks for
    const sim::Scenario* s = sim::find_scenario("tracking");
    CHECK(s->delay_s >= 0.008);
    CHECK(paper.leader_peak_speed >= 0.25);
    CHECK(paper.leader_peak_accel >= 0.5);
    CHECK(paper.min_distance >= 1.0);
    CHECK(paper.max_distance <= 3.0);
    CHECK(paper.summary.max_error_deg < 1.0);
    CHECK(ff.summary.max_error_deg * 5.0 <= paper.summary.max_error_deg);
    std::printf("tracking max error: %.4f deg without feedforward, %.4f deg with (ratio %.1f)\n",
                paper.summary.max_error_deg, ff.summary.max_error_deg,
                paper.summary.max_error_deg / ff.summary.max_error_deg);
    // roll suppression: A6 never moved
    for (const sim::Sample& x : ff.recorder.samples()) REQUIRE(x.q[5] == ff.recorder.samples().front().q[5]);
}

TEST_CASE("section III-C: the orthographic task settles 180 deg off, the stereographic converges", "[scenario]") {
    const sim::SimResult o = run("orthographic-behind");
    CHECK(o.recorder.samples().front().angle_error_deg >= 169.9);
    CHECK(o.summary.final_error_deg > 179.0);
    const sim::SimResult s = run("orthographic-behind", true, true, TaskKind::Stereographic);
    CHECK(s.summary.final_error_deg < 0.5);
}

TEST_CASE("section III-A: the perspective task cannot follow a target through the camera plane", "[scenario]") {
    const sim::SimResult p = run("perspective-plane");
    CHECK(error_at(p, 0.9) < 0.5);  // it tracks while the target is in front
    // after the step behind the camera it never comes back through the plane
    for (const sim::Sample& x : p.recorder.samples())
        if (x.t > 1.0) REQUIRE(x.angle_error_deg > 90.0);
    CHECK(p.summary.final_error_deg > 170.0);
    const sim::SimResult s = run("perspective-plane", true, true, TaskKind::Stereographic);
    CHECK(s.summary.final_error_deg < 0.5);
}

TEST_CASE("section III-B: the Euler (pan/tilt) task fails looking straight up", "[scenario]") {
    const sim::SimResult e = run("euler-up");
    CHECK(e.recorder.samples().front().angle_error_deg < 1e-6);
    CHECK(e.undefined_cycles > 100);
    CHECK(e.summary.final_error_deg > 10.0);
    const sim::SimResult s = run("euler-up", true, true, TaskKind::Stereographic);
    CHECK(s.undefined_cycles == 0);
    CHECK(s.summary.max_error_deg < 1.0);
}

TEST_CASE("section V: the inertial stereographic task is undefined pointing straight down", "[scenario]") {
    const sim::SimResult e = run("inertial-down");
    CHECK(e.undefined_cycles > 100);
    CHECK(e.summary.final_error_deg > 10.0);
    const sim::SimResult s = run("inertial-down", true, true, TaskKind::Stereographic);
    CHECK(s.undefined_cycles == 0);
    CHECK(s.summary.max_error_deg < 1.0);
}
