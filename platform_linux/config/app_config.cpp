#include "config/app_config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <locale>
#include <map>
#include <set>
#include <sstream>
#include <cstring>

#include "camtrack/controller.hpp"
#include "camtrack/protocol.hpp"

namespace camtrack::config {

namespace {

constexpr int kConfigVersion = 1;
// The limits of camtrack's own drive protocol (docs/protocol.md, profile camtrack-v1), from its header:
// rad: what one CMD frame can carry
constexpr double kMaxIncrement =
    static_cast<double>(proto::kIncrementScale.raw_max) / proto::kIncrementScale.counts_per_unit;
static_assert(proto::kIncrementScale.raw_min == -proto::kIncrementScale.raw_max, "a symmetric increment range");
// rad: CMD increment resolution
constexpr double kQuantum = 1.0 / proto::kIncrementScale.counts_per_unit;
// rad: DRIVE_FB position range, from proto::kPositionScale
constexpr double kMaxPosition = kProtocolPositionMax;
static_assert(kProtocolPositionMin == -kProtocolPositionMax, "the checks below assume a symmetric position range");

std::string num(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

std::string hex(std::uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%03X", v);
    return b;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<std::size_t> d(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) d[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        std::size_t prev = d[0];
        d[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t cur = d[j];
            d[j] = std::min({d[j] + 1, d[j - 1] + 1, prev + (a[i - 1] == b[j - 1] ? 0u : 1u)});
            prev = cur;
        }
    }
    return d[b.size()];
}

/// Collects messages "key: what (file:line)".
struct Ctx {
    std::string source;
    std::vector<std::string> errors;
    std::vector<int> order;            ///< line of each message, for sorting
    std::set<std::string> bad;         ///< keys (and their parents' prefixes) with an error
    std::map<std::string, int> lines;  ///< key -> 1-based line where its value is

    void error(const std::string& key, const std::string& what, int line = 0) {
        if (line <= 0) {
            auto it = lines.find(key);
            if (it != lines.end()) line = it->second;
        }
        std::string m = key + ": " + what;
        if (line > 0)
            m += " (" + source + ":" + std::to_string(line) + ")";
        else if (!source.empty())
            m += " (" + source + ")";
        errors.push_back(m);
        order.push_back(line > 0 ? line : 1 << 30);
        bad.insert(key);
    }
    /// The messages in file order (those without a line last), stable otherwise.
    std::vector<std::string> sorted() const {
        std::vector<std::size_t> idx(errors.size());
        for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
        std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return order[a] < order[b]; });
        std::vector<std::string> out;
        for (std::size_t i : idx) out.push_back(errors[i]);
        return out;
    }
    bool is_bad(const std::string& key) const {
        for (const auto& b : bad)
            if (key == b || key.compare(0, b.size() + 1, b + ".") == 0 || key.compare(0, b.size() + 1, b + "[") == 0 ||
                b.compare(0, key.size() + 1, key + "[") == 0 || b.compare(0, key.size() + 1, key + ".") == 0)
                return true;
        return false;
    }
    bool has_error(const std::string& key) const { return bad.count(key) != 0; }
};

int line_of(const YAML::Node& n) {
    const YAML::Mark m = n.Mark();
    return m.line >= 0 ? m.line + 1 : 0;
}

std::string describe(const YAML::Node& n) {
    switch (n.Type()) {
        case YAML::NodeType::Null: return "nothing (null)";
        case YAML::NodeType::Sequence: return "a list";
        case YAML::NodeType::Map: return "a mapping";
        case YAML::NodeType::Scalar: return (n.Tag() == "?" ? "'" : "the quoted string '") + n.Scalar() + "'";
        default: return "an undefined value";
    }
}

/// A mapping in the file: its known keys, each looked up once.
class Section {
  public:
    Section(Ctx& c, const YAML::Node& n, std::string path, std::vector<std::string> known)
        : c_(c), path_(std::move(path)) {
        if (!n.IsDefined() || n.IsNull()) return;  // absent: all defaults
        if (!n.IsMap()) {
            c_.error(path_.empty() ? std::string("(top level)") : path_,
                     "must be a mapping of keys, got " + describe(n), line_of(n));
            return;
        }
        for (auto it = n.begin(); it != n.end(); ++it) {
            const std::string k =
                it->first.IsScalar() ? it->first.Scalar() : std::string("<") + describe(it->first) + ">";
            const std::string full = key(k);
            if (std::find(known.begin(), known.end(), k) == known.end()) {
                std::string msg = "unknown key";
                std::size_t best = 3;
                std::string sugg;
                for (const auto& kn : known) {
                    const std::size_t d = edit_distance(k, kn);
                    if (d < best) best = d, sugg = kn;
                }
                if (!sugg.empty())
                    msg += " (did you mean '" + sugg + "'?)";
                else {
                    msg += " (known here:";
                    for (const auto& kn : known) msg += " " + kn;
                    msg += ")";
                }
                c_.error(full, msg, line_of(it->first));
                continue;
            }
            if (values_.count(k)) {
                c_.error(full, "duplicate key (first at line " + std::to_string(c_.lines[full]) + ")",
                         line_of(it->first));
                continue;
            }
            values_.emplace(k, it->second);
            c_.lines[full] = line_of(it->second) ? line_of(it->second) : line_of(it->first);
        }
    }
    /// The value of `k`, or an undefined node if absent.
    YAML::Node get(const std::string& k) const {
        auto it = values_.find(k);
        return it == values_.end() ? YAML::Node(YAML::NodeType::Undefined) : it->second;
    }
    bool has(const std::string& k) const { return values_.count(k) != 0; }
    std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }
    Ctx& ctx() const { return c_; }

