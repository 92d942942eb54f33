// The YAML configuration (platform_linux/config/app_config): defaults, the
// shipped example, every kind of error with its full key path, all at once.
// (The robot from a URDF file: test_config_urdf.cpp.)
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "camtrack/kinematics.hpp"
#include "camtrack/param_ranges.hpp"
#include "config/app_config.hpp"
#include "config/yaml_schema.hpp"
#include "config_helpers.hpp"

using namespace camtrack;
using namespace camtrack::config;
using namespace camtrack::config_test;
using Catch::Contains;

namespace {

const std::string kDocs = CAMTRACK_DOCS_DIR;

bool same_pose(const Pose& a, const Pose& b) { return a.R == b.R && a.t == b.t; }

bool same_robot(const RobotSpec& a, const RobotSpec& b) {
    if (!same_pose(a.base, b.base) || !same_pose(a.flange, b.flange) || !same_pose(a.camera, b.camera)) return false;
    for (int i = 0; i < kJoints; ++i) {
        const JointSpec &x = a.joints[i], &y = b.joints[i];
        if (!(x.xyz == y.xyz && x.rpy == y.rpy && x.axis == y.axis && x.lower == y.lower && x.upper == y.upper &&
              x.velocity == y.velocity && x.acceleration == y.acceleration))
            return false;
    }
    return true;
}

bool same_ids(const proto::Ids& a, const proto::Ids& b) {
    for (std::size_t i = 0; i < proto::kDrives; ++i)
        if (a.drive_fb[i] != b.drive_fb[i]) return false;
    return a.sync == b.sync && a.cmd_a == b.cmd_a && a.cmd_b == b.cmd_b && a.leader_a == b.leader_a &&
           a.leader_b == b.leader_b && a.ctrl_status == b.ctrl_status && a.ctrl_diag == b.ctrl_diag;
}

bool same_canopen(const FollowerConfig& a, const FollowerConfig& b) {
    const canopen::MasterConfig &x = a.canopen, &y = b.canopen;
    bool ok = a.profile == b.profile && x.master_node == y.master_node && x.cycle_us == y.cycle_us &&
              x.drive_heartbeat_ms == y.drive_heartbeat_ms && x.drive_lost_ms == y.drive_lost_ms &&
              x.master_heartbeat_ms == y.master_heartbeat_ms && x.master_lost_ms == y.master_lost_ms &&
              x.following_error_window_rad == y.following_error_window_rad && x.sdo_timeout_ms == y.sdo_timeout_ms &&
              x.sdo_retries == y.sdo_retries && x.boot_timeout_ms == y.boot_timeout_ms &&
              x.enable_timeout_ms == y.enable_timeout_ms;
    for (int i = 0; i < kJoints; ++i) {
        const canopen::DriveNode &p = x.drives[i], &q = y.drives[i];
        ok = ok && p.node == q.node && p.scaling.counts_per_rev == q.scaling.counts_per_rev &&
             p.scaling.gear_ratio == q.scaling.gear_ratio && p.scaling.sign == q.scaling.sign &&
             p.scaling.zero_offset == q.scaling.zero_offset;
    }
    return ok;
}

/// Every field of AppConfig.
bool same(const AppConfig& a, const AppConfig& b) {
    const ControllerParams &c = a.follower.control, &d = b.follower.control;
    const EstimatorParams &e = a.follower.estimator, &f = b.follower.estimator;
    const WatchdogParams &w = a.follower.watchdog, &v = b.follower.watchdog;
    bool ranges = a.notes == b.notes;
    for (int i = 0; i < kJoints; ++i)
        ranges =
            ranges &&
            a.joint_ranges[static_cast<std::size_t>(i)].continuous ==
                b.joint_ranges[static_cast<std::size_t>(i)].continuous &&
            a.joint_ranges[static_cast<std::size_t>(i)].source == b.joint_ranges[static_cast<std::size_t>(i)].source;
    return same_robot(a.robot, b.robot) && ranges && a.joint_names == b.joint_names && a.urdf == b.urdf &&
           a.base_link == b.base_link && a.tip_link == b.tip_link &&
           // control
           c.cycle_s == d.cycle_s && c.kp == d.kp && c.task_decel == d.task_decel && c.task == d.task &&
           c.mobility == d.mobility && c.damping_sigma == d.damping_sigma && c.damping_max == d.damping_max &&
           c.nullspace_gain == d.nullspace_gain && c.limit_band == d.limit_band && c.limit_margin == d.limit_margin &&
           c.increment_quantum == d.increment_quantum && c.geometry.min_distance == d.geometry.min_distance &&
           c.distance_min == d.distance_min && c.distance_decel == d.distance_decel &&
           c.distance_speed == d.distance_speed && c.geometry.escape_rho == d.geometry.escape_rho &&
           c.geometry.singular_eps == d.geometry.singular_eps &&
           // estimator
           e.feedforward == f.feedforward && e.window == f.window && e.lead_s == f.lead_s &&
           // watchdog
           w.leader_stale_cycles == v.leader_stale_cycles && w.leader_max_speed_mps == v.leader_max_speed_mps &&
           w.leader_jump_margin_m == v.leader_jump_margin_m && w.hold_predict_s == v.hold_predict_s &&
           w.drive_timeout_cycles == v.drive_timeout_cycles && w.following_error_rad == v.following_error_rad &&
           w.following_error_lag_s == v.following_error_lag_s && w.deadline_budget_s == v.deadline_budget_s &&
           w.overrun_fault_cycles == v.overrun_fault_cycles && w.recovery_cycles == v.recovery_cycles &&
           w.leader_min_interval_s == v.leader_min_interval_s &&
           w.leader_max_extrapolation_s == v.leader_max_extrapolation_s &&
           w.leader_workspace_min == v.leader_workspace_min && w.leader_workspace_max == v.leader_workspace_max &&
           w.drive_sync_timeout_cycles == v.drive_sync_timeout_cycles &&
           w.feedback_jump_margin_rad == v.feedback_jump_margin_rad && w.counter_max_step == v.counter_max_step &&
           // can, realtime, simulator
           same_ids(a.follower.ids, b.follower.ids) && same_canopen(a.follower, b.follower) &&
           a.follower.status_period_cycles == b.follower.status_period_cycles && a.can_interface == b.can_interface &&
           a.rt_priority == b.rt_priority && a.cpu == b.cpu && a.lock_memory == b.lock_memory &&
           a.simulator.servo_tau_s == b.simulator.servo_tau_s &&
           a.simulator.leader_period_s == b.simulator.leader_period_s &&
           a.simulator.leader_delay_s == b.simulator.leader_delay_s;
}

}  // namespace

