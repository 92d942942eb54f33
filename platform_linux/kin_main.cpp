// camtrack-kin: one state in, the controller's view of it out (JSON).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>

#include "camtrack/controller.hpp"
#include "cli_numbers.hpp"
#ifdef CAMTRACK_HAVE_CONFIG  // set by platform_linux/config/config.cmake
#include "config/app_config.hpp"
#include "config/urdf_loader.hpp"
#endif

using namespace camtrack;

namespace {

/// A matrix as a flat row-major array.  nlohmann-json writes each double in the
/// shortest form that reads back as the same double (as %.17g did, exactly),
/// and NaN or infinity as null.
template <typename M>
nlohmann::ordered_json jmat(const M& m) {
    nlohmann::ordered_json o = nlohmann::ordered_json::array();
    for (int r = 0; r < m.rows(); ++r)
        for (int c = 0; c < m.cols(); ++c) o.push_back(static_cast<double>(m(r, c)));
    return o;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-kin: forward kinematics, Jacobian, camera task and the controller's joint velocity for "
        "one state, as JSON in SI units (row-major matrices)"};
    app.set_version_flag("--version", std::string("camtrack-kin ") + CAMTRACK_VERSION);
    std::string qs, ts;
    app.add_option("--q", qs, "joint angles q1,...,q6 in rad")->required();
    app.add_option("--target", ts, "target point x,y,z in m (base frame)")->required();
#ifdef CAMTRACK_HAVE_CONFIG
    std::string urdf, base_link, tip_link, config_file;
    auto* o_urdf = app.add_option("--urdf", urdf,
                                  "robot from this URDF file instead of the built-in KR16-2 (needs --base and --tip); "
                                  "camera 0.10 m along the tip's z, acceleration limits 2 x velocity limits");
    auto* o_base = app.add_option("--base", base_link, "URDF link the chain starts at (with --urdf)");
    auto* o_tip = app.add_option("--tip", tip_link, "URDF link the chain ends at, the camera's flange (with --urdf)");
    auto* o_cfg = app.add_option("--config", config_file,
                                 "camtrack YAML configuration: its robot (built-in or robot.urdf, camera mount, "
                                 "acceleration limits) and its control parameters (nullspace_gain still 0)");
    o_urdf->needs(o_base)->needs(o_tip);
    o_base->needs(o_urdf);
    o_tip->needs(o_urdf);
    o_cfg->excludes(o_urdf)->excludes(o_base)->excludes(o_tip);
#endif
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return platform::exit_status(app, e);
    }

    double qa[6], ta[3];
    if (!platform::parse_decimal_list(qs, qa, 6)) {
        std::fprintf(stderr,
                     "camtrack-kin: --q needs 6 comma-separated plain decimal numbers (rad; no hex, inf or nan), "
                     "got '%s'\n",
                     qs.c_str());
        return 2;
    }
    if (!platform::parse_decimal_list(ts, ta, 3)) {
        std::fprintf(stderr,
                     "camtrack-kin: --target needs 3 comma-separated plain decimal numbers (m; no hex, inf or nan), "
                     "got '%s'\n",
                     ts.c_str());
        return 2;
    }
    RobotSpec spec = kr16_spec();
    ControllerParams p;
    std::string source = "built-in KR16-2";
#ifdef CAMTRACK_HAVE_CONFIG
    if (!config_file.empty()) {
        config::AppConfig cfg;
        std::vector<std::string> errors;
        if (!config::load_config(config_file, cfg, errors)) {
            for (const auto& e : errors) std::fprintf(stderr, "camtrack-kin: %s\n", e.c_str());
            return 2;
        }
        for (const std::string& n : cfg.notes) std::fprintf(stderr, "camtrack-kin: note: %s\n", n.c_str());
        spec = cfg.robot;
        p = cfg.follower.control;
        source = config_file;
    } else if (!urdf.empty()) {
        std::string error;
        config::JointNames names;
        config::JointRanges ranges;
        if (!config::load_urdf(urdf, base_link, tip_link, spec, error, &names, &ranges)) {
            std::stringstream lines(error);
            std::string l;
            while (std::getline(lines, l)) std::fprintf(stderr, "camtrack-kin: %s\n", l.c_str());
            return 2;
        }
        source = urdf;
        for (int i = 0; i < 6; ++i)
            if (ranges[static_cast<std::size_t>(i)].continuous)
                std::fprintf(stderr, "camtrack-kin: note: %s: %s\n", urdf.c_str(),
                             config::range_note(i, names[static_cast<std::size_t>(i)], spec.joints[i],
                                                ranges[static_cast<std::size_t>(i)])
                                 .c_str());
    }
#endif
    p.nullspace_gain = 0.0;
    RobotModel m;
    int bad_joint = -1;
    const ModelError me = build_model(spec, m, &bad_joint);
    if (me != ModelError::Ok) {
        std::fprintf(stderr, "camtrack-kin: %s: robot refused (joint %d): %s\n", source.c_str(), bad_joint + 1,
                     to_string(me));
        return 2;
    }
    Controller c;
    const ParamError pe = c.configure(m, p);
    if (pe != ParamError::Ok) {
        std::fprintf(stderr, "camtrack-kin: %s: the controller refuses this robot with these parameters: %s\n",
                     source.c_str(), to_string(pe));
        return 2;
    }
    // the joint range of whichever robot was loaded (built-in, --urdf, --config)
    for (int i = 0; i < 6; ++i) {
        if (!(qa[i] >= m.limits.q_min[i] && qa[i] <= m.limits.q_max[i])) {
            std::fprintf(stderr, "camtrack-kin: --q joint %d = %.17g rad is outside its range [%.17g, %.17g] (%s)\n",
                         i + 1, qa[i], m.limits.q_min[i], m.limits.q_max[i], source.c_str());
            return 2;
        }
    }
    if (!(std::abs(ta[0]) <= 1e3 && std::abs(ta[1]) <= 1e3 && std::abs(ta[2]) <= 1e3)) {
        std::fprintf(stderr, "camtrack-kin: --target must be within 1000 m of the base in each axis, got '%s'\n",
                     ts.c_str());
        return 2;
    }
    VecJ q;
    for (int i = 0; i < 6; ++i) q[i] = qa[i];
    Target t;
    t.p = Vec3(ta[0], ta[1], ta[2]);
    Kinematics k;
    forward_kinematics(m, q, k);
    const Eigen::Matrix<double, 4, 4> T = camera_transform(m, q);
    TaskEval e;
    evaluate_task(TaskKind::StereographicUnscaled, k, t, p.geometry, e);
    TaskEval es;
    evaluate_task(TaskKind::Stereographic, k, t, p.geometry, es);
    StepInput in;
    in.q = q;
    in.target = t;
    StepOutput so;
    c.step(in, so);
    nlohmann::ordered_json j;
    j["T"] = jmat(T);
    j["J"] = jmat(jacobian(k));
    j["y"] = jmat(es.y.transpose());
    j["psi"] = e.defined ? jmat(e.psi.transpose()) : nlohmann::ordered_json(nullptr);
    j["Jt"] = e.defined ? jmat(e.Jt) : nlohmann::ordered_json(nullptr);
    j["psi_scaled"] = jmat(es.psi.transpose());
    j["Jt_scaled"] = jmat(es.Jt);
    j["view_error_rad"] = view_error(k, t);  // null if not finite
    j["qdot"] = jmat(so.qdot.transpose());
    j["flags"] = static_cast<unsigned>(so.flags);
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
}