  private:
    Ctx& c_;
    std::string path_;
    std::map<std::string, YAML::Node> values_;
};

/// A number in the strict sense: plain scalar, decimal notation (int or float).
bool parse_number_text(const std::string& s, double& out) {
    if (s.empty()) return false;
    for (char ch : s)
        if (!(std::isdigit(static_cast<unsigned char>(ch)) || ch == '.' || ch == 'e' || ch == 'E' || ch == '+' ||
              ch == '-'))
            return false;
    std::istringstream in(s);
    in.imbue(std::locale::classic());
    double v = 0.0;
    in >> std::noskipws >> v;
    if (in.fail() || !in.eof()) return false;
    out = v;
    return true;
}

/// "4 ms", "10deg", ...: the number and the SI value the suffix stands for.
bool unit_suffix(const std::string& s, double& si, std::string& unit) {
    static const std::pair<const char*, double> units[] = {
        {"ms", 1e-3},         {"us", 1e-6}, {"s", 1.0},  {"mm", 1e-3}, {"cm", 1e-2},   {"m", 1.0},
        {"deg", kPi / 180.0}, {"rad", 1.0}, {"Hz", 1.0}, {"m/s", 1.0}, {"rad/s", 1.0}, {"rad/s^2", 1.0}};
    std::size_t i = 0;
    while (i < s.size() && (std::isdigit(static_cast<unsigned char>(s[i])) || s[i] == '.' || s[i] == '-' ||
                            s[i] == '+' || s[i] == 'e' || s[i] == 'E'))
        ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] == ' ') ++j;
    if (i == 0 || j == s.size()) return false;
    double v = 0.0;
    if (!parse_number_text(s.substr(0, i), v)) return false;
    const std::string u = s.substr(j);
    for (const auto& p : units)
        if (u == p.first) {
            si = v * p.second;
            unit = u;
            return true;
        }
    return false;
}

/// What a number must satisfy, in words.
struct Rule {
    std::function<bool(double)> ok;
    std::string text;  ///< e.g. "must be in [0.0005, 0.1] s"
};

