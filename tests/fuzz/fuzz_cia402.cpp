// libFuzzer harness: the real Follower on the cia402 drive bus (Cia402Bus
// owning canopen::Master) driven through bring-up and tracking by an event
// program, against the emulated CiA 402 drives (platform_linux/sim) whose
// traffic the program drops, delays and mixes with frames of its own.
//
// Input: 2 configuration bytes (config_from(): node ids, drive timeout,
// status period, estimator feedforward; all zero = the cia402 defaults, nodes
// 1..6), then events, each an opcode byte (mod 16) and its arguments (past
// the end of the input every byte reads as 0):
//   0 cycle      late u8, creep u8 (10 us units, as fuzz_cycle): one cycle
//   1 streak     1..64 cycles with a leader sample moving at a velocity from
//                the input (bring-up and tracking come from these)
//   2 tpdo       TPDO1 on a drive's id (or any node): statusword from a table
//                (operation enabled, fault, quick stop active, ... or raw),
//                position actual: the emulated drive's plus an offset, or any;
//                any length; optionally instead of the drive's own frames of
//                the next cycle (a late frame that is the only one)
//   3 nmt ec     boot-up / heartbeat (operational, pre-operational, stopped,
//                raw) of a drive's node or any node, or a malformed one
//   4 sdo reply  SDO server->client of a drive's node: download done, upload
//                done (value), abort, raw command byte; index/sub from the
//                master's objects or any; any length (unsolicited, malformed)
//   5 emcy       EMCY of a drive's node or any node: code (0 = error reset),
//                register, length 8 or any
//   6 foreign    SYNC from someone else (any length), NMT of another master,
//                the master's own heartbeat id, an RPDO/SDO request on a
//                drive's id (our own identifiers coming back)
//   7 camtrack   LEADER_A/LEADER_B (valid, jumps, A only, B only), or an
//                OPERATOR_CMD stop / acknowledge (right or repeated counter)
//   8 time       the follower's time: t += n us, t -= n us, t = any u64, or
//                the clock alone (the drives' time only goes forward)
//   9 raw        any id, any length, 8 data bytes
//  10 filter     for the next cycle: drop the emulated drives' frames of a
//                set of drives, drop everything the follower sends to them,
//                hold the drives' answers back one cycle (late TPDOs)
//  11 stall      2..65 periods pass without a cycle (the drives' SYNC watchdog)
//  12 bus state  hal::BusState of the follower's bus
//  13 replay     the last delivered frame again, optionally one bit flipped
//  14 ack        a correct OPERATOR_CMD acknowledge
//  15 stop       Follower::request_stop()
// Each frame delivered gets a receive timestamp: the follower's clock, 0 (no
// timestamps), or one from the future.
//
// After every cycle, on last_record() and on every frame the follower sent
// (the model below reads only frames, plus which TPDO the follower accepted,
// from the master's DriveView), any breach calls abort():
//  A. no RPDO to a node that is not one of the six configured;
//  B. a drive whose boot-up message the follower took gets controlword 0x0000
//     in every RPDO until the follower sent it an SDO download and then NMT
//     start (docs/cia402.md, "Every cycle": a drive that sends a boot-up
//     while running gets disable voltage from that cycle on ... until the
//     acknowledged bring-up has configured it again); before its first
//     bring-up no drive is configured;
//  C. no enable operation (0x000F) to a drive that, since the last
//     OPERATOR_CMD acknowledge the follower took, reported (a TPDO the
//     follower accepted) anything but operation enabled while the follower
//     was tracking, holding, stopping or in fault, or after it had reported
//     operation enabled in the start-up (docs/cia402.md: "A drive that
//     reported anything but operation enabled while it had to follow gets no
//     enable operation again before the next start-up (an operator's
//     acknowledge)"; "A drive that reached operation enabled in a start-up
//     and leaves it again before tracking begins is a fault (code 9), not
//     walked up a second time");
//  D. once the follower was in Fault, no enable operation until an
//     acknowledge (docs/cia402.md "Supervision": all CANopen faults latch
//     until the operator's acknowledge; docs/safety.md: fault latches), and
//     in Fault only quick stop, fault reset or disable voltage;
//  E. controlword bit 7 (fault reset) to a drive at most as often as
//     acknowledges were taken (docs/cia402.md: "the operator's acknowledge
//     sends one fault reset (controlword bit 7, a rising edge) and nothing
//     else does");
//  F. every target is the recorded q_cmd in counts; in Tracking, Holding and
//     Stopping every target is within the soft limits, and any enable
//     operation target that moved is; between enable operation RPDOs of
//     consecutive cycles |step| <= v_max T and |step change| <= a_max T^2
//     (after a stall against rest), in counts with one count of rounding per
//     position (docs/cia402.md: "The speed, acceleration and soft-limit
//     invariants hold on the counts the drives receive"); the first enable
//     operation target after an RPDO that did not enable is within v_max T
//     of the drive's position actual as the master took it (docs/cia402.md:
//     "While a drive does not follow yet, its target is its own position
//     actual (no jump when it enables)"), and the record's
//     increments obey the same bounds as in fuzz_cycle;
//  G. dq, q_cmd, q_fb, p_est, v_est finite; reject counters never decrease.
// No heap check: fuzz_cycle has none either (tests/test_alloc*.cpp count the
// cycle's allocations on both profiles).
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "camtrack/cia402_bus.hpp"
#include "camtrack/drive_buses.hpp"
#include "camtrack/follower.hpp"
#include "camtrack/hal/loopback.hpp"
#include "fuzz_common.hpp"
#include "sim/cia402_drives.hpp"

