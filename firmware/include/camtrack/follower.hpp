// The follower's control cycle and its state machine, written once against the
// HAL (hal/include/camtrack/hal) and the drive bus (drive_bus.hpp): runs
// unchanged on SocketCAN (platform_linux) and on the in-memory loopback bus
// (host tests), with either bus profile (CamtrackBus, Cia402Bus).
//
// One cycle, at its nominal start time:
//   1. drain every received frame: the drive bus's own services first, then
//      decode, check the alive counter, take it or count why not (nothing is
//      dropped silently);
//   2. supervise: drive report freshness, drive and bus faults, following
//      error, leader freshness and jumps, bus state, own deadline overruns;
//   3. the state machine picks the increment: the control step (tracking),
//      prediction or a controlled stop (holding), a ramp to rest (stopping),
//      zero (startup, fault);
//   4. the drive bus sends the commands (camtrack: CMD_A, CMD_B, then SYNC;
//      cia402: RPDO1 per drive, then SYNC; the drives latch on SYNC); every
//      status_period cycles also CTRL_STATUS and one CTRL_DIAG page.
// docs/safety.md has the fault reaction table.
#pragma once

#include "camtrack/controller.hpp"
#include "camtrack/drive_bus.hpp"
#include "camtrack/drive_buses.hpp"
#include "camtrack/estimator.hpp"
#include "camtrack/follower_config.hpp"
#include "camtrack/hal/can.hpp"
#include "camtrack/hal/clock.hpp"
#include "camtrack/protocol.hpp"

