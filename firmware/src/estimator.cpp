#include "camtrack/estimator.hpp"

#include <cmath>

namespace camtrack {

void LeaderEstimator::configure(const EstimatorParams& p) {
    params_ = p;
    if (params_.window < 2) params_.window = 2;
    if (params_.window > kMaxWindow) params_.window = kMaxWindow;
    reset();
}

bool LeaderEstimator::push(double t, const Vec3& p) {
    if (!std::isfinite(t) || !p.allFinite()) return false;
    if (n_ > 0 && !(t > last_time())) return false;
    t_[head_] = t;
    p_[head_] = p;
    head_ = (head_ + 1) % kMaxWindow;
    if (n_ < kMaxWindow) ++n_;
    return true;
}

bool LeaderEstimator::estimate(double t, Vec3& p, Vec3& v) const {
    if (n_ == 0) return false;
    const int m = n_ < params_.window ? n_ : params_.window;
    if (!params_.feedforward || m < 2) {
        p = last_position();
        v = Vec3::Zero();
        return true;
    }
    // centre the times on the newest sample for conditioning
    const double t0 = last_time();
    double st = 0.0;
    Vec3 sp = Vec3::Zero();
    for (int j = 0; j < m; ++j) {
        const int idx = (head_ + kMaxWindow - 1 - j) % kMaxWindow;
        st += t_[idx] - t0;
        sp += p_[idx];
    }
    const double tm = st / m;
    const Vec3 pm = sp / m;
    double stt = 0.0;
    Vec3 stp = Vec3::Zero();
    for (int j = 0; j < m; ++j) {
        const int idx = (head_ + kMaxWindow - 1 - j) % kMaxWindow;
        const double dt = t_[idx] - t0 - tm;
        stt += dt * dt;
        stp += dt * (p_[idx] - pm);
    }
    v = stt > 0.0 ? Vec3(stp / stt) : Vec3::Zero();
    p = pm + v * (t + params_.lead_s - t0 - tm);
    return true;
}

}  // namespace camtrack
