// The far side of the drive bus, simulated: the six drives and the leader's
// controller, speaking the camtrack protocol on any hal::CanBus (the in-memory loopback
// in host tests, SocketCAN/vcan in camtrack-bus-sim).
//
// Drives: on SYNC(k) each drive applies the latched command whose counter is
// k mod 16 (none: no increment, counted), refuses an increment beyond its speed
// limit or a position beyond its hard limits with a fault status (code 1), and
// answers DRIVE_FB with its actual position (DrivePlant: reference integrated
// over the cycle, first-order servo lag).  A command with enable = 0 disables
// the drive and clears its fault.
// Leader: samples its scripted path every leader_period_s and publishes each
// sample delay_s later (LEADER_A then LEADER_B, age = delay_s).
// Everything is recorded from what crossed the bus, and checked against the
// motion invariants: speed, acceleration, soft position limits.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "camtrack/follower.hpp"
#include "camtrack/protocol.hpp"
#include "cia402_drives.hpp"
#include "plant.hpp"
#include "recorder.hpp"
#include "scenario.hpp"

namespace camtrack::sim {

/// Faults injected by the simulated peers (issue #5's fault plan).
struct FaultPlan {
    unsigned seed = 1;
    double drop_feedback = 0, drop_leader = 0;              ///< share of frames not sent
    double corrupt_feedback = 0, corrupt_leader = 0;        ///< share sent with one bit flipped in the CRC'd payload
    double duplicate_feedback = 0, duplicate_leader = 0;    ///< share sent twice
    double shares_from_s = 0, shares_to_s = 1e300;          ///< the three shares above apply in this window only
    double leader_stop_from_s = -1, leader_stop_to_s = -1;  ///< leader silent in this window
    int silent_drive = -1;                                  ///< 0..5: this drive stops answering ...
    double silent_from_s = -1, silent_to_s = -1;            ///< ... in this window
    int fault_drive = -1;                                   ///< 0..5: this drive reports a fault ...
    double fault_at_s = -1;                                 ///< ... once, at this time, until disabled
    double jump_at_s = -1;                                  ///< the leader publishes one sample 1 m off at this time
    int sto_drive = -1;                                     ///< 0..5: this drive's safe torque off trips ...
    double sto_at_s = -1;        ///< ... at this time: it reports Disabled from then on, and holds
    int stuck_drive = -1;        ///< 0..5: this drive stops following its commands ...
    double stuck_at_s = -1;      ///< ... from this time on, reporting Enabled (following error)
    double replay_feedback = 0;  ///< share of feedback frames re-sent 2 cycles late (a replay)
    bool any() const;
};

/// What the peers counted.
struct PeerStats {
    std::uint64_t syncs = 0;
    std::uint64_t commands_applied = 0;  ///< (drive, cycle) pairs with a matching command
    std::uint64_t commands_missing = 0;  ///< (drive, cycle) pairs without one
    std::uint64_t commands_refused = 0;  ///< increments beyond the drive's limits (drive faulted)
    std::uint64_t rejected_frames = 0;   ///< frames the peers could not decode
    std::uint64_t feedback_sent = 0, leader_samples_sent = 0;
    std::uint64_t injected_drop = 0, injected_corrupt = 0, injected_duplicate = 0, injected_jump = 0;
    std::uint64_t injected_silent_cycles = 0, injected_leader_stop_samples = 0;
    std::uint64_t injected_replay = 0;                   ///< feedback frames re-sent 2 cycles late
    std::uint64_t injected_sto = 0, injected_stuck = 0;  ///< 1 once the drive's STO tripped / it got stuck
    std::uint64_t drive_watchdog_stops = 0;              ///< SYNC gaps > 1.5 cycles: the drives stopped on their own
    std::uint64_t fault_reset_edges = 0;                 ///< rising edges of the SYNC's fault-reset bit
    std::uint64_t invariant_violations = 0;              ///< commanded motion outside the limits (from the bus)
    std::uint64_t state_cycles[5] = {};                  ///< cycles per follower state, from SYNC
};

struct PeerOptions {
    Scenario scenario;
    RobotModel model;            ///< limits for refusing commands and checking invariants
    double cycle_s = 0.004;      ///< the follower's cycle (for the invariant checks)
    double limit_margin = 0.02;  ///< the follower's soft-limit margin (for the invariant checks)
    DriveParams drives;
    double leader_period_s = 0.004;
    double leader_delay_s = 0.008;
    proto::Ids ids;
    FaultPlan faults;
    bool publish_leader = true;  ///< false: drives only (the leader's frames come from elsewhere)
    /// cia402: six emulated CiA 402 drives (Cia402Drives) instead of the camtrack protocol's;
    /// their nodes, scaling and faults from here (model, q0 and servo lag from above).
    BusProfile profile = BusProfile::Camtrack;
    std::uint8_t node[kJoints] = {1, 2, 3, 4, 5, 6};
    canopen::DriveScaling scaling[kJoints];
    Cia402Faults cia402;
};

class BusPeers {
  public:
    explicit BusPeers(const PeerOptions& o);

