// Simulated drives: each integrates the commanded increments into a position
// reference (linearly over the cycle that follows, as an interpolating drive
// does) and the actual position follows that reference with a first-order
// servo lag of time constant tau.  The reference moves by exactly the
// commanded increment, however long the cycle really was: it stops at the
// increment's end when the next command is late, and completes the rest at
// once when the next command comes early (the reference is always the sum of
// the increments received, as in an interpolated-position drive).
#pragma once

#include "camtrack/types.hpp"

namespace camtrack::sim {

struct DriveParams {
    double servo_tau_s = 0.006;  ///< first-order lag of the position loop, s
    double substep_s = 0.0005;   ///< integration step, s
};

class DrivePlant {
  public:
    explicit DrivePlant(const DriveParams& p = {}) : p_(p) {}
    void reset(const VecJ& q0) {
        ref_ = q0;
        goal_ = q0;
        q_ = q0;
        rate_ = VecJ::Zero();
    }
    /// A new increment, spread over the next `cycle_s` seconds (what is left of
    /// the previous one is completed first).
    void command(const VecJ& dq, double cycle_s) {
        ref_ = goal_;
        goal_ += dq;
        rate_ = dq / cycle_s;
    }
    /// Advance the drives by dt seconds.
    void advance(double dt);
    const VecJ& actual() const { return q_; }
    const VecJ& reference() const { return ref_; }

  private:
    DriveParams p_;
    VecJ ref_ = VecJ::Zero(), goal_ = VecJ::Zero(), q_ = VecJ::Zero(), rate_ = VecJ::Zero();
};

}  // namespace camtrack::sim
