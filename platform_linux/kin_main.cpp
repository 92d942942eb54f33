// camtrack-kin: one state in, the controller's view of it out (JSON).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sstream>

#include "camtrack/controller.hpp"

using namespace camtrack;

namespace {

bool parse_list(const std::string& s, double* out, int n) {
    std::stringstream ss(s);
    std::string item;
    int i = 0;
    while (std::getline(ss, item, ',')) {
        if (i >= n) return false;
        try {
            std::size_t pos = 0;
            out[i] = std::stod(item, &pos);
            if (pos != item.size()) return false;
        } catch (...) {
            return false;
        }
        ++i;
    }
    return i == n;
}

template <typename M>
std::string jmat(const M& m) {
    std::string o = "[";
    for (int r = 0; r < m.rows(); ++r) {
        for (int c = 0; c < m.cols(); ++c) {
            char b[40];
            const double v = m(r, c);
            if (std::isfinite(v)) std::snprintf(b, sizeof b, "%.17g", v);
            else std::snprintf(b, sizeof b, "null");
            o += b;
            if (r != m.rows() - 1 || c != m.cols() - 1) o += ", ";
        }
    }
    return o + "]";
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"camtrack-kin: forward kinematics, Jacobian, camera task and the controller's joint velocity for "
                 "one state, as JSON in SI units (row-major matrices)"};
    app.set_version_flag("--version", std::string("camtrack-kin ") + CAMTRACK_VERSION);
    std::string qs, ts;
    app.add_option("--q", qs, "joint angles q1,...,q6 in rad")->required();
    app.add_option("--target", ts, "target point x,y,z in m (base frame)")->required();
    CLI11_PARSE(app, argc, argv);

    double qa[6], ta[3];
    if (!parse_list(qs, qa, 6)) {
        std::fprintf(stderr, "camtrack-kin: --q needs 6 comma-separated numbers, got '%s'\n", qs.c_str());
        return 2;
    }
    if (!parse_list(ts, ta, 3)) {
        std::fprintf(stderr, "camtrack-kin: --target needs 3 comma-separated numbers, got '%s'\n", ts.c_str());
        return 2;
    }
    RobotModel m;
    build_model(kr16_spec(), m);
    ControllerParams p;
    p.nullspace_gain = 0.0;
    Controller c;
    if (c.configure(m, p) != ParamError::Ok) {
        std::fprintf(stderr, "camtrack-kin: internal: default parameters refused\n");
        return 1;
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
    std::printf("{\n  \"T\": %s,\n  \"J\": %s,\n  \"y\": %s,\n", jmat(T).c_str(), jmat(jacobian(k)).c_str(),
                jmat(es.y.transpose()).c_str());
    if (e.defined) std::printf("  \"psi\": %s,\n  \"Jt\": %s,\n", jmat(e.psi.transpose()).c_str(), jmat(e.Jt).c_str());
    else std::printf("  \"psi\": null,\n  \"Jt\": null,\n");
    std::printf("  \"psi_scaled\": %s,\n  \"Jt_scaled\": %s,\n", jmat(es.psi.transpose()).c_str(), jmat(es.Jt).c_str());
    std::printf("  \"view_error_rad\": %.17g,\n", view_error(k, t));
    std::printf("  \"qdot\": %s,\n  \"flags\": %u\n}\n", jmat(so.qdot.transpose()).c_str(), static_cast<unsigned>(so.flags));
    return 0;
}
