// Continuous joints (platform_linux/config/urdf_loader): they get a position
// range, their <limit lower upper>, else the drive protocol's; the Kinova
// j2s6s200 (continuous joints 1, 4, 5, 6) loads so, its FK equals a DH product
// by hand, and the closed loop on it tracks and keeps every joint inside its
// range.  (Moved from test_urdf.cpp.)
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <random>
#include <string>
#include <vector>

#include "camtrack/controller.hpp"
#include "camtrack/kinematics.hpp"
#include "config/app_config.hpp"
#include "config/urdf_loader.hpp"
#include "sim/simulation.hpp"
#include "urdf_helpers.hpp"

using namespace camtrack;
using namespace camtrack::config;
using namespace camtrack::urdf_test;
using Catch::Contains;

namespace {

const char* const kKinova = "kinova_j2s6s200.urdf";
const char* const kKinovaBase = "root";
const char* const kKinovaTip = "j2s6s200_end_effector";

/// The drive protocol's position range, from the protocol's own scale.
double protocol_max() { return proto::from_raw(proto::kPositionScale, proto::kPositionScale.raw_max); }
double protocol_min() { return proto::from_raw(proto::kPositionScale, proto::kPositionScale.raw_min); }

/// The j2s6s200 by hand: Kinova's classic DH rows (alpha, a, d) and the file's
/// joint offsets (tests/data/kinova_j2s6s200.urdf), DH frame 6 = end effector.
Eigen::Matrix4d kinova_dh(const VecJ& q) {
    const double D1 = 0.2755, D2 = 0.41, D3 = 0.2073, D4 = 0.0743, D5 = 0.0743, D6 = 0.1687, e2 = 0.0098;
    const double alpha[6] = {kHalfPi, kPi, kHalfPi, kHalfPi, kHalfPi, kPi};
    const double a[6] = {0, D2, 0, 0, 0, 0};
    const double d[6] = {D1, 0, -e2, -(D3 + D4), 0, -(D5 + D6)};
    const double theta[6] = {-q[0], q[1] - kHalfPi, q[2] + kHalfPi, q[3], q[4], q[5] + kHalfPi};
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    for (int i = 0; i < 6; ++i) {
        const double ct = std::cos(theta[i]), st = std::sin(theta[i]), ca = std::cos(alpha[i]), sa = std::sin(alpha[i]);
        Eigen::Matrix4d A;
        A << ct, -st * ca, st * sa, a[i] * ct,  //
            st, ct * ca, -ct * sa, a[i] * st,   //
            0, sa, ca, d[i],                    //
            0, 0, 0, 1;
        T = T * A;
    }
    return T;
}

RobotSpec load_kinova(JointNames* names = nullptr, JointRanges* ranges = nullptr) {
    RobotSpec s;
    std::string err;
    INFO(err);
    REQUIRE(load_urdf(data(kKinova), kKinovaBase, kKinovaTip, s, err, names, ranges));
    return s;
}

/// URDF text with `from` replaced by `to` (which must occur).
std::string replaced(std::string xml, const std::string& from, const std::string& to) {
    const auto at = xml.find(from);
    REQUIRE(at != std::string::npos);
    xml.replace(at, from.size(), to);
    return xml;
}

const std::string kLimit6 = "<limit effort=\"10\" velocity=\"6\"/>";  // continuous_6r.urdf's joint_6

}  // namespace