Rule in_range(double lo, double hi, const std::string& unit) {
    return {[lo, hi](double v) { return v >= lo && v <= hi; },
            "must be in [" + num(lo) + ", " + num(hi) + "]" + (unit.empty() ? "" : " " + unit)};
}
Rule above(double lo, double hi, const std::string& unit) {  // (lo, hi]
    return {[lo, hi](double v) { return v > lo && v <= hi; },
            "must be > " + num(lo) + " and <= " + num(hi) + (unit.empty() ? "" : " " + unit)};
}

/// A hint when the value looks like it was given in a neighbouring unit.
std::string unit_hint(const std::string& unit, double v, const Rule& r) {
    if (unit == "s" && r.ok(v * 1e-3))
        return " (the unit is s: did you mean " + num(v * 1e-3) + ", i.e. " + num(v) + " ms?)";
    if (unit == "m" && r.ok(v * 1e-3))
        return " (the unit is m: did you mean " + num(v * 1e-3) + ", i.e. " + num(v) + " mm?)";
    if (unit == "rad" && r.ok(v * kPi / 180.0))
        return " (the unit is rad: did you mean " + num(v * kPi / 180.0) + ", i.e. " + num(v) + " deg?)";
    return std::string();
}

/// Read a number (an int is fine).  Reports type errors; false if absent or bad.
bool read_number(Ctx& c, const std::string& key, const YAML::Node& n, const std::string& unit, double& out) {
    const std::string unit_text = unit.empty() ? "" : " in " + unit;
    if (!n.IsScalar()) {
        c.error(key, "must be a number" + unit_text + ", got " + describe(n), line_of(n));
        return false;
    }
    double v = 0.0;
    const std::string& s = n.Scalar();
    if (n.Tag() != "?" || !parse_number_text(s, v)) {
        double si = 0.0;
        std::string u;
        std::string msg = "must be a number" + unit_text + ", got " + describe(n);
        if (unit_suffix(s, si, u)) msg += " (plain SI numbers only, no unit suffixes: write " + num(si) + ")";
        c.error(key, msg, line_of(n));
        return false;
    }
    if (!std::isfinite(v)) {
        c.error(key, "must be a finite number" + unit_text + ", got " + s, line_of(n));
        return false;
    }
    out = v;
    return true;
}

/// Read and check a number; `out` changes only if it is valid.
void number(const Section& s, const std::string& k, double& out, const std::string& unit, const Rule& r) {
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return;
    const std::string key = s.key(k);
    double v = 0.0;
    if (!read_number(s.ctx(), key, n, unit, v)) return;
    if (!r.ok(v)) {
        s.ctx().error(key, r.text + ", got " + n.Scalar() + unit_hint(unit, v, r), line_of(n));
        return;
    }
    out = v;
}

bool read_int(Ctx& c, const std::string& key, const YAML::Node& n, long long& out) {
    if (!n.IsScalar() || n.Tag() != "?") {
        c.error(key, "must be an integer, got " + describe(n), line_of(n));
        return false;
    }
    const std::string& s = n.Scalar();
    std::size_t i = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? 1 : 0;
    int base = 10;
    if (s.size() > i + 2 && s[i] == '0' && (s[i + 1] == 'x' || s[i + 1] == 'X')) {
        base = 16;
        i += 2;
    } else if (s.size() > i + 1 && s[i] == '0') {
        c.error(key,
                "ambiguous integer '" + s +
                    "' (a leading 0 means octal in YAML 1.1): write it in decimal "
                    "without leading zeros, or in hex as 0x...",
                line_of(n));
        return false;
    }
    bool ok = i < s.size();
    for (std::size_t k = i; k < s.size() && ok; ++k)
        ok = base == 16 ? std::isxdigit(static_cast<unsigned char>(s[k])) != 0
                        : std::isdigit(static_cast<unsigned char>(s[k])) != 0;
    if (!ok || s.size() - i > 12) {
        double d = 0.0;
        if (parse_number_text(s, d))
            c.error(key, "must be an integer, got " + s, line_of(n));
        else
            c.error(key, "must be an integer, got " + describe(n), line_of(n));
        return false;
    }
    long long v = std::stoll(s.substr(i), nullptr, base);
    if (s[0] == '-') v = -v;
    out = v;
    return true;
}

