// The follower's state machine against a scripted drive bus (FakeDriveBus):
// the follower talks to its drives only through camtrack::DriveBus, so a test
// can set every drive's report, the bus's traits, its latched fault and its
// answers, and see every DriveOrder, without any CAN drive frame.  The leader
// and the operator still come as real frames over the loopback bus.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "camtrack/drive_bus.hpp"
#include "camtrack/follower.hpp"
#include "camtrack/hal/loopback.hpp"
#include "camtrack/kinematics.hpp"

using namespace camtrack;

namespace Catch {  // failures name the state and the fault
template <>
struct StringMaker<FaultCode> {
    static std::string convert(FaultCode f) { return to_string(f); }
};
template <>
struct StringMaker<ControllerState> {
    static std::string convert(ControllerState s) { return to_string(s); }
};
}  // namespace Catch

namespace {

/// A drive bus whose every answer the test sets, and which records every call.
// (final, never destroyed through a DriveBus: see CamtrackBus)
class FakeDriveBus final : public DriveBus {  // NOLINT(cppcoreguidelines-virtual-class-destructor)
  public:
    // ---- the script
    BusProfile bus_profile = BusProfile::Camtrack;
    DriveBusTraits bus_traits{};
    BusFault latched = BusFault::None;    ///< what fault() returns
    bool ack_returns = false;             ///< what acknowledge() returns
    bool expected = true;                 ///< what drives_expected() returns
    DriveRx verdict = DriveRx::NotForUs;  ///< what on_drive_message() returns
    DriveSample message_sample{};         ///< what on_drive_message() fills on DriveRx::Sample
    std::uint32_t accept_returns = 0;
    std::uint32_t send_returns = 0;
    std::vector<RxFilter> filters;
    /// The next sample take_sample() delivers for a drive (once).
    void set_sample(int drive, const DriveSample& s) {
        next_[drive] = s;
        has_[drive] = true;
    }

    // ---- the record
    struct Order {
        DriveOrder o;
        VecJ q_cmd, dq;
    };
    struct Rx {
        proto::Message m;
        std::uint64_t rx_ns, cycle;
    };
    std::vector<Order> orders;
    std::vector<Rx> messages;
    std::vector<DriveSample> accepted;          ///< accept()ed samples of on_drive_message()
    std::vector<DriveSample> accepted_reports;  ///< accept()ed samples of take_sample()
    int missing_calls[kJoints] = {};
    int ack_calls = 0, supervise_calls = 0;
    mutable int filters_max = -1;  ///< the max rx_filters() was given

    BusProfile profile() const override { return bus_profile; }
    DriveBusTraits traits() const override { return bus_traits; }
    bool configure_checks_profile = true;  ///< configure() refuses a configuration of another profile
    ConfigError configure(const RobotModel&, const FollowerConfig& c) override {
        return !configure_checks_profile || c.profile == bus_profile ? ConfigError::Ok : ConfigError::Profile;
    }
    bool on_frame(const hal::CanFrame&) override { return false; }
    DriveRx on_drive_message(const proto::Message& m, std::uint64_t rx_ns, std::uint64_t cycle,
                             DriveSample& s) override {
        messages.push_back({m, rx_ns, cycle});
        if (verdict == DriveRx::Sample) s = message_sample;
        from_message_ = verdict == DriveRx::Sample;
        return verdict;
    }
    std::uint32_t accept(const DriveSample& s) override {
        (from_message_ ? accepted : accepted_reports).push_back(s);
        return accept_returns;
    }
    bool take_sample(int drive, DriveSample& s) override {
        from_message_ = false;
        if (!has_[drive]) return false;
        has_[drive] = false;
        s = next_[drive];
        return true;
    }
    void supervise(std::uint64_t) override { ++supervise_calls; }
    bool drives_expected() const override { return expected; }
    void drive_missing(int drive) override { ++missing_calls[drive]; }
    BusFault fault() const override { return latched; }
    bool acknowledge() override {
        ++ack_calls;
        latched = BusFault::None;  // (as canopen::Master does, restarting or not)
        return ack_returns;
    }
    std::uint32_t send(const DriveOrder& o, hal::CanBus&) override {
        orders.push_back({o, *o.q_cmd, *o.dq});
        return send_returns;
    }
    int rx_filters(RxFilter* out, int max) const override {
        filters_max = max;
        const int n = static_cast<int>(filters.size());
        for (int i = 0; i < n && i < max; ++i) out[i] = filters[static_cast<std::size_t>(i)];
        return n;
    }

