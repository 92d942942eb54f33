#include "recorder.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace camtrack::sim {

Summary Recorder::summarize(double from_s, double to_s) const {
    Summary s;
    double sum2 = 0;
    double last_bad = -1;
    bool any = false;
    double first_t = 0;
    double last_t = 0;
    for (const Sample& x : samples_) {
        if (x.t < from_s || x.t > to_s) continue;
        if (!any) first_t = x.t;
        last_t = x.t;
        any = true;
        ++s.cycles;
        s.max_error_deg = std::max(s.max_error_deg, x.angle_error_deg);
        sum2 += x.angle_error_deg * x.angle_error_deg;
        if (!(x.angle_error_deg < s.settle_threshold_deg)) last_bad = x.t;
        for (int i = 0; i < kJoints; ++i)
            s.max_joint_speed_ratio = std::max(s.max_joint_speed_ratio, std::abs(x.qdot[i]) / v_max_[i]);
        s.final_error_deg = x.angle_error_deg;
    }
    if (s.cycles > 0) s.rms_error_deg = std::sqrt(sum2 / static_cast<double>(s.cycles));
    if (any) {
        if (last_bad < 0)
            s.settle_time_s = first_t;
        else if (last_t > last_bad && !(s.final_error_deg >= s.settle_threshold_deg)) {
            // the sample after the last bad one
            for (const Sample& x : samples_)
                if (x.t > last_bad && x.t <= to_s) {
                    s.settle_time_s = x.t;
                    break;
                }
        }
    }
    return s;
}

bool Recorder::write_csv(const std::string& path) const {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    std::fprintf(f, "t,angle_error_deg");
    for (int i = 1; i <= kJoints; ++i) std::fprintf(f, ",q%d", i);
    for (int i = 1; i <= kJoints; ++i) std::fprintf(f, ",qdot%d", i);
    std::fprintf(f, ",p_x,p_y,p_z,state,flags\n");
    for (const Sample& x : samples_) {
        std::fprintf(f, "%.4f,%.6f", x.t, x.angle_error_deg);
        for (int i = 0; i < kJoints; ++i) std::fprintf(f, ",%.7f", x.q[i]);
        for (int i = 0; i < kJoints; ++i) std::fprintf(f, ",%.6f", x.qdot[i]);
        std::fprintf(f, ",%.6f,%.6f,%.6f,%d,%u\n", x.p.x(), x.p.y(), x.p.z(), x.state, x.flags);
    }
    return std::fclose(f) == 0;
}

nlohmann::ordered_json json_number(double v) {
    if (!std::isfinite(v)) return nullptr;
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v);
    const double r = std::strtod(b, nullptr);
    // %.6g wrote integral values without a fraction ("8", "2000"): keep them integers
    if (std::abs(r) < 1e15 && r == std::trunc(r)) return static_cast<std::int64_t>(r);
    return r;
}

std::string summary_json(const Summary& s, const nlohmann::ordered_json& extra) {
    nlohmann::ordered_json j;
    j["max_error_deg"] = json_number(s.max_error_deg);
    j["rms_error_deg"] = json_number(s.rms_error_deg);
    j["settle_time_s"] = s.settle_time_s < 0 ? nlohmann::ordered_json(nullptr) : json_number(s.settle_time_s);
    j["settle_threshold_deg"] = json_number(s.settle_threshold_deg);
    j["final_error_deg"] = json_number(s.final_error_deg);
    j["max_joint_speed_ratio"] = json_number(s.max_joint_speed_ratio);
    j["cycles"] = s.cycles;
    for (const auto& kv : extra.items()) j[kv.key()] = kv.value();
    // a scenario or interface name that is not valid UTF-8: U+FFFD instead of an exception
    return j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
}

bool Recorder::write_json(const std::string& path, const Summary& s, const nlohmann::ordered_json& extra) {
    const std::string text = summary_json(s, extra);
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    return std::fclose(f) == 0 && ok;
}

}  // namespace camtrack::sim