TEST_CASE("Kinova j2s6s200 URDF loads: its continuous joints get the drive protocol's position range", "[urdf]") {
    JointNames names;
    JointRanges ranges;
    const RobotSpec s = load_kinova(&names, &ranges);
    CHECK(names == JointNames{{"j2s6s200_joint_1", "j2s6s200_joint_2", "j2s6s200_joint_3", "j2s6s200_joint_4",
                               "j2s6s200_joint_5", "j2s6s200_joint_6"}});
    // the protocol's range is what DRIVE_FB carries, and what the loader uses
    CHECK(kProtocolPositionMax == protocol_max());
    CHECK(kProtocolPositionMin == protocol_min());
    const bool continuous[6] = {true, false, false, true, true, true};
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint " << i + 1);
        CHECK(ranges[static_cast<std::size_t>(i)].continuous == continuous[i]);
        CHECK(ranges[static_cast<std::size_t>(i)].source ==
              (continuous[i] ? RangeSource::Protocol : RangeSource::Model));
        if (continuous[i]) {
            CHECK(s.joints[i].lower == protocol_min());
            CHECK(s.joints[i].upper == protocol_max());
        }
    }
    CHECK(s.joints[1].lower == 0.8203047484373349);  // 47 deg
    CHECK(s.joints[1].upper == 5.462880558742252);   // 313 deg
    CHECK(s.joints[2].lower == 0.3316125578789226);  // 19 deg
    CHECK(s.joints[2].upper == 5.951572749300664);   // 341 deg
    CHECK(s.joints[0].velocity == 0.6283185307179586);
    CHECK(s.joints[5].velocity == 0.8377580409572781);
    CHECK(s.joints[5].acceleration == 2.0 * s.joints[5].velocity);
    CHECK((s.joints[0].axis == Vec3(0, 0, -1)));

    // the user is told: which range, from where
    const std::string note = range_note(0, names[0], s.joints[0], ranges[0]);
    CHECK_THAT(note, Contains("joint 1 'j2s6s200_joint_1' (continuous)") && Contains("[-7, 7] rad") &&
                         Contains("drive protocol's position range"));
    CHECK_THAT(range_note(1, names[1], s.joints[1], ranges[1]), !Contains("continuous"));

    // and the range is the controller's joint box: model limits, soft limits inside them
    const RobotModel m = model_of(s);
    ControllerParams p;
    Controller c;
    REQUIRE(c.configure(m, p) == ParamError::Ok);
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint " << i + 1);
        CHECK(m.limits.q_min[i] == s.joints[i].lower);
        CHECK(m.limits.q_max[i] == s.joints[i].upper);
        CHECK(c.soft_min()[i] == Approx(s.joints[i].lower + p.limit_margin).margin(1e-12));
        CHECK(c.soft_max()[i] == Approx(s.joints[i].upper - p.limit_margin).margin(1e-12));
    }
}

TEST_CASE("Kinova j2s6s200 forward kinematics equals the DH product computed by hand", "[urdf]") {
    RobotSpec s = load_kinova();
    s.camera = Pose{};  // the end effector itself
    const RobotModel m = model_of(s);
    // one pose worked out separately (the DH product in double precision, printed to 12 digits)
    const VecJ q1 = (VecJ() << 0.3, 2.0, 2.5, 1.0, 2.0, 0.5).finished();
    const Eigen::Matrix4d T1 = camera_transform(m, q1);
    CHECK((T1.block<3, 1>(0, 3) - Vec3(0.573701379966, -0.38234818101, 0.724755706957)).norm() < 1e-11);
    CHECK((T1.block<3, 1>(0, 2) - Vec3(0.376379604846, -0.917347123047, 0.129663598948)).norm() < 1e-11);
    CHECK((T1.block<3, 1>(0, 0) - Vec3(-0.600335088618, -0.134890336203, 0.788290795692)).norm() < 1e-11);
    // the upright "candle" pose, every joint at pi: the hand straight up, 1.2101 m above the base
    const Eigen::Matrix4d Tc = camera_transform(m, VecJ::Constant(kPi));
    CHECK((Tc.block<3, 1>(0, 3) - Vec3(0, 0.0098, 0.2755 + 0.41 + 0.2073 + 0.0743 + 0.0743 + 0.1687)).norm() < 1e-12);
    CHECK((Tc.block<3, 1>(0, 2) - Vec3::UnitZ()).norm() < 1e-12);
    // and anywhere in the range (seed printed)
    const unsigned seed = 2026;
    std::printf("Kinova FK against DH: seed %u\n", seed);
    std::mt19937 rng(seed);
    double worst = 0.0;
    for (int k = 0; k < 500; ++k) {
        const VecJ q = random_q(rng, m);
        worst = std::max(worst, (camera_transform(m, q) - kinova_dh(q)).cwiseAbs().maxCoeff());
    }
    CHECK(worst < 1e-12);
}

