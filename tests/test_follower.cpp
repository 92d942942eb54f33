// The follower's cycle and state machine against the simulated drives and
// leader, over the in-memory loopback bus (host; the same code runs on
// SocketCAN on the board).
#include <catch2/catch.hpp>

#include <cstdio>

#include "camtrack/follower.hpp"
#include "camtrack/hal/loopback.hpp"
#include "follower_rig.hpp"
#include "sim/bus_peers.hpp"

using namespace camtrack;
using camtrack::test::CreepingClock;
using camtrack::test::is_cia402;
using camtrack::test::profile_config;
using camtrack::test::profile_peers;
using camtrack::test::Rig;

// The tests tagged [both] run on both bus profiles (issue #22): camtrack's own
// protocol with its simulated drives, and CiA 402 with the emulated drives
// (tests/follower_rig.hpp: profile_config, profile_peers).  Where the profiles
// legitimately differ the expected value is branched on the profile, with why.

namespace {

FollowerConfig defaults() { return FollowerConfig{}; }

/// cia402: the first cycle in tracking comes after the drives' bring-up (boot-up,
/// SDO configuration, NMT start, the power state machine walked up): 0.3 s at
/// most on the loopback bus (cycle 49 today; test_cia402's bring-up test: under 1 s).
constexpr long kCia402BringupCycles = 75;

}  // namespace

TEST_CASE("closed loop over the loopback bus: start-up, then tracking within the paper's bounds", "[follower][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    FollowerConfig c = defaults();
    c.estimator.feedforward = false;
    Rig paper(profile_peers(profile, "tracking"), profile_config(profile, c));
    paper.run(7500);  // 30 s
    const long start = paper.first(ControllerState::Tracking);
    REQUIRE(start >= 0);
    // camtrack: drives answer the first SYNC, leader sample arrives 8 ms in;
    // cia402: after the drives' bring-up
    CHECK(start <= (is_cia402(profile) ? kCia402BringupCycles : 5));
    CHECK(paper.follower.state() == ControllerState::Tracking);
    CHECK(paper.follower.state_changes() == 1);
    // the error from 0.1 s after tracking began (camtrack: from 0.1 s, as before;
    // cia402: the arm stood still during the bring-up while the leader moved)
    const double from_s = is_cia402(profile) ? static_cast<double>(start) * paper.T + 0.1 : 0.1;
    const sim::Summary s_paper = paper.peers.recorder().summarize(from_s);
    Rig ff(profile_peers(profile, "tracking"), profile_config(profile, defaults()));
    ff.run(7500);
    const sim::Summary s_ff = ff.peers.recorder().summarize(from_s);
    std::printf("loopback tracking (%s): max error %.4f deg without feedforward, %.4f deg with\n", to_string(profile),
                s_paper.max_error_deg, s_ff.max_error_deg);
    CHECK(s_paper.max_error_deg < 1.0);
    CHECK(s_ff.max_error_deg * 5.0 <= s_paper.max_error_deg);
    for (Rig* r : {&paper, &ff}) {
        CHECK(r->peers.stats().invariant_violations == 0);
        // the drives refused no command (cia402: no target refused, no EMCY 0x8611)
        CHECK((is_cia402(profile) ? r->peers.cia402()->stats().refused_targets : r->peers.stats().commands_refused) ==
              0);
        const RejectCounters& rj = r->follower.rejects();
        CHECK(rj.crc_mismatch + rj.unknown_id + rj.wrong_length + rj.out_of_range + rj.counter_repeated == 0);
        CHECK(rj.leader_jump == 0);
    }
}

TEST_CASE("approach over the loopback bus", "[follower][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    Rig r(profile_peers(profile, "approach"), profile_config(profile));
    r.run(1500);
    const sim::Summary s = r.peers.recorder().summarize();
    CHECK(s.max_error_deg >= 170.0);
    CHECK(s.final_error_deg < 0.5);
    CHECK(r.peers.stats().invariant_violations == 0);
}