TEST_CASE("no file content: the built-in defaults", "[config]") {
    const AppConfig d;
    CHECK(same(load_ok(""), d));
    CHECK(same(load_ok("# only a comment\n"), d));
    CHECK(same(load_ok("version: 1\nrobot: {}\ncontrol:\n"), d));
    CHECK(same_robot(d.robot, [] {
        RobotSpec s = kr16_spec();
        return s;
    }()));
    CHECK(d.can_interface == "vcan0");
    CHECK(d.rt_priority == 80);
    CHECK(d.cpu == -1);
    CHECK(d.lock_memory);
}

TEST_CASE("docs/camtrack.example.yaml loads and equals the defaults", "[config]") {
    AppConfig cfg;
    cfg.cpu = 5;
    std::vector<std::string> errors;
    const bool ok = load_config(kDocs + "/camtrack.example.yaml", cfg, errors);
    INFO(Catch::Detail::stringify(errors));
    REQUIRE(ok);
    CHECK(same(cfg, AppConfig{}));
}

TEST_CASE("every key is read", "[config]") {
    const AppConfig c = load_ok(R"(
robot:
  urdf: ~
  base_link: base_link
  tip_link: tool0
  camera: {xyz: [0.05, -0.01, 0.2], rpy: [0.1, -0.2, 0.3]}
  acceleration: [5, 5, 5, 10, 10, 20]
control:
  cycle_s: 0.002
  kp: 30
  task_decel: 0
  task: perspective
  mobility: [1, 0.5, 1, 1, 1, 1]
  damping_sigma: 0.08
  damping_max: 0.1
  nullspace_gain: 0.25
  limit_band: 0.2
  limit_margin: 0.05
  min_distance: 0.1
  distance_min: 0.4
  distance_decel: 3
  distance_speed: 0.2
estimator: {feedforward: false, window: 8, lead_s: 0.009}
watchdog:
  leader_stale_cycles: 5
  leader_max_speed_mps: 3.5
  leader_jump_margin_m: 0.02
  hold_predict_s: 0.2
  drive_timeout_cycles: 4
  following_error_rad: 0.03
  following_error_lag_s: 0.07
  deadline_budget_s: 0.001
  overrun_fault_cycles: 6
  recovery_cycles: 500
  leader_min_interval_s: 0.002
  leader_max_extrapolation_s: 0.05
  leader_workspace_min_m: [-2, -3, -0.5]
  leader_workspace_max_m: [2.5, 3, 2]
  drive_sync_timeout_cycles: 2.5
  feedback_jump_margin_rad: 0.004
  counter_max_step: 3
can:
  interface: can1
  status_period_cycles: 50
  ids:
    sync: 0x013
    cmd_a: 0x110
    cmd_b: 0x111
    drive_fb: [0x191, 0x192, 0x193, 0x194, 0x195, 0x196]
    leader_a: 0x210
    leader_b: 529
    ctrl_status: 0x310
    ctrl_diag: 0x311
realtime: {priority: 90, cpu: 1, lock_memory: false}
simulator: {servo_tau_s: 0.01, leader_period_s: 0.01, leader_delay_s: 0.02}
)",
                                kData);
    CHECK(c.urdf.empty());
    CHECK(c.joint_names[0] == "A1");
    CHECK(c.robot.joints[0].lower == kr16_spec().joints[0].lower);
    CHECK((c.robot.camera.t == Vec3(0.05, -0.01, 0.2)));
    CHECK((c.robot.camera.R == rot_rpy(0.1, -0.2, 0.3)));
    CHECK(c.robot.joints[0].acceleration == 5.0);
    CHECK(c.robot.joints[5].acceleration == 20.0);
    const ControllerParams& p = c.follower.control;
    CHECK(p.cycle_s == 0.002);
    CHECK(p.kp == 30.0);
    CHECK(p.task_decel == 0.0);
    CHECK(p.task == TaskKind::Perspective);
    CHECK(p.mobility[1] == 0.5);
    CHECK(p.mobility[5] == 1.0);
    CHECK(p.damping_sigma == 0.08);
    CHECK(p.damping_max == 0.1);
    CHECK(p.nullspace_gain == 0.25);
    CHECK(p.limit_band == 0.2);
    CHECK(p.limit_margin == 0.05);
    CHECK(p.geometry.min_distance == 0.1);
    CHECK(p.distance_min == 0.4);
    CHECK(p.distance_decel == 3.0);
    CHECK(p.distance_speed == 0.2);
    CHECK_FALSE(c.follower.estimator.feedforward);
    CHECK(c.follower.estimator.window == 8);
    CHECK(c.follower.estimator.lead_s == 0.009);
    const WatchdogParams& w = c.follower.watchdog;
    CHECK(w.leader_stale_cycles == 5);
    CHECK(w.leader_max_speed_mps == 3.5);
    CHECK(w.leader_jump_margin_m == 0.02);
    CHECK(w.hold_predict_s == 0.2);
    CHECK(w.drive_timeout_cycles == 4);
    CHECK(w.following_error_rad == 0.03);
    CHECK(w.following_error_lag_s == 0.07);
    CHECK(w.deadline_budget_s == 0.001);
    CHECK(w.overrun_fault_cycles == 6);
    CHECK(w.recovery_cycles == 500);
    CHECK(w.leader_min_interval_s == 0.002);
    CHECK(w.leader_max_extrapolation_s == 0.05);
    CHECK((w.leader_workspace_min == Vec3(-2, -3, -0.5)));
    CHECK((w.leader_workspace_max == Vec3(2.5, 3, 2)));
    CHECK(w.drive_sync_timeout_cycles == 2.5);
    CHECK(w.feedback_jump_margin_rad == 0.004);
    CHECK(w.counter_max_step == 3);
    CHECK(c.can_interface == "can1");
    CHECK(c.follower.status_period_cycles == 50);
    CHECK(c.follower.ids.sync == 0x013);
    CHECK(c.follower.ids.cmd_b == 0x111);
    CHECK(c.follower.ids.drive_fb[5] == 0x196);
    CHECK(c.follower.ids.leader_b == 0x211);
    CHECK(c.follower.ids.ctrl_diag == 0x311);
    CHECK(c.rt_priority == 90);
    CHECK(c.cpu == 1);
    CHECK_FALSE(c.lock_memory);
    CHECK(c.simulator.servo_tau_s == 0.01);
    CHECK(c.simulator.leader_period_s == 0.01);
    CHECK(c.simulator.leader_delay_s == 0.02);
}

