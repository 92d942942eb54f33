// camtrack-bench: the input classes.  Every class is generated from a fixed
// seed, so a class is the same list of inputs in every run (the instruction
// counts depend on that).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "camtrack/controller.hpp"

namespace camtrack::bench {

enum class InputClass : std::uint8_t {
    Random = 0,      ///< random state inside the soft limits, target 0.3-5 m away in any direction
    Projection = 1,  ///< target behind the camera: view error 180 - 10^U(-3,0) deg (> 179 deg)
    Singular = 2,    ///< stretched elbow, target at (within 1e-3 m of) p_s of Proposition 1
    Limits = 3,      ///< every joint inside its avoidance band, a third of them at the soft limit
    Saturated = 4,   ///< large view error, target 3-5 m away, moving at full speed: speed scaling active
    /// two to four joints at a soft limit at rest and a target that asks them to
    /// go on: the limiter clamps them, saturation in the null space re-solves
    /// (kFlagSaturated on every input)
    Saturating = 5,
};
constexpr int kClasses = 6;

const char* to_string(InputClass c);
bool parse_class(const std::string& name, InputClass& out);

/// The bench's robot models by name: "kr16" (kr16_spec()) and "kr16-tilted"
/// (the KR16 on a base tilted by 0.3 rad about (1, 2, 3) and a camera mount
/// rotated by 0.2 rad about (-1, 1, 0): fixed rotations, the step's
/// general-model code).  false for any other name.
bool model_spec(const std::string& name, RobotSpec& out);

/// `n` inputs of class `c` for controller `ctl` (KR16 model, default params).
/// Every target lies within the leader frame's range (|x|,|y|,|z| < 8 m).
std::vector<StepInput> make_inputs(const Controller& ctl, InputClass c, int n, std::uint64_t seed);

}  // namespace camtrack::bench