TEST_CASE("leader silent: holding within the stale bound, tracking again when it returns", "[follower][faults][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    sim::FaultPlan fp;
    fp.leader_stop_from_s = 2.0;
    fp.leader_stop_to_s = 3.0;
    Rig r(profile_peers(profile, "tracking", fp), profile_config(profile));
    r.run(1250);
    // last sample measured just before 2.0 s arrives 8 ms later
    const long last_arrival = static_cast<long>((2.0 + 0.008) / r.T);
    const long hold = r.first(ControllerState::Holding);
    REQUIRE(hold > 0);
    CHECK(hold - last_arrival <= r.cfg.watchdog.leader_stale_cycles + 1);
    const long back = r.first(ControllerState::Tracking, hold);
    REQUIRE(back > 0);
    CHECK(static_cast<double>(back) * r.T <= 3.0 + 0.008 + 2 * r.T);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.peers.stats().invariant_violations == 0);
    CHECK(r.peers.recorder().summarize(4.0).max_error_deg < 0.5);
}

TEST_CASE("a silent drive: controlled stop within 2 cycles, fault latched until the acknowledge, then start-up",
          "[follower][faults][ack][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    sim::FaultPlan fp;  // cia402: its TPDO1 answers to the SYNCs in [1.0, 1.5) s lost, its heartbeat goes on
    fp.silent_drive = 2;
    fp.silent_from_s = 1.0;
    fp.silent_to_s = 1.5;
    FollowerConfig c = profile_config(profile, defaults());
    Rig r(profile_peers(profile, "tracking", fp), c);
    r.run(375);         // 1.5 s: the drive is silent until now
    r.send_operator();  // an acknowledge while the drive is still silent is refused
    r.run(1000);        // 4 s more: nothing restarts by itself
    const long first_missing = static_cast<long>(1.0 / r.T);  // the SYNC at 1.0 s gets no answer
    const long stop = r.first(ControllerState::Stopping);
    REQUIRE(stop > 0);
    CHECK(stop - first_missing <= c.watchdog.drive_timeout_cycles + 1);
    const long fault = r.first(ControllerState::Fault, stop);
    REQUIRE(fault > 0);
    CHECK(r.count(ControllerState::Fault, fault, r.k) == r.k - fault);  // latched: fault every cycle since
    CHECK(r.follower.rejects().operator_refused == 1);
    CHECK(r.follower.state() == ControllerState::Fault);
    CHECK(r.follower.fault() == FaultCode::DriveTimeout);
    const long ack_at = r.k;
    r.send_operator();
    r.run(100);
    const long again = r.first(ControllerState::Tracking, ack_at);
    REQUIRE(again > 0);
    CHECK(r.first(ControllerState::Startup, ack_at) == ack_at);  // start-up re-reads the positions
    CHECK(again - ack_at <= 5);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.follower.acknowledges() == 1);
    CHECK(r.follower.fault_count() == 1);
    CHECK(r.follower.last_fault() == FaultCode::DriveTimeout);  // kept after the acknowledge
    CHECK(r.follower.fault() == FaultCode::None);
    CHECK(r.peers.stats().invariant_violations == 0);
}