void integer(const Section& s, const std::string& k, int& out, long long lo, long long hi,
             const std::string& unit = "") {
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return;
    long long v = 0;
    if (!read_int(s.ctx(), s.key(k), n, v)) return;
    if (v < lo || v > hi) {
        s.ctx().error(s.key(k),
                      "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]" +
                          (unit.empty() ? "" : " " + unit) + ", got " + n.Scalar(),
                      line_of(n));
        return;
    }
    out = static_cast<int>(v);
}

void boolean(const Section& s, const std::string& k, bool& out) {
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return;
    if (n.IsScalar() && n.Tag() == "?") {
        const std::string& v = n.Scalar();
        if (v == "true" || v == "True" || v == "TRUE") return void(out = true);
        if (v == "false" || v == "False" || v == "FALSE") return void(out = false);
    }
    s.ctx().error(s.key(k), "must be true or false, got " + describe(n), line_of(n));
}

/// A string; null is accepted as "" only if `allow_empty`.
bool string(const Section& s, const std::string& k, std::string& out, bool allow_empty) {
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return false;
    if (allow_empty && n.IsNull()) {
        out.clear();
        return true;
    }
    if (!n.IsScalar() || (!allow_empty && n.Scalar().empty())) {
        s.ctx().error(s.key(k),
                      std::string("must be a ") + (allow_empty ? "" : "non-empty ") + "string, got " + describe(n),
                      line_of(n));
        return false;
    }
    out = n.Scalar();
    return true;
}

/// A list of exactly `count` numbers, each checked by `r`; `out` changes only if all are valid.
bool number_list(const Section& s, const std::string& k, double* out, int count, const std::string& unit,
                 const Rule& r) {
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return false;
    const std::string key = s.key(k);
    if (!n.IsSequence() || static_cast<int>(n.size()) != count) {
        s.ctx().error(key,
                      "must be a list of " + std::to_string(count) + " numbers" + (unit.empty() ? "" : " in " + unit) +
                          ", got " + (n.IsSequence() ? "a list of " + std::to_string(n.size()) : describe(n)),
                      line_of(n));
        return false;
    }
    double tmp[kJoints] = {};
    bool ok = true;
    for (int i = 0; i < count; ++i) {
        const std::string ek = key + "[" + std::to_string(i) + "]";
        const YAML::Node e = n[static_cast<std::size_t>(i)];
        s.ctx().lines[ek] = line_of(e);
        if (!read_number(s.ctx(), ek, e, unit, tmp[i])) {
            ok = false;
        } else if (!r.ok(tmp[i])) {
            s.ctx().error(ek, r.text + ", got " + e.Scalar() + unit_hint(unit, tmp[i], r), line_of(e));
            ok = false;
        }
    }
    if (ok)
        for (int i = 0; i < count; ++i) out[i] = tmp[i];
    return ok;
}

// ------------------------------------------------------------------ sections

