// Every numeric parameter's documented range (firmware/include/camtrack/
// param_ranges.hpp) is what the firmware's own configure() enforces (issue
// #21): every field of every table, element by element, set to NaN, +-inf,
// -1, 0, +-1e300, each end and just outside each end, into
// Follower::configure() (the firmware's entry point): refused exactly when
// outside the range, with the parameter and element named and the unit's own
// error; inside, accepted or refused only by a rule linking it to another
// value (Refusal::linked).  No randomness.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "camtrack/cia402_bus.hpp"
#include "camtrack/drive_buses.hpp"
#include "camtrack/follower.hpp"
#include "camtrack/param_ranges.hpp"

using namespace camtrack;

namespace {

struct Rig {
    RobotModel model;
    FollowerConfig cfg;
};

Rig default_rig(BusProfile profile) {
    Rig r;
    REQUIRE(build_model(kr16_spec(), r.model) == ModelError::Ok);
    r.cfg.profile = profile;
    if (profile == BusProfile::Cia402) r.cfg.ids = cia402_default_ids();
    return r;
}

struct Result {
    ConfigError error = ConfigError::Ok;
    ParamError controller = ParamError::Ok;
    canopen::MasterConfigError canopen = canopen::MasterConfigError::Ok;
    params::Refusal why;
};

Result configure(const Rig& r) {
    auto buses = std::make_unique<DriveBuses>();
    auto f = std::make_unique<Follower>();
    Result out;
    out.error = f->configure(r.model, r.cfg, buses->of(r.cfg.profile));
    out.controller = f->controller_error();
    out.canopen = buses->cia402.canopen_error();
    out.why = f->refusal();
    return out;
}

/// The values every element is tried with: the hostile ones, each end and
/// just outside and inside each end.
std::vector<double> probes(const params::Range& r) {
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<double> v = {std::nan(""), inf, -inf, -1.0, 0.0, 1e300, -1e300, r.lo, r.hi};
    const double step_lo = r.integer ? 1.0 : std::max(std::abs(r.lo), 1.0) * 1e-9;
    const double step_hi = r.integer ? 1.0 : std::max(std::abs(r.hi), 1.0) * 1e-9;
    v.insert(v.end(), {r.lo - step_lo, r.lo + step_lo, r.hi - step_hi, r.hi + step_hi});
    return v;
}

std::string show(double v) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}

struct Counts {
    int outside = 0, inside = 0, refused_outside = 0, accepted_inside = 0, linked_inside = 0;
};

/// One table: for each row, element and probe, set it in a default rig (of
/// `profile`), configure, and check; `subject` picks the table's struct from
/// the rig, `right_error(result, row error)` says whether the follower's and
/// the unit's errors are the row's.
template <class S, class E, std::size_t N, class Subject, class RightError>
Counts sweep(const params::Row<S, E> (&rows)[N], BusProfile profile, Subject subject, RightError right_error) {
    Counts n;
    for (const auto& row : rows) {
        for (int i = 0; i < row.count; ++i) {
            for (double v : probes(row.range)) {
                Rig rig = default_rig(profile);
                row.set(subject(rig), i, v);
                const double stored = row.get(subject(rig), i);
                // a field of doubles holds the probe itself (NaN, inf); the integer ones
                // (counts, node ids, the CANopen times in whole ms or us) the nearest value
                const bool held_in_int = row.range.integer || std::strstr(row.range.name, "_ms") != nullptr ||
                                         std::strstr(row.range.name, "_us") != nullptr;
                if (!held_in_int) REQUIRE((stored == v || (std::isnan(stored) && std::isnan(v))));
                const bool inside = row.range.contains(stored);
                const Result res = configure(rig);
                INFO(row.range.name << "[" << i << "] = " << show(stored) << " (set " << show(v) << "), range "
                                    << (row.range.lo_open ? "(" : "[") << row.range.lo << ", " << row.range.hi
                                    << (row.range.hi_open ? ")" : "]") << ": ConfigError " << to_string(res.error)
                                    << ", refusal " << (res.why.range ? res.why.range->name : "none") << "["
                                    << res.why.index << "]" << (res.why.linked ? " linked" : ""));
                if (inside) {
                    ++n.inside;
                    CHECK((res.error == ConfigError::Ok || res.why.linked));
                    n.accepted_inside += res.error == ConfigError::Ok;
                    n.linked_inside += res.error != ConfigError::Ok;
                } else {
                    ++n.outside;
                    n.refused_outside += res.error != ConfigError::Ok;
                    CHECK(right_error(res, row.error));
                    REQUIRE(res.why.range != nullptr);
                    CHECK(std::strcmp(res.why.range->name, row.range.name) == 0);
                    CHECK(std::strcmp(res.why.range->label(), row.range.label()) == 0);
                    CHECK(res.why.index == (row.count > 1 ? i : -1));
                    CHECK(!res.why.linked);
                }
            }
        }
    }
    return n;
}