// camtrack profile only: the cia402 profile refuses watchdog.auto_recovery
// (ConfigError::AutoRecovery, test_cia402: CANopen faults latch until acknowledged).
TEST_CASE("automatic recovery (configured, off by default) counts cycles without a fault condition",
          "[follower][faults]") {
    // with watchdog.auto_recovery on: after a silent drive, 2 % of the feedback
    // frames are lost (seeded): a drive misses one cycle now and then (below
    // drive_timeout_cycles, not a fault), so a recovery that wanted every frame
    // of 50 cycles would almost never end ((0.98^6)^50 = 0.2 %)
    CHECK_FALSE(defaults().watchdog.auto_recovery);
    sim::FaultPlan fp;
    fp.seed = 7;
    std::printf("recovery with 2 %% feedback loss: fault plan seed %u\n", fp.seed);
    fp.silent_drive = 2;
    fp.silent_from_s = 1.0;
    fp.silent_to_s = 1.5;
    fp.drop_feedback = 0.02;
    fp.shares_from_s = 1.5;
    FollowerConfig c = defaults();
    c.watchdog.auto_recovery = true;
    c.watchdog.recovery_cycles = 50;
    Rig r("tracking", c, fp);
    bool flag = false;
    r.on_sent = [&](const hal::CanFrame& f, long) {
        proto::Message m;
        if (proto::decode(r.cfg.ids, f, m) == proto::DecodeResult::Ok && m.kind == proto::Kind::CtrlStatus)
            flag = flag || (m.status.flags & proto::kStatusAutoRecovery) != 0;
    };
    r.run(1500);
    const long fault = r.first(ControllerState::Fault);
    REQUIRE(fault > 0);
    const long again = r.first(ControllerState::Tracking, fault);
    REQUIRE(again > 0);
    CHECK(static_cast<double>(again) * r.T >= 1.5);
    CHECK(static_cast<double>(again) * r.T <= 1.5 + 3 * 50 * r.T);
    CHECK(r.peers.stats().injected_drop > 100);
    CHECK(r.peers.stats().invariant_violations == 0);
    CHECK(flag);  // CTRL_STATUS says so
}

TEST_CASE("a drive fault: controlled stop, fault, and the drive is reset only on the acknowledge",
          "[follower][faults][ack][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    sim::FaultPlan fp;  // cia402: the drive's EMCY (0x2310) and its power state fault at 1.0 s
    fp.fault_drive = 4;
    fp.fault_at_s = 1.0;
    FollowerConfig c = profile_config(profile, defaults());
    Rig r(profile_peers(profile, "tracking", fp), c);
    // the drives' fault resets: camtrack, rising edges of the SYNC's fault-reset
    // bit; cia402, drives that left their fault on the controlword's bit 7
    auto resets = [&r] {
        return r.peers.cia402() ? r.peers.cia402()->stats().fault_resets : r.peers.stats().fault_reset_edges;
    };
    // the reaction's name: the cia402 drive's fault arrives as its EMCY, which the
    // bus latches (DriveEmergency) and which comes first in the fault priority
    const FaultCode expected = is_cia402(profile) ? FaultCode::DriveEmergency : FaultCode::DriveFault;
    r.run(1000);
    const long stop = r.first(ControllerState::Stopping);
    REQUIRE(stop > 0);
    CHECK(stop - static_cast<long>(1.0 / r.T) <= 2);
    const long fault = r.first(ControllerState::Fault, stop);
    REQUIRE(fault > stop);
    CHECK(r.count(ControllerState::Fault, fault, r.k) == r.k - fault);  // disabling the drives reset nothing
    CHECK(resets() == 0);
    CHECK(r.follower.fault() == expected);
    const long ack_at = r.k;
    r.send_operator();
    r.run(100);
    CHECK(resets() == 1);  // one rising edge of the SYNC's fault-reset bit (cia402: the one drive reset)
    const long again = r.first(ControllerState::Tracking, ack_at);
    REQUIRE(again > 0);
    CHECK(again - ack_at <= 6);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.follower.last_fault() == expected);
    CHECK(r.peers.stats().invariant_violations == 0);
}