namespace camtrack {

using proto::ControllerState;

/// Fault codes (CTRL_STATUS fault_code).  0 = none.
enum class FaultCode : std::uint8_t {
    None = 0,
    DriveTimeout = 1,        ///< a drive's feedback missing for watchdog.drive_timeout_cycles cycles
    DriveFault = 2,          ///< a drive reported status Fault
    FollowingError = 3,      ///< reported position disagrees with the commanded one
    BusOff = 4,              ///< the CAN controller went bus-off
    BusDown = 5,             ///< the interface is down or gone
    DeadlineOverrun = 6,     ///< watchdog.overrun_fault_cycles consecutive overruns
    JointOutsideLimits = 7,  ///< at start-up a drive reported a position outside the soft limits
    StopRequested = 8,       ///< an operator stop (SIGINT/SIGTERM): not a fault, reported as the reason
    DriveDisabled = 9,       ///< a drive reported Disabled (e.g. its safe torque off) while it had to follow
    OperatorStop = 10,       ///< an OPERATOR_CMD stop: controlled stop, latched like a fault
    // raised by the drive bus (BusFault; Cia402Bus::master().fault() has the details)
    DriveStartup = 11,    ///< bring-up failed: boot-up, SDO configuration, or operation enabled not reached
    DriveLost = 12,       ///< a drive's heartbeat stopped, or it left NMT operational
    DriveEmergency = 13,  ///< a drive sent an EMCY (error code and register in the log)
    DriveRebooted = 14,   ///< a drive sent a boot-up message while running (its configuration is gone)
};
constexpr int kFaultCodes = 15;
/// A fault: not None, and not StopRequested (a reason, not a fault).
constexpr bool is_fault(FaultCode f) { return f != FaultCode::None && f != FaultCode::StopRequested; }
const char* to_string(FaultCode f);
const char* to_string(ControllerState s);

/// Why received frames were not used.  Each counter never decreases.
struct RejectCounters {
    std::uint32_t unknown_id = 0;
    std::uint32_t wrong_length = 0;
    std::uint32_t crc_mismatch = 0;
    std::uint32_t counter_repeated = 0;
    std::uint32_t counter_skipped = 0;  ///< frames missing according to counter gaps (the frame itself is used)
    /// counter more than counter_max_step ahead or behind: a replayed or reordered frame
    std::uint32_t counter_out_of_window = 0;
    /// DRIVE_FB whose counter is not the last SYNC's: a replay, or an answer that came
    /// a cycle late (that drive then misses the cycle)
    std::uint32_t feedback_not_current = 0;
    std::uint32_t leader_time = 0;  ///< leader samples whose measurement time did not advance by leader_min_interval_s
    std::uint32_t leader_outside_workspace = 0;  ///< cycles whose leader estimate lay outside the workspace (not used)
    std::uint32_t feedback_implausible = 0;      ///< DRIVE_FB positions no drive could have reached since its last one
    std::uint32_t out_of_range = 0;
    std::uint32_t leader_jump = 0;
    std::uint32_t leader_incomplete = 0;  ///< LEADER_B without its LEADER_A (or with another counter)
    std::uint32_t leader_b_missing = 0;   ///< LEADER_A not followed by its LEADER_B (the next A came first)
    std::uint32_t drive_timeouts = 0;     ///< cycles in which some drive's feedback was missing
    std::uint32_t bus_errors = 0;         ///< bus error events reported by the backend
    std::uint32_t rx_overflow = 0;        ///< frames the backend/kernel dropped
    std::uint32_t tx_failed = 0;          ///< send() calls that did not queue the frame
    std::uint32_t not_for_us = 0;         ///< well-formed frames this node sends itself (SYNC, CMD, status) seen on RX
    std::uint32_t operator_refused = 0;   ///< acknowledges that could not restart (a fault condition still held)
    std::uint32_t operator_ignored = 0;   ///< acknowledges outside fault (nothing to acknowledge)
};

/// A fixed-size histogram of durations on a logarithmic scale: 4 bins per
/// octave from 64 ns (bin 0: below 64 ns) to about 1 s (the last bin: above).
/// Bin b >= 1 holds [lower_ns(b), upper_ns(b)); resolution about 19 %.
struct Histogram {
    static constexpr int kBins = 96;
    std::uint32_t count[kBins] = {};
    static int bin_of(std::uint64_t ns) {
        if (ns < 64) return 0;
        const int msb = 63 - __builtin_clzll(ns);  // floor(log2(ns)) >= 6
        const int frac = static_cast<int>((ns >> (msb - 2)) & 3u);
        const int b = (msb - 6) * 4 + frac + 1;
        return b < kBins ? b : kBins - 1;
    }
    /// Lower edge of bin b (0 for bin 0).
    static std::uint64_t lower_ns(int b) {
        if (b <= 0) return 0;
        const int o = (b - 1) / 4 + 6, f = (b - 1) % 4;
        return static_cast<std::uint64_t>(4 + f) << (o - 2);
    }
    static std::uint64_t upper_ns(int b) { return b + 1 < kBins ? lower_ns(b + 1) : ~0ull; }
    void add(std::uint64_t ns) { ++count[bin_of(ns)]; }
};

struct TimingStats {
    std::uint64_t cycles = 0;
    std::uint32_t overruns = 0;  ///< cycles whose frames left after the deadline budget
    std::uint32_t consecutive_overruns = 0;
    std::uint32_t stalls = 0;              ///< gaps between cycles longer than the drives' SYNC watchdog
    std::uint32_t view_stuck_samples = 0;  ///< view samples (every 0.1 s) with the ViewErrorStuck flag raised
    std::uint64_t step_ns_hwm = 0;         ///< control step alone
    std::uint64_t cycle_ns_hwm = 0;        ///< receive-to-send
    std::uint64_t wake_late_ns_hwm = 0;    ///< how late the cycle started against its nominal time
    std::uint64_t send_late_ns_hwm = 0;  ///< nominal cycle start to the last frame sent: what deadline_budget_s bounds
    Histogram step_hist;                 ///< control step alone
    Histogram cycle_hist;                ///< receive-to-send
    Histogram wake_hist;                 ///< wake-up lateness (cycle jitter)
    Histogram send_hist;                 ///< nominal cycle start to the last frame sent (the overrun test's time)
};

/// What one cycle did, for logging (a copy goes to the platform's ring buffer).
struct CycleRecord {
    std::uint64_t cycle = 0;
    std::uint64_t t_ns = 0;  ///< nominal cycle start
    ControllerState state = ControllerState::Startup;
    FaultCode fault = FaultCode::None;
    VecJ q_cmd = VecJ::Zero();  ///< commanded position after this cycle's increment
    VecJ dq = VecJ::Zero();     ///< increment sent this cycle
    VecJ q_fb = VecJ::Zero();   ///< latest reported drive positions
    Vec3 p_est = Vec3::Zero();  ///< leader position used by the step
    Vec3 v_est = Vec3::Zero();  ///< leader velocity used by the step
    std::uint16_t flags = 0;    ///< step flags
    std::uint32_t step_ns = 0;
    std::uint32_t cycle_ns = 0;
};

class Follower {
  public:
    /// Check and take the configuration; before the real-time loop.  `drives`
    /// is the drive bus of config.profile (the caller owns it and keeps it for
    /// as long as the follower runs); it checks its own part of the configuration.
    /// Every numeric parameter is checked against its documented range
    /// (param_ranges.hpp), then the rules linking them; refusal() names the one
    /// refused (its YAML key, C++ name, element and value).
    ConfigError configure(const RobotModel& model, const FollowerConfig& config, DriveBus& drives);
    ParamError controller_error() const { return controller_error_; }
    /// What the last configure() refused as out of its range (range nullptr
    /// if it returned Ok, or refused something that is not a range: ids, profile, ...).
    const params::Refusal& refusal() const { return refusal_; }
    BusProfile config_profile() const { return config_.profile; }
    double deadline_budget_s() const { return config_.watchdog.deadline_budget_s; }
    /// Every identifier the follower receives (the drive bus's, the leader's and
    /// the operator's): writes at most max, returns how many there are.
    int rx_filters(RxFilter* out, int max) const;

