// Leader motion from delayed, sampled positions (the paper's future work).
//
// A least-squares straight line through the last `window` samples (each at its
// measurement time, i.e. receive time minus the age the leader reports), then
// evaluated at the time the command will act.  This gives the velocity for the
// feedforward term P (eq. 19) and compensates the measurement delay by
// extrapolating the position over it.  Deterministic, fixed storage.
#pragma once

#include "camtrack/types.hpp"

namespace camtrack {

struct EstimatorParams {
    bool feedforward = true;  ///< false: the paper's variant (latest sample, P = 0)
    int window = 6;           ///< samples in the fit, 2 .. kMaxWindow
    double lead_s = 0.004;    ///< extrapolate this far beyond "now" (the command acts one cycle later)
};

class LeaderEstimator {
public:
    static constexpr int kMaxWindow = 16;

    /// Forget all samples.
    void reset() { n_ = 0; head_ = 0; }

    /// Set the window (clamped to 2 .. kMaxWindow) and forget all samples.
    void configure(const EstimatorParams& p);

    /// Add a sample measured at time t (s).  Returns false (and ignores it) if t
    /// is not later than the previous sample's or a value is not finite.
    bool push(double t, const Vec3& p);

    /// Position and velocity at time t.  With feedforward off: the latest
    /// sample and zero velocity.  Returns false if there is no sample.
    bool estimate(double t, Vec3& p, Vec3& v) const;

    /// Position predicted at t by the fit (used to check new samples for jumps).
    int count() const { return n_; }
    double last_time() const { return n_ ? t_[(head_ + kMaxWindow - 1) % kMaxWindow] : 0.0; }
    Vec3 last_position() const { return n_ ? p_[(head_ + kMaxWindow - 1) % kMaxWindow] : Vec3::Zero(); }

private:
    EstimatorParams params_{};
    double t_[kMaxWindow] = {};
    Vec3 p_[kMaxWindow];
    int n_ = 0;
    int head_ = 0;
};

}  // namespace camtrack