TEST_CASE("unknown keys, at the top level and nested, are errors", "[config]") {
    const auto e = errors_of(R"(
contol:
  kp: 20
control:
  kpp: 20
  cycle: 0.004
can:
  ids:
    snyc: 0x080
robot:
  camera:
    xyz: [0, 0, 0.1]
    offset: 3
)");
    CHECK_THAT(message_for(e, "contol"), Contains("unknown key (did you mean 'control'?)") && Contains("test.yaml:2"));
    CHECK_THAT(message_for(e, "control.kpp"), Contains("unknown key (did you mean 'kp'?)") && Contains("test.yaml:5"));
    CHECK_THAT(message_for(e, "control.cycle"), Contains("unknown key"));
    CHECK_THAT(message_for(e, "can.ids.snyc"), Contains("did you mean 'sync'?"));
    CHECK_THAT(message_for(e, "robot.camera.offset"), Contains("unknown key") && Contains("known here: xyz rpy"));
    CHECK(e.size() == 5);
}

TEST_CASE("wrong types are errors", "[config]") {
    const auto e = errors_of(R"(
control:
  kp: fast
  cycle_s: "0.004"
  mobility: 1
  task: [stereographic]
  damping_sigma:
estimator:
  window: 6.5
  feedforward: yes
watchdog: 3
can:
  ids:
    drive_fb: [0x181, 0x182]
realtime:
  priority: 80.0
)");
    CHECK_THAT(message_for(e, "control.kp"),
               Contains("must be a number in 1/s, got 'fast'") && Contains("test.yaml:3"));
    CHECK_THAT(message_for(e, "control.cycle_s"), Contains("must be a number in s, got the quoted string '0.004'"));
    CHECK_THAT(message_for(e, "control.mobility"), Contains("must be a list of 6 numbers"));
    CHECK_THAT(message_for(e, "control.task"), Contains("must be a non-empty string, got a list"));
    CHECK_THAT(message_for(e, "control.damping_sigma"), Contains("must be a number, got nothing (null)"));
    CHECK_THAT(message_for(e, "estimator.window"), Contains("must be an integer, got 6.5"));
    CHECK_THAT(message_for(e, "estimator.feedforward"), Contains("must be true or false, got 'yes'"));
    CHECK_THAT(message_for(e, "watchdog"), Contains("must be a mapping of keys, got '3'"));
    CHECK_THAT(message_for(e, "can.ids.drive_fb"), Contains("must be a list of 6 CAN ids") && Contains("a list of 2"));
    CHECK_THAT(message_for(e, "realtime.priority"), Contains("must be an integer, got 80.0"));
    CHECK(e.size() == 10);
}

