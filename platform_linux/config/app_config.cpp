// The configuration's entry points: read the file, parse the YAML, then the
// sections (section_readers.hpp, on the schema layer yaml_schema.hpp) and the
// cross-key checks (cross_checks.hpp), and report the messages in file order.
#include "config/app_config.hpp"

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "config/cross_checks.hpp"
#include "config/section_readers.hpp"
#include "config/yaml_schema.hpp"

namespace camtrack::config {

namespace {

using schema::Ctx;
using schema::Section;

constexpr int kConfigVersion = 1;

bool load_impl(const YAML::Node& root, Ctx& c, const std::string& base_dir, AppConfig& out) {
    AppConfig cfg;
    const Section top(c, root, "",
                      {"version", "robot", "control", "estimator", "watchdog", "bus", "can", "realtime", "simulator"});
    if (top.has("version")) {
        int version = kConfigVersion;
        schema::integer(top, "version", version, kConfigVersion, kConfigVersion);
    }
    const bool accel_given = detail::read_robot(top, base_dir, cfg);
    detail::read_control(top, cfg.follower.control);
    detail::read_estimator(top, cfg.follower.estimator);
    detail::read_watchdog(top, cfg.follower.watchdog);
    detail::read_bus(top, cfg);
    select_profile(cfg, cfg.follower.profile);  // (the defaults, before can.ids is read)
    detail::read_can(top, cfg);
    cfg.follower.canopen.cycle_us = static_cast<std::uint32_t>(std::lround(cfg.follower.control.cycle_s * 1e6));
    detail::read_realtime(top, cfg);
    detail::read_simulator(top, cfg.simulator);
    detail::check_cross_keys(c, cfg, accel_given);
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