TEST_CASE("an operator stop (OPERATOR_CMD) ramps to rest and stays a stop until acknowledged",
          "[follower][faults][ack][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    Rig r(profile_peers(profile, "tracking"), profile_config(profile));
    r.run(500);
    REQUIRE(r.follower.state() == ControllerState::Tracking);
    r.send_operator();  // an acknowledge outside fault: nothing to acknowledge
    r.run(1);
    CHECK(r.follower.rejects().operator_ignored == 1);
    CHECK(r.follower.state() == ControllerState::Tracking);
    const long at = r.k;
    r.send_operator(proto::OperatorAction::Stop);
    r.run(750);
    CHECK(r.states[static_cast<std::size_t>(at)] == ControllerState::Stopping);
    const long fault = r.first(ControllerState::Fault, at);
    REQUIRE(fault > at);
    CHECK(r.count(ControllerState::Fault, fault, r.k) == r.k - fault);
    CHECK(r.follower.fault() == FaultCode::OperatorStop);
    // CTRL_STATUS while waiting: fault active, awaiting acknowledge, one fault so far
    proto::CtrlStatus st;
    bool seen = false;
    r.on_sent = [&](const hal::CanFrame& f, long) {
        proto::Message m;
        if (proto::decode(r.cfg.ids, f, m) == proto::DecodeResult::Ok && m.kind == proto::Kind::CtrlStatus) {
            st = m.status;
            seen = true;
        }
    };
    r.run(25);
    REQUIRE(seen);
    CHECK(st.fault_code == static_cast<std::uint8_t>(FaultCode::OperatorStop));
    CHECK(st.fault_count == 1);
    CHECK((st.flags & proto::kStatusAwaitingAck) != 0);
    CHECK((st.flags & proto::kStatusAutoRecovery) == 0);
    r.send_operator();
    seen = false;
    r.run(50);
    CHECK(r.follower.state() == ControllerState::Tracking);
    REQUIRE(seen);
    CHECK(st.fault_code == 0);
    CHECK(st.last_fault == static_cast<std::uint8_t>(FaultCode::OperatorStop));  // kept after the acknowledge
    CHECK(st.fault_count == 1);
    CHECK(st.flags == 0);
    CHECK(r.peers.stats().invariant_violations == 0);
}

// camtrack profile only: the feedback's corruption, duplicates and alive-counter
// gaps are DRIVE_FB's (CRC, counter), and the drive timeouts recover by
// watchdog.auto_recovery, which the cia402 profile refuses.
TEST_CASE("corrupted, duplicated and dropped frames are counted exactly", "[follower][faults]") {
    sim::FaultPlan fp;
    fp.seed = 77;
    fp.corrupt_feedback = 0.02;
    fp.corrupt_leader = 0.02;
    fp.duplicate_feedback = 0.02;
    fp.duplicate_leader = 0.02;
    fp.drop_leader = 0.02;
    std::printf("fault plan seed %u\n", fp.seed);
    FollowerConfig c = defaults();
    c.watchdog.auto_recovery = true;  // the drive timeouts below restart by themselves here
    c.watchdog.recovery_cycles = 25;
    Rig r("tracking", c, fp);
    r.run(2500);
    const sim::PeerStats ps = r.peers.stats();  // what was injected up to the last cycle ...
    r.run(1);                                   // ... is all received in this one
    const RejectCounters& rj = r.follower.rejects();
    CHECK(ps.injected_corrupt > 50);
    CHECK(ps.injected_duplicate > 50);
    CHECK(rj.crc_mismatch == ps.injected_corrupt);
    CHECK(rj.counter_repeated == ps.injected_duplicate);
    // every frame lost (dropped) or refused for its CRC (corrupted), on the leader's
    // ids and the drives', shows as a gap in its id's alive counter at the next
    // frame of that id: the frames missing by the counters are exactly those
    // (deterministic: fixed seed, nominal clock)
    std::printf("frames missing by the counters %u; injected: dropped %llu, corrupted %llu\n", rj.counter_skipped,
                (unsigned long long)ps.injected_drop, (unsigned long long)ps.injected_corrupt);
    CHECK(ps.injected_drop > 50);
    CHECK(rj.counter_skipped == ps.injected_drop + ps.injected_corrupt);
    CHECK(r.peers.stats().invariant_violations == 0);
    // two lost answers of one drive in a row are a drive timeout (2 % loss makes
    // that happen here); every stop then recovered
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(rj.drive_timeouts > 0);
}