    /// One control cycle whose nominal start is `t_ns` (Clock time base).
    /// Reads `clock` only to measure its own execution time.  Allocation-free.
    void cycle(std::uint64_t t_ns, hal::CanBus& bus, hal::Clock& clock);

    /// Ask for a controlled stop (e.g. on SIGTERM): tracking/holding go to
    /// stopping; once at rest, finished() is true.  Safe to call from the loop's thread only.
    void request_stop() { stop_requested_ = true; }
    bool finished() const {
        return stop_requested_ && (state_ == ControllerState::Fault || state_ == ControllerState::Startup) && at_rest_;
    }

    ControllerState state() const { return state_; }
    FaultCode fault() const { return fault_; }
    /// The last fault since start (kept after an acknowledge) and how many there were.
    FaultCode last_fault() const { return last_fault_; }
    std::uint32_t fault_count() const { return fault_count_; }
    std::uint32_t acknowledges() const { return acknowledges_; }
    /// The view error is large and not decreasing while the target is slow (see
    /// WatchdogParams::view_stuck_deg); the last sampled view error, deg.
    bool view_stuck() const { return view_stuck_; }
    double view_error_deg() const { return view_error_deg_; }
    const RejectCounters& rejects() const { return rejects_; }
    const TimingStats& timing() const { return timing_; }
    const CycleRecord& last_record() const { return record_; }
    const Controller& controller() const { return controller_; }
    std::uint32_t state_changes() const { return state_changes_; }

  private:
    void receive_all(hal::CanBus& bus);
    /// Use a frame that passed decode() and the alive window; false if its content
    /// was refused (then its counter is not stored, so it cannot move the window).
    bool handle(const proto::Message& m, const hal::CanFrame& f);
    /// A decoded SYNC, CMD or DRIVE_FB: the drive bus says what it is.
    void take_drive_message(const proto::Message& m, const hal::CanFrame& f);
    /// A drive's report; false (not used) if no drive could have moved so far.
    bool take_feedback(const DriveSample& s);
    FaultCode bus_fault() const;  ///< the drive bus's latched fault as a FaultCode
    void send_status(hal::CanBus& bus);
    /// The leader estimate for the step at t_ns, if there is one inside the workspace.
    bool leader_estimate(std::uint64_t t_ns, Vec3& p, Vec3& v) const {
        return estimator_.estimate(seconds(t_ns), p, v) && in_workspace(p);
    }
    bool in_workspace(const Vec3& p) const {
        const WatchdogParams& w = config_.watchdog;
        return (p.array() >= w.leader_workspace_min.array()).all() &&
               (p.array() <= w.leader_workspace_max.array()).all();
    }
    /// What supervise() found in this cycle, for the state's handler.
    struct Conditions {
        bool drives_expected = true;        ///< the drive bus expects reports (not during cia402's bring-up)
        bool timeout = false;               ///< a drive's reports missing for drive_timeout_cycles
        bool drive_fault = false;           ///< a drive reports Fault
        bool drive_disabled = false;        ///< a drive reports Disabled
        bool following = false;             ///< following error (the follower's bound or the drive's own flag)
        bool leader_stale = false;          ///< no fresh leader sample, or its estimate outside the workspace
        bool outside = false;               ///< the leader's estimate outside the workspace
        bool overrun = false;               ///< overrun_fault_cycles consecutive deadline overruns
        bool op_stop = false;               ///< an OPERATOR_CMD stop this cycle
        bool ack = false;                   ///< an OPERATOR_CMD acknowledge this cycle (not yet used)
        FaultCode bus = FaultCode::None;    ///< the drive bus's latched fault
        FaultCode drive = FaultCode::None;  ///< the first condition in the fault priority, None if none holds
    };
    /// The drives' reports, freshness, timeouts, faults and following error.
    void collect_drives(std::uint64_t t_ns, Conditions& c);
    void collect_leader(std::uint64_t t_ns, Conditions& c);
    /// The cycle's conditions, the reactions every state shares (bus-off, the
    /// bus fault's acknowledge), then the current state's handler.
    void supervise(std::uint64_t t_ns, hal::CanBus& bus);
    void on_startup(const Conditions& c);
    void on_moving(std::uint64_t t_ns, const Conditions& c);  ///< tracking, holding
    void on_stopping(const Conditions& c);
    void on_fault(const Conditions& c);
    void enter(ControllerState s, FaultCode f = FaultCode::None);
    void raise_fault(FaultCode f);  ///< fault_ := f, counted as a new fault if none was active
    void supervise_view();          ///< after the step: the view-error supervision
    void choose_increment(std::uint64_t t_ns, hal::Clock& clock);
    void send_all(hal::CanBus& bus);
    void send(hal::CanBus& bus, const hal::CanFrame& f);
    double seconds(std::uint64_t t_ns) const {
        return static_cast<double>(static_cast<std::int64_t>(t_ns - t0_ns_)) * 1e-9;
    }