  private:
    bool from_message_ = false;
    DriveSample next_[kJoints] = {};
    bool has_[kJoints] = {};
};

VecJ home() { return (VecJ() << 0.0, -1.75, 1.6, 0.0, 0.45, 0.0).finished(); }

/// The follower on a FakeDriveBus; the leader (a static target 1.5 m from the
/// lens, 20 deg off the view axis) and the operator over the loopback bus.
/// Each cycle every drive with deliver[i] reports a perfect sample: the last
/// DriveOrder's q_cmd (+ offset[i]), state[i], received at the nominal time.
struct FakeRig {
    FakeDriveBus drives;
    hal::ManualClock clock, bus_clock;
    hal::LoopbackBus fbus{&bus_clock}, pbus{&bus_clock};
    Follower follower;
    FollowerConfig cfg;
    RobotModel model;
    double T;
    long k = 0;
    VecJ q0 = home();
    Vec3 target = Vec3::Zero();
    bool leader = true;
    bool deliver[kJoints];
    DriveState state[kJoints];
    double offset[kJoints] = {};
    std::uint8_t leader_counter = 0, operator_counter = 0;
    std::vector<hal::CanFrame> queued;  ///< sent into the follower at the next cycle's time
    std::vector<ControllerState> states;
    long foreign_frames = 0;  ///< frames the follower sent itself other than CTRL_STATUS / CTRL_DIAG