TEST_CASE("a leader jump is rejected and counted", "[follower][faults][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    sim::FaultPlan fp;
    fp.jump_at_s = 1.0;
    Rig r(profile_peers(profile, "tracking", fp), profile_config(profile));
    r.run(500);
    CHECK(r.peers.stats().injected_jump == 1);
    CHECK(r.follower.rejects().leader_jump == 1);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.peers.recorder().summarize().max_error_deg < 0.5);
}

TEST_CASE("bus-off: fault at once, latched when the bus is back, tracking after the acknowledge",
          "[follower][faults][ack][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    FollowerConfig c = profile_config(profile, defaults());
    Rig r(profile_peers(profile, "tracking"), c);
    r.run(250);
    REQUIRE(r.follower.state() == ControllerState::Tracking);
    r.fbus.set_state(hal::BusState::BusOff);
    r.run(1);
    CHECK(r.follower.state() == ControllerState::Fault);
    CHECK(r.follower.fault() == FaultCode::BusOff);
    r.send_operator();  // an acknowledge received while the bus is off is not kept for later
    r.run(50);
    CHECK(r.follower.rejects().operator_ignored == 1);
    r.fbus.set_state(hal::BusState::ErrorActive);
    r.run(500);
    CHECK(r.follower.state() == ControllerState::Fault);  // no restart by itself
    r.send_operator();
    r.run(50);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.follower.last_fault() == FaultCode::BusOff);
    CHECK(r.peers.stats().invariant_violations == 0);
}

TEST_CASE("deadline overruns are counted and three in a row stop the follower", "[follower][faults][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    Rig r(profile_peers(profile, "tracking"), profile_config(profile));
    r.run(250);
    REQUIRE(r.follower.state() == ControllerState::Tracking);
    r.clock.step_ = 1000000;  // every clock read takes 1 ms: each cycle ends past its budget (<= 0.9 ms)
    r.run(4);
    CHECK(r.follower.timing().overruns >= 3);
    CHECK(r.follower.state() == ControllerState::Stopping);
    r.clock.step_ = 0;
    r.run(200);
    CHECK(r.follower.state() != ControllerState::Tracking);
    CHECK(r.peers.stats().invariant_violations == 0);
}

TEST_CASE("a stop request ramps to rest and finishes", "[follower][both]") {
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    INFO("profile " << to_string(profile));
    Rig r(profile_peers(profile, "tracking"), profile_config(profile));
    r.run(300);
    r.follower.request_stop();
    r.run(1);
    CHECK(r.follower.state() == ControllerState::Stopping);
    r.run(300);
    CHECK(r.follower.finished());
    CHECK(r.follower.last_record().dq.isZero(0.0));
    CHECK(r.peers.stats().invariant_violations == 0);
}