TEST_CASE("hostile-bus watchdog keys: ranges and an empty workspace are errors", "[config]") {
    const auto e = errors_of(R"(
watchdog:
  leader_min_interval_s: 0
  leader_max_extrapolation_s: 2
  leader_workspace_min_m: [0, 0, 1]
  leader_workspace_max_m: [1, 1, 0.5]
  drive_sync_timeout_cycles: 0.5
  counter_max_step: 9
)");
    CHECK_THAT(message_for(e, "watchdog.leader_min_interval_s"), Contains("must be in [1e-06, 1] s, got 0"));
    CHECK_THAT(message_for(e, "watchdog.leader_max_extrapolation_s"), Contains("must be in [0.001, 1] s, got 2"));
    CHECK_THAT(message_for(e, "watchdog.leader_workspace_max_m"),
               Contains("must exceed watchdog.leader_workspace_min_m in z"));
    CHECK_THAT(message_for(e, "watchdog.drive_sync_timeout_cycles"), Contains("got 0.5"));
    CHECK_THAT(message_for(e, "watchdog.counter_max_step"), Contains("9"));
    CHECK(e.size() == 5);
}

TEST_CASE("out-of-range values and wrong units are errors", "[config]") {
    const auto e = errors_of(R"(
control:
  kp: -3
  mobility: [1, 1, 1, 1, 2, 0]
  limit_margin: 5
  task: fancy
estimator:
  window: 40
  lead_s: 4 ms
watchdog:
  hold_predict_s: -1
  following_error_rad: 0
realtime:
  priority: 120
  cpu: -2
simulator:
  leader_delay_s: 8
robot:
  camera:
    xyz: [0, 0, 100]
)");
    CHECK_THAT(message_for(e, "control.kp"), Contains("control.kp: must be > 0 and <= 0.5/cycle_s = 125 1/s, got -3"));
    CHECK_THAT(message_for(e, "control.mobility[4]"), Contains("must be in [0, 1], got 2"));
    CHECK_THAT(message_for(e, "control.limit_margin"),
               Contains("must be in [0, 0.5] rad, got 5") && Contains("did you mean 0.0872664626, i.e. 5 deg?"));
    CHECK_THAT(message_for(e, "control.task"), Contains("unknown task 'fancy'") && Contains("stereographic"));
    CHECK_THAT(message_for(e, "estimator.window"), Contains("must be an integer in [2, 16] samples, got 40"));
    CHECK_THAT(message_for(e, "estimator.lead_s"), Contains("no unit suffixes: write 0.004"));
    CHECK_THAT(message_for(e, "watchdog.hold_predict_s"), Contains("must be in [0, 10] s, got -1"));
    CHECK_THAT(message_for(e, "watchdog.following_error_rad"), Contains("must be > 0 and <= 1 rad, got 0"));
    CHECK_THAT(message_for(e, "realtime.priority"), Contains("must be an integer in [1, 99], got 120"));
    CHECK_THAT(message_for(e, "realtime.cpu"), Contains("[-1, 1023]"));
    CHECK_THAT(message_for(e, "simulator.leader_delay_s"), Contains("did you mean 0.008, i.e. 8 ms?"));
    CHECK_THAT(message_for(e, "robot.camera.xyz[2]"), Contains("did you mean 0.1, i.e. 100 mm?"));
    CHECK(e.size() == 12);
}