using namespace camtrack;
using namespace camtrack::fuzz;

namespace {

// coverage of the run (CAMTRACK_FUZZ_STATS=1 prints it at exit)
struct Stats {
    unsigned long runs = 0, running = 0, tracking = 0, fault_after_tracking = 0, restarted = 0;
};
Stats g_stats;
void print_stats() {
    const double n = g_stats.runs ? static_cast<double>(g_stats.runs) : 1.0;
    std::fprintf(stderr,
                 "camtrack fuzz_cia402 stats: %lu runs; master running %lu (%.1f %%), follower tracking %lu (%.1f %%), "
                 "fault after tracking %lu (%.1f %%), acknowledged bring-up restart %lu (%.1f %%)\n",
                 g_stats.runs, g_stats.running, 100.0 * static_cast<double>(g_stats.running) / n, g_stats.tracking,
                 100.0 * static_cast<double>(g_stats.tracking) / n, g_stats.fault_after_tracking,
                 100.0 * static_cast<double>(g_stats.fault_after_tracking) / n, g_stats.restarted,
                 100.0 * static_cast<double>(g_stats.restarted) / n);
}

struct Rig {
    FollowerConfig cfg;
    DriveBuses buses;
    Follower f;
    FuzzClock clock;
    hal::ManualClock emu_clock;
    hal::LoopbackBus fbus{&clock}, peer{&clock};              // the follower's bus, and its far end
    hal::LoopbackBus emu_tx{&emu_clock}, emu_rx{&emu_clock};  // the emulated drives send on emu_tx
    sim::Cia402Drives* emu = nullptr;
    std::uint64_t t = 1000000000ull;  ///< the follower's nominal start of the next cycle
    std::uint64_t p_ns = 0;           ///< the drives' (physical) time: only forward
    Vec3 lp = Vec3::Zero();
    std::uint8_t leader_ctr = 0, op_ctr = 0;
    hal::CanFrame last{};
    bool have_last = false;
    bool trace = false;
    // filters for the next cycle (opcode 10)
    std::uint8_t drop_drives = 0;  ///< bit i: drive i's frames from the emulator are lost
    bool drop_to_drives = false, hold_answers = false;
    hal::CanFrame held[64];
    int nheld = 0;

    // ---------------------------------------------------------------- the model
    // frames delivered to the follower's queue, in order, not yet received by it
    hal::CanFrame fifo[hal::LoopbackBus::kCapacity];
    int fifo_head = 0, fifo_n = 0;
    bool unconfigured[kJoints];    ///< B: a boot-up taken, not configured and started since
    bool sdo_since_boot[kJoints];  ///< B: an SDO download sent since that boot-up
    bool enabled_seen[kJoints];    ///< C: reported operation enabled since the last acknowledge
    bool blocked[kJoints];         ///< C: no enable operation until an acknowledge
    bool fault_latched = false;    ///< D
    long acks = 0;                 ///< E: acknowledges taken (OPERATOR_CMD decoded)
    long resets[kJoints];          ///< E: fault resets sent
    canopen::DriveView view_before[kJoints];
    bool have_prev_target[kJoints];  ///< F: an enable operation target in the previous cycle
    bool prev_not_enable[kJoints];   ///< F: an RPDO in the previous cycle, not enable operation
    bool have_prev_step[kJoints];
    std::int32_t prev_target[kJoints];
    double prev_step[kJoints];
    VecJ dq_prev = VecJ::Zero();
    RejectCounters rej{};
    std::uint64_t cycles = 0;
    std::uint64_t last_cycle_t = 0;
    bool have_last_cycle = false;
    bool was_tracking = false, was_running = false;
    std::uint16_t cw_sent[kJoints] = {};  ///< for the trace: this cycle's controlwords (0xFFFF: none)

    Rig() {
        for (int i = 0; i < kJoints; ++i) {
            unconfigured[i] = true;
            sdo_since_boot[i] = enabled_seen[i] = blocked[i] = false;
            resets[i] = 0;
            have_prev_target[i] = have_prev_step[i] = prev_not_enable[i] = false;
            prev_target[i] = 0;
            prev_step[i] = 0.0;
        }
    }