void report(const char* table, const Counts& n) {
    std::printf("%s: %d values outside their range, %d refused; %d inside, %d accepted, %d refused by a linking rule\n",
                table, n.outside, n.refused_outside, n.inside, n.accepted_inside, n.linked_inside);
}

}  // namespace

TEST_CASE("param ranges: the defaults lie inside every documented range and configure", "[params]") {
    for (BusProfile p : {BusProfile::Camtrack, BusProfile::Cia402}) {
        const Rig rig = default_rig(p);
        CHECK(params::first_refused(params::kLimitRows, rig.model.limits) == nullptr);
        CHECK(params::first_refused(params::kControllerRows, rig.cfg.control) == nullptr);
        CHECK(params::first_refused(params::kFollowerRows, rig.cfg) == nullptr);
        CHECK(params::first_refused(params::kCanopenRows, rig.cfg.canopen) == nullptr);
        CHECK(configure(rig).error == ConfigError::Ok);
    }
}

TEST_CASE("param ranges: every name is unique and every range is well formed", "[params]") {
    std::vector<std::string> names;
    params::for_each_range([&](const params::Range& r) {
        INFO(r.name);
        CHECK(std::isfinite(r.lo));
        CHECK(std::isfinite(r.hi));
        CHECK(r.lo < r.hi);
        for (const auto& n : names) CHECK(n != r.name);
        names.push_back(r.name);
        CHECK(params::find(r.name) == &r);
    });
    CHECK(names.size() >= 59);  // (60 rows when this was written, then tpdo_hold_cycles left: derived)
}

TEST_CASE("param ranges: Follower::configure refuses every value outside its range, naming it, and no other",
          "[params]") {
    SECTION("FollowerConfig: watchdog, estimator, status period") {
        const Counts n = sweep(
            params::kFollowerRows, BusProfile::Camtrack, [](Rig& r) -> FollowerConfig& { return r.cfg; },
            [](const Result& r, ConfigError e) { return r.error == e; });
        report("FollowerConfig (kFollowerRows)", n);
        CHECK(n.refused_outside == n.outside);
    }
    SECTION("ControllerParams") {
        const Counts n = sweep(
            params::kControllerRows, BusProfile::Camtrack, [](Rig& r) -> ControllerParams& { return r.cfg.control; },
            [](const Result& r, ParamError e) { return r.error == ConfigError::Controller && r.controller == e; });
        report("ControllerParams (kControllerRows)", n);
        CHECK(n.refused_outside == n.outside);
    }
    SECTION("the model's joint limits") {
        const Counts n = sweep(
            params::kLimitRows, BusProfile::Camtrack, [](Rig& r) -> JointLimits& { return r.model.limits; },
            [](const Result& r, LimiterError e) {
                return e == LimiterError::BadLimits && r.error == ConfigError::Controller &&
                       r.controller == ParamError::BadLimits;
            });
        report("JointLimits (kLimitRows)", n);
        CHECK(n.refused_outside == n.outside);
    }
    SECTION("the CANopen master (profile cia402)") {
        const Counts n = sweep(
            params::kCanopenRows, BusProfile::Cia402, [](Rig& r) -> canopen::MasterConfig& { return r.cfg.canopen; },
            [](const Result& r, canopen::MasterConfigError e) {
                return r.error == ConfigError::Canopen && r.canopen == e;
            });
        report("canopen::MasterConfig (kCanopenRows)", n);
        CHECK(n.refused_outside == n.outside);
    }
}

