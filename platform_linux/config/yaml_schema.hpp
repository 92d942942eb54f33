// A strict reader for YAML configuration files (internal to camtrack_config).
//
// Generic: it knows keys, SI units, ranges and YAML nodes, nothing of what the
// keys mean.  Its rules: a mapping's keys are looked up once each, an unknown
// key is an error with a did-you-mean (or the list of the known keys), a
// duplicate key is an error; numbers are plain decimal scalars (no unit
// suffixes: "4 ms" is refused with a hint to write 0.004), integers refuse
// YAML 1.1's octal, booleans are true/false only.  Every problem is one
// message "key: what (file:line)" collected in a Ctx; a value is written only
// if it is valid, so an absent or bad key keeps the caller's default.
//
// yaml-cpp is visible here: include this header from camtrack_config's own
// sources only, never from a public header.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "camtrack/param_range.hpp"

namespace camtrack::config::schema {

/// A number as messages show it ("%.10g").
std::string num(double v);

/// Collects messages "key: what (file:line)".
struct Ctx {
    std::string source;  ///< the file, as messages name it
    std::vector<std::string> errors;
    std::vector<int> order;            ///< line of each message, for sorting
    std::set<std::string> bad;         ///< keys (and their parents' prefixes) with an error
    std::map<std::string, int> lines;  ///< key -> 1-based line where its value is

    /// One message about `key`, at `line` (0: the line recorded for `key`, if any).
    void error(const std::string& key, const std::string& what, int line = 0);
    /// The messages in file order (those without a line last), stable otherwise.
    std::vector<std::string> sorted() const;
    /// `key`, one of its parents or one of its children has an error.
    bool is_bad(const std::string& key) const;
    /// `key` itself has an error.
    bool has_error(const std::string& key) const { return bad.count(key) != 0; }
};

/// The 1-based line of a node, 0 if it has none.
int line_of(const YAML::Node& n);

/// A node as messages name it: "nothing (null)", "a list", "'abc'", ...
std::string describe(const YAML::Node& n);

/// A mapping in the file: its known keys, each looked up once.
class Section {
  public:
    /// Reports a node that is not a mapping, unknown keys (with a did-you-mean)
    /// and duplicate keys; records the line of each key's value in `c.lines`.
    /// An absent or null node is an empty section (all defaults).
    Section(Ctx& c, const YAML::Node& n, std::string path, std::vector<std::string> known);
    /// The value of `k`, or an undefined node if absent.
    YAML::Node get(const std::string& k) const {
        auto it = values_.find(k);
        return it == values_.end() ? YAML::Node(YAML::NodeType::Undefined) : it->second;
    }
    bool has(const std::string& k) const { return values_.count(k) != 0; }
    /// The full path of `k` ("a.b.k").
    std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }
    Ctx& ctx() const { return c_; }

  private:
    Ctx& c_;
    std::string path_;
    std::map<std::string, YAML::Node> values_;
};

/// What a number must satisfy, in words.
struct Rule {
    std::function<bool(double)> ok;
    std::string text;  ///< e.g. "must be in [0.0005, 0.1] s"
};

/// [lo, hi], in words "must be in [lo, hi] unit".
Rule in_range(double lo, double hi, const std::string& unit);
/// (lo, hi], in words "must be > lo and <= hi unit".
Rule above(double lo, double hi, const std::string& unit);

/// A parameter's documented range (camtrack/param_ranges.hpp), in words:
/// "must be in [lo, hi] unit", "must be > lo and <= hi unit", "must be 0 or in
/// [lo, hi] unit", with the expression of an upper bound set by another key
/// ("<= 0.5/cycle_s (at most 1000)").
Rule rule(const params::Range& r);
/// The documented range of the parameter named `name` (Range::name); throws
/// std::logic_error if there is none (a typo here, not in the file).
const params::Range& range(const char* name);

/// What a configure() refused, in one sentence for a message: the parameter
/// as the user gives it (its YAML key, with the joint or axis), its value in
/// that key's unit and the unit, and why: "bus.cia402.drive_heartbeat_s =
/// 0.0005 s, out of its range: must be in [0.001, 65.535] s (the firmware's
/// MasterConfig::drive_heartbeat_ms)".  A parameter without a key is named by
/// its C++ name and its value is given in that field's own unit where the name
/// says one (_ms, _us), so that a name and a value never disagree.  "" if
/// `r.range` is null.
std::string refusal_text(const params::Refusal& r);

/// A hint when the value `v` (given for a key in `unit`) looks like it was
/// given in a neighbouring unit (ms for s, mm for m, deg for rad); "" if not.
std::string unit_hint(const std::string& unit, double v, const Rule& r);

/// Read a number (an int is fine).  Reports type errors; false if absent or bad.
bool read_number(Ctx& c, const std::string& key, const YAML::Node& n, const std::string& unit, double& out);

/// Read and check a number; `out` changes only if it is valid.
void number(const Section& s, const std::string& k, double& out, const std::string& unit, const Rule& r);

/// Read an integer (decimal, or hex as 0x...; no leading zeros).  Reports type
/// errors; false if bad.
bool read_int(Ctx& c, const std::string& key, const YAML::Node& n, long long& out);

/// Read and check an integer in [lo, hi]; `out` changes only if it is valid.
void integer(const Section& s, const std::string& k, int& out, long long lo, long long hi,
             const std::string& unit = "");

/// Read and check an integer in its documented range.
void integer(const Section& s, const std::string& k, int& out, const params::Range& r);

/// true/false (True, TRUE, False, FALSE); `out` changes only if it is valid.
void boolean(const Section& s, const std::string& k, bool& out);

/// A string; null is accepted as "" only if `allow_empty`.  True if read.
bool string(const Section& s, const std::string& k, std::string& out, bool allow_empty);

/// A list of exactly `count` numbers, each checked by `r`; `out` changes only if all are valid.
bool number_list(const Section& s, const std::string& k, double* out, int count, const std::string& unit,
                 const Rule& r);

}  // namespace camtrack::config::schema