    explicit FakeRig(const DriveBusTraits& traits = {}, const FollowerConfig& c = {}) : cfg(c), T(c.control.cycle_s) {
        drives.bus_traits = traits;
        for (int i = 0; i < kJoints; ++i) {
            deliver[i] = true;
            state[i] = DriveState::Enabled;
        }
        REQUIRE(fbus.connect(pbus));
        REQUIRE(build_model(kr16_spec(), model) == ModelError::Ok);
        REQUIRE(follower.configure(model, cfg, drives) == ConfigError::Ok);
        Kinematics kin;
        forward_kinematics(model, q0, kin);
        const double a = 20.0 * kPi / 180.0;
        target = kin.x + 1.5 * (std::cos(a) * kin.R.col(2) + std::sin(a) * kin.R.col(0));
    }
    std::uint64_t tns(long i) const {
        return static_cast<std::uint64_t>(i) * static_cast<std::uint64_t>(T * 1e9 + 0.5);
    }
    /// Where a perfect drive is: at the last position it was sent.
    double q_of(int i) const { return drives.orders.empty() ? q0[i] : drives.orders.back().q_cmd[i]; }
    void send_leader() {
        proto::LeaderA a;
        a.valid = true;
        a.x = target.x();
        a.y = target.y();
        proto::LeaderB b;
        b.z = target.z();
        b.age = 0.002;
        hal::CanFrame f;
        REQUIRE(proto::encode_leader_a(cfg.ids, a, leader_counter, f) == proto::EncodeResult::Ok);
        REQUIRE(pbus.send(f) == hal::IoResult::Ok);
        REQUIRE(proto::encode_leader_b(cfg.ids, b, leader_counter, f) == proto::EncodeResult::Ok);
        REQUIRE(pbus.send(f) == hal::IoResult::Ok);
        leader_counter = static_cast<std::uint8_t>((leader_counter + 1) % proto::kCounterModulo);
    }
    void send_operator(proto::OperatorAction action = proto::OperatorAction::Acknowledge) {
        proto::OperatorCommand c;
        c.action = action;
        hal::CanFrame f;
        REQUIRE(proto::encode_operator_cmd(cfg.ids, c, operator_counter, f) == proto::EncodeResult::Ok);
        queued.push_back(f);
        operator_counter = static_cast<std::uint8_t>((operator_counter + 1) % proto::kCounterModulo);
    }
    void run(long n) {
        for (long j = 0; j < n; ++j, ++k) {
            const std::uint64_t t = tns(k);
            clock.set(t);
            bus_clock.set(t);
            if (leader) send_leader();
            for (const hal::CanFrame& f : queued) REQUIRE(pbus.send(f) == hal::IoResult::Ok);
            queued.clear();
            for (int i = 0; i < kJoints; ++i) {
                if (!deliver[i]) continue;
                DriveSample s;
                s.drive = i;
                s.q = q_of(i) + offset[i];
                s.state = state[i];
                s.fault_code = state[i] == DriveState::Fault ? 7 : 0;
                s.rx_ns = t;
                drives.set_sample(i, s);
            }
            follower.cycle(t, fbus, clock);
            hal::CanFrame f;
            while (pbus.receive(f) == hal::IoResult::Ok)
                if (f.id != cfg.ids.ctrl_status && f.id != cfg.ids.ctrl_diag) ++foreign_frames;
            states.push_back(follower.state());
        }
    }
    /// Run until the follower is in state s (at most max cycles); the cycles run, -1 if never.
    long run_until(ControllerState s, long max = 1000) {
        for (long n = 1; n <= max; ++n) {
            run(1);
            if (follower.state() == s) return n;
        }
        return -1;
    }
    void track() {
        REQUIRE(run_until(ControllerState::Tracking, 20) > 0);
        run(20);  // moving toward the target
        REQUIRE(follower.state() == ControllerState::Tracking);
    }
};

struct Field {
    const char* name;
    std::uint32_t RejectCounters::*p;
};
const Field kFields[] = {
    {"unknown_id", &RejectCounters::unknown_id},
    {"wrong_length", &RejectCounters::wrong_length},
    {"crc_mismatch", &RejectCounters::crc_mismatch},
    {"counter_repeated", &RejectCounters::counter_repeated},
    {"counter_skipped", &RejectCounters::counter_skipped},
    {"counter_out_of_window", &RejectCounters::counter_out_of_window},
    {"feedback_not_current", &RejectCounters::feedback_not_current},
    {"leader_time", &RejectCounters::leader_time},
    {"leader_outside_workspace", &RejectCounters::leader_outside_workspace},
    {"feedback_implausible", &RejectCounters::feedback_implausible},
    {"out_of_range", &RejectCounters::out_of_range},
    {"leader_jump", &RejectCounters::leader_jump},
    {"leader_incomplete", &RejectCounters::leader_incomplete},
    {"leader_b_missing", &RejectCounters::leader_b_missing},
    {"drive_timeouts", &RejectCounters::drive_timeouts},
    {"bus_errors", &RejectCounters::bus_errors},
    {"rx_overflow", &RejectCounters::rx_overflow},
    {"tx_failed", &RejectCounters::tx_failed},
    {"not_for_us", &RejectCounters::not_for_us},
    {"operator_refused", &RejectCounters::operator_refused},
    {"operator_ignored", &RejectCounters::operator_ignored},
};

/// Every counter equal between a and b, except `name`, which grew by `by`.
void check_only(const RejectCounters& a, const RejectCounters& b, const char* name, std::uint32_t by) {
    for (const Field& fl : kFields) {
        INFO(fl.name);
        const bool it = std::strcmp(fl.name, name) == 0;
        CHECK(b.*fl.p - a.*fl.p == (it ? by : 0u));
    }
}

}  // namespace

TEST_CASE("start-up ends in tracking once every drive is enabled and the leader fresh, not before",
          "[follower][fakebus]") {
    SECTION("one drive disabled") {
        FakeRig r;
        r.state[3] = DriveState::Disabled;
        r.run(50);
        CHECK(r.follower.state() == ControllerState::Startup);
        CHECK(r.follower.fault() == FaultCode::None);
        r.state[3] = DriveState::Enabled;
        r.run(1);
        CHECK(r.follower.state() == ControllerState::Tracking);
        CHECK(r.follower.state_changes() == 1);
    }
    SECTION("no leader") {
        FakeRig r;
        r.leader = false;
        r.run(50);
        CHECK(r.follower.state() == ControllerState::Startup);
        r.leader = true;
        CHECK(r.run_until(ControllerState::Tracking, 5) > 0);
    }
    SECTION("drives not expected: no start, and no timeout") {
        FakeRig r;
        r.drives.expected = false;
        r.run(50);  // every drive enabled, the leader fresh: only drives_expected() holds it
        CHECK(r.follower.state() == ControllerState::Startup);
        for (bool& d : r.deliver) d = false;
        r.run(50);  // nor is a silent drive missing
        CHECK(r.follower.state() == ControllerState::Startup);
        CHECK(r.follower.fault() == FaultCode::None);
        CHECK(r.follower.rejects().drive_timeouts == 0);
        for (int i = 0; i < kJoints; ++i) CHECK(r.drives.missing_calls[i] == 0);
        r.drives.expected = true;  // now the silence counts
        r.run(r.cfg.watchdog.drive_timeout_cycles);
        CHECK(r.follower.rejects().drive_timeouts > 0);
        for (int i = 0; i < kJoints; ++i) CHECK(r.drives.missing_calls[i] == 1);
        CHECK(r.follower.state() == ControllerState::Startup);
        for (bool& d : r.deliver) d = true;
        CHECK(r.run_until(ControllerState::Tracking, 5) > 0);
    }
}