struct RobotInput {
    bool have_camera_xyz = false, have_camera_rpy = false, have_accel = false;
    double camera_xyz[3] = {0, 0, 0.10};
    double camera_rpy[3] = {0, 0, 0};
    double accel[kJoints] = {};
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

void read_robot(const Section& r, const std::string& base_dir, AppConfig& cfg, RobotInput& in) {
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
        in.have_accel = number_list(r, "acceleration", in.accel, kJoints, "rad/s^2", above(0.0, 1000.0, "rad/s^2"));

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
}

void read_control(const Section& s, ControllerParams& p) {
    number(s, "cycle_s", p.cycle_s, "s", in_range(0.0005, 0.1, "s"));
    // the upper bound 0.5 / cycle_s is checked with the other cross-key rules
    number(s, "kp", p.kp, "1/s", {[](double) { return true; }, ""});
    number(s, "task_decel", p.task_decel, "rad/s^2", in_range(0.0, 1000.0, "rad/s^2"));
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
    if (number_list(s, "mobility", mob, kJoints, "", in_range(0.0, 1.0, ""))) {
        int free = 0;
        for (double m : mob) free += m > 0.0 ? 1 : 0;
        if (free < 2)
            s.ctx().error(s.key("mobility"), "at least 2 joints need a mobility > 0, got " + std::to_string(free));
        else
            for (int i = 0; i < kJoints; ++i) p.mobility[i] = mob[i];
    }
    number(s, "damping_sigma", p.damping_sigma, "", in_range(0.0, 1.0, ""));
    number(s, "damping_max", p.damping_max, "", in_range(0.0, 1.0, ""));
    number(s, "nullspace_gain", p.nullspace_gain, "rad/s", in_range(0.0, 10.0, "rad/s"));
    number(s, "limit_band", p.limit_band, "rad", above(0.0, kPi, "rad"));
    number(s, "limit_margin", p.limit_margin, "rad", in_range(0.0, 0.5, "rad"));
    number(s, "min_distance", p.geometry.min_distance, "m", above(0.0, 10.0, "m"));
}

void read_estimator(const Section& s, EstimatorParams& p) {
    boolean(s, "feedforward", p.feedforward);
    integer(s, "window", p.window, 2, LeaderEstimator::kMaxWindow, "samples");
    number(s, "lead_s", p.lead_s, "s", in_range(0.0, 0.5, "s"));
}

void read_watchdog(const Section& s, WatchdogParams& w) {
    integer(s, "leader_stale_cycles", w.leader_stale_cycles, 1, 10000, "cycles");
    number(s, "leader_max_speed_mps", w.leader_max_speed_mps, "m/s", above(0.0, 100.0, "m/s"));
    number(s, "leader_jump_margin_m", w.leader_jump_margin_m, "m", in_range(0.0, 1.0, "m"));
    number(s, "hold_predict_s", w.hold_predict_s, "s", in_range(0.0, 10.0, "s"));
    integer(s, "drive_timeout_cycles", w.drive_timeout_cycles, 1, 1000, "cycles");
    number(s, "following_error_rad", w.following_error_rad, "rad", above(0.0, 1.0, "rad"));
    number(s, "following_error_lag_s", w.following_error_lag_s, "s", in_range(0.0, 10.0, "s"));
    // upper bound: below control.cycle_s (cross-key)
    number(s, "deadline_budget_s", w.deadline_budget_s, "s", above(0.0, 0.1, "s"));
    integer(s, "overrun_fault_cycles", w.overrun_fault_cycles, 1, 10000, "cycles");
    integer(s, "recovery_cycles", w.recovery_cycles, 1, 1000000, "cycles");
    number(s, "leader_min_interval_s", w.leader_min_interval_s, "s", in_range(1e-6, 1.0, "s"));
    number(s, "leader_max_extrapolation_s", w.leader_max_extrapolation_s, "s", in_range(1e-3, 1.0, "s"));
    double lo[3] = {w.leader_workspace_min.x(), w.leader_workspace_min.y(), w.leader_workspace_min.z()};
    double hi[3] = {w.leader_workspace_max.x(), w.leader_workspace_max.y(), w.leader_workspace_max.z()};
    if (number_list(s, "leader_workspace_min_m", lo, 3, "m", in_range(-8.0, 8.0, "m")))
        w.leader_workspace_min = Vec3(lo[0], lo[1], lo[2]);
    if (number_list(s, "leader_workspace_max_m", hi, 3, "m", in_range(-8.0, 8.0, "m")))
        w.leader_workspace_max = Vec3(hi[0], hi[1], hi[2]);
    number(s, "drive_sync_timeout_cycles", w.drive_sync_timeout_cycles, "cycles", in_range(1.0, 100.0, "cycles"));
    number(s, "feedback_jump_margin_rad", w.feedback_jump_margin_rad, "rad", in_range(0.0, 1.0, "rad"));
    integer(s, "counter_max_step", w.counter_max_step, 1, 8, "");
    boolean(s, "auto_recovery", w.auto_recovery);
    integer(s, "ack_timeout_cycles", w.ack_timeout_cycles, 1, 100000, "cycles");
}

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

void read_id(const Section& s, const std::string& k, const YAML::Node& n, std::uint32_t& out) {
    long long v = 0;
    if (!read_int(s.ctx(), k, n, v)) return;
    if (v < 0 || v > 0x7FF) {
        s.ctx().error(k, "must be an 11-bit CAN id in [0, 0x7FF], got " + n.Scalar(), line_of(n));
        return;
    }
    out = static_cast<std::uint32_t>(v);
}

void read_can(const Section& s, AppConfig& cfg) {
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
    integer(s, "status_period_cycles", cfg.follower.status_period_cycles, 1, 10000, "cycles");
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

/// A time in seconds that a CANopen object holds in whole milliseconds (1 .. 65535 ms).
void millis(const Section& s, const std::string& k, std::uint16_t& out) {
    double v = out * 1e-3;
    const YAML::Node n = s.get(k);
    if (!n.IsDefined()) return;
    number(s, k, v, "s", in_range(0.001, 65.535, "s"));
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

void read_bus(const Section& s, AppConfig& cfg) {
    std::string profile;
    if (string(s, "profile", profile, false)) {
        if (profile == "camtrack-v1")
            cfg.follower.profile = BusProfile::CamtrackV1;
        else if (profile == "cia402")
            cfg.follower.profile = BusProfile::Cia402;
        else
            s.ctx().error(s.key("profile"), "must be camtrack-v1 or cia402, got '" + profile + "'");
    }
    const Section co(
        s.ctx(), s.get("cia402"), s.key("cia402"),
        {"master_node", "drive_heartbeat_s", "drive_lost_s", "master_heartbeat_s", "master_lost_s",
         "following_error_window_rad", "sdo_timeout_s", "sdo_retries", "boot_timeout_s", "enable_timeout_s", "drives"});
    canopen::MasterConfig& m = cfg.follower.canopen;
    int master = m.master_node, retries = m.sdo_retries;
    integer(co, "master_node", master, 1, 127);
    m.master_node = static_cast<std::uint8_t>(master);
    millis(co, "drive_heartbeat_s", m.drive_heartbeat_ms);
    millis(co, "drive_lost_s", m.drive_lost_ms);
    millis(co, "master_heartbeat_s", m.master_heartbeat_ms);
    millis(co, "master_lost_s", m.master_lost_ms);
    millis(co, "sdo_timeout_s", m.sdo_timeout_ms);
    millis(co, "boot_timeout_s", m.boot_timeout_ms);
    millis(co, "enable_timeout_s", m.enable_timeout_ms);
    integer(co, "sdo_retries", retries, 0, 10);
    m.sdo_retries = static_cast<std::uint8_t>(retries);
    number(co, "following_error_window_rad", m.following_error_window_rad, "rad", above(0.0, 6.283185307179586, "rad"));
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
        integer(d, "node", node, 1, 127);
        n.node = static_cast<std::uint8_t>(node);
        number(d, "counts_per_rev", n.scaling.counts_per_rev, "", above(0.0, 1e12, ""));
        number(d, "gear_ratio", n.scaling.gear_ratio, "", above(0.0, 1e6, ""));
        integer(d, "sign", sign, -1, 1);
        if (sign == 0 && !s.ctx().is_bad(d.key("sign"))) s.ctx().error(d.key("sign"), "must be 1 or -1, got 0");
        n.scaling.sign = sign;
        integer(d, "zero_offset", zero, -2147483647LL - 1, 2147483647LL, "counts");
        n.scaling.zero_offset = zero;
    }
}

void read_realtime(const Section& s, AppConfig& cfg) {
    integer(s, "priority", cfg.rt_priority, 1, 99);
    integer(s, "cpu", cfg.cpu, -1, 1023);
    boolean(s, "lock_memory", cfg.lock_memory);
}

void read_simulator(const Section& s, AppConfig::Simulator& sim) {
    number(s, "servo_tau_s", sim.servo_tau_s, "s", in_range(0.0, 1.0, "s"));
    number(s, "leader_period_s", sim.leader_period_s, "s", above(0.0, 1.0, "s"));
    number(s, "leader_delay_s", sim.leader_delay_s, "s", in_range(0.0, 0.5, "s"));
}

// ------------------------------------------------------------ cross-key checks

std::string joint_label(const AppConfig& cfg, int i) {
    return "joint " + std::to_string(i + 1) + " '" + cfg.joint_names[static_cast<std::size_t>(i)] + "'";
}

/// The key a joint property comes from.
std::string robot_key(const AppConfig& cfg) { return cfg.urdf.empty() ? "robot" : "robot.urdf"; }

void validate(Ctx& c, const AppConfig& cfg, bool accel_given) {
    const ControllerParams& p = cfg.follower.control;
    const RobotSpec& r = cfg.robot;
    const double T = p.cycle_s;
    const bool robot_ok = !c.is_bad("robot.urdf") && !c.is_bad("robot.base_link") && !c.is_bad("robot.tip_link");
    const bool cycle_ok = !c.is_bad("control.cycle_s");
    const std::string accel_key = accel_given ? "robot.acceleration" : robot_key(cfg);

    if (!cycle_ok && !c.is_bad("control.kp") && !(p.kp > 0.0))
        c.error("control.kp", "must be > 0 and <= 0.5/cycle_s 1/s, got " + num(p.kp));
    if (cycle_ok && !c.is_bad("control.kp") && !(p.kp > 0.0 && p.kp <= 0.5 / T))
        c.error("control.kp", "must be > 0 and <= 0.5/cycle_s = " + num(0.5 / T) + " 1/s, got " + num(p.kp));
    if (!c.is_bad("watchdog.deadline_budget_s") && cycle_ok &&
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
            default: break;  // a newer error: reported under "control"
        }
        if (!c.is_bad(key) && !c.has_error(accel_key))
            c.error(key, std::string("refused by Controller::configure: ") + to_string(pe));
        return;
    }
    Follower follower;
    const ConfigError fe = follower.configure(model, cfg.follower);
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
            default: break;  // Controller: checked above; Quantum: not configurable
        }
        std::string why = to_string(fe);
        if (fe == ConfigError::Canopen) why += std::string(": ") + canopen::to_string(follower.canopen_error());
        if (fe == ConfigError::IdCollision) {
            const IdCollision& k = follower.collision();
            std::string id_key = k.frame;  // LEADER_A -> can.ids.leader_a
            for (char& ch : id_key) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
            why += std::string(": ") + k.frame + " " + hex(k.id) + " is " + canopen::to_string(k.use) + " of node " +
                   std::to_string(k.node) + " (give can.ids." + id_key + " an id outside it)";
        }
        if (!c.is_bad(key)) c.error(key, std::string("refused by Follower::configure: ") + why);
    }
}

