// The configuration's cross-key checks: rules that involve more than one key
// or a derived quantity (the drive protocol's increment and position ranges,
// the CAN ids' CRC), then the firmware's own configure() checks mapped back to
// keys.  They run after the section readers, on the values those accepted.
#include "config/cross_checks.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <utility>
#include <vector>

#include "camtrack/controller.hpp"
#include "camtrack/param_ranges.hpp"
#include "camtrack/protocol.hpp"

namespace camtrack::config::detail {

using namespace schema;

namespace {

// The limits of camtrack's own drive protocol (docs/protocol.md, profile camtrack), from its header:
// rad: what one CMD frame can carry
constexpr double kMaxIncrement =
    static_cast<double>(proto::kIncrementScale.raw_max) / proto::kIncrementScale.counts_per_unit;
static_assert(proto::kIncrementScale.raw_min == -proto::kIncrementScale.raw_max, "a symmetric increment range");
// rad: CMD increment resolution
constexpr double kQuantum = 1.0 / proto::kIncrementScale.counts_per_unit;
// rad: DRIVE_FB position range, from proto::kPositionScale
constexpr double kMaxPosition = kProtocolPositionMax;
static_assert(kProtocolPositionMin == -kProtocolPositionMax, "the checks below assume a symmetric position range");

/// A CAN id as messages show it (0x012).
std::string hex(std::uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%03X", v);
    return b;
}

/// can.ids' keys (below "can.ids.") and the ids they stand for, in protocol order.
std::vector<std::pair<std::string, std::uint32_t*>> id_refs(proto::Ids& ids) {
    std::vector<std::pair<std::string, std::uint32_t*>> v = {
        {"sync", &ids.sync}, {"cmd_a", &ids.cmd_a}, {"cmd_b", &ids.cmd_b}};
    for (std::size_t i = 0; i < proto::kDrives; ++i)
        v.push_back({"drive_fb[" + std::to_string(i) + "]", &ids.drive_fb[i]});
    v.push_back({"leader_a", &ids.leader_a});
    v.push_back({"leader_b", &ids.leader_b});
    v.push_back({"ctrl_status", &ids.ctrl_status});
    v.push_back({"ctrl_diag", &ids.ctrl_diag});
    v.push_back({"operator_cmd", &ids.operator_cmd});
    return v;
}

/// "joint 3 'A3'", as messages name a joint.
std::string joint_label(const AppConfig& cfg, int i) {
    return "joint " + std::to_string(i + 1) + " '" + cfg.joint_names[static_cast<std::size_t>(i)] + "'";
}

/// The key a joint property comes from.
std::string robot_key(const AppConfig& cfg) { return cfg.urdf.empty() ? "robot" : "robot.urdf"; }

}  // namespace

void check_cross_keys(Ctx& c, const AppConfig& cfg, bool accel_given) {
    const ControllerParams& p = cfg.follower.control;
    const RobotSpec& r = cfg.robot;
    const double T = p.cycle_s;
    const bool robot_ok = !c.is_bad("robot.urdf") && !c.is_bad("robot.base_link") && !c.is_bad("robot.tip_link");
    const bool cycle_ok = !c.is_bad("control.cycle_s");
    const std::string accel_key = accel_given ? "robot.acceleration" : robot_key(cfg);

    // kp's range (param_ranges.hpp) is (0, 0.5/cycle_s]: with cycle_s refused, its widest (0, 1000]
    if (!cycle_ok && !c.is_bad("control.kp") && !params::find("ControllerParams::kp")->contains(p.kp))
        c.error("control.kp", "must be > 0 and <= 0.5/cycle_s 1/s, got " + num(p.kp));
    if (cycle_ok && !c.is_bad("control.kp") && !(p.kp > 0.0 && p.kp <= 0.5 / T))
        c.error("control.kp", "must be > 0 and <= 0.5/cycle_s = " + num(0.5 / T) + " 1/s, got " + num(p.kp));
    const double budget = deadline_budget_s(cfg.follower);  // 0: the profile's default
    if (!c.is_bad("watchdog.deadline_budget_s") && cycle_ok && cfg.follower.watchdog.deadline_budget_s == 0.0 &&
        !(budget < T))
        c.error("watchdog.deadline_budget_s",
                std::string("0 (the default) is the ") + to_string(cfg.follower.profile) + " profile's " + num(budget) +
                    " s, which must be < control.cycle_s = " + num(T) + " s: give a budget below the cycle");
    if (!c.is_bad("watchdog.deadline_budget_s") && cycle_ok && cfg.follower.watchdog.deadline_budget_s != 0.0 &&
        !(cfg.follower.watchdog.deadline_budget_s > 0.0 && cfg.follower.watchdog.deadline_budget_s < T))
        c.error("watchdog.deadline_budget_s", "must be > 0 and < control.cycle_s = " + num(T) + " s, got " +
                                                  num(cfg.follower.watchdog.deadline_budget_s) +
                                                  unit_hint("s", cfg.follower.watchdog.deadline_budget_s,
                                                            {[T](double v) { return v > 0 && v < T; }, ""}));

    {
        const WatchdogParams& w = cfg.follower.watchdog;
        const char* axes = "xyz";
        for (int i = 0; i < 3; ++i)
            if (!c.is_bad("watchdog.leader_workspace_min_m") && !c.is_bad("watchdog.leader_workspace_max_m") &&
                !(w.leader_workspace_min[i] < w.leader_workspace_max[i])) {
                c.error("watchdog.leader_workspace_max_m",
                        std::string("must exceed watchdog.leader_workspace_min_m in ") + axes[i] + ": " +
                            num(w.leader_workspace_max[i]) + " m is not above " + num(w.leader_workspace_min[i]) +
                            " m");
                break;
            }
    }

    if (robot_ok) {
        // one message per key, listing every joint concerned
        std::string range, speed, accel, margin;
        double max_v = 0.0, need_a = 4.0 * kQuantum / (T * T);
        auto add = [](std::string& list, const std::string& item) { list += (list.empty() ? "" : "; ") + item; };
        for (int i = 0; i < kJoints; ++i) {
            const JointSpec& j = r.joints[i];
            if (std::abs(j.lower) > kMaxPosition || std::abs(j.upper) > kMaxPosition)
                add(range, joint_label(cfg, i) + " [" + num(j.lower) + ", " + num(j.upper) + "] rad");
            if (j.velocity * T > kMaxIncrement) {
                add(speed, joint_label(cfg, i) + " " + num(j.velocity) + " rad/s x " + num(T) +
                               " s = " + num(j.velocity * T) + " rad");
                max_v = std::max(max_v, j.velocity);
            }
            if (!(4.0 * kQuantum < j.acceleration * T * T))
                add(accel, joint_label(cfg, i) + " " + num(j.acceleration) + " rad/s^2");
            if (!((j.upper - p.limit_margin) - (j.lower + p.limit_margin) > 1e-3))
                add(margin, joint_label(cfg, i) + " [" + num(j.lower) + ", " + num(j.upper) + "] rad");
        }
        if (!range.empty())
            c.error(robot_key(cfg), "position limits outside the drive feedback range +-" + num(kMaxPosition) +
                                        " rad (docs/protocol.md, DRIVE_FB Position): " + range);
        if (cycle_ok && !speed.empty())
            c.error("control.cycle_s", "velocity limit x cycle_s exceeds the " + num(kMaxIncrement) +
                                           " rad a CMD frame can carry: " + speed +
                                           "; need cycle_s <= " + num(kMaxIncrement / max_v) + " s");
        if (cycle_ok && !c.is_bad("robot.acceleration") && !accel.empty())
            c.error(accel_key,
                    "acceleration limit x cycle_s^2 must exceed 4 x the 2e-6 rad increment quantum, i.e. "
                    "need > " +
                        num(need_a) + " rad/s^2 at cycle_s = " + num(T) + " s: " + accel);
        if (!c.is_bad("control.limit_margin") && !margin.empty())
            c.error("control.limit_margin",
                    "margin " + num(p.limit_margin) + " rad leaves no room between the soft limits of " + margin);
    }

    // CAN ids: 11-bit, distinct, distinguishable by the CRC's data ID
    {
        proto::Ids ids = cfg.follower.ids;
        const auto refs = id_refs(ids);
        for (std::size_t a = 0; a < refs.size(); ++a) {
            const std::string ka = "can.ids." + refs[a].first;
            if (c.is_bad(ka)) continue;
            const std::uint32_t ia = *refs[a].second;
            if (ia > 0x7FF) {
                c.error(ka, "must be an 11-bit CAN id in [0, 0x7FF], got " + hex(ia));
                continue;
            }
            for (std::size_t b = 0; b < a; ++b) {
                const std::string kb = "can.ids." + refs[b].first;
                if (c.is_bad(kb)) continue;
                const std::uint32_t ib = *refs[b].second;
                if (ib > 0x7FF) continue;
                // blame the id the file sets (the later one if it sets both)
                const bool swap = c.lines.count(kb) && !c.lines.count(ka);
                const std::string& blame = swap ? kb : ka;
                const std::string& other = swap ? ka : kb;
                const std::uint32_t iblame = swap ? ib : ia, iother = swap ? ia : ib;
                if (ia == ib) {
                    c.error(blame, "duplicate CAN id " + hex(ia) + ", also used by " + other);
                    break;
                }
                const std::uint8_t da[2] = {static_cast<std::uint8_t>(ia & 0xFF), static_cast<std::uint8_t>(ia >> 8)};
                const std::uint8_t db[2] = {static_cast<std::uint8_t>(ib & 0xFF), static_cast<std::uint8_t>(ib >> 8)};
                if (proto::crc8(da, 2) == proto::crc8(db, 2)) {
                    c.error(blame, "CAN id " + hex(iblame) + " has the same CRC-8 over its data ID as " + other + " (" +
                                       hex(iother) +
                                       "): a frame re-sent under the other id would pass the CRC; "
                                       "choose another id");
                    break;
                }
            }
        }
        bool any_bad = false;
        for (const auto& rf : refs) any_bad = any_bad || c.is_bad("can.ids." + rf.first);
        if (!any_bad && !proto::valid(cfg.follower.ids))
            c.error("can.ids", "refused by the protocol's own check (proto::valid)");
    }

    // the firmware's own checks, mapped to keys (reported unless already reported above)
    if (!robot_ok) return;
    RobotModel model;
    int bad = -1;
    const ModelError me = build_model(r, model, &bad);
    if (me != ModelError::Ok) {
        std::string key = robot_key(cfg);
        if (me == ModelError::BadAccelLimit) key = accel_key;
        if (me == ModelError::BadTransform && bad < 0) key = "robot.camera";
        if (!c.has_error(key))
            c.error(key, std::string("refused by build_model: ") + (bad >= 0 ? joint_label(cfg, bad) + ": " : "") +
                             to_string(me));
        return;
    }
    Controller ctl;
    const ParamError pe = ctl.configure(model, p);
    if (pe != ParamError::Ok) {
        const char* key = "control";
        switch (pe) {
            case ParamError::CycleOutOfRange: key = "control.cycle_s"; break;
            case ParamError::GainOutOfRange: key = "control.kp"; break;
            case ParamError::BadMobility: key = "control.mobility"; break;
            case ParamError::BadDamping: key = "control.damping_sigma"; break;
            case ParamError::BadNullspace: key = "control.limit_band"; break;
            case ParamError::BadMargin: key = "control.limit_margin"; break;
            case ParamError::BadQuantum: key = "control.cycle_s"; break;
            case ParamError::BadGeometry: key = "control.min_distance"; break;
            case ParamError::BadTaskDecel: key = "control.task_decel"; break;
            case ParamError::BadDistance: key = "control.distance_min"; break;
            default: break;  // a newer error: reported under "control"
        }
        // the parameter refused, where it has a key (the limits come from the URDF or the built-in model)
        const params::Refusal& why = ctl.refusal();
        std::string named = key;
        if (why.range != nullptr && why.range->key[0] != '\0') named = why.range->key;
        if (pe == ParamError::BadLimits)
            named = why.range != nullptr && why.range->key == std::string("robot.acceleration") ? accel_key
                                                                                                : robot_key(cfg);
        std::string what = to_string(pe);
        if (why.range != nullptr) what += " (" + schema::refusal_text(why) + ")";
        if (!c.is_bad(named) && !c.has_error(accel_key))
            c.error(named, std::string("refused by Controller::configure: ") + what);
        return;
    }
    DriveBuses buses;
    Follower follower;
    const ConfigError fe = follower.configure(model, cfg.follower, buses.of(cfg.follower.profile));
    if (fe != ConfigError::Ok) {
        const char* key = "follower";
        switch (fe) {
            case ConfigError::Ids: key = "can.ids"; break;
            case ConfigError::Watchdog: key = "watchdog"; break;
            case ConfigError::StatusPeriod: key = "can.status_period_cycles"; break;
            case ConfigError::IncrementRange: key = "control.cycle_s"; break;
            case ConfigError::Canopen: key = "bus.cia402"; break;
            case ConfigError::IdCollision: key = "can.ids"; break;
            case ConfigError::AutoRecovery: key = "watchdog.auto_recovery"; break;
            case ConfigError::Profile: key = "bus.profile"; break;
            case ConfigError::Estimator: key = "estimator"; break;
            default: break;  // Controller: checked above; Quantum: not configurable
        }
        // the parameter refused, where it has a key
        const params::Refusal& refused = follower.refusal();
        std::string named = key;
        if (refused.range != nullptr && refused.range->key[0] != '\0') named = refused.range->key;
        std::string why = to_string(fe);
        if (refused.range != nullptr) why += " (" + schema::refusal_text(refused) + ")";
        if (fe == ConfigError::Canopen) why += std::string(": ") + canopen::to_string(buses.cia402.canopen_error());
        if (fe == ConfigError::IdCollision) {
            const IdCollision& k = buses.cia402.collision();
            std::string id_key = k.frame;  // LEADER_A -> can.ids.leader_a
            for (char& ch : id_key) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
            why += std::string(": ") + k.frame + " " + hex(k.id) + " is " + canopen::to_string(k.use) + " of node " +
                   std::to_string(k.node) + " (give can.ids." + id_key + " an id outside it)";
        }
        if (!c.is_bad(named) && !c.is_bad(key)) c.error(named, std::string("refused by Follower::configure: ") + why);
    }
}

}  // namespace camtrack::config::detail
