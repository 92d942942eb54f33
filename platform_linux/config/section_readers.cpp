// The configuration file's sections, read into an AppConfig with the schema
// layer (yaml_schema.hpp): each reader checks its section's keys, their types
// and their ranges (one key each), and writes only valid values.  Checks
// that involve more than one key come after, in cross_checks.cpp.
#include "config/section_readers.hpp"

#include <cctype>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <utility>
#include <vector>

#include "camtrack/param_ranges.hpp"
#include "camtrack/protocol.hpp"

namespace camtrack::config::detail {

using namespace schema;

namespace {

// robot.position_limits' range is the firmware's range of the joint limits
static_assert(kProtocolPositionMin == -params::kJointRangeMax && kProtocolPositionMax == params::kJointRangeMax,
              "robot.position_limits and JointLimits::q_min/q_max have one range (param_ranges.hpp)");

/// What robot: gives besides the URDF, before it is combined into cfg.robot.
struct RobotInput {
    bool have_camera_xyz = false, have_camera_rpy = false, have_accel = false, have_jerk = false;
    double camera_xyz[3] = {0, 0, 0.10};
    double camera_rpy[3] = {0, 0, 0};
    double accel[kJoints] = {};
    double jerk[kJoints] = {};
    bool base_given = false, tip_given = false;
};

/// robot.position_limits: {JOINT_NAME: [lower, upper]} in rad, per joint of the
/// loaded robot.  A continuous joint may take any range inside the drive
/// protocol's; a revolute (or built-in) joint's range may only be narrowed.
void read_position_limits(const Section& r, AppConfig& cfg) {
    Ctx& c = r.ctx();
    const YAML::Node pl = r.get("position_limits");
    if (!pl.IsDefined() || pl.IsNull()) return;
    const std::string key = r.key("position_limits");
    if (c.is_bad(r.key("urdf"))) {  // the joints are not known
        c.bad.insert(key);
        return;
    }
    const Section s(c, pl, key, std::vector<std::string>(cfg.joint_names.begin(), cfg.joint_names.end()));
    const std::string proto_range = "[" + num(kProtocolPositionMin) + ", " + num(kProtocolPositionMax) + "] rad";
    for (int i = 0; i < kJoints; ++i) {
        const std::string& name = cfg.joint_names[static_cast<std::size_t>(i)];
        const YAML::Node n = s.get(name);
        if (!n.IsDefined()) continue;
        const std::string jk = s.key(name);
        const std::string label = "joint " + std::to_string(i + 1) + " '" + name + "'";
        if (!n.IsSequence() || n.size() != 2) {
            c.error(jk,
                    label + ": must be a list of 2 numbers [lower, upper] in rad, got " +
                        (n.IsSequence() ? "a list of " + std::to_string(n.size()) : describe(n)),
                    line_of(n));
            continue;
        }
        double v[2] = {0.0, 0.0};
        bool ok = true;
        for (std::size_t e = 0; e < 2; ++e) {
            const std::string ek = jk + "[" + std::to_string(e) + "]";
            c.lines[ek] = line_of(n[e]);
            ok = read_number(c, ek, n[e], "rad", v[e]) && ok;
        }
        if (!ok) continue;
        const std::string got = "[" + num(v[0]) + ", " + num(v[1]) + "] rad";
        if (!(v[0] >= kProtocolPositionMin && v[1] <= kProtocolPositionMax && v[0] <= kProtocolPositionMax &&
              v[1] >= kProtocolPositionMin)) {
            std::string hint;
            const double d = kPi / 180.0;
            // values this large are degrees, not a slightly too wide range in rad
            if (std::max(std::abs(v[0]), std::abs(v[1])) >= 45.0 && v[0] * d >= kProtocolPositionMin &&
                v[1] * d <= kProtocolPositionMax && v[0] < v[1])
                hint = " (the unit is rad: did you mean [" + num(v[0] * d) + ", " + num(v[1] * d) + "], i.e. " +
                       got.substr(0, got.size() - 4) + " deg?)";
            c.error(jk,
                    label + ": " + got + " lies outside the drive protocol's position range " + proto_range +
                        " (what DRIVE_FB can carry)" + hint,
                    line_of(n));
            continue;
        }
        if (!(v[0] < v[1])) {
            c.error(jk, label + ": lower must be < upper, got " + got, line_of(n));
            continue;
        }
        JointSpec& j = cfg.robot.joints[i];
        JointRange& jr = cfg.joint_ranges[static_cast<std::size_t>(i)];
        if (!jr.continuous && !(v[0] >= j.lower && v[1] <= j.upper)) {
            c.error(jk,
                    label + ": " + got + " is wider than its " + (cfg.urdf.empty() ? "built-in" : "URDF") +
                        " limits [" + num(j.lower) + ", " + num(j.upper) +
                        "] rad: position_limits may only narrow the range of a revolute joint "
                        "(a continuous joint's may be set anywhere in " +
                        proto_range + ")",
                    line_of(n));
            continue;
        }
        j.lower = v[0];
        j.upper = v[1];
        jr.source = RangeSource::Config;
    }
}

void read_id(const Section& s, const std::string& k, const YAML::Node& n, std::uint32_t& out) {
    long long v = 0;
    if (!read_int(s.ctx(), k, n, v)) return;
    if (v < 0 || v > 0x7FF) {
        s.ctx().error(k, "must be an 11-bit CAN id in [0, 0x7FF], got " + n.Scalar(), line_of(n));
        return;
    }
    out = static_cast<std::uint32_t>(v);
}

/// A time in seconds that a CANopen object holds in whole milliseconds (1 .. 65535 ms);
/// `name`: its documented range (param_ranges.hpp).
void millis(const Section& s, const std::string& k, std::uint16_t& out, const char* name) {
    double v = out * 1e-3;
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return;
    number(s, k, v, "s", rule(range(name)));
    const double ms = v * 1e3;
    if (s.ctx().is_bad(s.key(k))) return;
    if (std::abs(ms - std::round(ms)) > 1e-6) {
        s.ctx().error(s.key(k),
                      "must be a whole number of milliseconds (the drives hold it in ms), got " + num(v) + " s",
                      line_of(n));
        return;
    }
    out = static_cast<std::uint16_t>(std::lround(ms));
}

}  // namespace

bool read_robot(const Section& top, const std::string& base_dir, AppConfig& cfg) {
    const Section r(top.ctx(), top.get("robot"), top.key("robot"),
                    {"urdf", "base_link", "tip_link", "camera", "acceleration", "jerk", "position_limits"});
    RobotInput in;
    Ctx& c = r.ctx();
    std::string urdf;
    if (string(r, "urdf", urdf, true)) cfg.urdf = urdf;
    in.base_given = string(r, "base_link", cfg.base_link, false);
    in.tip_given = string(r, "tip_link", cfg.tip_link, false);

    const Section cam(c, r.get("camera"), r.key("camera"), {"xyz", "rpy"});
    in.have_camera_xyz = number_list(cam, "xyz", in.camera_xyz, 3, "m", in_range(-2.0, 2.0, "m"));
    in.have_camera_rpy = number_list(cam, "rpy", in.camera_rpy, 3, "rad", in_range(-2 * kPi, 2 * kPi, "rad"));

    const YAML::Node acc = r.get("acceleration");
    if (acc.IsDefined() && !acc.IsNull())
        in.have_accel = number_list(r, "acceleration", in.accel, kJoints, "rad/s^2", rule(range("JointLimits::a_max")));
    // (0: the default for that joint, as ~ for all of them)
    const YAML::Node jrk = r.get("jerk");
    if (jrk.IsDefined() && !jrk.IsNull())
        in.have_jerk = number_list(r, "jerk", in.jerk, kJoints, "rad/s^3", rule(range("JointLimits::j_max")));

    if (!cfg.urdf.empty()) {
        if (cfg.urdf[0] != '/' && !base_dir.empty()) cfg.urdf = base_dir + "/" + cfg.urdf;
        RobotSpec spec;
        JointNames names;
        JointRanges ranges;
        std::string err;
        if (c.is_bad(r.key("base_link")) || c.is_bad(r.key("tip_link"))) {
            c.bad.insert(r.key("urdf"));
        } else if (!load_urdf(cfg.urdf, cfg.base_link, cfg.tip_link, spec, err, &names, &ranges)) {
            std::istringstream lines(err);
            std::string l;
            while (std::getline(lines, l)) {
                c.error(r.key("urdf"), l);
            }
        } else {
            cfg.robot = spec;
            cfg.joint_names = names;
            cfg.joint_ranges = ranges;
        }
    } else {
        const AppConfig d;
        if (in.base_given && cfg.base_link != d.base_link)
            c.error(r.key("base_link"),
                    "set to '" + cfg.base_link + "' but robot.urdf is empty (the built-in KR16-2 is used)");
        if (in.tip_given && cfg.tip_link != d.tip_link)
            c.error(r.key("tip_link"),
                    "set to '" + cfg.tip_link + "' but robot.urdf is empty (the built-in KR16-2 is used)");
    }
    read_position_limits(r, cfg);
    const std::string robot_source = cfg.urdf.empty() ? std::string("built-in KR16-2") : cfg.urdf;
    for (int i = 0; i < kJoints; ++i) {
        const JointRange& jr = cfg.joint_ranges[static_cast<std::size_t>(i)];
        if (jr.continuous || jr.source != RangeSource::Model)
            cfg.notes.push_back(robot_source + ": " +
                                range_note(i, cfg.joint_names[static_cast<std::size_t>(i)], cfg.robot.joints[i], jr));
    }
    Pose cam_pose;
    cam_pose.t = Vec3(in.camera_xyz[0], in.camera_xyz[1], in.camera_xyz[2]);
    cam_pose.R = rot_rpy(in.camera_rpy[0], in.camera_rpy[1], in.camera_rpy[2]);
    cfg.robot.camera = cam_pose;
    for (int i = 0; i < kJoints; ++i)
        cfg.robot.joints[i].acceleration =
            in.have_accel ? in.accel[i] : kDefaultAccelPerVelocity * cfg.robot.joints[i].velocity;
    for (int i = 0; i < kJoints; ++i) cfg.robot.joints[i].jerk = in.have_jerk ? in.jerk[i] : 0.0;
    return in.have_accel;
}

void read_control(const Section& top, ControllerParams& p) {
    const Section s(
        top.ctx(), top.get("control"), top.key("control"),
        {"cycle_s", "kp", "task_decel", "task", "mobility", "damping_sigma", "damping_max", "nullspace_gain",
         "limit_band", "limit_margin", "min_distance", "distance_min", "distance_decel", "distance_speed"});
    number(s, "cycle_s", p.cycle_s, "s", rule(range("ControllerParams::cycle_s")));
    // its range, (0, 0.5/cycle_s], is checked with the other cross-key rules (one message)
    number(s, "kp", p.kp, "1/s", {[](double) { return true; }, ""});
    number(s, "task_decel", p.task_decel, "rad/s^2", rule(range("ControllerParams::task_decel")));
    std::string task;
    if (string(s, "task", task, false)) {
        TaskKind k;
        if (parse_task_kind(task.c_str(), k)) {
            p.task = k;
        } else {
            std::string names;
            for (int i = 0; i <= 5; ++i) names += std::string(i ? ", " : "") + to_string(static_cast<TaskKind>(i));
            s.ctx().error(s.key("task"), "unknown task '" + task + "' (one of: " + names + ")");
        }
    }
    double mob[kJoints];
    if (number_list(s, "mobility", mob, kJoints, "", rule(range("ControllerParams::mobility")))) {
        int free = 0;
        for (double m : mob) free += m > 0.0 ? 1 : 0;
        if (free < 2)
            s.ctx().error(s.key("mobility"), "at least 2 joints need a mobility > 0, got " + std::to_string(free));
        else
            for (int i = 0; i < kJoints; ++i) p.mobility[i] = mob[i];
    }
    number(s, "damping_sigma", p.damping_sigma, "", rule(range("ControllerParams::damping_sigma")));
    number(s, "damping_max", p.damping_max, "", rule(range("ControllerParams::damping_max")));
    number(s, "nullspace_gain", p.nullspace_gain, "rad/s", rule(range("ControllerParams::nullspace_gain")));
    number(s, "limit_band", p.limit_band, "rad", rule(range("ControllerParams::limit_band")));
    number(s, "limit_margin", p.limit_margin, "rad", rule(range("ControllerParams::limit_margin")));
    number(s, "min_distance", p.geometry.min_distance, "m", rule(range("TaskGeometry::min_distance")));
    // 0 turns the band off; otherwise at least min_distance (cross_checks: Controller::configure)
    number(s, "distance_min", p.distance_min, "m", rule(range("ControllerParams::distance_min")));
    number(s, "distance_decel", p.distance_decel, "m/s^2", rule(range("ControllerParams::distance_decel")));
    number(s, "distance_speed", p.distance_speed, "m/s", rule(range("ControllerParams::distance_speed")));
}

void read_estimator(const Section& top, EstimatorParams& p) {
    const Section s(top.ctx(), top.get("estimator"), top.key("estimator"), {"feedforward", "window", "lead_s"});
    boolean(s, "feedforward", p.feedforward);
    integer(s, "window", p.window, range("EstimatorParams::window"));
    number(s, "lead_s", p.lead_s, "s", rule(range("EstimatorParams::lead_s")));
}

void read_watchdog(const Section& top, WatchdogParams& w) {
    const Section s(top.ctx(), top.get("watchdog"), top.key("watchdog"),
                    {"leader_stale_cycles", "leader_max_speed_mps", "leader_jump_margin_m", "hold_predict_s",
                     "drive_timeout_cycles", "following_error_rad", "following_error_lag_s", "deadline_budget_s",
                     "overrun_fault_cycles", "recovery_cycles", "leader_min_interval_s", "leader_max_extrapolation_s",
                     "leader_workspace_min_m", "leader_workspace_max_m", "drive_sync_timeout_cycles",
                     "feedback_jump_margin_rad", "counter_max_step", "auto_recovery", "ack_timeout_cycles"});
    integer(s, "leader_stale_cycles", w.leader_stale_cycles, range("WatchdogParams::leader_stale_cycles"));
    number(s, "leader_max_speed_mps", w.leader_max_speed_mps, "m/s",
           rule(range("WatchdogParams::leader_max_speed_mps")));
    number(s, "leader_jump_margin_m", w.leader_jump_margin_m, "m", rule(range("WatchdogParams::leader_jump_margin_m")));
    number(s, "hold_predict_s", w.hold_predict_s, "s", rule(range("WatchdogParams::hold_predict_s")));
    integer(s, "drive_timeout_cycles", w.drive_timeout_cycles, range("WatchdogParams::drive_timeout_cycles"));
    number(s, "following_error_rad", w.following_error_rad, "rad", rule(range("WatchdogParams::following_error_rad")));
    number(s, "following_error_lag_s", w.following_error_lag_s, "s",
           rule(range("WatchdogParams::following_error_lag_s")));
    // upper bound: below control.cycle_s (cross-key)
    number(s, "deadline_budget_s", w.deadline_budget_s, "s", rule(range("WatchdogParams::deadline_budget_s")));
    integer(s, "overrun_fault_cycles", w.overrun_fault_cycles, range("WatchdogParams::overrun_fault_cycles"));
    integer(s, "recovery_cycles", w.recovery_cycles, range("WatchdogParams::recovery_cycles"));
    number(s, "leader_min_interval_s", w.leader_min_interval_s, "s",
           rule(range("WatchdogParams::leader_min_interval_s")));
    number(s, "leader_max_extrapolation_s", w.leader_max_extrapolation_s, "s",
           rule(range("WatchdogParams::leader_max_extrapolation_s")));
    double lo[3] = {w.leader_workspace_min.x(), w.leader_workspace_min.y(), w.leader_workspace_min.z()};
    double hi[3] = {w.leader_workspace_max.x(), w.leader_workspace_max.y(), w.leader_workspace_max.z()};
    if (number_list(s, "leader_workspace_min_m", lo, 3, "m", rule(range("WatchdogParams::leader_workspace_min"))))
        w.leader_workspace_min = Vec3(lo[0], lo[1], lo[2]);
    if (number_list(s, "leader_workspace_max_m", hi, 3, "m", rule(range("WatchdogParams::leader_workspace_max"))))
        w.leader_workspace_max = Vec3(hi[0], hi[1], hi[2]);
    number(s, "drive_sync_timeout_cycles", w.drive_sync_timeout_cycles, "cycles",
           rule(range("WatchdogParams::drive_sync_timeout_cycles")));
    number(s, "feedback_jump_margin_rad", w.feedback_jump_margin_rad, "rad",
           rule(range("WatchdogParams::feedback_jump_margin_rad")));
    integer(s, "counter_max_step", w.counter_max_step, range("WatchdogParams::counter_max_step"));
    boolean(s, "auto_recovery", w.auto_recovery);
    integer(s, "ack_timeout_cycles", w.ack_timeout_cycles, range("WatchdogParams::ack_timeout_cycles"));
}

void read_bus(const Section& top, AppConfig& cfg) {
    const Section s(top.ctx(), top.get("bus"), top.key("bus"), {"profile", "cia402"});
    std::string profile;
    if (string(s, "profile", profile, false)) {
        if (profile == "camtrack" || profile == "camtrack-v1") {
            cfg.follower.profile = BusProfile::Camtrack;
            if (profile == "camtrack-v1")
                cfg.notes.push_back(s.key("profile") +
                                    ": 'camtrack-v1' is the old name of 'camtrack' (camtrack's own protocol, "
                                    "version 2): accepted, but say 'camtrack'");
        } else if (profile == "cia402") {
            cfg.follower.profile = BusProfile::Cia402;
        } else {
            s.ctx().error(s.key("profile"), "must be camtrack or cia402, got '" + profile + "'");
        }
    }
    const Section co(
        s.ctx(), s.get("cia402"), s.key("cia402"),
        {"master_node", "drive_heartbeat_s", "drive_lost_s", "master_heartbeat_s", "master_lost_s",
         "following_error_window_rad", "sdo_timeout_s", "sdo_retries", "boot_timeout_s", "enable_timeout_s", "drives"});
    canopen::MasterConfig& m = cfg.follower.canopen;
    int master = m.master_node, retries = m.sdo_retries;
    integer(co, "master_node", master, range("MasterConfig::master_node"));
    m.master_node = static_cast<std::uint8_t>(master);
    millis(co, "drive_heartbeat_s", m.drive_heartbeat_ms, "MasterConfig::drive_heartbeat_ms");
    millis(co, "drive_lost_s", m.drive_lost_ms, "MasterConfig::drive_lost_ms");
    millis(co, "master_heartbeat_s", m.master_heartbeat_ms, "MasterConfig::master_heartbeat_ms");
    millis(co, "master_lost_s", m.master_lost_ms, "MasterConfig::master_lost_ms");
    millis(co, "sdo_timeout_s", m.sdo_timeout_ms, "MasterConfig::sdo_timeout_ms");
    millis(co, "boot_timeout_s", m.boot_timeout_ms, "MasterConfig::boot_timeout_ms");
    millis(co, "enable_timeout_s", m.enable_timeout_ms, "MasterConfig::enable_timeout_ms");
    integer(co, "sdo_retries", retries, range("MasterConfig::sdo_retries"));
    m.sdo_retries = static_cast<std::uint8_t>(retries);
    number(co, "following_error_window_rad", m.following_error_window_rad, "rad",
           rule(range("MasterConfig::following_error_window_rad")));
    const YAML::Node dr = co.get("drives");
    if (!dr.IsDefined()) return;
    if (!dr.IsSequence() || dr.size() != static_cast<std::size_t>(kJoints)) {
        s.ctx().error(co.key("drives"),
                      "must be a list of 6 drives (joints 1..6), got " +
                          (dr.IsSequence() ? "a list of " + std::to_string(dr.size()) : describe(dr)),
                      line_of(dr));
        return;
    }
    for (int i = 0; i < kJoints; ++i) {
        const std::string dk = co.key("drives") + "[" + std::to_string(i) + "]";
        const Section d(s.ctx(), dr[static_cast<std::size_t>(i)], dk,
                        {"node", "counts_per_rev", "gear_ratio", "sign", "zero_offset"});
        canopen::DriveNode& n = m.drives[i];
        int node = n.node, sign = n.scaling.sign, zero = static_cast<int>(n.scaling.zero_offset);
        integer(d, "node", node, range("DriveNode::node"));
        n.node = static_cast<std::uint8_t>(node);
        number(d, "counts_per_rev", n.scaling.counts_per_rev, "", rule(range("DriveScaling::counts_per_rev")));
        number(d, "gear_ratio", n.scaling.gear_ratio, "", rule(range("DriveScaling::gear_ratio")));
        integer(d, "sign", sign, -1, 1);
        if (sign == 0 && !s.ctx().is_bad(d.key("sign"))) s.ctx().error(d.key("sign"), "must be 1 or -1, got 0");
        n.scaling.sign = sign;
        integer(d, "zero_offset", zero, -2147483647LL - 1, 2147483647LL, "counts");
        n.scaling.zero_offset = zero;
    }
}

void read_can(const Section& top, AppConfig& cfg) {
    const Section s(top.ctx(), top.get("can"), top.key("can"), {"interface", "status_period_cycles", "ids"});
    cfg.ids_given = s.has("ids");
    std::string ifname;
    if (string(s, "interface", ifname, false)) {
        bool ok = ifname.size() <= 15 && ifname != "." && ifname != "..";
        for (char ch : ifname) ok = ok && ch != '/' && ch != ':' && !std::isspace(static_cast<unsigned char>(ch));
        if (ok)
            cfg.can_interface = ifname;
        else
            s.ctx().error(s.key("interface"), "'" + ifname +
                                                  "' is not a valid network interface name "
                                                  "(at most 15 characters, no '/', ':' or spaces)");
    }
    integer(s, "status_period_cycles", cfg.follower.status_period_cycles,
            range("FollowerConfig::status_period_cycles"));
    const Section ids(
        s.ctx(), s.get("ids"), s.key("ids"),
        {"sync", "cmd_a", "cmd_b", "drive_fb", "leader_a", "leader_b", "ctrl_status", "ctrl_diag", "operator_cmd"});
    proto::Ids& v = cfg.follower.ids;
    for (auto& [k, p] : std::vector<std::pair<std::string, std::uint32_t*>>{{"sync", &v.sync},
                                                                            {"cmd_a", &v.cmd_a},
                                                                            {"cmd_b", &v.cmd_b},
                                                                            {"leader_a", &v.leader_a},
                                                                            {"leader_b", &v.leader_b},
                                                                            {"ctrl_status", &v.ctrl_status},
                                                                            {"ctrl_diag", &v.ctrl_diag},
                                                                            {"operator_cmd", &v.operator_cmd}}) {
        const YAML::Node n = ids.get(k);
        if (n.IsDefined()) read_id(ids, ids.key(k), n, *p);
    }
    const YAML::Node fb = ids.get("drive_fb");
    if (fb.IsDefined()) {
        if (!fb.IsSequence() || fb.size() != proto::kDrives) {
            s.ctx().error(ids.key("drive_fb"),
                          "must be a list of 6 CAN ids (joints 1..6), got " +
                              (fb.IsSequence() ? "a list of " + std::to_string(fb.size()) : describe(fb)),
                          line_of(fb));
        } else {
            for (std::size_t i = 0; i < proto::kDrives; ++i) {
                const std::string ek = ids.key("drive_fb") + "[" + std::to_string(i) + "]";
                s.ctx().lines[ek] = line_of(fb[i]);
                read_id(ids, ek, fb[i], v.drive_fb[i]);
            }
        }
    }
}

void read_realtime(const Section& top, AppConfig& cfg) {
    const Section s(top.ctx(), top.get("realtime"), top.key("realtime"), {"priority", "cpu", "lock_memory"});
    integer(s, "priority", cfg.rt_priority, 1, 99);
    integer(s, "cpu", cfg.cpu, -1, 1023);
    boolean(s, "lock_memory", cfg.lock_memory);
}

void read_simulator(const Section& top, AppConfig::Simulator& sim) {
    const Section s(top.ctx(), top.get("simulator"), top.key("simulator"),
                    {"servo_tau_s", "leader_period_s", "leader_delay_s"});
    number(s, "servo_tau_s", sim.servo_tau_s, "s", in_range(0.0, 1.0, "s"));
    number(s, "leader_period_s", sim.leader_period_s, "s", above(0.0, 1.0, "s"));
    number(s, "leader_delay_s", sim.leader_delay_s, "s", in_range(0.0, 0.5, "s"));
}

}  // namespace camtrack::config::detail
