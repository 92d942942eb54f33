// The firmware's control step against the KDL + dynamic Eigen + JacobiSVD peer
// (platform_linux/bench/peer_kdl.hpp) on every input class of camtrack-bench
// (platform_linux/bench/inputs.hpp), for the KR16 and for a model with fixed
// rotations (the step's general-model code).  This was camtrack-bench's
// built-in check; the bench now only measures.
//
// The law's qdot, relative to its largest component.  At the singular view
// point the law itself is ill-conditioned: there a perturbation of q by 1e-15
// rad (a few ulps) already moves qdot by up to 1e-7 relative, so no two
// implementations can agree to 1e-9.  The allowance there is the firmware's own
// rounding sensitivity: an input passes if |dqdot| <= 1e-9 |qdot| or
// |dqdot| <= 10 * sens, with sens = max_k |qdot(q +- 1e-15 e_k) - qdot(q)|.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "camtrack/controller.hpp"
#include "inputs.hpp"
#include "peer_kdl.hpp"

using namespace camtrack;
using namespace camtrack::bench;

namespace {

constexpr std::uint64_t kSeed = 1;  // camtrack-bench's default --seed
constexpr int kInputs = 1024;       // as the bench's check ran in ctest before (--inputs 1024): ~0.5 s per model

struct Agreement {
    double max_rel_diff = 0.0;  ///< max over the inputs of |dqdot| / |qdot|
    double worst_ratio = 0.0;   ///< max over the inputs of min(rel / 1e-9, diff / (10 sens)): must be <= 1
    int conditioned = 0;        ///< inputs above 1e-9 relative (judged by the conditioning allowance)
    int worst_input = -1;
    int inputs = 0;
};

/// `fw` stepped against `peer` on the inputs of class `c` (generated for `gen`).
Agreement compare(const Controller& fw, PeerKdl& peer, const Controller& gen, InputClass c) {
    const std::vector<StepInput> in = make_inputs(gen, c, kInputs, kSeed);
    Agreement a;
    a.inputs = static_cast<int>(in.size());
    StepOutput out, pert;
    Eigen::VectorXd pq(kJoints), pdq(kJoints);
    for (int i = 0; i < a.inputs; ++i) {
        const StepInput& si = in[static_cast<std::size_t>(i)];
        fw.step(si, out);
        peer.step(si, pq, pdq);
        const double scale = std::max(out.qdot.cwiseAbs().maxCoeff(), 1e-300);
        const double diff = (out.qdot - VecJ(pq)).cwiseAbs().maxCoeff();
        const double d = diff / scale;
        a.max_rel_diff = std::max(a.max_rel_diff, d);
        double ratio = d / 1e-9;
        if (ratio > 1.0) {
            ++a.conditioned;
            double sens = 0.0;
            for (int j = 0; j < kJoints; ++j) {
                for (double e : {1e-15, -1e-15}) {
                    StepInput sp = si;
                    sp.q[j] += e;
                    fw.step(sp, pert);
                    sens = std::max(sens, (pert.qdot - out.qdot).cwiseAbs().maxCoeff());
                }
            }
            ratio = std::min(ratio, diff / std::max(10.0 * sens, 1e-300));
        }
        if (!(ratio <= a.worst_ratio)) {
            a.worst_ratio = ratio;
            a.worst_input = i;
        }
    }
    return a;
}

void every_class_agrees(const std::string& model_name) {
    RobotSpec spec;
    REQUIRE(model_spec(model_name, spec));
    RobotModel model;
    REQUIRE(build_model(spec, model) == ModelError::Ok);
    Controller ctl;
    REQUIRE(ctl.configure(model, ControllerParams{}) == ParamError::Ok);
    PeerKdl peer(spec, ctl);
    std::printf("bench peer (%s): seed %llu, %d inputs per class\n", model_name.c_str(),
                static_cast<unsigned long long>(kSeed), kInputs);
    for (int k = 0; k < kClasses; ++k) {
        const InputClass c = static_cast<InputClass>(k);
        const Agreement a = compare(ctl, peer, ctl, c);
        std::printf(
            "  %-10s max rel diff %.3e, %d inputs above 1e-9 (conditioning allowance), worst %.3e of the "
            "allowance (input %d)\n",
            to_string(c), a.max_rel_diff, a.conditioned, a.worst_ratio, a.worst_input);
        INFO("model " << model_name << ", class " << to_string(c) << ", seed " << kSeed << ", worst input "
                      << a.worst_input << ", max relative qdot difference " << a.max_rel_diff);
        CHECK(a.inputs == kInputs);
        CHECK(a.worst_ratio <= 1.0);
    }
}

}  // namespace

TEST_CASE("the step equals the KDL + JacobiSVD peer on every input class (kr16)") { every_class_agrees("kr16"); }

TEST_CASE("the step equals the KDL + JacobiSVD peer on every input class (kr16-tilted)") {
    every_class_agrees("kr16-tilted");
}

// The comparison can fail: a firmware step with a gain 1e-6 larger than the
// peer's is caught on every class where the law is not saturated away
TEST_CASE("the peer comparison finds a step whose gain differs by 1e-6") {
    RobotSpec spec;
    REQUIRE(model_spec("kr16", spec));
    RobotModel model;
    REQUIRE(build_model(spec, model) == ModelError::Ok);
    Controller ref, off;
    ControllerParams p;
    REQUIRE(ref.configure(model, p) == ParamError::Ok);
    p.kp *= 1.0 + 1e-6;
    REQUIRE(off.configure(model, p) == ParamError::Ok);
    PeerKdl peer(spec, ref);
    std::printf("bench peer (kr16, kp x (1 + 1e-6)): seed %llu, %d inputs\n", static_cast<unsigned long long>(kSeed),
                kInputs);
    const Agreement a = compare(off, peer, ref, InputClass::Random);
    INFO("max relative qdot difference " << a.max_rel_diff);
    CHECK(a.worst_ratio > 1.0);
}