TEST_CASE("a continuous joint whose <limit> gives lower and upper gets that range", "[urdf]") {
    JointNames names;
    JointRanges ranges;
    RobotSpec s;
    std::string err;
    SECTION("without lower/upper: the protocol's") {
        REQUIRE(load_urdf(data("continuous_6r.urdf"), "base_link", "tool0", s, err, &names, &ranges));
        CHECK(ranges[5].continuous);
        CHECK(ranges[5].source == RangeSource::Protocol);
        CHECK(s.joints[5].lower == protocol_min());
        CHECK(s.joints[5].upper == protocol_max());
        CHECK(s.joints[5].velocity == 6.0);
        CHECK_FALSE(ranges[4].continuous);
        CHECK(s.joints[4].upper == 2.0);
    }
    SECTION("with lower and upper: those") {
        const std::string xml = replaced(read_text(data("continuous_6r.urdf")), kLimit6,
                                         "<limit lower=\"-4\" upper=\"5.5\" effort=\"10\" velocity=\"6\"/>");
        REQUIRE(load_urdf_string(xml, "ranged.urdf", "base_link", "tool0", s, err, &names, &ranges));
        CHECK(ranges[5].continuous);
        CHECK(ranges[5].source == RangeSource::Model);
        CHECK(s.joints[5].lower == -4.0);
        CHECK(s.joints[5].upper == 5.5);
        CHECK_THAT(range_note(5, names[5], s.joints[5], ranges[5]),
                   Contains("joint 6 'joint_6' (continuous): position range [-4, 5.5] rad") &&
                       Contains("lower and upper of its URDF <limit>"));
        const RobotModel m = model_of(s);
        CHECK(m.limits.q_min[5] == -4.0);
        CHECK(m.limits.q_max[5] == 5.5);
    }
    SECTION("half a range, an empty one or no limit at all: refused") {
        const std::string base = read_text(data("continuous_6r.urdf"));
        const std::pair<std::string, std::string> cases[] = {
            {"<limit lower=\"-4\" effort=\"10\" velocity=\"6\"/>",
             "joint 'joint_6': continuous joint whose <limit> gives lower but no upper"},
            {"<limit upper=\"4\" effort=\"10\" velocity=\"6\"/>",
             "joint 'joint_6': continuous joint whose <limit> gives upper but no lower"},
            // 0 and 0 written out is a range (empty), not "no range"
            {"<limit lower=\"0\" upper=\"0\" effort=\"10\" velocity=\"6\"/>",
             "joint 'joint_6': position limits need finite lower < upper"},
            {"<limit lower=\"3\" upper=\"-3\" effort=\"10\" velocity=\"6\"/>",
             "joint 'joint_6': position limits need finite lower < upper"},
            {"<limit effort=\"10\" velocity=\"0\"/>", "joint 'joint_6': velocity limit must be > 0"},
            {"", "joint 'joint_6': continuous joint without <limit>"},
        };
        for (const auto& [limit, message] : cases) {
            INFO(limit);
            RobotSpec out = kr16_spec();
            out.joints[0].xyz = Vec3(9, 9, 9);  // sentinel: untouched
            CHECK_FALSE(load_urdf_string(replaced(base, kLimit6, limit), "c.urdf", "base_link", "tool0", out, err));
            CHECK_THAT(err, Contains("c.urdf: " + message));
            CHECK((out.joints[0].xyz == Vec3(9, 9, 9)));
        }
    }
}

namespace {

/// The Kinova from a configuration text (robot.urdf relative to tests/data).
config::AppConfig kinova_config(const std::string& extra_robot_keys = "") {
    config::AppConfig cfg;
    std::vector<std::string> errors;
    const std::string yaml =
        "robot:\n  urdf: kinova_j2s6s200.urdf\n  base_link: root\n  tip_link: j2s6s200_end_effector\n" +
        extra_robot_keys;
    const bool ok = config::load_config_string(yaml, "kinova.yaml", kData, cfg, errors);
    INFO(Catch::Detail::stringify(errors));
    REQUIRE(ok);
    return cfg;
}

sim::SimResult run_kinova(const config::AppConfig& cfg, const sim::Scenario& s) {
    sim::SimOptions o;
    REQUIRE(build_model(cfg.robot, o.model) == ModelError::Ok);
    o.params = cfg.follower.control;
    o.task_override = true;  // the configuration's task (stereographic)
    o.estimator = cfg.follower.estimator;
    o.drives.servo_tau_s = cfg.simulator.servo_tau_s;
    sim::SimResult r;
    std::string err;
    INFO(err);
    REQUIRE(sim::run(s, o, r, err));
    return r;
}

/// Max over the run of q_i - q_max_i and q_min_i - q_i (<= 0: never out of range).
double worst_excursion(const sim::SimResult& r, const RobotModel& m, int joint) {
    double w = -1e9;
    for (const sim::Sample& x : r.recorder.samples())
        w = std::max({w, x.q[joint] - m.limits.q_max[joint], m.limits.q_min[joint] - x.q[joint]});
    return w;
}

/// A realistic working pose inside every range: upper arm forward, forearm level, hand forward.
const VecJ kKinovaStart = (VecJ() << 0.0, 2.6, 1.9, kPi, 2.4, 0.0).finished();

}  // namespace