    const Cia402Bus& bus() const { return buses.cia402; }
    const canopen::Master& master() const { return buses.cia402.master(); }
    std::uint8_t node(int i) const { return cfg.canopen.drives[i].node; }
    int drive_of_node(std::uint32_t n) const {
        for (int i = 0; i < kJoints; ++i)
            if (node(i) == n) return i;
        return -1;
    }
    double cpr(int i) const { return canopen::counts_per_rad(cfg.canopen.drives[i].scaling); }

    void deliver(hal::CanFrame fr, std::uint8_t ts_mode = 0) {
        switch (ts_mode % 8) {
            case 6: fr.timestamp_ns = 0; break;
            case 7: fr.timestamp_ns = clock.t_ + kPeriodNs * 3; break;
            default: fr.timestamp_ns = clock.t_; break;
        }
        const int before = fbus.pending();
        fbus.deliver(fr);
        if (fbus.pending() == before) return;  // dropped (bus down, queue full): the follower never sees it
        fifo[(fifo_head + fifo_n) % hal::LoopbackBus::kCapacity] = fr;
        ++fifo_n;
        last = fr;
        have_last = true;
    }
    // the emulated drives' frames so far, through the filters, to the follower
    void pump() {
        hal::CanFrame fr;
        while (emu_rx.receive(fr) == hal::IoResult::Ok) {
            const std::uint32_t base = fr.id & 0x780u;
            const int d = drive_of_node(fr.id & 0x7Fu);
            if (d >= 0 && base != 0 && (drop_drives >> d) & 1u) continue;
            if (hold_answers && nheld < 64) {
                held[nheld++] = fr;
                continue;
            }
            deliver(fr);
        }
    }
    void release_held() {
        for (int k = 0; k < nheld; ++k) deliver(held[k]);
        nheld = 0;
    }
    std::int32_t actual_counts(int i) const {
        std::int32_t c = 0;
        canopen::to_counts(cfg.canopen.drives[i].scaling, emu->actual()[i], c);
        return c;
    }
    void leader(const Vec3& p, bool valid, double age, int mode, std::uint8_t ts_mode) {
        proto::LeaderA a;
        a.valid = valid;
        a.x = p.x() < -8.0 ? -8.0 : p.x() > 8.0 ? 8.0 : p.x();
        a.y = p.y() < -8.0 ? -8.0 : p.y() > 8.0 ? 8.0 : p.y();
        proto::LeaderB b;
        b.z = p.z() < -8.0 ? -8.0 : p.z() > 8.0 ? 8.0 : p.z();
        b.age = age;
        const std::uint8_t ca = leader_ctr;
        leader_ctr = static_cast<std::uint8_t>((leader_ctr + 1u) & 15u);
        const std::uint8_t cb = mode == 3 ? static_cast<std::uint8_t>((ca + 1u) & 15u) : ca;
        hal::CanFrame fa, fbr;
        const bool ok_a = proto::encode_leader_a(cfg.ids, a, ca, fa) == proto::EncodeResult::Ok;
        const bool ok_b = proto::encode_leader_b(cfg.ids, b, cb, fbr) == proto::EncodeResult::Ok;
        if (mode != 2 && ok_a) deliver(fa, ts_mode);
        if (mode != 1 && ok_b) deliver(fbr, ts_mode);
        lp = Vec3(a.x, a.y, b.z);
    }
    void operator_cmd(proto::OperatorAction act, bool repeat) {
        proto::OperatorCommand c;
        c.action = act;
        hal::CanFrame fr;
        const std::uint8_t ctr = repeat ? static_cast<std::uint8_t>((op_ctr + 15u) & 15u) : op_ctr;
        if (!repeat) op_ctr = static_cast<std::uint8_t>((op_ctr + 1u) & 15u);
        if (proto::encode_operator_cmd(cfg.ids, c, ctr, fr) == proto::EncodeResult::Ok) deliver(fr);
    }

    [[noreturn]] void broken(const char* what, int drive, const hal::CanFrame* fr) {
        const CycleRecord& r = f.last_record();
        std::fprintf(stderr, "camtrack fuzz: cycle %llu (t=%llu ns) state=%s fault=%s master=%s (%s) drive %d\n",
                     static_cast<unsigned long long>(r.cycle), static_cast<unsigned long long>(r.t_ns),
                     to_string(r.state), to_string(r.fault), canopen::to_string(master().phase()),
                     canopen::to_string(master().fault().kind), drive + 1);
        if (fr) print_frame("frame", *fr);
        for (int i = 0; i < kJoints; ++i)
            std::fprintf(stderr,
                         "  drive %d node %u: unconfigured=%d sdo=%d enabled_seen=%d blocked=%d resets=%ld/%ld "
                         "q_cmd=%.9g in [%.9g, %.9g] dq=%.9g\n",
                         i + 1, static_cast<unsigned>(node(i)), unconfigured[i], sdo_since_boot[i], enabled_seen[i],
                         blocked[i], resets[i], acks, r.q_cmd[i], f.controller().soft_min()[i],
                         f.controller().soft_max()[i], r.dq[i]);
        fail(what);
    }

