#include "recorder.hpp"

#include <cmath>
#include <cstdio>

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
        if (last_bad < 0) s.settle_time_s = first_t;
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

std::string json_number(double v) {
    if (!std::isfinite(v)) return "null";
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v);
    return b;
}

std::string json_string(const std::string& s) {
    std::string o = "\"";
    for (char c : s) {
        const auto u = static_cast<unsigned char>(c);
        if (c == '"' || c == '\\') {
            o += '\\';
            o += c;
        } else if (c == '\n') {
            o += "\\n";
        } else if (u < 0x20) {  // other control characters: \u00XX (RFC 8259)
            char b[8];
            std::snprintf(b, sizeof b, "\\u%04x", u);
            o += b;
        } else {
            o += c;
        }
    }
    return o + "\"";
}

bool Recorder::write_json(const std::string& path, const Summary& s,
                          const std::vector<std::pair<std::string, std::string>>& extra) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return false;
    std::fprintf(f, "{\n");
    std::fprintf(f, "  \"max_error_deg\": %s,\n", json_number(s.max_error_deg).c_str());
    std::fprintf(f, "  \"rms_error_deg\": %s,\n", json_number(s.rms_error_deg).c_str());
    std::fprintf(f, "  \"settle_time_s\": %s,\n", s.settle_time_s < 0 ? "null" : json_number(s.settle_time_s).c_str());
    std::fprintf(f, "  \"settle_threshold_deg\": %s,\n", json_number(s.settle_threshold_deg).c_str());
    std::fprintf(f, "  \"final_error_deg\": %s,\n", json_number(s.final_error_deg).c_str());
    std::fprintf(f, "  \"max_joint_speed_ratio\": %s,\n", json_number(s.max_joint_speed_ratio).c_str());
    std::fprintf(f, "  \"cycles\": %ld", s.cycles);
    for (const auto& kv : extra) std::fprintf(f, ",\n  %s: %s", json_string(kv.first).c_str(), kv.second.c_str());
    std::fprintf(f, "\n}\n");
    return std::fclose(f) == 0;
}

}  // namespace camtrack::sim