TEST_CASE("a drive's samples stop: stopping with DriveTimeout, drive_missing, then fault at rest",
          "[follower][fakebus]") {
    FakeRig r;
    r.track();
    const int n = r.cfg.watchdog.drive_timeout_cycles;
    const std::size_t before = r.drives.orders.size();
    r.deliver[2] = false;
    r.run(n - 1);
    CHECK(r.follower.state() == ControllerState::Tracking);
    CHECK(r.drives.missing_calls[2] == 0);
    r.run(1);  // the n-th cycle without its sample
    CHECK(r.follower.state() == ControllerState::Stopping);
    CHECK(r.follower.fault() == FaultCode::DriveTimeout);
    CHECK(r.drives.missing_calls[2] == 1);
    REQUIRE(r.run_until(ControllerState::Fault) > 0);
    CHECK(r.follower.fault() == FaultCode::DriveTimeout);
    CHECK(r.follower.last_record().dq.isZero(0.0));
    for (int i = 0; i < kJoints; ++i)
        if (i != 2) CHECK(r.drives.missing_calls[i] == 0);
    int stopping = 0;
    for (std::size_t j = before; j < r.drives.orders.size(); ++j) {
        const DriveOrder& o = r.drives.orders[j].o;
        if (o.state != ControllerState::Stopping) continue;
        ++stopping;
        CHECK(o.enable);
    }
    CHECK(stopping >= 2);                          // the arm was moving: a ramp, not one cycle
    CHECK_FALSE(r.drives.orders.back().o.enable);  // fault: the drives do not follow
    CHECK(r.foreign_frames == 0);
}

TEST_CASE("each latched BusFault is its own FaultCode: stopping, then fault", "[follower][fakebus]") {
    const std::pair<BusFault, FaultCode> table[] = {
        {BusFault::Lost, FaultCode::DriveLost},
        {BusFault::Startup, FaultCode::DriveStartup},
        {BusFault::Emergency, FaultCode::DriveEmergency},
        {BusFault::Rebooted, FaultCode::DriveRebooted},
    };
    for (const auto& e : table) {
        INFO("BusFault " << static_cast<int>(e.first));
        FakeRig r;
        r.track();
        r.drives.latched = e.first;
        r.run(1);
        CHECK(r.follower.state() == ControllerState::Stopping);
        CHECK(r.follower.fault() == e.second);
        REQUIRE(r.run_until(ControllerState::Fault) > 0);
        CHECK(r.follower.fault() == e.second);
        CHECK(r.follower.last_fault() == e.second);
        CHECK(r.follower.fault_count() == 1);
        // in start-up: fault at once (nothing moves), the same code
        FakeRig s;
        s.leader = false;
        s.run(5);
        s.drives.latched = e.first;
        s.run(1);
        CHECK(s.follower.state() == ControllerState::Fault);
        CHECK(s.follower.fault() == e.second);
    }
}

TEST_CASE("the acknowledge of a bus fault: restart through acknowledge(), or refused", "[follower][fakebus][ack]") {
    SECTION("Lost, acknowledge() true: start-up") {
        FakeRig r;
        r.track();
        r.drives.latched = BusFault::Lost;
        REQUIRE(r.run_until(ControllerState::Fault) > 0);
        r.run(10);
        CHECK(r.follower.state() == ControllerState::Fault);  // latched
        CHECK(r.drives.ack_calls == 0);
        r.drives.ack_returns = true;
        r.send_operator();
        r.run(1);
        CHECK(r.drives.ack_calls == 1);
        CHECK(r.follower.state() == ControllerState::Startup);
        CHECK(r.follower.acknowledges() == 1);
        CHECK(r.follower.fault() == FaultCode::None);
        CHECK(r.follower.last_fault() == FaultCode::DriveLost);
        CHECK(r.run_until(ControllerState::Tracking, 5) > 0);
        CHECK(r.drives.ack_calls == 1);
        CHECK(r.follower.rejects().operator_refused == 0);
    }
    SECTION("Emergency while a drive is timed out: refused, acknowledge() not called") {
        FakeRig r;
        r.track();
        r.deliver[1] = false;
        REQUIRE(r.run_until(ControllerState::Fault) > 0);
        CHECK(r.follower.fault() == FaultCode::DriveTimeout);
        r.drives.latched = BusFault::Emergency;
        r.drives.ack_returns = true;
        r.run(5);
        r.send_operator();
        r.run(1);
        CHECK(r.follower.rejects().operator_refused == 1);
        CHECK(r.drives.ack_calls == 0);
        CHECK(r.follower.state() == ControllerState::Fault);
        CHECK(r.follower.acknowledges() == 0);
        r.run(10);
        CHECK(r.follower.state() == ControllerState::Fault);
    }
}

