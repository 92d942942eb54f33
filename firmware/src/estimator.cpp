#include "camtrack/estimator.hpp"

#include <cmath>

namespace camtrack {

void LeaderEstimator::configure(const EstimatorParams& p, const EstimatorBounds& b) {
    params_ = p;
    bounds_ = b;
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

void LeaderEstimator::fit(double t, Vec3& p, Vec3& v) const {
    const int m = n_ < params_.window ? n_ : params_.window;
    const double t0 = last_time();
    const Vec3 p0 = last_position();
    // extrapolation horizon: at most max_extrapolation_s beyond the newest sample
    double h = t - t0;
    bool frozen = false;
    if (!(h <= bounds_.max_extrapolation_s)) {
        h = bounds_.max_extrapolation_s;
        frozen = true;  // the estimate stands still beyond the horizon
    }
    if (m < 2) {
        p = p0;
        v = Vec3::Zero();
        return;
    }
    // least-squares line, times centred on the newest sample for conditioning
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
    const double vmax = bounds_.max_speed_mps;
    const double speed = v.norm();
    if (!(speed <= vmax)) v = std::isfinite(speed) ? Vec3(v * (vmax / speed)) : Vec3::Zero();
    p = pm + v * (h - tm);
    // within max_speed * h + margin of the newest sample, whatever the fit says
    const double r = vmax * (h > 0.0 ? h : 0.0) + bounds_.position_margin_m;
    const Vec3 d = p - p0;
    const double dn = d.norm();
    if (!(dn <= r)) p = std::isfinite(dn) ? Vec3(p0 + d * (r / dn)) : p0;
    if (frozen) v = Vec3::Zero();
}

bool LeaderEstimator::at(double t, Vec3& p, Vec3& v) const {
    if (n_ == 0) return false;
    if (!params_.feedforward) {
        p = last_position();
        v = Vec3::Zero();
        return true;
    }
    fit(t, p, v);
    return true;
}

Vec3 LeaderEstimator::predict(double t) const {
    if (n_ == 0) return Vec3::Zero();
    Vec3 p, v;
    fit(t, p, v);
    return p;
}

}  // namespace camtrack
