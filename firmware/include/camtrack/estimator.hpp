// Leader motion from delayed, sampled positions (the paper's future work).
//
// A least-squares straight line through the last `window` samples (each at its
// measurement time, i.e. receive time minus the age the leader reports), then
// evaluated the feedforward's lead (EstimatorParams::lead_s) beyond now.  This
// gives the velocity for the feedforward term P (eq. 19) and compensates the
// measurement delay by extrapolating the position over it.  Deterministic,
// fixed storage.
//
// Whatever the samples say, the estimate stays plausible (issue 11.1):
//   - its speed never exceeds max_speed_mps (the fit's velocity is scaled down);
//   - it is extrapolated at most max_extrapolation_s beyond the newest sample
//     (beyond that it stands still, velocity zero);
//   - its position lies within max_speed_mps * h + position_margin_m of the
//     newest sample, h the extrapolation (at most max_extrapolation_s).
// The caller (Follower) rejects samples whose measurement times do not advance
// by a minimum and samples too far from predict(); see follower.hpp.
#pragma once

#include "camtrack/types.hpp"

namespace camtrack {

struct EstimatorParams {
    bool feedforward = true;  ///< false: the paper's variant (latest sample, P = 0)
    int window = 6;           ///< samples in the fit, 2 .. kMaxWindow
    /// The feedforward's lead, s: how far ahead of the leader the commanded
    /// camera looks.  The command of the cycle at time t is reached at t + T (the
    /// drives interpolate it over the next cycle) and the step carries the
    /// estimate over that cycle with P T, so the estimate is taken at t + lead_s
    /// and the commanded position reached at any time t' looks at the leader's
    /// position at t' + lead_s.  The drives' position loop lags its reference by
    /// its servo lag tau (a first-order lag delays a ramp by tau), so the camera
    /// itself looks at the leader's position at t' + lead_s - tau: lead_s = tau
    /// and it neither leads nor lags.  Default: the simulated drives' 6 ms
    /// (sim::DriveParams::servo_tau_s; docs/lead.md).  0: the commanded camera
    /// looks at the leader now.
    double lead_s = 0.006;
};

/// The plausibility bounds of the estimate (the Follower sets them from its watchdog).
struct EstimatorBounds {
    double max_speed_mps = 2.0;        ///< > 0
    double max_extrapolation_s = 0.1;  ///< > 0
    double position_margin_m = 0.01;   ///< >= 0
};

class LeaderEstimator {
  public:
    static constexpr int kMaxWindow = 16;

    /// Forget all samples.
    void reset() {
        n_ = 0;
        head_ = 0;
    }

    /// Set the window (clamped to 2 .. kMaxWindow) and the bounds, and forget all samples.
    void configure(const EstimatorParams& p, const EstimatorBounds& b = {});

    /// Add a sample measured at time t (s).  Returns false (and ignores it) if t
    /// is not later than the previous sample's or a value is not finite.
    bool push(double t, const Vec3& p);

    /// Position and velocity at time t + lead_s (the feedforward's lead, above),
    /// within the bounds above.  With feedforward off: the latest sample and
    /// zero velocity.  Returns false if there is no sample.
    bool estimate(double t, Vec3& p, Vec3& v) const { return at(t + params_.lead_s, p, v); }

    /// Position predicted at t (no lead) by the bounded fit, with feedforward on
    /// or off: what a new sample measured at t is checked against for jumps.
    /// The newest sample if there is only one; Zero if there is none.
    Vec3 predict(double t) const;

    int count() const { return n_; }
    double last_time() const { return n_ ? t_[(head_ + kMaxWindow - 1) % kMaxWindow] : 0.0; }
    Vec3 last_position() const { return n_ ? p_[(head_ + kMaxWindow - 1) % kMaxWindow] : Vec3::Zero(); }

  private:
    bool at(double t, Vec3& p, Vec3& v) const;
    /// The bounded line fit evaluated at t (velocity zero beyond the horizon).
    void fit(double t, Vec3& p, Vec3& v) const;

    EstimatorParams params_{};
    EstimatorBounds bounds_{};
    double t_[kMaxWindow] = {};
    Vec3 p_[kMaxWindow];
    int n_ = 0;
    int head_ = 0;
};

}  // namespace camtrack