TEST_CASE("traits: enable_once makes a drive that left enabled in start-up a fault", "[follower][fakebus][traits]") {
    for (const bool once : {true, false}) {
        INFO("enable_once " << once);
        DriveBusTraits t;
        t.enable_once = once;
        FakeRig r(t);
        r.leader = false;  // start-up holds: no leader
        r.run(10);
        REQUIRE(r.follower.state() == ControllerState::Startup);
        r.state[4] = DriveState::Disabled;
        r.run(1);
        if (once) {
            CHECK(r.follower.state() == ControllerState::Fault);
            CHECK(r.follower.fault() == FaultCode::DriveDisabled);
        } else {
            CHECK(r.follower.state() == ControllerState::Startup);
            CHECK(r.follower.fault() == FaultCode::None);
            r.state[4] = DriveState::Enabled;
            r.leader = true;
            CHECK(r.run_until(ControllerState::Tracking, 5) > 0);  // walked up again
        }
    }
}

TEST_CASE("traits: absolute_targets keeps an enabled drive's commanded position in start-up",
          "[follower][fakebus][traits]") {
    for (const bool absolute : {true, false}) {
        INFO("absolute_targets " << absolute);
        DriveBusTraits t;
        t.absolute_targets = absolute;
        FakeRig r(t);
        r.leader = false;
        for (DriveState& s : r.state) s = DriveState::Disabled;
        r.run(3);  // disabled: the command starts from the reported position
        for (int i = 0; i < kJoints; ++i) CHECK(r.drives.orders.back().q_cmd[i] == r.q0[i]);
        for (DriveState& s : r.state) s = DriveState::Enabled;
        r.run(3);
        // drive 0 enabled, drive 1 disabled, both reporting 0.01 rad away from their command
        r.state[1] = DriveState::Disabled;
        r.offset[0] = r.offset[1] = 0.01;
        r.run(1);
        REQUIRE(r.follower.state() == ControllerState::Startup);
        const VecJ& q = r.drives.orders.back().q_cmd;
        CHECK(q[0] == (absolute ? r.q0[0] : r.q0[0] + 0.01));  // held target, or the actual
        CHECK(q[1] == r.q0[1] + 0.01);                         // a drive that does not follow: its actual
        CHECK(q[2] == r.q0[2]);
        CHECK(r.follower.rejects().feedback_implausible == 0);
    }
}

TEST_CASE("absolute_targets: a drive whose first report is already enabled is sent its actual, never zero",
          "[follower][fakebus][traits]") {
    // (a drive that stayed in operation enabled across the master's reset, or a
    // follower restarted while its drives follow: the follower never sent the
    // target the drive holds, so its command starts from the actual position)
    DriveBusTraits t;
    t.absolute_targets = true;
    FakeRig r(t);
    r.leader = false;
    r.run(3);  // enabled from the first report on (the reports reach the cycle that sends)
    REQUIRE(r.follower.state() == ControllerState::Startup);
    REQUIRE(r.drives.orders.size() == 3u);
    for (const FakeDriveBus::Order& o : r.drives.orders)
        for (int i = 0; i < kJoints; ++i) {
            INFO("cycle " << o.o.cycle << ", drive " << i);
            CHECK(o.q_cmd[i] == r.q0[i]);
        }
}

