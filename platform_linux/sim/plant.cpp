#include "plant.hpp"

#include <algorithm>
#include <cmath>

namespace camtrack::sim {

void DrivePlant::advance(double dt) {
    const int n = std::max(1, static_cast<int>(std::ceil(dt / p_.substep_s - 1e-9)));
    const double h = dt / n;
    const double alpha = 1.0 - std::exp(-h / p_.servo_tau_s);
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < kJoints; ++j) {  // toward goal_, never past it
            const double r = ref_[j] + rate_[j] * h;
            ref_[j] = rate_[j] > 0 ? std::min(r, goal_[j]) : rate_[j] < 0 ? std::max(r, goal_[j]) : ref_[j];
        }
        q_ += alpha * (ref_ - q_);
    }
}

}  // namespace camtrack::sim