TEST_CASE("rules across keys", "[config]") {
    SECTION("cycle_s in ms") {
        const auto e = errors_of("control:\n  cycle_s: 4\n");
        CHECK_THAT(message_for(e, "control.cycle_s"),
                   Contains("must be in [0.0005, 0.1] s, got 4") && Contains("did you mean 0.004, i.e. 4 ms?"));
    }
    SECTION("kp bound follows cycle_s") {
        load_ok("control:\n  cycle_s: 0.01\n  kp: 50\n");
        const auto e = errors_of("control:\n  cycle_s: 0.01\n  kp: 51\n");
        CHECK_THAT(message_for(e, "control.kp"),
                   Contains("<= 0.5/cycle_s = 50 1/s, got 51") && Contains("test.yaml:3"));
    }
    SECTION("a cycle too long for a CMD frame") {
        const auto e = errors_of("control:\n  cycle_s: 0.05\n  kp: 5\n");
        // KR16-2: A1-A3 2.72 rad/s, A4-A5 5.76 rad/s, A6 10.73 rad/s
        CHECK_THAT(message_for(e, "control.cycle_s"), Contains("0.13 rad a CMD frame can carry: joint 1 'A1'") &&
                                                          Contains("joint 6 'A6' 10.7337749 rad/s x 0.05 s") &&
                                                          Contains("need cycle_s <= 0.01211130299 s"));
    }
    SECTION("deadline budget inside the cycle") {
        const auto e = errors_of("control:\n  cycle_s: 0.002\nwatchdog:\n  deadline_budget_s: 0.002\n");
        CHECK_THAT(message_for(e, "watchdog.deadline_budget_s"), Contains("< control.cycle_s = 0.002 s"));
    }
    SECTION("acceleration too small for the increment quantum") {
        const auto e = errors_of("robot:\n  acceleration: [1, 1, 1, 1, 1, 0.1]\n");
        CHECK_THAT(message_for(e, "robot.acceleration"), Contains("joint 6 'A6'") && Contains("need > 0.5 rad/s^2"));
    }
    SECTION("fewer than 2 mobile joints") {
        const auto e = errors_of("control:\n  mobility: [0, 0, 1, 0, 0, 0]\n");
        CHECK_THAT(message_for(e, "control.mobility"), Contains("at least 2 joints"));
    }
    SECTION("links without a URDF") {
        const auto e = errors_of("robot:\n  tip_link: camera\n");
        CHECK_THAT(message_for(e, "robot.tip_link"), Contains("robot.urdf is empty"));
        load_ok("robot:\n  base_link: base_link\n  tip_link: tool0\n");  // the defaults, as in the example
    }
}