TEST_CASE("param ranges: the Limiter and canopen::check on their own name the parameter refused", "[params]") {
    const Rig rig = default_rig(BusProfile::Camtrack);
    Limiter l;
    JointLimits lim = rig.model.limits;
    lim.a_max[2] = std::numeric_limits<double>::infinity();
    CHECK(l.configure(lim, 0.004, 0.02, 2e-6) == LimiterError::BadLimits);
    REQUIRE(l.refusal().range != nullptr);
    CHECK(std::string(l.refusal().range->label()) == "robot.acceleration");
    CHECK(l.refusal().index == 2);
    CHECK(l.configure(rig.model.limits, -0.004, 0.02, 2e-6) == LimiterError::BadCycle);
    CHECK(l.configure(rig.model.limits, 0.004, std::nan(""), 2e-6) == LimiterError::BadMargin);
    CHECK(l.configure(rig.model.limits, 0.004, 0.02, -2e-6) == LimiterError::BadQuantum);
    CHECK(l.configure(rig.model.limits, 0.004, 0.02, 2e-6) == LimiterError::Ok);
    CHECK(l.refusal().range == nullptr);
    canopen::MasterConfig m;
    m.sdo_retries = 11;
    params::Refusal why;
    CHECK(canopen::check(m, 3.0, &why) == canopen::MasterConfigError::Timeouts);
    REQUIRE(why.range != nullptr);
    CHECK(std::string(why.range->label()) == "bus.cia402.sdo_retries");
}

// The sweep above reads each range from the table and checks the refusal
// against the same table: a wrong bound or key in the table would pass it.
// These cases are pinned to literal values and key names, as
// docs/configuration.md gives them (issue #21, review).
namespace {

struct Pinned {
    ConfigError error;
    std::string label;  ///< the refused parameter's name in the message: its key, or its C++ name
    int index;
    bool linked;
};

Pinned pinned(const Rig& rig) {
    const Result r = configure(rig);
    return {r.error, r.why.range != nullptr ? r.why.range->label() : "", r.why.index, r.why.linked};
}

}  // namespace