    // the frames the follower took in this cycle: those it received from its queue
    void take_processed() {
        int n = fifo_n - fbus.pending();
        if (n < 0) n = 0;
        for (int k = 0; k < n; ++k) {
            const hal::CanFrame& fr = fifo[fifo_head];
            fifo_head = (fifo_head + 1) % hal::LoopbackBus::kCapacity;
            --fifo_n;
            std::uint8_t nd = 0;
            canopen::NmtState s{};
            if ((fr.id & 0x780u) == canopen::kIdHeartbeat && canopen::decode_heartbeat(fr, nd, s) &&
                s == canopen::NmtState::BootUp) {
                const int i = drive_of_node(nd);
                if (i >= 0 && fr.id == canopen::kIdHeartbeat + nd) {
                    unconfigured[i] = true;
                    sdo_since_boot[i] = false;
                }
            }
            proto::Message m;
            if (proto::decode(cfg.ids, fr, m) == proto::DecodeResult::Ok && m.kind == proto::Kind::OperatorCmd &&
                m.operator_cmd.action == proto::OperatorAction::Acknowledge) {
                ++acks;
                fault_latched = false;
                for (int i = 0; i < kJoints; ++i) blocked[i] = enabled_seen[i] = false;
            }
        }
    }

    // the TPDOs the follower accepted in this cycle (the master's view changed)
    void take_accepted(ControllerState st) {
        for (int i = 0; i < kJoints; ++i) {
            const canopen::DriveView& v = master().drive(i);
            const canopen::DriveView& b = view_before[i];
            if (!v.seen) continue;
            if (b.seen && v.statusword == b.statusword && v.actual == b.actual && v.rx_ns == b.rx_ns) continue;
            const bool oe = canopen::power_state(v.statusword) == canopen::PowerState::OperationEnabled;
            if (oe)
                enabled_seen[i] = true;
            else if (st != ControllerState::Startup || enabled_seen[i])
                blocked[i] = true;
        }
    }