TEST_CASE("CAN ids: range, duplicates, CRC aliases, octal", "[config]") {
    const auto e = errors_of(R"(
can:
  interface: "can 0"
  status_period_cycles: 0
  ids:
    cmd_b: 0x100
    leader_a: 0x800
    ctrl_status: 0300
    drive_fb: [0x181, 0x182, 0x183, 0x184, 0x185, 0x181]
)");
    CHECK_THAT(message_for(e, "can.interface"), Contains("not a valid network interface name"));
    CHECK_THAT(message_for(e, "can.status_period_cycles"), Contains("[1, 10000]"));
    CHECK_THAT(message_for(e, "can.ids.cmd_b"),
               Contains("duplicate CAN id 0x100, also used by can.ids.cmd_a") && Contains("test.yaml:6"));
    CHECK_THAT(message_for(e, "can.ids.leader_a"), Contains("[0, 0x7FF], got 0x800"));
    CHECK_THAT(message_for(e, "can.ids.ctrl_status"), Contains("ambiguous integer '0300'"));
    CHECK_THAT(message_for(e, "can.ids.drive_fb[5]"),
               Contains("duplicate CAN id 0x181, also used by can.ids.drive_fb[0]") && Contains("test.yaml:9"));
    CHECK(e.size() == 6);

    // 0x083 and 0x100 have the same CRC over the data ID (docs/protocol.md)
    const auto a = errors_of("can:\n  ids:\n    sync: 0x083\n");
    CHECK_THAT(message_for(a, "can.ids.sync"), Contains("CAN id 0x083 has the same CRC-8 over its data ID as "
                                                        "can.ids.cmd_a (0x100)") &&
                                                   Contains("test.yaml:3"));
}

TEST_CASE("file-level problems", "[config]") {
    {
        const auto e = errors_of("control:\n  kp: [1\n");
        REQUIRE(e.size() == 1);
        CHECK_THAT(e[0], Contains("test.yaml:") && Contains("YAML syntax error"));
    }
    {
        const auto e = errors_of("- a\n- b\n");
        CHECK_THAT(message_for(e, "(top level)"), Contains("must be a mapping"));
    }
    {
        const auto e = errors_of("control:\n  kp: 10\n  kp: 12\n");
        CHECK_THAT(message_for(e, "control.kp"),
                   Contains("duplicate key (first at line 2)") && Contains("test.yaml:3"));
    }
    {
        const auto e = errors_of("version: 2\n");
        CHECK_THAT(message_for(e, "version"), Contains("[1, 1]"));
    }
    {
        AppConfig cfg;
        std::vector<std::string> errors;
        CHECK_FALSE(load_config(kData + "/no_such.yaml", cfg, errors));
        REQUIRE(errors.size() == 1);
        CHECK_THAT(errors[0], Contains("no_such.yaml: cannot open configuration file"));
    }
}

TEST_CASE("several errors are reported at once, in file order", "[config]") {
    const auto e = errors_of(R"(
robot:
  acceleration: [1, 2, 3]
control:
  cycle_s: 0
  kp: x
  nullspace_gain: -1
estimator:
  window: 1
watchdog:
  recovery_cycles: -5
can:
  ids:
    sync: 0x100
realtime:
  lock_memory: 1
simulator:
  servo_tau_s: .nan
extra: true
)");
    for (const char* k :
         {"robot.acceleration", "control.cycle_s", "control.kp", "control.nullspace_gain", "estimator.window",
          "watchdog.recovery_cycles", "can.ids.sync", "realtime.lock_memory", "simulator.servo_tau_s", "extra"})
        message_for(e, k);
    REQUIRE(e.size() == 10);
    CHECK_THAT(e[0], Contains("robot.acceleration") && Contains("test.yaml:3"));
    CHECK_THAT(e[1], Contains("control.cycle_s") && Contains("test.yaml:5"));
    CHECK_THAT(e[2], Contains("control.kp: must be a number") && Contains("test.yaml:6"));
    CHECK_THAT(e[9], Contains("extra: unknown key") && Contains("test.yaml:19"));
}