    /// Handle one frame received at `now_s` (seconds on the scenario's clock).
    void on_frame(const hal::CanFrame& f, double now_s, hal::CanBus& bus);
    /// Publish everything due by `now_s` (leader samples).
    void poll(double now_s, hal::CanBus& bus);
    /// The next time poll() has something to do.
    double next_due() const;

    const Recorder& recorder() const { return rec_; }
    /// cia402: the emulated drives (nullptr with the camtrack protocol).
    const Cia402Drives* cia402() const { return cia_.get(); }
    /// Reserve (and touch) the recorder's storage for n SYNCs before the run, so
    /// that recording allocates nothing while the drives answer.
    void reserve_samples(std::size_t n) { rec_.reserve(n); }
    const PeerStats& stats() const { return stats_; }
    /// The first few invariant violations, described.
    const std::vector<std::string>& violation_notes() const { return notes_; }
    /// Send a frame with one bit of its payload flipped (for the injector and tests).
    static hal::CanFrame corrupted(const hal::CanFrame& f, unsigned bit);

  private:
    void on_sync(const proto::Message& m, double now_s, hal::CanBus& bus);
    void on_sync_cia402(double now_s);
    double leader_due() const;
    void record(double now_s, const VecJ& dq, int state);
    void send(hal::CanBus& bus, const hal::CanFrame& f, double now_s, double p_drop, double p_corrupt, double p_dup);

    PeerOptions o_;
    DrivePlant plant_;
    bool fault_injected_ = false;
    bool last_fault_reset_ = false;
    Recorder rec_;
    PeerStats stats_{};
    std::mt19937_64 rng_;
    std::uniform_real_distribution<double> u_{0.0, 1.0};
    // latched commands per group
    bool have_cmd_[2] = {};
    std::uint8_t cmd_counter_[2] = {};
    proto::Command cmd_[2];
    proto::DriveStatus status_[kJoints] = {};
    std::uint8_t fault_code_[kJoints] = {};
    double last_sync_s_ = -1;
    long next_sample_ = 0;
    VecJ q_ref_ = VecJ::Zero();     ///< integral of applied increments (what the drives were told)
    VecJ dq_prev_ = VecJ::Zero();   ///< last commanded increments
    VecJ ddq_prev_ = VecJ::Zero();  ///< their last change (the jerk check), valid if have_a_
    bool have_a_ = false;
    VecJ jmax_ = VecJ::Zero();     ///< j_max T^3: the firmware's default jerk bound (default_jerk, robot.hpp)
    VecJ cmd_pos_ = VecJ::Zero();  ///< the follower's commanded position, rebuilt from the bus
    bool have_prev_ = false;
    std::vector<std::string> notes_;
    hal::CanFrame fb_hist_[2][kJoints] = {};  ///< feedback frames of the last two SYNCs (for replays)
    bool fb_hist_ok_[2][kJoints] = {};
    // cia402
    std::unique_ptr<Cia402Drives> cia_;
    int reported_state_ = 0;       ///< the follower's state, as its last CTRL_STATUS said
    bool have_t_[kJoints] = {};    ///< the drive followed at the previous SYNC
    double prev_t_[kJoints] = {};  ///< its target then, rad
    double prev_d_[kJoints] = {};  ///< its target step then, rad
    double prev_a_[kJoints] = {};  ///< the change of step then, rad
};

}  // namespace camtrack::sim