    FollowerConfig config_{};
    Controller controller_{};
    ParamError controller_error_ = ParamError::Ok;
    params::Refusal refusal_{};
    DriveBus* drives_ = nullptr;
    DriveBusTraits traits_{};
    bool following_bit_[kJoints] = {};       ///< the drive's own following-error flag in its last report
    bool enabled_in_startup_[kJoints] = {};  ///< traits_.enable_once: the drive reached enabled in this start-up
    LeaderEstimator estimator_{};
    proto::AliveCounterCheck alive_{};
    bool configured_ = false;

    ControllerState state_ = ControllerState::Startup;
    FaultCode fault_ = FaultCode::None;
    FaultCode last_fault_ = FaultCode::None;
    std::uint32_t fault_count_ = 0;
    std::uint32_t acknowledges_ = 0;  ///< acknowledges that restarted the follower
    bool ack_received_ = false;       ///< an OPERATOR_CMD acknowledge arrived this cycle
    bool op_stop_received_ = false;   ///< an OPERATOR_CMD stop arrived this cycle
    int ack_wait_ = 0;                ///< cycles left for the drives to leave their fault after an acknowledge
    bool fault_reset_ = false;        ///< SYNC carries the drives' fault reset this cycle
    std::uint32_t state_changes_ = 0;
    bool stop_requested_ = false;
    bool at_rest_ = true;
    std::uint64_t cycle_index_ = 0;
    std::uint64_t t0_ns_ = 0;
    bool have_t0_ = false;
    std::uint64_t last_cycle_ns_ = 0;      ///< nominal start of the previous cycle
    std::uint64_t last_sync_sent_ns_ = 0;  ///< clock time just after the previous cycle's SYNC left
    bool stalled_ = false;                 ///< this cycle follows a stall: the drives are at rest

    // drives
    VecJ q_fb_ = VecJ::Zero();
    DriveState drive_status_[kJoints] = {};
    std::uint8_t drive_fault_code_[kJoints] = {};
    bool fb_fresh_[kJoints] = {};   ///< a feedback arrived since the last cycle
    int fb_missing_[kJoints] = {};  ///< consecutive cycles without feedback
    bool fb_seen_[kJoints] = {};
    /// traits_.absolute_targets: q_cmd_[i] is the target drive i was sent since
    /// its reports began (else a drive already enabled takes its actual)
    bool target_known_[kJoints] = {};
    std::uint64_t fb_rx_ns_[kJoints] = {};  ///< receive time of the last accepted feedback

    // leader
    bool leader_a_pending_ = false;
    std::uint8_t leader_a_counter_ = 0;
    proto::LeaderA leader_a_{};
    int leader_missing_ = 1000;  ///< cycles since the last accepted sample
    bool leader_fresh_ = false;
    std::uint64_t hold_since_ns_ = 0;
    std::uint64_t leader_rx_ns_ = 0;  ///< receive time of the last accepted leader sample

    // command
    VecJ q_cmd_ = VecJ::Zero();
    VecJ dq_prev_ = VecJ::Zero();
    VecJ ddq_prev_ = VecJ::Zero();         ///< the last change of increment (the jerk bound's state)
    VecJ dq_before_stall_ = VecJ::Zero();  ///< the stall cycle: the increment before the stall
    VecJ residue_ = VecJ::Zero();          ///< the quantiser's residue, carried from step to step (StepInput::residue)

    // view supervision: the view error sampled every view_every_ cycles (0.1 s)
    static constexpr int kViewRing = 64;
    double view_ring_[kViewRing] = {};
    int view_count_ = 0;  ///< samples in the ring since tracking began (saturating at kViewRing)
    int view_head_ = 0;
    int view_tick_ = 0;
    int view_every_ = 25;
    int view_window_ = 20;  ///< samples spanning view_stuck_window_s
    bool view_stuck_ = false;
    double view_error_deg_ = 0.0;
    VecJ dq_ = VecJ::Zero();
    bool enable_ = false;
    int healthy_cycles_ = 0;
    std::uint8_t diag_page_ = 0;
    std::uint8_t status_counter_ = 0;  ///< CTRL_STATUS alive counter: +1 per frame
    std::uint8_t diag_counter_ = 0;    ///< CTRL_DIAG alive counter: +1 per frame

    RejectCounters rejects_{};
    TimingStats timing_{};
    CycleRecord record_{};
    hal::BusCounters last_bus_{};
};

}  // namespace camtrack
