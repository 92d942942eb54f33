#include "config/program.hpp"

#include <cstdio>

#include "config/yaml_schema.hpp"

namespace camtrack::platform {

bool load_config(const char* program, const std::string& path, const std::string& profile, config::AppConfig& cfg) {
    if (!path.empty()) {
        std::vector<std::string> errors;
        if (!config::load_config(path, cfg, errors)) {
            for (const std::string& e : errors) std::fprintf(stderr, "%s: %s\n", program, e.c_str());
            return false;
        }
        for (const std::string& n : cfg.notes) std::fprintf(stderr, "%s: note: %s\n", program, n.c_str());
    }
    if (profile == "camtrack-v1")
        std::fprintf(stderr, "%s: note: --profile camtrack-v1 is the old name of camtrack: say camtrack\n", program);
    if (!profile.empty()) config::select_profile(cfg, profile == "cia402" ? BusProfile::Cia402 : BusProfile::Camtrack);
    return true;
}

bool build_model(const char* program, const config::AppConfig& cfg, RobotModel& model) {
    int bad = -1;
    const ModelError me = camtrack::build_model(cfg.robot, model, &bad);
    if (me == ModelError::Ok) return true;
    std::fprintf(stderr, "%s: robot model refused (joint %d): %s\n", program, bad + 1, to_string(me));
    return false;
}

bool configure_follower(const char* program, Follower& f, const RobotModel& model, const FollowerConfig& c,
                        DriveBuses& buses) {
    const ConfigError ce = f.configure(model, c, buses.of(c.profile));
    if (ce == ConfigError::Ok) return true;
    std::string why;
    if (ce == ConfigError::Controller) why = std::string(": ") + to_string(f.controller_error());
    if (ce == ConfigError::Canopen) why = std::string(": ") + canopen::to_string(buses.cia402.canopen_error());
    if (ce == ConfigError::IdCollision) {
        const IdCollision& k = buses.cia402.collision();
        char b[160];
        std::snprintf(b, sizeof b, ": %s 0x%03X is %s of node %u", k.frame, k.id, canopen::to_string(k.use),
                      static_cast<unsigned>(k.node));
        why = b;
    }
    const params::Refusal& r = f.refusal();  // the parameter, where a range or a rule refused one
    if (r.range != nullptr) why += " (" + config::schema::refusal_text(r) + ")";
    std::fprintf(stderr, "%s: configuration refused: %s%s\n", program, to_string(ce), why.c_str());
    return false;
}

}  // namespace camtrack::platform
