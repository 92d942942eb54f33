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
#include "config/program.hpp"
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

struct Options {
    std::string q, target;
    std::string urdf, base_link, tip_link, config_file;  // (with the configuration library only)
};

/// The command line; false with the exit status in `status` (--help, --version, a usage error).
bool parse(int argc, char** argv, Options& o, int& status) {
    CLI::App app{
        "camtrack-kin: forward kinematics, Jacobian, camera task and the controller's joint velocity for "
        "one state, as JSON in SI units (row-major matrices)"};
    app.set_version_flag("--version", std::string("camtrack-kin ") + CAMTRACK_VERSION);
    app.add_option("--q", o.q, "joint angles q1,...,q6 in rad")->required();
    app.add_option("--target", o.target, "target point x,y,z in m (base frame)")->required();
#ifdef CAMTRACK_HAVE_CONFIG
    auto* o_urdf = app.add_option("--urdf", o.urdf,
                                  "robot from this URDF file instead of the built-in KR16-2 (needs --base and --tip); "
                                  "camera 0.10 m along the tip's z, acceleration limits 2 x velocity limits");
    auto* o_base = app.add_option("--base", o.base_link, "URDF link the chain starts at (with --urdf)");
    auto* o_tip = app.add_option("--tip", o.tip_link, "URDF link the chain ends at, the camera's flange (with --urdf)");
    auto* o_cfg = app.add_option("--config", o.config_file,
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
        status = platform::exit_status(app, e);
        return false;
    }
    return true;
}

/// The robot and the control parameters: --config's, --urdf's (with the
/// built-in parameters) or the built-in KR16-2's, and where they came from in
/// `source`; false after printing why.
bool load_robot(const Options& o, RobotSpec& spec, ControllerParams& p, std::string& source) {
    spec = kr16_spec();
    source = "built-in KR16-2";
#ifdef CAMTRACK_HAVE_CONFIG
    if (!o.config_file.empty()) {
        config::AppConfig cfg;
        if (!platform::load_config("camtrack-kin", o.config_file, "", cfg)) return false;
        spec = cfg.robot;
        p = cfg.follower.control;
        source = o.config_file;
    } else if (!o.urdf.empty()) {
        std::string error;
        config::JointNames names;
        config::JointRanges ranges;
        if (!config::load_urdf(o.urdf, o.base_link, o.tip_link, spec, error, &names, &ranges)) {
            std::stringstream lines(error);
            std::string l;
            while (std::getline(lines, l)) std::fprintf(stderr, "camtrack-kin: %s\n", l.c_str());
            return false;
        }
        source = o.urdf;
        for (int i = 0; i < 6; ++i)
            if (ranges[static_cast<std::size_t>(i)].continuous)
                std::fprintf(stderr, "camtrack-kin: note: %s: %s\n", o.urdf.c_str(),
                             config::range_note(i, names[static_cast<std::size_t>(i)], spec.joints[i],
                                                ranges[static_cast<std::size_t>(i)])
                                 .c_str());
    }
#else
    (void)o;
    (void)p;
#endif
    return true;
}

/// The model of `spec` and the controller on it, with qa inside the model's
/// joint ranges; false after printing why.
bool configure(const RobotSpec& spec, const ControllerParams& p, const std::string& source, const double* qa,
               RobotModel& m, Controller& c) {
    int bad_joint = -1;
    const ModelError me = build_model(spec, m, &bad_joint);
    if (me != ModelError::Ok) {
        std::fprintf(stderr, "camtrack-kin: %s: robot refused (joint %d): %s\n", source.c_str(), bad_joint + 1,
                     to_string(me));
        return false;
    }
    const ParamError pe = c.configure(m, p);
    if (pe != ParamError::Ok) {
        std::fprintf(stderr, "camtrack-kin: %s: the controller refuses this robot with these parameters: %s\n",
                     source.c_str(), to_string(pe));
        return false;
    }
    // the joint range of whichever robot was loaded (built-in, --urdf, --config)
    for (int i = 0; i < 6; ++i) {
        if (!(qa[i] >= m.limits.q_min[i] && qa[i] <= m.limits.q_max[i])) {
            std::fprintf(stderr, "camtrack-kin: --q joint %d = %.17g rad is outside its range [%.17g, %.17g] (%s)\n",
                         i + 1, qa[i], m.limits.q_min[i], m.limits.q_max[i], source.c_str());
            return false;
        }
    }
    return true;
}

/// The controller's view of joint angles `qa` and target `ta`, as JSON.
nlohmann::ordered_json view(const RobotModel& m, const Controller& c, const ControllerParams& p, const double* qa,
                            const double* ta) {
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
    return j;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    int status = 0;
    if (!parse(argc, argv, o, status)) return status;
    double qa[6], ta[3];
    if (!platform::parse_decimal_list(o.q, qa, 6)) {
        std::fprintf(stderr,
                     "camtrack-kin: --q needs 6 comma-separated plain decimal numbers (rad; no hex, inf or nan), "
                     "got '%s'\n",
                     o.q.c_str());
        return 2;
    }
    if (!platform::parse_decimal_list(o.target, ta, 3)) {
        std::fprintf(stderr,
                     "camtrack-kin: --target needs 3 comma-separated plain decimal numbers (m; no hex, inf or nan), "
                     "got '%s'\n",
                     o.target.c_str());
        return 2;
    }
    RobotSpec spec;
    ControllerParams p;
    std::string source;
    if (!load_robot(o, spec, p, source)) return 2;
    p.nullspace_gain = 0.0;
    RobotModel m;
    Controller c;
    if (!configure(spec, p, source, qa, m, c)) return 2;
    if (!(std::abs(ta[0]) <= 1e3 && std::abs(ta[1]) <= 1e3 && std::abs(ta[2]) <= 1e3)) {
        std::fprintf(stderr, "camtrack-kin: --target must be within 1000 m of the base in each axis, got '%s'\n",
                     o.target.c_str());
        return 2;
    }
    std::printf("%s\n", view(m, c, p, qa, ta).dump(2).c_str());
    return 0;
}