bool load_impl(const YAML::Node& root, Ctx& c, const std::string& base_dir, AppConfig& out) {
    AppConfig cfg;
    const Section top(c, root, "",
                      {"version", "robot", "control", "estimator", "watchdog", "bus", "can", "realtime", "simulator"});
    if (top.has("version")) {
        int version = kConfigVersion;
        integer(top, "version", version, kConfigVersion, kConfigVersion);
    }
    RobotInput rin;
    read_robot(Section(c, top.get("robot"), "robot",
                       {"urdf", "base_link", "tip_link", "camera", "acceleration", "position_limits"}),
               base_dir, cfg, rin);
    read_control(Section(c, top.get("control"), "control",
                         {"cycle_s", "kp", "task_decel", "task", "mobility", "damping_sigma", "damping_max",
                          "nullspace_gain", "limit_band", "limit_margin", "min_distance"}),
                 cfg.follower.control);
    read_estimator(Section(c, top.get("estimator"), "estimator", {"feedforward", "window", "lead_s"}),
                   cfg.follower.estimator);
    read_watchdog(
        Section(c, top.get("watchdog"), "watchdog",
                {"leader_stale_cycles", "leader_max_speed_mps", "leader_jump_margin_m", "hold_predict_s",
                 "drive_timeout_cycles", "following_error_rad", "following_error_lag_s", "deadline_budget_s",
                 "overrun_fault_cycles", "recovery_cycles", "leader_min_interval_s", "leader_max_extrapolation_s",
                 "leader_workspace_min_m", "leader_workspace_max_m", "drive_sync_timeout_cycles",
                 "feedback_jump_margin_rad", "counter_max_step", "auto_recovery", "ack_timeout_cycles"}),
        cfg.follower.watchdog);
    read_bus(Section(c, top.get("bus"), "bus", {"profile", "cia402"}), cfg);
    select_profile(cfg, cfg.follower.profile);  // (the defaults, before can.ids is read)
    const Section can(c, top.get("can"), "can", {"interface", "status_period_cycles", "ids"});
    cfg.ids_given = can.has("ids");
    read_can(can, cfg);
    cfg.follower.canopen.cycle_us = static_cast<std::uint32_t>(std::lround(cfg.follower.control.cycle_s * 1e6));
    read_realtime(Section(c, top.get("realtime"), "realtime", {"priority", "cpu", "lock_memory"}), cfg);
    read_simulator(Section(c, top.get("simulator"), "simulator", {"servo_tau_s", "leader_period_s", "leader_delay_s"}),
                   cfg.simulator);
    validate(c, cfg, rin.have_accel);
    if (!c.errors.empty()) return false;
    out = cfg;
    return true;
}

}  // namespace

