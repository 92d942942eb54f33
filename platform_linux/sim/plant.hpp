// Simulated drives: each integrates the commanded increments into a position
// reference (linearly over the cycle that follows, as an interpolating drive
// does) and the actual position follows that reference with a first-order
// servo lag of time constant tau.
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
        q_ = q0;
        rate_ = VecJ::Zero();
    }
    /// A new increment, spread over the next `cycle_s` seconds.
    void command(const VecJ& dq, double cycle_s) { rate_ = dq / cycle_s; }
    /// Stop integrating (no command arrived): the reference holds.
    void hold() { rate_ = VecJ::Zero(); }
    /// Advance the drives by dt seconds.
    void advance(double dt);
    const VecJ& actual() const { return q_; }
    const VecJ& reference() const { return ref_; }

private:
    DriveParams p_;
    VecJ ref_ = VecJ::Zero(), q_ = VecJ::Zero(), rate_ = VecJ::Zero();
};

}  // namespace camtrack::sim