TEST_CASE("closed loop on the Kinova j2s6s200: it tracks a moving target and every joint stays in its range",
          "[urdf]") {
    const config::AppConfig cfg = kinova_config();
    RobotModel m;
    REQUIRE(build_model(cfg.robot, m) == ModelError::Ok);
    Kinematics k0;
    forward_kinematics(m, kKinovaStart, k0);
    const unsigned seed = 13;
    std::printf("Kinova closed loop: gamepad leader seed %u\n", seed);
    // a point 1.5 m from the lens, 60 deg off the view axis: held for 3 s, then a person
    // moves it with a gamepad (up to 0.22 m/s, 0.9 m/s^2, in a box of +-0.8 m around it)
    const Vec3 start = k0.x + 1.5 * (std::cos(kPi / 3) * k0.R.col(2) + std::sin(kPi / 3) * k0.R.col(0));
    const auto pad = std::make_shared<sim::GamepadLeader>(start, seed, 20.0);
    sim::Scenario s;
    s.name = "kinova-tracking";
    s.duration_s = 20.0;
    s.q0 = kKinovaStart;
    s.leader = [pad, start](double t) { return t < 3.0 ? start : (*pad)(t - 3.0); };
    const sim::SimResult r = run_kinova(cfg, s);
    CHECK(r.invariants_ok);
    CHECK(r.recorder.samples().front().angle_error_deg > 59.0);
    // converged within 2.5 s of the start, and tracks the moving target to within 0.5 deg from then on
    double worst_tracking = 0.0;
    for (const sim::Sample& x : r.recorder.samples())
        if (x.t >= 2.5) worst_tracking = std::max(worst_tracking, x.angle_error_deg);
    std::printf("Kinova closed loop: max error after 2.5 s %.4f deg, final %.4f deg\n", worst_tracking,
                r.summary.final_error_deg);
    CHECK(worst_tracking < 0.5);
    CHECK(r.summary.max_joint_speed_ratio <= 1.0);
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint " << i + 1);
        CHECK(worst_excursion(r, m, i) <= -cfg.follower.control.limit_margin + 1e-9);
    }
    // the target moved: the arm did too
    double travelled = 0.0;
    for (const sim::Sample& x : r.recorder.samples())
        travelled = std::max(travelled, (x.q - kKinovaStart).cwiseAbs().maxCoeff());
    CHECK(travelled > 0.3);
}

TEST_CASE("Kinova adversarial: a target circling the base would wind joint 1 past its range, it stops at the range",
          "[urdf]") {
    // the target goes round the base (joint 1's axis) 2.5 times: joint 1 alone would turn ~15.7 rad
    const auto circling = [](const Vec3& first, double turns, double duration) {
        return [first, turns, duration](double t) {
            const double a = 2.0 * kPi * turns * std::min(1.0, std::max(0.0, t - 1.0) / (duration - 4.0));
            const double r = std::hypot(first.x(), first.y());
            const double a0 = std::atan2(first.y(), first.x());
            return Vec3(r * std::cos(a0 + a), r * std::sin(a0 + a), first.z());
        };
    };
    SECTION("the drive protocol's range (joints 1, 4, 5, 6 continuous)") {
        const config::AppConfig cfg = kinova_config();
        RobotModel m;
        REQUIRE(build_model(cfg.robot, m) == ModelError::Ok);
        sim::Scenario s;
        s.name = "kinova-circling";
        s.duration_s = 60.0;
        s.q0 = kKinovaStart;
        Kinematics k0;
        forward_kinematics(m, s.q0, k0);
        s.leader = circling(k0.x + 1.5 * k0.R.col(2), 2.5, s.duration_s);
        const sim::SimResult r = run_kinova(cfg, s);
        CHECK(r.invariants_ok);
        double reached = -1e9;
        for (int i = 0; i < kJoints; ++i) {
            INFO("joint " << i + 1);
            const double w = worst_excursion(r, m, i);
            CHECK(w <= -cfg.follower.control.limit_margin + 1e-9);  // never past the soft limit
            if (cfg.joint_ranges[static_cast<std::size_t>(i)].continuous) reached = std::max(reached, w);
        }
        std::printf("Kinova circling: closest continuous joint to its range %.4f rad\n", reached);
        // a continuous joint was driven to its range and held there
        CHECK(reached > -cfg.follower.control.limit_margin - 0.05);
    }
    SECTION("a narrower range for joint 1 from robot.position_limits") {
        // joints 4 and 6 held (mobility 0): joint 1 has to turn the camera round the base
        const config::AppConfig cfg = kinova_config(
            "  position_limits:\n    j2s6s200_joint_1: [-1.0, 1.0]\n"
            "control:\n  mobility: [1, 1, 1, 0, 1, 0]\n");
        REQUIRE(cfg.joint_ranges[0].source == RangeSource::Config);
        RobotModel m;
        REQUIRE(build_model(cfg.robot, m) == ModelError::Ok);
        CHECK(m.limits.q_min[0] == -1.0);
        CHECK(m.limits.q_max[0] == 1.0);
        sim::Scenario s;
        s.name = "kinova-circling-narrow";
        s.duration_s = 20.0;
        s.q0 = kKinovaStart;
        Kinematics k0;
        forward_kinematics(m, s.q0, k0);
        s.leader = circling(k0.x + 1.5 * k0.R.col(2), 0.5, s.duration_s);
        const sim::SimResult r = run_kinova(cfg, s);
        CHECK(r.invariants_ok);
        double q1_min = 1e9, q1_max = -1e9;
        for (const sim::Sample& x : r.recorder.samples()) {
            q1_min = std::min(q1_min, x.q[0]);
            q1_max = std::max(q1_max, x.q[0]);
        }
        std::printf("Kinova circling, joint 1 in [-1, 1]: it went over [%.4f, %.4f] rad\n", q1_min, q1_max);
        const double margin = cfg.follower.control.limit_margin;
        CHECK(q1_min >= -1.0 + margin - 1e-9);
        CHECK(q1_max <= 1.0 - margin + 1e-9);
        // it was stopped at the range, not short of it
        CHECK(std::max(-q1_min, q1_max) > 1.0 - margin - 0.02);
        for (int i = 0; i < kJoints; ++i) CHECK(worst_excursion(r, m, i) <= -margin + 1e-9);
    }
}