void select_profile(AppConfig& cfg, BusProfile profile) {
    cfg.follower.profile = profile;
    if (!cfg.ids_given) cfg.follower.ids = profile == BusProfile::Cia402 ? cia402_default_ids() : proto::Ids{};
}

bool load_config_string(const std::string& yaml, const std::string& source_name, const std::string& base_dir,
                        AppConfig& out, std::vector<std::string>& errors) {
    Ctx c;
    c.source = source_name;
    YAML::Node root;
    try {
        root = YAML::Load(yaml);
    } catch (const YAML::Exception& e) {
        errors.push_back(source_name + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                         ": YAML syntax error: " + e.msg);
        return false;
    }
    bool ok = false;
    try {
        ok = load_impl(root, c, base_dir, out);
    } catch (const YAML::Exception& e) {  // not expected: every access is checked
        c.errors.push_back(source_name + ": internal error reading YAML: " + e.what());
        ok = false;
    }
    const std::vector<std::string> sorted = c.sorted();
    errors.insert(errors.end(), sorted.begin(), sorted.end());
    return ok && c.errors.empty();
}

bool load_config(const std::string& path, AppConfig& out, std::vector<std::string>& errors) {
    std::ifstream f(path, std::ios::binary);
    if (!f) {
        errors.push_back(path + ": cannot open configuration file: " + std::strerror(errno));
        return false;
    }
    std::ostringstream ss;
    ss << f.rdbuf();
    if (f.bad()) {
        errors.push_back(path + ": cannot read configuration file");
        return false;
    }
    const std::size_t slash = path.find_last_of('/');
    const std::string dir = slash == std::string::npos ? std::string() : (slash == 0 ? "/" : path.substr(0, slash));
    return load_config_string(ss.str(), path, dir, out, errors);
}

}  // namespace camtrack::config