TEST_CASE("configure() refuses a drive bus of another profile than the configuration's", "[follower][fakebus]") {
    FakeDriveBus b;
    b.bus_profile = BusProfile::Cia402;
    FollowerConfig c;  // camtrack's own profile
    RobotModel m;
    REQUIRE(build_model(kr16_spec(), m) == ModelError::Ok);
    Follower f;
    b.configure_checks_profile = false;  // even when that bus's own configure() would take it
    CHECK(f.configure(m, c, b) == ConfigError::Profile);
    b.bus_profile = BusProfile::Camtrack;
    CHECK(f.configure(m, c, b) == ConfigError::Ok);
}

TEST_CASE("on_drive_message's verdicts are counted, and a Sample is checked before accept()", "[follower][fakebus]") {
    FakeRig r;
    r.track();
    const proto::Ids& ids = r.cfg.ids;
    hal::CanFrame sync, cmd, fb;
    proto::Sync sm;
    REQUIRE(proto::encode_sync(ids, sm, 3, sync) == proto::EncodeResult::Ok);
    proto::Command cm;
    REQUIRE(proto::encode_command(ids, proto::CommandGroup::A, cm, 3, cmd) == proto::EncodeResult::Ok);
    proto::DriveFeedback dm;
    dm.drive = 4;
    dm.status = proto::DriveStatus::Enabled;
    dm.position = 0.5;
    REQUIRE(proto::encode_drive_feedback(ids, dm, 3, fb) == proto::EncodeResult::Ok);
    const struct {
        DriveRx verdict;
        const hal::CanFrame* frame;
        proto::Kind kind;
        const char* counter;
    } cases[] = {
        {DriveRx::NotForUs, &sync, proto::Kind::Sync, "not_for_us"},
        {DriveRx::NotForUs, &cmd, proto::Kind::CommandA, "not_for_us"},
        {DriveRx::UnknownId, &fb, proto::Kind::DriveFeedback, "unknown_id"},
        {DriveRx::NotCurrent, &fb, proto::Kind::DriveFeedback, "feedback_not_current"},
        {DriveRx::Repeated, &fb, proto::Kind::DriveFeedback, "counter_repeated"},
        {DriveRx::OutOfWindow, &fb, proto::Kind::DriveFeedback, "counter_out_of_window"},
    };
    for (const auto& c : cases) {
        INFO(c.counter);
        r.drives.verdict = c.verdict;
        r.drives.messages.clear();
        const RejectCounters a = r.follower.rejects();
        const std::uint64_t cycle = r.drives.orders.back().o.cycle + 1;
        r.queued.push_back(*c.frame);
        r.run(1);
        check_only(a, r.follower.rejects(), c.counter, 1);
        REQUIRE(r.drives.messages.size() == 1);
        CHECK(r.drives.messages[0].m.kind == c.kind);
        CHECK(r.drives.messages[0].rx_ns == r.tns(r.k - 1));
        CHECK(r.drives.messages[0].cycle == cycle);
        if (c.kind == proto::Kind::DriveFeedback) {
            CHECK(r.drives.messages[0].m.feedback.drive == 4);
            CHECK(r.drives.messages[0].m.feedback.position == 0.5);
        }
    }
    CHECK(r.drives.accepted.empty());
    // the reports of take_sample() (perfect drives) were accepted, one per drive and cycle
    CHECK(r.drives.accepted_reports.size() == static_cast<std::size_t>(6 * r.k));
    r.drives.verdict = DriveRx::Sample;
    r.drives.accept_returns = 3;
    DriveSample s;
    s.drive = 0;
    s.state = DriveState::Enabled;
    SECTION("plausible: accept(), and its count is counter_skipped") {
        s.q = r.follower.last_record().q_fb[0];  // where the drive was a cycle ago
        s.rx_ns = r.tns(r.k);
        r.drives.message_sample = s;
        const RejectCounters a = r.follower.rejects();
        r.queued.push_back(fb);
        r.run(1);
        REQUIRE(r.drives.accepted.size() == 1);
        CHECK(r.drives.accepted[0].q == s.q);
        check_only(a, r.follower.rejects(), "counter_skipped", 3);
        CHECK(r.follower.state() == ControllerState::Tracking);
    }
    SECTION("1 rad from the last accepted position: refused, no accept()") {
        s.q = r.follower.last_record().q_fb[0] + 1.0;
        s.rx_ns = r.tns(r.k);
        r.drives.message_sample = s;
        const RejectCounters a = r.follower.rejects();
        r.queued.push_back(fb);
        r.run(1);
        CHECK(r.drives.accepted.empty());
        check_only(a, r.follower.rejects(), "feedback_implausible", 1);
        CHECK(std::abs(r.follower.last_record().q_fb[0] - s.q) > 0.5);
        CHECK(r.follower.state() == ControllerState::Tracking);
    }
}

