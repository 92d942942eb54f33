#include "config/yaml_schema.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <locale>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "camtrack/param_ranges.hpp"

namespace camtrack::config::schema {

namespace {

constexpr double kPi = 3.14159265358979323846;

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

}  // namespace

std::string num(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

void Ctx::error(const std::string& key, const std::string& what, int line) {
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

std::vector<std::string> Ctx::sorted() const {
    std::vector<std::size_t> idx(errors.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return order[a] < order[b]; });
    std::vector<std::string> out;
    for (std::size_t i : idx) out.push_back(errors[i]);
    return out;
}

bool Ctx::is_bad(const std::string& key) const {
    for (const auto& b : bad)
        if (key == b || key.compare(0, b.size() + 1, b + ".") == 0 || key.compare(0, b.size() + 1, b + "[") == 0 ||
            b.compare(0, key.size() + 1, key + "[") == 0 || b.compare(0, key.size() + 1, key + ".") == 0)
            return true;
    return false;
}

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

Section::Section(Ctx& c, const YAML::Node& n, std::string path, std::vector<std::string> known)
    : c_(c), path_(std::move(path)) {
    if (!n.IsDefined() || n.IsNull()) return;  // absent: all defaults
    if (!n.IsMap()) {
        c_.error(path_.empty() ? std::string("(top level)") : path_, "must be a mapping of keys, got " + describe(n),
                 line_of(n));
        return;
    }
    for (auto it = n.begin(); it != n.end(); ++it) {
        const std::string k = it->first.IsScalar() ? it->first.Scalar() : std::string("<") + describe(it->first) + ">";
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
            c_.error(full, "duplicate key (first at line " + std::to_string(c_.lines[full]) + ")", line_of(it->first));
            continue;
        }
        values_.emplace(k, it->second);
        c_.lines[full] = line_of(it->second) ? line_of(it->second) : line_of(it->first);
    }
}

Rule in_range(double lo, double hi, const std::string& unit) {
    return {[lo, hi](double v) { return v >= lo && v <= hi; },
            "must be in [" + num(lo) + ", " + num(hi) + "]" + (unit.empty() ? "" : " " + unit)};
}
Rule above(double lo, double hi, const std::string& unit) {  // (lo, hi]
    return {[lo, hi](double v) { return v > lo && v <= hi; },
            "must be > " + num(lo) + " and <= " + num(hi) + (unit.empty() ? "" : " " + unit)};
}

Rule rule(const params::Range& r) {
    const std::string unit = r.unit[0] != '\0' ? std::string(" ") + r.unit : std::string();
    const std::string hi = r.hi_expr[0] != '\0' ? std::string(r.hi_expr) + " (at most " + num(r.hi) + ")" : num(r.hi);
    std::string text;
    if (!r.lo_open && !r.hi_open && r.hi_expr[0] == '\0')
        text = "[" + num(r.lo) + ", " + hi + "]";
    else
        text = std::string(r.lo_open ? "> " : ">= ") + num(r.lo) + " and " + (r.hi_open ? "< " : "<= ") + hi;
    if (r.zero_ok)
        text = "0 or " + (text[0] == '[' ? "in " + text : text);
    else if (text[0] == '[')
        text = "in " + text;
    const params::Range copy = r;
    return {[copy](double v) { return copy.contains(v); }, "must be " + text + unit};
}

const params::Range& range(const char* name) {
    const params::Range* r = params::find(name);
    if (r == nullptr) throw std::logic_error(std::string("no documented range for ") + name);
    return *r;
}

std::string refusal_text(const params::Refusal& r) {
    if (r.range == nullptr) return std::string();
    const params::Range& g = *r.range;
    const std::string index = r.index >= 0 ? "[" + std::to_string(r.index) + "]" : std::string();
    const std::string name = g.name;
    auto ends_with = [&](const char* tail) {
        const std::string t = tail;
        return name.size() > t.size() && name.compare(name.size() - t.size(), t.size(), t) == 0;
    };
    std::string what;
    if (g.key[0] != '\0') {
        const std::string unit = g.unit[0] != '\0' ? std::string(" ") + g.unit : std::string();
        what = std::string(g.key) + index + " = " + num(r.value) + unit;
    } else {
        // the field's own unit where its name says one, the range's otherwise
        double v = r.value;
        std::string unit = g.unit;
        if (unit == "s" && ends_with("_ms")) v *= 1e3, unit = "ms";
        if (unit == "s" && ends_with("_us")) v *= 1e6, unit = "us";
        what = name + index + " = " + num(v) + (unit.empty() ? std::string() : " " + unit);
    }
    const Rule in = rule(g);
    what += r.linked ? ", inside its range but refused with another value (" + in.text + ")"
                     : ", out of its range: " + in.text;
    if (g.key[0] != '\0') what += std::string(" (the firmware's ") + g.name + ")";
    return what;
}

std::string unit_hint(const std::string& unit, double v, const Rule& r) {
    if (unit == "s" && r.ok(v * 1e-3))
        return " (the unit is s: did you mean " + num(v * 1e-3) + ", i.e. " + num(v) + " ms?)";
    if (unit == "m" && r.ok(v * 1e-3))
        return " (the unit is m: did you mean " + num(v * 1e-3) + ", i.e. " + num(v) + " mm?)";
    if (unit == "rad" && r.ok(v * kPi / 180.0))
        return " (the unit is rad: did you mean " + num(v * kPi / 180.0) + ", i.e. " + num(v) + " deg?)";
    return std::string();
}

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

void integer(const Section& s, const std::string& k, int& out, long long lo, long long hi, const std::string& unit) {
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

void integer(const Section& s, const std::string& k, int& out, const params::Range& r) {
    integer(s, k, out, static_cast<long long>(r.lo) + (r.lo_open ? 1 : 0),
            static_cast<long long>(r.hi) - (r.hi_open ? 1 : 0), r.unit);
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
    // (count >= 0 here: it equals the list's size)
    const std::size_t size = static_cast<std::size_t>(count);
    std::vector<double> tmp(size);
    bool ok = true;
    for (std::size_t i = 0; i < size; ++i) {
        const std::string ek = key + "[" + std::to_string(i) + "]";
        const YAML::Node e = n[i];
        s.ctx().lines[ek] = line_of(e);
        if (!read_number(s.ctx(), ek, e, unit, tmp[i])) {
            ok = false;
        } else if (!r.ok(tmp[i])) {
            s.ctx().error(ek, r.text + ", got " + e.Scalar() + unit_hint(unit, tmp[i], r), line_of(e));
            ok = false;
        }
    }
    if (ok) std::copy(tmp.begin(), tmp.end(), out);
    return ok;
}

}  // namespace camtrack::config::schema