TEST_CASE("bus.profile camtrack, and camtrack-v1 as its old name with a note", "[config]") {
    for (const char* name : {"camtrack", "camtrack-v1"}) {
        INFO(name);
        AppConfig c;
        c.follower.profile = BusProfile::Cia402;  // (so that the value read is seen)
        std::vector<std::string> errors;
        REQUIRE(load_config_string(std::string("bus:\n  profile: ") + name + "\n", "t.yaml", "", c, errors));
        CHECK(c.follower.profile == BusProfile::Camtrack);
        std::string notes;
        for (const std::string& n : c.notes) notes += n + "\n";
        if (std::string(name) == "camtrack")
            CHECK(notes.find("camtrack-v1") == std::string::npos);
        else
            CHECK_THAT(notes, Contains("bus.profile: 'camtrack-v1' is the old name of 'camtrack'"));
    }
    CHECK(std::string(to_string(BusProfile::Camtrack)) == "camtrack");
}

TEST_CASE("bus.profile cia402: the CANopen keys, its own default ids, and every refusal named", "[config]") {
    AppConfig c;
    std::vector<std::string> errors;
    const std::string base =
        "bus:\n  profile: cia402\n  cia402:\n    master_node: 120\n    drive_heartbeat_s: 0.01\n"
        "    drives:\n";
    std::string drives;
    for (int i = 0; i < 6; ++i)
        drives += "      - {node: " + std::to_string(10 + i) +
                  ", counts_per_rev: 4096, gear_ratio: 160, sign: " + (i == 2 ? "-1" : "1") +
                  ", zero_offset: " + std::to_string(1000 * i) + "}\n";
    REQUIRE(load_config_string(base + drives, "t.yaml", "", c, errors));
    CHECK(c.follower.profile == BusProfile::Cia402);
    CHECK(c.follower.canopen.master_node == 120);
    CHECK(c.follower.canopen.drive_heartbeat_ms == 10);
    CHECK(c.follower.canopen.cycle_us == 4000);
    CHECK(c.follower.canopen.drives[5].node == 15);
    CHECK(c.follower.canopen.drives[2].scaling.sign == -1);
    CHECK(c.follower.canopen.drives[4].scaling.zero_offset == 4000);
    CHECK(c.follower.canopen.drives[0].scaling.gear_ratio == 160.0);
    CHECK(c.follower.ids.leader_a == cia402_default_ids().leader_a);
    CHECK(!c.ids_given);
    auto refused = [&](const std::string& yaml) {
        AppConfig d;
        std::vector<std::string> e;
        const bool ok = load_config_string(yaml, "t.yaml", "", d, e);
        std::string all;
        for (const auto& x : e) all += x + "\n";
        INFO(yaml);
        CHECK(!ok);
        return all;
    };
    CHECK_THAT(refused("bus:\n  profile: canopen\n"), Contains("bus.profile: must be camtrack or cia402"));
    CHECK_THAT(refused("bus:\n  cia402:\n    drive_heartbeat_s: 0.0205\n"), Contains("whole number of milliseconds"));
    CHECK_THAT(refused("bus:\n  cia402:\n    drives: [{node: 1}]\n"), Contains("must be a list of 6 drives"));
    CHECK_THAT(refused("bus:\n  cia402:\n    drives:\n" + std::string(5, ' ') + "- {node: 1, sign: 0}\n" +
                       "     - {}\n     - {}\n     - {}\n     - {}\n     - {}\n"),
               Contains("bus.cia402.drives[0].sign: must be 1 or -1"));
    CHECK_THAT(
        refused(
            "bus:\n  cia402:\n    drives:\n     - {nod: 1}\n     - {}\n     - {}\n     - {}\n     - {}\n     - {}\n"),
        Contains("did you mean 'node'"));
    // two drives on one node id
    CHECK_THAT(refused("bus:\n  profile: cia402\n  cia402:\n    drives:\n     - {node: 2}\n     - {}\n     - {}\n"
                       "     - {}\n     - {}\n     - {}\n"),
               Contains("node ids must be 1..127 and distinct"));
    // camtrack's frames inside a node's predefined connection set: both named
    CHECK_THAT(refused("bus:\n  profile: cia402\ncan:\n  ids:\n    leader_b: 0x203\n"),
               Contains("LEADER_B 0x203 is RPDO1 of node 3"));
    // the master's node id counts too: node 100's TPDO1 is 0x1E4
    CHECK_THAT(refused("bus:\n  profile: cia402\n  cia402:\n    master_node: 100\n"),
               Contains("CTRL_DIAG 0x1E4 is TPDO1 of node 100"));
    // the camtrack protocol's ids with the cia402 profile
    CHECK_THAT(refused("bus:\n  profile: cia402\ncan:\n  ids:\n    leader_a: 0x200\n    leader_b: 0x201\n"),
               Contains("can.ids.leader_b an id outside it"));
    // a heartbeat lost time not above its period
    CHECK_THAT(refused("bus:\n  profile: cia402\n  cia402:\n    drive_lost_s: 0.02\n"), Contains("bus.cia402"));
}

