#include "plant.hpp"

#include <cmath>

namespace camtrack::sim {

void DrivePlant::advance(double dt) {
    const int n = std::max(1, static_cast<int>(std::ceil(dt / p_.substep_s - 1e-9)));
    const double h = dt / n;
    const double alpha = 1.0 - std::exp(-h / p_.servo_tau_s);
    for (int i = 0; i < n; ++i) {
        ref_ += rate_ * h;
        q_ += alpha * (ref_ - q_);
    }
}

}  // namespace camtrack::sim