TEST_CASE("param ranges: pinned values, refused or accepted naming the key as configuration.md does", "[params]") {
    const double inf = std::numeric_limits<double>::infinity();
    SECTION("watchdog") {
        Rig rig = default_rig(BusProfile::Camtrack);
        rig.cfg.watchdog.leader_max_speed_mps = inf;
        Pinned p = pinned(rig);
        CHECK(p.error == ConfigError::Watchdog);
        CHECK(p.label == "watchdog.leader_max_speed_mps");
        CHECK(!p.linked);
        rig = default_rig(BusProfile::Camtrack);
        rig.cfg.watchdog.leader_max_speed_mps = 100.0;  // (0, 100]: the top end is in
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig.cfg.watchdog.leader_max_speed_mps = 100.001;
        CHECK(pinned(rig).label == "watchdog.leader_max_speed_mps");
        rig = default_rig(BusProfile::Camtrack);
        rig.cfg.watchdog.drive_timeout_cycles = 0;  // [1, 1000]
        p = pinned(rig);
        CHECK(p.error == ConfigError::Watchdog);
        CHECK(p.label == "watchdog.drive_timeout_cycles");
        rig.cfg.watchdog.drive_timeout_cycles = 1001;
        CHECK(pinned(rig).label == "watchdog.drive_timeout_cycles");
        rig.cfg.watchdog.drive_timeout_cycles = 1000;
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig = default_rig(BusProfile::Camtrack);
        rig.cfg.watchdog.deadline_budget_s = 0.004;  // (0, cycle_s): the cycle itself is out, by the rule
        p = pinned(rig);
        CHECK(p.error == ConfigError::Watchdog);
        CHECK(p.label == "watchdog.deadline_budget_s");
        CHECK(p.linked);
        rig.cfg.watchdog.deadline_budget_s = -0.0001;
        p = pinned(rig);
        CHECK(p.label == "watchdog.deadline_budget_s");
        CHECK(!p.linked);
        rig.cfg.watchdog.deadline_budget_s = 0.0039;
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig.cfg.watchdog.deadline_budget_s = 0.0;  // 0: the profile's default
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig = default_rig(BusProfile::Camtrack);
        rig.cfg.status_period_cycles = 10001;  // [1, 10000]
        p = pinned(rig);
        CHECK(p.error == ConfigError::StatusPeriod);
        CHECK(p.label == "can.status_period_cycles");
    }
    SECTION("control and the model's limits") {
        Rig rig = default_rig(BusProfile::Camtrack);
        rig.cfg.control.kp = 0.0;  // (0, 0.5/cycle_s]
        Pinned p = pinned(rig);
        CHECK(p.error == ConfigError::Controller);
        CHECK(p.label == "control.kp");
        rig.cfg.control.kp = 125.0;  // 0.5 / 0.004
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig.cfg.control.kp = 126.0;  // inside the row's widest bound (1000), refused by the rule
        p = pinned(rig);
        CHECK(p.label == "control.kp");
        CHECK(p.linked);
        rig = default_rig(BusProfile::Camtrack);
        rig.model.limits.a_max[4] = 1e300;  // (0, 1000] rad/s^2
        p = pinned(rig);
        CHECK(p.error == ConfigError::Controller);
        CHECK(p.label == "robot.acceleration");
        CHECK(p.index == 4);
        rig = default_rig(BusProfile::Camtrack);
        rig.model.limits.v_max[1] = -1.0;  // (0, 100] rad/s, no key
        p = pinned(rig);
        CHECK(p.label == "JointLimits::v_max");
        CHECK(p.index == 1);
    }
    SECTION("the CANopen master, in the key's unit (s) although held in ms") {
        Rig rig = default_rig(BusProfile::Cia402);
        rig.cfg.canopen.drive_heartbeat_ms = 0;  // [0.001, 65.535] s
        Pinned p = pinned(rig);
        CHECK(p.error == ConfigError::Canopen);
        CHECK(p.label == "bus.cia402.drive_heartbeat_s");
        rig = default_rig(BusProfile::Cia402);
        rig.cfg.canopen.sdo_retries = 11;  // [0, 10]
        CHECK(pinned(rig).label == "bus.cia402.sdo_retries");
        rig.cfg.canopen.sdo_retries = 10;
        CHECK(pinned(rig).error == ConfigError::Ok);
        rig = default_rig(BusProfile::Cia402);
        rig.cfg.canopen.drive_lost_ms = rig.cfg.canopen.drive_heartbeat_ms;  // must be above the heartbeat
        p = pinned(rig);
        CHECK(p.label == "bus.cia402.drive_lost_s");
        CHECK(p.linked);
    }
}

TEST_CASE("param ranges: the deadline budget's default is the profile's", "[params]") {
    // issue #21: the response-time analysis of each profile's bus (tests/tools/can_rta.py) allows
    // sends within 0.95 ms (camtrack) and 0.545 ms (cia402) of the cycle start at 25 % margin
    for (BusProfile profile : {BusProfile::Camtrack, BusProfile::Cia402}) {
        const double want = profile == BusProfile::Cia402 ? 0.000545 : 0.0009;
        Rig rig = default_rig(profile);
        INFO(to_string(profile));
        CHECK(rig.cfg.watchdog.deadline_budget_s == 0.0);
        CHECK(deadline_budget_s(rig.cfg) == want);
        auto buses = std::make_unique<DriveBuses>();
        auto f = std::make_unique<Follower>();
        REQUIRE(f->configure(rig.model, rig.cfg, buses->of(profile)) == ConfigError::Ok);
        CHECK(f->deadline_budget_s() == want);
        rig.cfg.watchdog.deadline_budget_s = 0.0015;  // a budget given is taken as it is
        REQUIRE(f->configure(rig.model, rig.cfg, buses->of(profile)) == ConfigError::Ok);
        CHECK(f->deadline_budget_s() == 0.0015);
        // a cycle the profile's default does not fit in: refused, naming the budget
        rig = default_rig(profile);
        rig.cfg.control.cycle_s = 0.0005;
        rig.cfg.canopen.cycle_us = 500;
        for (int i = 0; i < kJoints; ++i) rig.model.limits.a_max[i] = 100.0;  // (a quantum small against a_max T^2)
        const Pinned p = pinned(rig);
        CHECK(p.error == ConfigError::Watchdog);
        CHECK(p.label == "watchdog.deadline_budget_s");
        CHECK(p.linked);
    }
}