TEST_CASE("stops keep the jerk bound through rest, also with a jerk bound below the default",
          "[follower][jerk][both]") {
    // (the review of the jerk bound: stops without the quantiser's residue are
    // lifted by up to a quantum a cycle by the truncation toward zero, release
    // slower than J and pass zero; at rest the follower disabled with a change
    // still to release: a third difference of 2 to 6 j_max T^3 at 40 and 30
    // a_max per second).  The sent increments, with 0 where the drives are
    // disabled (they hold), over a stop requested at speed.
    const BusProfile profile = GENERATE(BusProfile::Camtrack, BusProfile::Cia402);
    const double factor = GENERATE(30.0, 40.0, 50.0);
    INFO("profile " << to_string(profile) << ", j_max " << factor << " a_max/s");
    RobotSpec spec = kr16_spec();
    for (auto& j : spec.joints) j.jerk = factor * j.acceleration;
    sim::PeerOptions po = profile_peers(profile, Rig::peer_options("approach", {}, spec));
    Rig r(po, profile_config(profile), spec);
    const double T = r.T;
    VecJ jm;
    for (int i = 0; i < kJoints; ++i) jm[i] = factor * spec.joints[i].acceleration * T * T * T;
    std::vector<VecJ> sent;
    long stop_at = -1;
    r.after_cycle = [&](long k) {
        sent.push_back(r.follower.last_record().dq);
        // at speed: request the stop once a joint moves at a fifth of its speed bound
        if (stop_at < 0 && r.follower.state() == ControllerState::Tracking) {
            const VecJ& d = r.follower.last_record().dq;
            for (int i = 0; i < kJoints; ++i)
                if (std::abs(d[i]) > 0.2 * spec.joints[i].velocity * T) stop_at = k;
            if (stop_at >= 0) r.follower.request_stop();
        }
    };
    r.run(900);
    REQUIRE(stop_at >= 0);
    CHECK(r.follower.finished());
    double worst = 0.0;
    for (std::size_t k = 2; k < sent.size(); ++k)
        for (int i = 0; i < kJoints; ++i) {
            // (the increments are the positions' first difference)
            const double third = (sent[k][i] - sent[k - 1][i]) - (sent[k - 1][i] - sent[k - 2][i]);
            worst = std::max(worst, std::abs(third) / jm[i]);
        }
    std::printf(
        "stop at speed (%s, j_max %.0f a_max/s): stop requested at cycle %ld, worst |third difference| %.3f "
        "j_max T^3\n",
        to_string(profile), factor, stop_at, worst);
    CHECK(worst <= 1.0 + 1e-9);
    CHECK(r.peers.stats().invariant_violations == 0);
}

// camtrack profile's configuration checks (the cia402 profile's own: test_cia402's configure() tests).
TEST_CASE("bad follower configuration is refused", "[follower]") {
    RobotModel m;
    build_model(kr16_spec(), m);
    DriveBuses b;
    Follower f;
    FollowerConfig c = defaults();
    c.ids.cmd_b = c.ids.cmd_a;
    CHECK(f.configure(m, c, b.camtrack) == ConfigError::Ids);
    c = defaults();
    c.control.cycle_s = 0.02;  // A6 at 10.7 rad/s moves 0.21 rad per cycle: more than a CMD frame carries
    c.control.kp = 5;
    CHECK(f.configure(m, c, b.camtrack) == ConfigError::IncrementRange);
    c = defaults();
    c.watchdog.drive_timeout_cycles = 0;
    CHECK(f.configure(m, c, b.camtrack) == ConfigError::Watchdog);
    c = defaults();
    c.control.kp = -1;
    CHECK(f.configure(m, c, b.camtrack) == ConfigError::Controller);
    // the profile: one the drive bus given is not, and one that does not exist
    c = defaults();
    CHECK(f.configure(m, c, b.cia402) == ConfigError::Profile);
    c.profile = static_cast<BusProfile>(7);
    CHECK(f.configure(m, c, b.of(c.profile)) == ConfigError::Profile);
    CHECK(std::string(to_string(ConfigError::Profile)).find("profile") != std::string::npos);
}

TEST_CASE("the timing histogram bins durations on a log scale", "[follower]") {
    // edges: 64, 80, 96, 112, 128, 160, ... ns
    CHECK(Histogram::bin_of(0) == 0);
    CHECK(Histogram::bin_of(63) == 0);
    CHECK(Histogram::bin_of(64) == 1);
    CHECK(Histogram::bin_of(79) == 1);
    CHECK(Histogram::bin_of(80) == 2);
    CHECK(Histogram::bin_of(127) == 4);
    CHECK(Histogram::bin_of(128) == 5);
    CHECK(Histogram::lower_ns(5) == 128);
    CHECK(Histogram::lower_ns(6) == 160);
    for (int b = 1; b < Histogram::kBins - 1; ++b) {
        CHECK(Histogram::bin_of(Histogram::lower_ns(b)) == b);
        CHECK(Histogram::bin_of(Histogram::upper_ns(b) - 1) == b);
    }
    CHECK(Histogram::bin_of(~0ull) == Histogram::kBins - 1);
    CHECK(Histogram::lower_ns(Histogram::kBins - 1) > 1000000000ull / 2);  // covers at least 0.5 s
}