    void check_cycle(hal::BusState bus_state, bool gap, bool stalled) {
        const CycleRecord& r = f.last_record();
        const Controller& c = f.controller();
        const JointLimits& L = c.model().limits;
        const double T = cfg.control.cycle_s;
        if (!r.dq.allFinite() || !r.q_cmd.allFinite() || !r.q_fb.allFinite())
            broken("non-finite dq/q_cmd/q_fb", -1, nullptr);
        if (!r.p_est.allFinite() || !r.v_est.allFinite()) broken("non-finite leader estimate", -1, nullptr);
        const bool bus_dead = bus_state == hal::BusState::BusOff || bus_state == hal::BusState::Down;
        if (gap && !stalled) broken("a gap beyond the drives' SYNC watchdog was not taken as a stall", -1, nullptr);
        if (stalled) dq_prev = VecJ::Zero();
        for (int i = 0; i < kJoints; ++i) {
            if (std::abs(r.dq[i]) > L.v_max[i] * T + kTolSpeed) broken("|dq| > v_max T", i, nullptr);
            if (!bus_dead && std::abs(r.dq[i] - dq_prev[i]) > L.a_max[i] * T * T + kTolAccel)
                broken("|dq - dq_prev| > a_max T^2", i, nullptr);
            if (moving(r.state) && (r.q_cmd[i] < c.soft_min()[i] - kTolPos || r.q_cmd[i] > c.soft_max()[i] + kTolPos))
                broken("commanded position outside the soft limits while in a moving state", i, nullptr);
            if ((r.state == ControllerState::Startup || r.state == ControllerState::Fault) && r.dq[i] != 0.0)
                broken("Startup/Fault commanded a non-zero increment", i, nullptr);
        }
        dq_prev = r.dq;
        const RejectCounters& n = f.rejects();
        const std::uint32_t* a = &rej.unknown_id;
        const std::uint32_t* b = &n.unknown_id;
        for (std::size_t k = 0; k < sizeof(RejectCounters) / sizeof(std::uint32_t); ++k)
            if (b[k] < a[k]) broken("a reject counter decreased", -1, nullptr);
        rej = n;

        take_processed();
        take_accepted(r.state);

        // what the follower sent
        bool rpdo_seen[kJoints] = {};
        for (std::uint16_t& w : cw_sent) w = 0xFFFF;
        hal::CanFrame fr;
        hal::CanFrame out[64];
        int nout = 0;
        while (peer.receive(fr) == hal::IoResult::Ok) {
            if (nout < 64) out[nout++] = fr;
            const std::uint32_t base = fr.id & 0x780u;
            const std::uint32_t nd = fr.id & 0x7Fu;
            if (fr.id == canopen::kIdNmt) {
                if (fr.len != 2) broken("an NMT command that is not 2 bytes", -1, &fr);
                if (fr.data[0] == static_cast<std::uint8_t>(canopen::NmtCommand::Start)) {
                    for (int i = 0; i < kJoints; ++i)
                        if ((fr.data[1] == 0 || fr.data[1] == node(i)) && sdo_since_boot[i]) unconfigured[i] = false;
                }
                continue;
            }
            if (base == canopen::kIdSdoRx && nd != 0) {
                const int i = drive_of_node(nd);
                if (i < 0) broken("an SDO request to a node that is not configured", -1, &fr);
                if ((fr.data[0] & 0xE0u) == 0x20u) sdo_since_boot[i] = true;  // initiate download
                continue;
            }
            if (base != canopen::kIdRpdo1 || nd == 0) continue;  // SYNC, heartbeat, CTRL_STATUS/DIAG
            const int i = drive_of_node(nd);
            if (i < 0) broken("an RPDO to a node that is not configured", -1, &fr);
            std::uint8_t rn = 0;
            std::uint16_t cw = 0;
            std::int32_t target = 0;
            if (!canopen::decode_rpdo_csp(fr, rn, cw, target)) broken("an undecodable RPDO", i, &fr);
            if (rpdo_seen[i]) broken("two RPDOs to one drive in a cycle", i, &fr);
            rpdo_seen[i] = true;
            cw_sent[i] = cw;
            const bool enable_op = (cw & 0x008Fu) == 0x000Fu;
            // B
            if (unconfigured[i] && cw != canopen::cw::kDisableVoltage)
                broken("a controlword other than disable voltage to a drive not configured since its boot-up", i, &fr);
            // C
            if (enable_op && blocked[i])
                broken("enable operation to a drive that reported a stop or fault, without an acknowledge since", i,
                       &fr);
            // D
            if (enable_op && (fault_latched || r.state == ControllerState::Fault))
                broken("enable operation after a fault, without an acknowledge since", i, &fr);
            if (r.state == ControllerState::Fault && cw != canopen::cw::kQuickStop && cw != canopen::cw::kFaultReset &&
                cw != canopen::cw::kDisableVoltage)
                broken("in Fault a controlword other than quick stop, fault reset or disable voltage", i, &fr);
            // E
            if (cw & 0x0080u) {
                if (++resets[i] > acks) broken("more fault resets than acknowledges", i, &fr);
            }
            // F
            std::int32_t want = 0;
            const canopen::DriveScaling& sc = cfg.canopen.drives[i].scaling;
            if (canopen::to_counts(sc, r.q_cmd[i], want) && want != target)
                broken("the target sent is not the recorded q_cmd", i, &fr);
            const double q = canopen::to_rad(sc, target);
            const double tol = 1.0 / cpr(i);
            const bool inside = q >= c.soft_min()[i] - tol && q <= c.soft_max()[i] + tol;
            if (moving(r.state) && !inside) broken("a target outside the soft limits while moving", i, &fr);
            if (enable_op) {
                if (have_prev_target[i]) {
                    const double step = static_cast<double>(target) - static_cast<double>(prev_target[i]);
                    if (step != 0.0 && !inside)
                        broken("an enable operation target moved outside the soft limits", i, &fr);
                    if (std::abs(step) > L.v_max[i] * T * cpr(i) + 1.0 + 1e-6)
                        broken("a target step above v_max T", i, &fr);
                    const double before = stalled ? 0.0 : have_prev_step[i] ? prev_step[i] : step;
                    if (std::abs(step - before) > L.a_max[i] * T * T * cpr(i) + 2.0 + 1e-6)
                        broken("a target step change above a_max T^2", i, &fr);
                    prev_step[i] = step;
                    have_prev_step[i] = true;
                } else {
                    have_prev_step[i] = false;
                    if (prev_not_enable[i]) {
                        // the first enable operation after a controlword that did not enable: the
                        // drive did not follow, its target was its own position actual
                        // (docs/cia402.md, bring-up step 4: no jump when it enables), so this
                        // target is at most one step v_max T from the position the master took
                        // from it last
                        const canopen::DriveView& v = master().drive(i);
                        if (!v.seen)
                            broken("enable operation to a drive whose position actual was never taken", i, &fr);
                        const double from = static_cast<double>(target) - static_cast<double>(v.actual);
                        if (std::abs(from) > L.v_max[i] * T * cpr(i) + 1.0 + 1e-6)
                            broken(
                                "the first enable operation target is more than v_max T from the drive's position "
                                "actual",
                                i, &fr);
                    }
                }
                prev_target[i] = target;
            }
            have_prev_target[i] = enable_op;
            prev_not_enable[i] = !enable_op;
            if (!enable_op) have_prev_step[i] = false;
        }
        for (int i = 0; i < kJoints; ++i)
            if (!rpdo_seen[i]) have_prev_target[i] = have_prev_step[i] = prev_not_enable[i] = false;
        if (r.state == ControllerState::Fault) fault_latched = true;
        if (bus_dead && nout > 0) broken("frames crossed a dead bus", -1, &out[0]);

        // the drives take what the follower sent
        if (!drop_to_drives) {
            const double now_s = static_cast<double>(p_ns) * 1e-9;
            for (int k = 0; k < nout; ++k) emu->on_frame(out[k], now_s, emu_tx);
        }
    }