TEST_CASE("a scenario rebased onto the Kinova: the camera sees the leader's path exactly as the KR16-2's camera did",
          "[urdf]") {
    const config::AppConfig cfg = kinova_config();
    RobotModel kinova, kr16;
    REQUIRE(build_model(cfg.robot, kinova) == ModelError::Ok);
    build_model(kr16_spec(), kr16);
    for (const char* name : {"approach", "tracking"}) {
        INFO(name);
        const sim::Scenario* s = sim::find_scenario(name);
        REQUIRE(s != nullptr);
        std::string err;
        sim::Scenario out;
        // as scripted, the KR16-2 pose is outside the Kinova's joint 2 range [0.82, 5.46]: refused
        CHECK_FALSE(sim::scenario_for(*s, kinova, nullptr, out, err));
        CHECK_THAT(err, Contains("starts joint 2 at -1.75 rad, outside the configured robot's range") &&
                            Contains("give --start"));
        REQUIRE(sim::scenario_for(*s, kinova, &kKinovaStart, out, err));
        CHECK(out.q0 == kKinovaStart);
        Kinematics from, to;
        forward_kinematics(kr16, s->q0, from);
        forward_kinematics(kinova, kKinovaStart, to);
        double worst = 0.0, moved = 0.0;
        for (double t = 0.0; t <= s->duration_s; t += 0.37) {
            const Vec3 seen_before = from.R.transpose() * (s->leader(t) - from.x);
            const Vec3 seen_now = to.R.transpose() * (out.leader(t) - to.x);
            worst = std::max(worst, (seen_now - seen_before).norm());
            moved = std::max(moved, (out.leader(t) - s->leader(t)).norm());
        }
        CHECK(worst < 1e-12);
        CHECK(moved > 0.5);  // not the same points: carried over to the other camera
    }
    SECTION("onto the KR16-2 at its own start: the scenario as scripted") {
        const sim::Scenario* s = sim::find_scenario("tracking");
        sim::Scenario out;
        std::string err;
        REQUIRE(sim::scenario_for(*s, kr16, &s->q0, out, err));
        for (double t = 0.0; t <= s->duration_s; t += 0.5) CHECK((out.leader(t) - s->leader(t)).norm() < 1e-12);
    }
    SECTION("a start outside the range: refused, naming the joint and --start") {
        VecJ q = kKinovaStart;
        q[2] = 0.2;  // joint 3's range starts at 0.33
        sim::Scenario out;
        std::string err;
        CHECK_FALSE(sim::scenario_for(*sim::find_scenario("tracking"), kinova, &q, out, err));
        CHECK_THAT(err, Contains("starts joint 3 at 0.2 rad") && Contains("(--start)"));
        CHECK(sim::joint_outside_range(kinova, q) == 2);
        CHECK(sim::joint_outside_range(kinova, kKinovaStart) == -1);
    }
}