TEST_CASE("param ranges: tpdo_hold_cycles is derived from drive_timeout_cycles, never refused", "[params]") {
    {
        // drive_timeout_cycles - 1 fits MasterConfig::tpdo_hold_cycles (Cia402Bus::configure)
        const params::Range* t = params::find("WatchdogParams::drive_timeout_cycles");
        REQUIRE(t != nullptr);
        CHECK(t->lo >= 1.0);
        CHECK(t->hi - 1.0 <=
              static_cast<double>(std::numeric_limits<decltype(canopen::MasterConfig{}.tpdo_hold_cycles)>::max()));
    }
    // review of issue #21: the field has no key; a value the caller left in it was refused as
    // "MasterConfig::tpdo_hold_cycles", a name the user never wrote
    for (int timeout : {1, 2, 7, 1000}) {
        Rig rig = default_rig(BusProfile::Cia402);
        rig.cfg.canopen.tpdo_hold_cycles = 5000;  // whatever was in the field
        rig.cfg.watchdog.drive_timeout_cycles = timeout;
        auto buses = std::make_unique<DriveBuses>();
        auto f = std::make_unique<Follower>();
        INFO("drive_timeout_cycles " << timeout);
        REQUIRE(f->configure(rig.model, rig.cfg, buses->of(rig.cfg.profile)) == ConfigError::Ok);
        CHECK(buses->cia402.master().config().tpdo_hold_cycles == timeout - 1);
    }
    // Cia402Bus on its own, with a drive timeout outside its range: the key it comes from is named
    Rig rig = default_rig(BusProfile::Cia402);
    rig.cfg.watchdog.drive_timeout_cycles = 0;
    Cia402Bus bus;
    CHECK(bus.configure(rig.model, rig.cfg) == ConfigError::Watchdog);
    REQUIRE(bus.refusal().range != nullptr);
    CHECK(std::string(bus.refusal().range->label()) == "watchdog.drive_timeout_cycles");
    // and no row of the tables names it
    CHECK(params::find("MasterConfig::tpdo_hold_cycles") == nullptr);
}

TEST_CASE("param ranges: inverted joint limits are the limits' fault, not limit_margin's", "[params]") {
    // review of issue #21: q_min > q_max was refused as BadMargin naming control.limit_margin
    Rig rig = default_rig(BusProfile::Camtrack);
    rig.model.limits.q_min[2] = 1.0;
    rig.model.limits.q_max[2] = -1.0;
    const Result r = configure(rig);
    CHECK(r.error == ConfigError::Controller);
    CHECK(r.controller == ParamError::BadLimits);
    REQUIRE(r.why.range != nullptr);
    CHECK(std::string(r.why.range->name) == "JointLimits::q_max");
    CHECK(std::string(r.why.range->label()) == "robot.position_limits");
    CHECK(r.why.index == 2);
    CHECK(r.why.linked);
    // equal limits too; a range that the margin eats is still the margin's
    rig.model.limits.q_min[2] = rig.model.limits.q_max[2] = 0.5;
    CHECK(configure(rig).controller == ParamError::BadLimits);
    rig.model.limits.q_min[2] = 0.5;
    rig.model.limits.q_max[2] = 0.5 + 2.0 * rig.cfg.control.limit_margin;
    const Result m = configure(rig);
    CHECK(m.controller == ParamError::BadMargin);
    REQUIRE(m.why.range != nullptr);
    CHECK(std::string(m.why.range->label()) == "control.limit_margin");
    // the Limiter on its own says the same
    Limiter l;
    JointLimits lim = default_rig(BusProfile::Camtrack).model.limits;
    std::swap(lim.q_min[0], lim.q_max[0]);
    CHECK(l.configure(lim, 0.004, 0.02, 2e-6) == LimiterError::BadLimits);
    REQUIRE(l.refusal().range != nullptr);
    CHECK(std::string(l.refusal().range->name) == "JointLimits::q_max");
    CHECK(l.refusal().index == 0);
}