    void cycle(std::uint8_t late, std::uint8_t creep) {
        // the drives' timers (heartbeats, boot-up, their watchdogs) up to now
        emu_clock.set(p_ns);
        emu->poll(static_cast<double>(p_ns) * 1e-9, emu_tx);
        pump();
        clock.t_ = t + 10000ull * late;
        clock.creep_ = 10000ull * creep;
        const hal::BusState bs = fbus.state();
        const std::uint32_t stalls = f.timing().stalls;
        const bool gap = have_last_cycle && static_cast<double>(t - last_cycle_t) >
                                                cfg.watchdog.drive_sync_timeout_cycles * cfg.control.cycle_s * 1e9;
        for (int i = 0; i < kJoints; ++i) view_before[i] = master().drive(i);
        f.cycle(t, fbus, clock);
        last_cycle_t = t;
        have_last_cycle = true;
        clock.creep_ = 0;
        ++cycles;
        check_cycle(bs, gap, f.timing().stalls != stalls);
        const CycleRecord& r = f.last_record();
        if (master().running()) was_running = true;
        if (r.state == ControllerState::Tracking) was_tracking = true;
        if (trace)
            std::fprintf(stderr,
                         "cycle %llu t=%llu %s fault=%s master=%s/%s bus=%u acks=%ld cw=%04x %04x %04x %04x %04x "
                         "%04x sw=%04x %04x %04x %04x %04x %04x blocked=%d%d%d%d%d%d\n",
                         static_cast<unsigned long long>(r.cycle), static_cast<unsigned long long>(r.t_ns),
                         to_string(r.state), to_string(r.fault), canopen::to_string(master().phase()),
                         canopen::to_string(master().fault().kind), static_cast<unsigned>(bs), acks, cw_sent[0],
                         cw_sent[1], cw_sent[2], cw_sent[3], cw_sent[4], cw_sent[5], master().drive(0).statusword,
                         master().drive(1).statusword, master().drive(2).statusword, master().drive(3).statusword,
                         master().drive(4).statusword, master().drive(5).statusword, blocked[0], blocked[1], blocked[2],
                         blocked[3], blocked[4], blocked[5]);
        // the drives' answers (TPDOs after the SYNC, SDO replies) reach the follower's queue
        release_held();
        pump();
        hold_answers = false;
        drop_drives = 0;
        drop_to_drives = false;
        t += kPeriodNs;
        p_ns += kPeriodNs;
        clock.t_ = t;
    }
};

FollowerConfig config_from(Reader& in) {
    FollowerConfig c;
    c.profile = BusProfile::Cia402;
    c.ids = cia402_default_ids();
    c.canopen.cycle_us = 4000;
    const std::uint8_t b0 = in.u8(), b1 = in.u8();
    if (b0 & 1u) {  // other node ids (below 96: the camtrack frames' ids stay free), another master id
        static const std::uint8_t kNodes[kJoints] = {7, 3, 12, 95, 1, 50};
        for (int i = 0; i < kJoints; ++i) c.canopen.drives[i].node = kNodes[i];
        c.canopen.master_node = 0x70;
    }
    if ((b0 >> 1) & 3u) c.watchdog.drive_timeout_cycles = 1 + ((b0 >> 1) & 3);  // 2..4; 0 keeps 2
    static const int kStatus[4] = {25, 1, 2, 3};
    c.status_period_cycles = kStatus[(b0 >> 3) & 3u];
    c.estimator.feedforward = (b0 & 0x20u) == 0;
    if (b0 & 0x40u) c.watchdog.hold_predict_s = 0.0;
    if (b1 & 7u) c.watchdog.leader_stale_cycles = b1 & 7;
    if (b1 >> 5) c.watchdog.overrun_fault_cycles = b1 >> 5;
    return c;
}

std::uint16_t statusword_from(Reader& in) {
    // operation enabled, fault, quick stop active, switch on disabled, ready to
    // switch on, switched on, fault reaction active, not ready, following error
    static const std::uint16_t kWords[] = {0x0237, 0x0218, 0x0217, 0x0250, 0x0231,
                                           0x0233, 0x021F, 0x0200, 0x2237, 0x0037};
    const std::uint8_t sel = in.u8();
    if (sel >= 0xF0) return in.u16();
    return kWords[sel % (sizeof kWords / sizeof kWords[0])];
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const bool trace = std::getenv("CAMTRACK_FUZZ_TRACE") != nullptr;
    static const bool stats = [] {
        if (std::getenv("CAMTRACK_FUZZ_STATS")) std::atexit(print_stats);
        return true;
    }();
    (void)stats;
    Reader in(data, size);
    Rig g;
    g.trace = trace;
    g.cfg = config_from(in);
    if (!g.fbus.connect(g.peer) || !g.emu_tx.connect(g.emu_rx)) fail("connect");
    const ConfigError ce = g.f.configure(model(), g.cfg, g.buses.of(g.cfg.profile));
    if (ce != ConfigError::Ok) {
        std::fprintf(stderr, "configure: %s\n", to_string(ce));
        fail("the harness's configuration was refused");
    }
    sim::Cia402Options eo;
    eo.model = model();
    eo.q0 = home();
    for (int i = 0; i < kJoints; ++i) {
        eo.node[i] = g.node(i);
        eo.scaling[i] = g.cfg.canopen.drives[i].scaling;
    }
    sim::Cia402Drives emu(eo);
    g.emu = &emu;
    Kinematics k;
    forward_kinematics(model(), home(), k);
    g.lp = k.x + 1.5 * k.R.col(2) + Vec3(0.1, -0.05, 0.02);
    g.clock.t_ = g.t;

    int events = 0;
    while (!in.empty() && ++events <= 4096 && g.cycles < 20000) {
        switch (in.u8() % 16u) {
            case 0: {
                const std::uint8_t late = in.u8(), creep = in.u8();
                g.cycle(late, creep);
                break;
            }
            case 1: {
                const int n = 1 + in.u8() % 64;
                const Vec3 v(in.s16() * 1e-4, in.s16() * 1e-4, in.s16() * 1e-4);
                for (int i = 0; i < n; ++i) {
                    g.leader(g.lp + v * g.cfg.control.cycle_s, true, 0.002, 0, 0);
                    g.cycle(0, 0);
                }
                break;
            }
            case 2: {
                const std::uint8_t sel = in.u8();
                const int d = sel % kJoints;
                const std::uint32_t nd = (sel & 0x80u) ? (in.u8() & 0x7Fu) : g.node(d);
                const std::uint16_t w = statusword_from(in);
                const std::uint8_t pm = in.u8();
                std::int32_t pos = g.actual_counts(d);
                if (pm & 1u)
                    pos = static_cast<std::int32_t>(in.u32());
                else
                    pos = static_cast<std::int32_t>(static_cast<std::int64_t>(pos) + in.s16() * 16);
                hal::CanFrame fr;
                canopen::encode_tpdo_csp(static_cast<std::uint8_t>(nd ? nd : 1), w, pos, fr);
                if (pm & 2u) fr.len = static_cast<std::uint8_t>(in.u8() % 9u);
                // instead of the drive's own frames of the next cycle (they are lost)
                if ((pm & 4u) && !(sel & 0x80u)) g.drop_drives = static_cast<std::uint8_t>(g.drop_drives | (1u << d));
                g.deliver(fr, static_cast<std::uint8_t>(pm >> 3));
                break;
            }
            case 3: {
                const std::uint8_t sel = in.u8();
                const std::uint32_t nd = (sel & 0x80u) ? (in.u8() & 0x7Fu) : g.node(sel % kJoints);
                static const std::uint8_t kStates[] = {0x00, 0x05, 0x7F, 0x04};
                const std::uint8_t s8 = in.u8();
                hal::CanFrame fr;
                fr.id = canopen::kIdHeartbeat + nd;
                fr.len = (s8 & 0x40u) ? static_cast<std::uint8_t>(in.u8() % 9u) : 1;
                fr.data[0] = (s8 & 0x80u) ? in.u8() : kStates[s8 % 4u];
                g.deliver(fr, static_cast<std::uint8_t>(sel >> 4));
                break;
            }
            case 4: {
                const std::uint8_t sel = in.u8();
                const std::uint32_t nd = (sel & 0x80u) ? (in.u8() & 0x7Fu) : g.node(sel % kJoints);
                static const std::uint16_t kIdx[] = {0x1000, 0x6060, 0x60C2, 0x1017, 0x1016, 0x1400, 0x1600,
                                                     0x1800, 0x1A00, 0x6065, 0x605A, 0x6061, 0x6041, 0x1001};
                static const std::uint8_t kCmd[] = {0x60, 0x43, 0x4B, 0x4F, 0x80, 0x47, 0x00};
                const std::uint8_t kind = in.u8();
                hal::CanFrame fr;
                fr.id = canopen::kIdSdoTx + nd;
                fr.len = 8;
                fr.data[0] = (kind & 0x80u) ? in.u8() : kCmd[kind % 7u];
                const std::uint16_t idx = (kind & 0x40u) ? in.u16() : kIdx[(kind >> 3) % 14u];
                fr.data[1] = static_cast<std::uint8_t>(idx & 0xFFu);
                fr.data[2] = static_cast<std::uint8_t>(idx >> 8);
                fr.data[3] = in.u8() % 4u;
                const std::uint32_t v = (kind & 0x20u) ? in.u32() : 402u;
                for (int b = 0; b < 4; ++b) fr.data[4 + b] = static_cast<std::uint8_t>(v >> (8 * b));
                if (in.u8() & 1u) fr.len = static_cast<std::uint8_t>(in.u8() % 9u);
                g.deliver(fr);
                break;
            }
            case 5: {
                const std::uint8_t sel = in.u8();
                const std::uint32_t nd = (sel & 0x80u) ? (in.u8() & 0x7Fu) : g.node(sel % kJoints);
                canopen::Emcy e;
                e.node = static_cast<std::uint8_t>(nd ? nd : 1);
                e.error_code = (sel & 0x40u) ? 0 : in.u16();
                e.error_register = in.u8();
                hal::CanFrame fr;
                canopen::encode_emcy(e, fr);
                if (sel & 0x20u) fr.len = static_cast<std::uint8_t>(in.u8() % 9u);
                g.deliver(fr, static_cast<std::uint8_t>(sel >> 2));
                break;
            }
            case 6: {
                const std::uint8_t sel = in.u8();
                hal::CanFrame fr;
                switch (sel % 5u) {
                    case 0:
                        fr.id = canopen::kIdSync;
                        fr.len = (sel & 0x80u) ? in.u8() % 9u : 0;
                        break;
                    case 1:
                        fr.id = canopen::kIdNmt;
                        fr.len = 2;
                        fr.data[0] = in.u8();
                        fr.data[1] = in.u8();
                        break;
                    case 2:
                        fr.id = canopen::kIdHeartbeat + g.cfg.canopen.master_node;
                        fr.len = 1;
                        fr.data[0] = 0x05;
                        break;
                    case 3:
                        canopen::encode_rpdo_csp(g.node(in.u8() % kJoints), 0x000F, static_cast<std::int32_t>(in.u32()),
                                                 fr);
                        break;
                    default:
                        fr.id = canopen::kIdSdoRx + g.node(in.u8() % kJoints);
                        fr.len = 8;
                        for (std::uint8_t& b : fr.data) b = in.u8();
                        break;
                }
                g.deliver(fr);
                break;
            }
            case 7: {
                const std::uint8_t m = in.u8();
                if (m & 0x80u) {
                    g.operator_cmd((m & 1u) ? proto::OperatorAction::Stop : proto::OperatorAction::Acknowledge,
                                   (m & 2u) != 0);
                    break;
                }
                Vec3 p;
                if (m & 1u)
                    p = Vec3(in.s24() * 1e-6, in.s24() * 1e-6, in.s24() * 1e-6);
                else
                    p = g.lp + Vec3(in.s16() * 1e-5, in.s16() * 1e-5, in.s16() * 1e-5);
                const double age = (in.u16() % 50001u) * 1e-5;
                g.leader(p, (m & 2u) == 0, age, (m >> 2) & 3, static_cast<std::uint8_t>(m >> 4));
                break;
            }
            case 8: {
                const std::uint8_t sub = in.u8();
                switch (sub % 4u) {
                    case 0: g.t += 1000ull * in.u16(); break;
                    case 1: g.t -= 1000ull * in.u32(); break;
                    case 2: g.t = in.u64(); break;
                    default: g.clock.t_ += static_cast<std::uint64_t>(1000ll * in.s16()); continue;  // (wraps back)
                }
                g.clock.t_ = g.t;
                break;
            }
            case 9: {
                hal::CanFrame fr;
                fr.id = in.u16() & 0x7FFu;
                fr.len = in.u8() % 9u;
                for (std::uint8_t& b : fr.data) b = in.u8();
                g.deliver(fr);
                break;
            }
            case 10: {
                const std::uint8_t m = in.u8();
                g.drop_drives = static_cast<std::uint8_t>(m & 0x3Fu);
                g.drop_to_drives = (m & 0x40u) != 0;
                g.hold_answers = (m & 0x80u) != 0;
                break;
            }
            case 11: {
                const std::uint64_t n = 2u + in.u8() % 64u;
                for (std::uint64_t k2 = 0; k2 < n; ++k2) {  // the drives' time goes on, no cycle
                    g.p_ns += kPeriodNs;
                    g.emu_clock.set(g.p_ns);
                    g.emu->poll(static_cast<double>(g.p_ns) * 1e-9, g.emu_tx);
                }
                g.pump();
                g.t += kPeriodNs * n;
                g.clock.t_ = g.t;
                break;
            }
            case 12: g.fbus.set_state(static_cast<hal::BusState>(in.u8() % 5u)); break;
            case 13: {
                const std::uint8_t bit = in.u8();
                if (g.have_last) {
                    hal::CanFrame fr = g.last;
                    if (bit < 64) fr.data[bit / 8] = static_cast<std::uint8_t>(fr.data[bit / 8] ^ (1u << (bit % 8)));
                    g.deliver(fr);
                }
                break;
            }
            case 14: g.operator_cmd(proto::OperatorAction::Acknowledge, false); break;
            default: g.f.request_stop(); break;
        }
    }
    ++g_stats.runs;
    if (g.was_running) ++g_stats.running;
    if (g.was_tracking) ++g_stats.tracking;
    if (g.was_tracking && g.fault_latched) ++g_stats.fault_after_tracking;
    if (g.master().counters().bringups > 1) ++g_stats.restarted;
    return 0;
}