TEST_CASE("a refusal of configure() names the key, its unit and the value in that unit", "[config]") {
    // review of issue #21: the message gave the key's value (s) next to the C++ field's
    // name, which says ms ("MasterConfig::drive_lost_ms = 0.02")
    const auto e = errors_of("bus:\n  profile: cia402\n  cia402:\n    drive_lost_s: 0.02\n");
    const std::string m = message_for(e, "bus.cia402.drive_lost_s");
    CHECK_THAT(m, Contains("bus.cia402.drive_lost_s = 0.02 s, inside its range but refused with another value"));
    CHECK_THAT(m, Contains("(the firmware's MasterConfig::drive_lost_ms)"));
    CHECK_THAT(m, !Contains("_ms ="));
    CHECK_THAT(m, !Contains("_ms]"));
    // a parameter without a key: its C++ name, and the value in the unit that name says
    params::Refusal r{params::find("MasterConfig::cycle_us"), -1, 0.0041, true};
    CHECK_THAT(schema::refusal_text(r), Contains("MasterConfig::cycle_us = 4100 us, inside its range"));
    r = {params::find("MasterConfig::drive_heartbeat_ms"), -1, 0.0, false};
    CHECK(schema::refusal_text(r) ==
          "bus.cia402.drive_heartbeat_s = 0 s, out of its range: must be in [0.001, 65.535] s "
          "(the firmware's MasterConfig::drive_heartbeat_ms)");
    r = {params::find("JointLimits::a_max"), 3, -1.0, false};
    CHECK_THAT(schema::refusal_text(r), Contains("robot.acceleration[3] = -1 rad/s^2, out of its range"));
    CHECK(schema::refusal_text(params::Refusal{}).empty());
}

TEST_CASE("watchdog.deadline_budget_s: 0 is the profile's budget, which must fit the cycle", "[config]") {
    AppConfig c;
    std::vector<std::string> errors;
    REQUIRE(load_config_string("watchdog:\n  deadline_budget_s: 0\n", "t.yaml", "", c, errors));
    CHECK(c.follower.watchdog.deadline_budget_s == 0.0);
    CHECK(deadline_budget_s(c.follower) == 0.0009);
    select_profile(c, BusProfile::Cia402);
    CHECK(deadline_budget_s(c.follower) == 0.000545);
    const auto e = errors_of("control:\n  cycle_s: 0.0008\n");
    CHECK_THAT(
        message_for(e, "watchdog.deadline_budget_s"),
        Contains("0 (the default) is the camtrack profile's 0.0009 s, which must be < control.cycle_s = 0.0008 s"));
}

TEST_CASE("the distance band's keys: ranges, and 0 turns it off", "[config]") {
    const auto e = errors_of(R"(
control:
  distance_decel: 0
  distance_speed: .inf
)");
    CHECK_THAT(message_for(e, "control.distance_decel"), Contains("must be in [0.1, 100] m/s^2, got 0"));
    CHECK_THAT(message_for(e, "control.distance_speed"), Contains("control.distance_speed"));
    CHECK(e.size() == 2);
    const auto f = errors_of("control: {distance_min: -0.1, distance_decel: 200}\n");
    CHECK_THAT(message_for(f, "control.distance_min"), Contains("must be in [0, 10] m, got -0.1"));
    CHECK_THAT(message_for(f, "control.distance_decel"), Contains("must be in [0.1, 100] m/s^2, got 200"));
    CHECK(f.size() == 2);
    // a min_distance above the band's default is a configuration of its own (the band then acts inside it)
    const AppConfig far = load_ok("control: {min_distance: 0.5}\n");
    CHECK(far.follower.control.geometry.min_distance == 0.5);
    // 0: the band off
    const AppConfig off = load_ok("control: {distance_min: 0}\n");
    CHECK(off.follower.control.distance_min == 0.0);
}