TEST_CASE("send(): tx_failed, the order's cycle, and fault_reset only on an accepted acknowledge",
          "[follower][fakebus]") {
    FakeRig r;
    r.drives.send_returns = 2;
    r.run(10);
    CHECK(r.follower.rejects().tx_failed == 20);
    r.drives.send_returns = 0;
    r.track();
    r.state[5] = DriveState::Fault;  // the drive's own fault
    REQUIRE(r.run_until(ControllerState::Fault) > 0);
    CHECK(r.follower.fault() == FaultCode::DriveFault);
    r.run(5);
    const std::size_t ack = r.drives.orders.size();  // the index of the acknowledge's cycle
    r.send_operator();
    r.run(2);  // the drive is still in fault for a cycle after the reset
    r.state[5] = DriveState::Disabled;
    r.run(1);
    CHECK(r.follower.state() == ControllerState::Startup);
    CHECK(r.follower.acknowledges() == 1);
    r.state[5] = DriveState::Enabled;
    CHECK(r.run_until(ControllerState::Tracking, 5) > 0);
    r.send_operator();  // outside fault: ignored, no reset
    r.run(3);
    CHECK(r.follower.rejects().operator_ignored == 1);
    CHECK(r.follower.rejects().tx_failed == 20);
    for (std::size_t j = 0; j < r.drives.orders.size(); ++j) {
        INFO("order " << j);
        const DriveOrder& o = r.drives.orders[j].o;
        CHECK(o.cycle == j);
        CHECK(o.t_ns == r.tns(static_cast<long>(j)));
        CHECK(o.fault_reset == (j == ack));
    }
    CHECK(r.drives.orders[ack].o.state == ControllerState::Fault);
    CHECK(r.drives.supervise_calls == static_cast<int>(r.drives.orders.size()));
}

TEST_CASE("every refused acknowledge is counted, also one superseded by the next while the drive's fault holds",
          "[follower][fakebus][ack]") {
    FakeRig r;
    r.track();
    r.state[5] = DriveState::Fault;  // the drive's own fault, which no reset clears
    REQUIRE(r.run_until(ControllerState::Fault) > 0);
    r.run(5);
    const std::uint32_t before = r.follower.rejects().operator_refused;
    // an acknowledge every 10 cycles, faster than ack_timeout_cycles (50): each
    // one waits for the drive, the next one supersedes it
    for (int n = 0; n < 5; ++n) {
        r.send_operator();
        r.run(10);
    }
    r.run(r.cfg.watchdog.ack_timeout_cycles + 5);  // the last one's wait runs out
    CHECK(r.follower.state() == ControllerState::Fault);
    CHECK(r.follower.acknowledges() == 0);
    CHECK(r.follower.rejects().operator_refused - before == 5u);
}

TEST_CASE("rx_filters: the bus's filters, then the leader's and the operator's ids", "[follower][fakebus]") {
    FakeRig r;
    r.drives.filters = {{0x181, 0x7F8}, {0x701, 0x7FF}};
    const proto::Ids& ids = r.cfg.ids;
    RxFilter out[8];
    REQUIRE(r.follower.rx_filters(out, 8) == 5);
    CHECK(r.drives.filters_max == 8);
    const RxFilter want[5] = {
        {0x181, 0x7F8}, {0x701, 0x7FF}, {ids.leader_a, 0x7FF}, {ids.leader_b, 0x7FF}, {ids.operator_cmd, 0x7FF}};
    for (int i = 0; i < 5; ++i) {
        INFO("filter " << i);
        CHECK(out[i].id == want[i].id);
        CHECK(out[i].mask == want[i].mask);
    }
    for (const int max : {0, 1, 3, 4}) {
        INFO("max " << max);
        RxFilter few[6];
        for (RxFilter& f : few) f = {0x7AB, 0x123};  // untouched beyond max
        CHECK(r.follower.rx_filters(few, max) == 5);
        for (int i = 0; i < 6; ++i) {
            INFO("filter " << i);
            CHECK(few[i].id == (i < max ? want[i].id : 0x7ABu));
            CHECK(few[i].mask == (i < max ? want[i].mask : 0x123u));
        }
    }
}
