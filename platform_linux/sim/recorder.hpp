// Results of a closed-loop run: per-cycle samples, the CSV and the JSON summary
// (the same format from camtrack-simulate and camtrack-bus-sim).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "camtrack/types.hpp"

namespace camtrack::sim {

struct Sample {
    double t = 0;
    double angle_error_deg = 0;
    VecJ q = VecJ::Zero();     ///< actual joint position
    VecJ qdot = VecJ::Zero();  ///< commanded joint velocity (increment / cycle)
    Vec3 p = Vec3::Zero();     ///< true leader position
    int state = 1;             ///< follower state (1 = tracking in camtrack-simulate)
    std::uint32_t flags = 0;   ///< step flags
};

struct Summary {
    double max_error_deg = 0;
    double rms_error_deg = 0;
    double settle_time_s = -1;  ///< first time after which the error stays < settle_threshold_deg; -1: never
    double final_error_deg = 0;
    double max_joint_speed_ratio = 0;
    double settle_threshold_deg = 0.5;
    long cycles = 0;
};

class Recorder {
  public:
    explicit Recorder(VecJ v_max = VecJ::Ones()) : v_max_(std::move(v_max)) {}
    void add(const Sample& s) { samples_.push_back(s); }
    /// Storage for n samples, allocated and its pages touched now (not while the
    /// loop runs).
    void reserve(std::size_t n) {
        samples_.resize(samples_.size() + n);
        samples_.resize(samples_.size() - n);
    }
    std::size_t capacity() const { return samples_.capacity(); }
    const std::vector<Sample>& samples() const { return samples_; }
    /// Summary over samples with from_s <= t <= to_s.
    Summary summarize(double from_s = 0.0, double to_s = 1e300) const;
    /// Write DIR/NAME.csv; false (with errno set) on I/O error.
    bool write_csv(const std::string& path) const;
    /// Write DIR/NAME.json: summary_json(s, extra).  false (with errno set) on I/O error.
    static bool write_json(const std::string& path, const Summary& s, const nlohmann::ordered_json& extra);

  private:
    VecJ v_max_;
    std::vector<Sample> samples_;
};

/// The summary's JSON text (nlohmann-json): the Summary's fields, then the
/// key/values of the object `extra` in their order.  Built after the run only.
/// settle_time_s < 0 (never settled) is null.
std::string summary_json(const Summary& s, const nlohmann::ordered_json& extra);
/// A floating-point figure of the summary: 6 significant digits (as %.6g),
/// integral values as integers, NaN and infinity as null.
nlohmann::ordered_json json_number(double v);

}  // namespace camtrack::sim
