// The motion invariants over 1,000,000 seeded random cycles: random start
// states, random leader motion (including jumps and positions at the lens or
// behind the camera), random fault sequences (silent/faulting drives, lost,
// corrupted and duplicated frames, a silent leader, bus-off, overruns).  Every
// increment that crosses the bus is checked by the simulated drives:
//   |dq_i| <= v_max,i T,  |dq_i - dq_prev,i| <= a_max,i T^2,
//   commanded position within [q_min + margin, q_max - margin], finite.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "camtrack/follower.hpp"
#include "camtrack/hal/loopback.hpp"
#include "alloc_counter.hpp"
#include "follower_rig.hpp"
#include "sim/bus_peers.hpp"

using namespace camtrack;

using camtrack::test::CreepingClock;  // tests/follower_rig.hpp

TEST_CASE(
    "motion invariants hold, and Follower::cycle allocates nothing, over 1,000,000 random cycles with random "
    "faults in every state",
    "[invariants][random][noheap]") {
    const unsigned seed = 1000003u;
    std::printf("invariants seed %u\n", seed);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    RobotModel model;
    REQUIRE(build_model(kr16_spec(), model) == ModelError::Ok);
    const FollowerConfig defaults;
    const double T = defaults.control.cycle_s;
    const long episodes = 500, cycles = 2000;
    long total = 0, faults_seen = 0, holds_seen = 0, refused = 0, violations = 0, nonfinite = 0;
    long stalls_injected = 0, stalls_seen = 0, replays = 0, replays_refused = 0;
    long stuck_episodes = 0, following_errors = 0, following_without_stuck = 0;
    long outside_episodes = 0, outside_faults = 0, outside_wrong = 0, sto_episodes = 0, sto_faults = 0;
    long state_cycles[5] = {};
    long cycle_allocs = 0;         // heap allocations inside Follower::cycle (alloc_counter.cpp)
    long faults_by_code[11] = {};  // episodes in which each FaultCode was the follower's fault
    for (long e = 0; e < episodes; ++e) {
        FollowerConfig cfg = defaults;
        cfg.watchdog.recovery_cycles = 20 + static_cast<int>(u(rng) * 100);
        // half the episodes restart by themselves (configured), the others on an
        // operator's acknowledge, sent at random (about every 0.8 s)
        cfg.watchdog.auto_recovery = u(rng) < 0.5;
        std::uint8_t ack_counter = 0;
        cfg.estimator.feedforward = u(rng) < 0.7;
        cfg.control.task_decel = u(rng) < 0.5 ? 3.0 : 0.0;
        // a random start inside the soft limits; in 5 % of the episodes one joint starts
        // between its soft and hard limit (the follower must refuse to start)
        sim::Scenario s;
        s.name = "random";
        for (int i = 0; i < kJoints; ++i) {
            const double lo = model.limits.q_min[i] + cfg.control.limit_margin;
            const double hi = model.limits.q_max[i] - cfg.control.limit_margin;
            s.q0[i] = lo + u(rng) * (hi - lo);
        }
        const bool outside = u(rng) < 0.05;
        if (outside) {
            const int j = static_cast<int>(u(rng) * 6);
            const double frac = 0.1 + 0.8 * u(rng);
            s.q0[j] = u(rng) < 0.5 ? model.limits.q_min[j] + frac * cfg.control.limit_margin
                                   : model.limits.q_max[j] - frac * cfg.control.limit_margin;
        }
        // a random leader: a random walk of velocity up to 2 m/s around a point 0.3-4 m from the lens,
        // with occasional teleports (also onto the lens and behind the camera)
        Kinematics k;
        forward_kinematics(model, s.q0, k);
        auto path = std::make_shared<std::vector<Vec3>>();
        std::normal_distribution<double> g;
        Vec3 p = k.x + (0.3 + 3.7 * u(rng)) * Vec3(g(rng), g(rng), g(rng)).normalized();
        Vec3 v = Vec3::Zero();
        for (long i = 0; i <= cycles + 10; ++i) {
            v += Vec3(g(rng), g(rng), g(rng)) * 0.05;
            if (v.norm() > 2.0) v *= 2.0 / v.norm();
            p += v * T;
            if (u(rng) < 0.002)
                p = k.x + (u(rng) < 0.2 ? 0.01 : 0.3 + 4.0 * u(rng)) * Vec3(g(rng), g(rng), g(rng)).normalized();
            path->push_back(p);
        }
        s.leader = [path, T](double t) {
            const std::size_t i = std::min(path->size() - 1, static_cast<std::size_t>(std::max(0.0, t / T)));
            return (*path)[i];
        };
        sim::FaultPlan fp;
        fp.seed = static_cast<unsigned>(rng());
        const double dur = cycles * T;
        if (u(rng) < 0.5) fp.drop_feedback = 0.02 * u(rng);
        if (u(rng) < 0.5) fp.corrupt_feedback = 0.02 * u(rng);
        if (u(rng) < 0.5) fp.duplicate_feedback = 0.05 * u(rng);
        if (u(rng) < 0.5) fp.drop_leader = 0.1 * u(rng);
        if (u(rng) < 0.5) fp.corrupt_leader = 0.05 * u(rng);
        if (u(rng) < 0.3) {
            fp.leader_stop_from_s = u(rng) * dur;
            fp.leader_stop_to_s = fp.leader_stop_from_s + u(rng) * 1.0;
        }
        if (u(rng) < 0.3) {
            fp.silent_drive = static_cast<int>(u(rng) * 6);
            fp.silent_from_s = u(rng) * dur;
            fp.silent_to_s = fp.silent_from_s + u(rng) * 0.5;
        }
        if (u(rng) < 0.2) {
            fp.fault_drive = static_cast<int>(u(rng) * 6);
            fp.fault_at_s = u(rng) * dur;
        }
        if (u(rng) < 0.2) fp.jump_at_s = u(rng) * dur;
        if (u(rng) < 0.2) fp.replay_feedback = 0.05 * u(rng);
        const bool stuck = u(rng) < 0.1;
        if (stuck) {  // a drive stops following, reporting Enabled: following error
            fp.stuck_drive = static_cast<int>(u(rng) * 6);
            fp.stuck_at_s = (0.2 + 0.4 * u(rng)) * dur;
        }
        const bool sto = !stuck && u(rng) < 0.05;
        if (sto) {  // a drive's safe torque off trips: it reports Disabled
            fp.sto_drive = static_cast<int>(u(rng) * 6);
            fp.sto_at_s = (0.2 + 0.4 * u(rng)) * dur;
        }
        sim::PeerOptions po;
        po.scenario = s;
        po.model = model;
        po.faults = fp;
        sim::BusPeers peers(po);
        CreepingClock clock;         // the follower's clock (creeps to provoke overruns)
        hal::ManualClock bus_clock;  // stamps frames at nominal time (the peers run on it)
        hal::LoopbackBus fbus(&bus_clock), pbus(&bus_clock);
        REQUIRE(fbus.connect(pbus));
        DriveBuses buses;
        Follower f;
        REQUIRE(f.configure(model, cfg, buses.of(cfg.profile)) == ConfigError::Ok);
        const long busoff_at = u(rng) < 0.2 ? static_cast<long>(u(rng) * cycles) : -1;
        const long busoff_len = 1 + static_cast<long>(u(rng) * 100);
        const long overrun_at = u(rng) < 0.2 ? static_cast<long>(u(rng) * cycles) : -1;
        // the interface goes down for a while (unplugged), in 5 % of the episodes
        const long down_at = u(rng) < 0.05 ? static_cast<long>(u(rng) * cycles) : -1;
        const long down_len = 1 + static_cast<long>(u(rng) * 100);
        // an operator's stop (OPERATOR_CMD) at a random time in 10 %, a stop request (SIGINT) near the end in 5 %
        const long opstop_at = u(rng) < 0.1 ? static_cast<long>(u(rng) * cycles) : -1;
        const long sigint_at = u(rng) < 0.05 ? cycles - 1 - static_cast<long>(u(rng) * 400) : -1;
        // the loop stalls (2 to 50 periods without a cycle, as after a page fault)
        const long stall_at = u(rng) < 0.2 ? static_cast<long>(u(rng) * cycles) : -1;
        const long stall_len = 2 + static_cast<long>(u(rng) * 49);
        bool saw[11] = {};  // by FaultCode (None .. OperatorStop)
        // stuck drive: how far the follower commanded it away from where it stuck, while moving
        double stuck_q = 0.0, stuck_dev = 0.0;
        bool stuck_known = false;
        ControllerState sto_state = ControllerState::Startup;
        bool sto_known = false;
        for (long c = 0; c < cycles; ++c) {
            const double t = static_cast<double>(c) * T;
            const std::uint64_t tns = static_cast<std::uint64_t>(c) * 4000000ull;
            clock.set(tns);
            bus_clock.set(tns);
            clock.step_ = (overrun_at >= 0 && c >= overrun_at && c < overrun_at + 5) ? 1000000 : 0;
            if (c == busoff_at) fbus.set_state(hal::BusState::BusOff);
            if (c == busoff_at + busoff_len) fbus.set_state(hal::BusState::ErrorActive);
            if (c == down_at) fbus.set_state(hal::BusState::Down);
            if (c == down_at + down_len) fbus.set_state(hal::BusState::ErrorActive);
            if (c == sigint_at) f.request_stop();
            peers.poll(t, pbus);
            if (c == opstop_at) {
                hal::CanFrame sf;
                proto::OperatorCommand oc;
                oc.action = proto::OperatorAction::Stop;
                REQUIRE(proto::encode_operator_cmd(cfg.ids, oc, ack_counter, sf) == proto::EncodeResult::Ok);
                ack_counter = static_cast<std::uint8_t>((ack_counter + 1) % 16);
                pbus.send(sf);
            }
            if (!cfg.watchdog.auto_recovery && u(rng) < 0.005) {
                hal::CanFrame af;
                proto::OperatorCommand oc;
                REQUIRE(proto::encode_operator_cmd(cfg.ids, oc, ack_counter, af) == proto::EncodeResult::Ok);
                ack_counter = static_cast<std::uint8_t>((ack_counter + 1) % 16);
                pbus.send(af);
            }
            if (c >= stall_at && c < stall_at + stall_len && stall_at >= 0) continue;  // no cycle: stalled
            const long allocs_before = test::alloc_count();
            f.cycle(tns, fbus, clock);
            cycle_allocs += test::alloc_count() - allocs_before;
            saw[static_cast<int>(f.fault())] = true;
            if (!f.last_record().dq.allFinite() || !f.last_record().q_cmd.allFinite()) ++nonfinite;
            ++state_cycles[static_cast<int>(f.state())];
            hal::CanFrame fr;
            while (pbus.receive(fr) == hal::IoResult::Ok) peers.on_frame(fr, t, pbus);
            ++total;
            // (after the peers: the state in which the follower commanded this cycle)
            if (peers.stats().injected_stuck && !stuck_known) {
                stuck_known = true;
                stuck_q = f.last_record().q_fb[fp.stuck_drive];
            }
            if (stuck_known && (f.state() == ControllerState::Tracking || f.state() == ControllerState::Holding)) {
                // the follower's own bound for its next check: following_error_rad + |dq| / T * lag
                const int j = fp.stuck_drive;
                const double bound = cfg.watchdog.following_error_rad +
                                     std::abs(f.last_record().dq[j]) / T * cfg.watchdog.following_error_lag_s;
                stuck_dev = std::max(stuck_dev, std::abs(f.last_record().q_cmd[j] - stuck_q) - bound);
            }
            if (peers.stats().injected_sto && !sto_known) {
                sto_known = true;
                sto_state = f.state();
            }
        }
        // one more cycle receives what the peers sent in the last one (replays, duplicates)
        const sim::PeerStats ps_end = peers.stats();
        clock.set(static_cast<std::uint64_t>(cycles) * 4000000ull);
        bus_clock.set(static_cast<std::uint64_t>(cycles) * 4000000ull);
        f.cycle(static_cast<std::uint64_t>(cycles) * 4000000ull, fbus, clock);
        if (stall_at > 0) ++stalls_injected;  // (a stall at cycle 0 only delays the first cycle)
        stalls_seen += f.timing().stalls;
        replays += static_cast<long>(ps_end.injected_replay);
        replays_refused += f.rejects().feedback_not_current + f.rejects().counter_repeated -
                           static_cast<long>(ps_end.injected_duplicate);
        const bool fe = saw[static_cast<int>(FaultCode::FollowingError)];
        if (peers.stats().injected_stuck && stuck_dev > 1e-4) {
            ++stuck_episodes;  // commanded beyond the bound while the drive stood still
            // a following error, unless a more severe fault of the same drive came first
            following_errors += fe || saw[static_cast<int>(FaultCode::DriveTimeout)] ||
                                        saw[static_cast<int>(FaultCode::DriveFault)] ||
                                        saw[static_cast<int>(FaultCode::DriveDisabled)]
                                    ? 1
                                    : 0;
        } else if (fe && !peers.stats().injected_stuck) {
            ++following_without_stuck;
            std::printf(
                "episode %ld: following error without a stuck drive (stall %ld+%ld overrun %ld busoff %ld "
                "replays %llu silent %d fault %d jump %.2f)\n",
                e, stall_at, stall_len, overrun_at, busoff_at, (unsigned long long)peers.stats().injected_replay,
                fp.silent_drive, fp.fault_drive, fp.jump_at_s);
        }
        const bool jo = saw[static_cast<int>(FaultCode::JointOutsideLimits)];
        if (outside) {
            ++outside_episodes;
            outside_faults += jo && peers.stats().state_cycles[1] == 0 ? 1 : 0;  // refused, never tracked
        } else if (jo) {
            ++outside_wrong;
        }
        if (peers.stats().injected_sto &&
            (sto_state == ControllerState::Tracking || sto_state == ControllerState::Holding)) {
            ++sto_episodes;  // tripped while the drive had to follow
            sto_faults += saw[static_cast<int>(FaultCode::DriveDisabled)] ? 1 : 0;
        }
        for (int code = 0; code < 11; ++code) faults_by_code[code] += saw[code] ? 1 : 0;
        faults_seen += f.state_changes() > 0 ? 1 : 0;
        holds_seen += peers.stats().state_cycles[2] > 0 ? 1 : 0;
        refused += static_cast<long>(peers.stats().commands_refused);
        violations += static_cast<long>(peers.stats().invariant_violations);
        for (const std::string& n : peers.violation_notes()) std::printf("episode %ld: %s\n", e, n.c_str());
    }
    std::printf(
        "cycles %ld: startup %ld, tracking %ld, holding %ld, stopping %ld, fault %ld; "
        "violations %ld, refused %ld\n",
        total, state_cycles[0], state_cycles[1], state_cycles[2], state_cycles[3], state_cycles[4], violations,
        refused);
    std::printf(
        "stalls %ld injected, %ld seen; replays %ld, refused %ld; stuck drives %ld, following error in %ld "
        "(%ld without); joint outside limits %ld, refused %ld (%ld wrongly); safe torque off %ld, fault %ld\n",
        stalls_injected, stalls_seen, replays, replays_refused, stuck_episodes, following_errors,
        following_without_stuck, outside_episodes, outside_faults, outside_wrong, sto_episodes, sto_faults);
    std::printf(
        "episodes per fault: timeout %ld, drive fault %ld, following %ld, bus-off %ld, bus down %ld, "
        "overrun %ld, outside %ld, stop request %ld, disabled %ld, operator stop %ld; allocations in cycle %ld\n",
        faults_by_code[1], faults_by_code[2], faults_by_code[3], faults_by_code[4], faults_by_code[5],
        faults_by_code[6], faults_by_code[7], faults_by_code[8], faults_by_code[9], faults_by_code[10], cycle_allocs);
    // the whole cycle allocates nothing, in every state and through every fault,
    // acknowledge, automatic recovery, stall and replay above
    CHECK(cycle_allocs == 0);
    for (int code = 1; code < 11; ++code) {
        CAPTURE(code);
        CHECK(faults_by_code[code] > 0);
    }
    CHECK(violations == 0);
    CHECK(refused == 0);
    CHECK(nonfinite == 0);
    // every state was really visited
    for (long sc : state_cycles) CHECK(sc > 1000);
    CHECK(holds_seen > 10);
    // a stall is detected (and the drives are taken as at rest: no violation above)
    CHECK(stalls_injected > 50);
    CHECK(stalls_seen == stalls_injected);
    // every replay refused
    CHECK(replays > 1000);
    CHECK(replays_refused >= replays);  // (late answers after a bus-off count there too)
    // following error: provoked by a drive that stops following, and only by it
    CHECK(stuck_episodes > 20);
    CHECK(following_errors == stuck_episodes);
    CHECK(following_without_stuck == 0);
    // a joint outside its soft limits at start-up: refused every time, never otherwise
    CHECK(outside_episodes > 10);
    CHECK(outside_faults == outside_episodes);
    CHECK(outside_wrong == 0);
    CHECK(sto_episodes > 5);
    CHECK(sto_faults == sto_episodes);
}
