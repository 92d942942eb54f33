// URDF loading (platform_linux/config/urdf_loader): real-world-like files load,
// their FK agrees with the built-in model / a plain product of transforms, and
// broken files are refused with messages naming the file, the joint and the reason.
// (Continuous joints and the closed loop on the Kinova j2s6s200: test_urdf_kinova.cpp.)
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <random>
#include <string>
#include <vector>

#include "camtrack/kinematics.hpp"
#include "config/urdf_loader.hpp"
#include "urdf_helpers.hpp"

using namespace camtrack;
using namespace camtrack::config;
using namespace camtrack::urdf_test;
using Catch::Contains;

namespace {

/// Max |T_a - T_b| and |J_a - J_b| over `n` random q.
std::pair<double, double> max_difference(const RobotModel& a, const RobotModel& b, int n, unsigned seed = 1) {
    std::mt19937 rng(seed);
    double dT = 0.0, dJ = 0.0;
    for (int k = 0; k < n; ++k) {
        const VecJ q = random_q(rng, a, 0.5);
        dT = std::max(dT, (camera_transform(a, q) - camera_transform(b, q)).cwiseAbs().maxCoeff());
        Kinematics ka, kb;
        forward_kinematics(a, q, ka);
        forward_kinematics(b, q, kb);
        dJ = std::max(dJ, (jacobian(ka) - jacobian(kb)).cwiseAbs().maxCoeff());
    }
    return {dT, dJ};
}

// An independent reference: the URDF chain as a product of 4x4 transforms, every
// rotation from Eigen::AngleAxis, joints about their normalised axes.
struct Row {
    bool revolute;
    Vec3 xyz, rpy, axis;
};

Eigen::Matrix4d tf(const Mat3& R, const Vec3& t) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.block<3, 3>(0, 0) = R;
    T.block<3, 1>(0, 3) = t;
    return T;
}

Mat3 rpy_ref(const Vec3& rpy) {
    return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
            Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
        .toRotationMatrix();
}

Eigen::Matrix4d reference_fk(const std::vector<Row>& rows, const VecJ& q, const Eigen::Matrix4d& tool) {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    int k = 0;
    for (const Row& r : rows) {
        T = T * tf(rpy_ref(r.rpy), r.xyz);
        if (r.revolute) T = T * tf(Eigen::AngleAxisd(q[k++], r.axis.normalized()).toRotationMatrix(), Vec3::Zero());
    }
    REQUIRE(k == kJoints);
    return T * tool;
}

Eigen::Matrix4d trans(double x, double y, double z) { return tf(Mat3::Identity(), Vec3(x, y, z)); }

// tests/data/general_axes.urdf, world -> tcp
const std::vector<Row> kGeneralRows = {
    {false, {0.5, -0.2, 0.1}, {0, 0, 0.7}, {}},               // world_to_base
    {true, {0, 0, 0.4}, {0.1, 0, 0}, {0, 0, 1}},              // j1
    {false, {0.05, 0.01, 0.2}, {0.2, -0.3, 0.4}, {}},         // j1_offset
    {true, {0.15, 0, 0}, {0, 0, 0}, {0.3, -0.5, 0.81}},       // j2
    {true, {0.6, 0.02, -0.01}, {kHalfPi, 0, 0}, {0, 0, -1}},  // j3
    {true, {0.1, 0, 0.55}, {0, -0.25, 0.1}, {1, 1, 0}},       // j4
    {true, {0, 0, 0.12}, {0, kHalfPi, 0}, {0, 1, 0}},         // j5
    {false, {0, 0, 0.01}, {3.14159, 0.5, -2}, {}},            // wrist_fixed
    {true, {0.08, 0, 0}, {0, 0, 0}, {-1, 0, 0}},              // j6
    {false, {0.02, 0, 0}, {0, kHalfPi, 0}, {}},               // j6_flange
    {false, {0, 0.01, 0.05}, {0, 0, 0.3}, {}},                // flange_tcp
};

// tests/data/abb_irb2400.urdf, base_link -> tool0 (published numbers)
const std::vector<Row> kAbbRows = {
    {true, {0, 0, 0}, {0, 0, 0}, {0, 0, 1}},     {true, {0.1, 0, 0.615}, {0, 0, 0}, {0, 1, 0}},
    {true, {0, 0, 0.705}, {0, 0, 0}, {0, 1, 0}}, {true, {0.258, 0, 0.135}, {0, 0, 0}, {1, 0, 0}},
    {true, {0.497, 0, 0}, {0, 0, 0}, {0, 1, 0}}, {true, {0.085, 0, 0}, {0, 0, 0}, {1, 0, 0}},
    {false, {0, 0, 0}, {0, 0, 0}, {}},
};

void expect_refused(const std::string& file, const std::string& base, const std::string& tip,
                    const std::vector<std::string>& must_contain) {
    RobotSpec out = kr16_spec();
    out.joints[0].xyz = Vec3(9, 9, 9);  // sentinel: must stay untouched
    std::string err;
    INFO(file);
    CHECK_FALSE(load_urdf(data(file), base, tip, out, err));
    INFO(err);
    CHECK_THAT(err, Contains(data(file)));
    for (const auto& s : must_contain) CHECK_THAT(err, Contains(s));
    CHECK((out.joints[0].xyz == Vec3(9, 9, 9)));
}

}  // namespace

TEST_CASE("KR16-2 URDF (tree with base, tool0, meshes, inertials) matches the built-in kr16_spec", "[urdf]") {
    RobotSpec s;
    std::string err;
    JointNames names;
    REQUIRE(load_urdf(data("kuka_kr16_2.urdf"), "base_link", "tool0", s, err, &names));
    CHECK(err.empty());
    CHECK(names == JointNames{{"joint_a1", "joint_a2", "joint_a3", "joint_a4", "joint_a5", "joint_a6"}});

    const RobotSpec ref = kr16_spec();
    for (int i = 0; i < kJoints; ++i) {
        INFO("joint " << i + 1);
        CHECK((s.joints[i].xyz - ref.joints[i].xyz).cwiseAbs().maxCoeff() == 0.0);
        CHECK((s.joints[i].rpy == Vec3::Zero()));
        CHECK((s.joints[i].axis == ref.joints[i].axis));
        // the built-in limits are the file's rounded to 4 decimals
        CHECK(s.joints[i].lower == Approx(ref.joints[i].lower).margin(1e-4));
        CHECK(s.joints[i].upper == Approx(ref.joints[i].upper).margin(1e-4));
        CHECK(s.joints[i].velocity == Approx(ref.joints[i].velocity).margin(1e-4));
        CHECK(s.joints[i].acceleration == 2.0 * s.joints[i].velocity);  // the default
    }
    CHECK(s.joints[0].lower == -3.22885911619);
    CHECK(s.joints[5].velocity == 10.7337748998);
    CHECK((s.base.t == Vec3::Zero()));
    CHECK((s.base.R == Mat3::Identity()));
    CHECK((s.flange.R - ref.flange.R).cwiseAbs().maxCoeff() < 1e-15);
    CHECK((s.flange.t == ref.flange.t));
    // camera mount default: 0.10 m along tool0's z, looking along it
    CHECK((s.camera.t == Vec3(0, 0, 0.10)));
    CHECK((s.camera.R == Mat3::Identity()));

    const auto [dT, dJ] = max_difference(model_of(s), model_of(ref), 500);
    CHECK(dT < 1e-12);
    CHECK(dJ < 1e-12);
}

TEST_CASE("KR16-2 with the published pitch 1.57079632679 differs from pi/2 by ~5e-12 only", "[urdf]") {
    std::string xml = read_text(data("kuka_kr16_2.urdf"));
    const std::string exact = "rpy=\"0 1.5707963267948966 0\"";
    const auto at = xml.find(exact);
    REQUIRE(at != std::string::npos);
    xml.replace(at, exact.size(), "rpy=\"0 1.57079632679 0\"");
    RobotSpec s;
    std::string err;
    REQUIRE(load_urdf_string(xml, "published.urdf", "base_link", "tool0", s, err));
    const auto [dT, dJ] = max_difference(model_of(s), model_of(kr16_spec()), 200);
    CHECK(dT > 1e-13);
    CHECK(dT < 6e-12);  // |pi/2 - 1.57079632679| = 4.9e-12 rad
    CHECK(dJ < 1e-12);
}

TEST_CASE("a camera frame after tool0 as the tip replaces the camera mount", "[urdf]") {
    SECTION("KR16-2 + camera_link 0.10 m along tool0 z, zero mount: same as the built-in model") {
        std::string xml = read_text(data("kuka_kr16_2.urdf"));
        const auto end = xml.rfind("</robot>");
        REQUIRE(end != std::string::npos);
        xml.insert(end, R"(  <link name="camera_link"/>
  <joint name="tool0-camera_link" type="fixed">
    <parent link="tool0"/>
    <child link="camera_link"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
  </joint>
)");
        RobotSpec s;
        std::string err;
        REQUIRE(load_urdf_string(xml, "kr16_camera.urdf", "base_link", "camera_link", s, err));
        s.camera = Pose{};  // the configuration's camera mount: none
        const auto [dT, dJ] = max_difference(model_of(s), model_of(kr16_spec()), 200);
        CHECK(dT < 1e-12);
        CHECK(dJ < 1e-12);
    }
    SECTION("ABB IRB2400-like: tool0 and camera_optical_frame") {
        RobotSpec s0, s1;
        std::string err;
        JointNames names;
        REQUIRE(load_urdf(data("abb_irb2400.urdf"), "base_link", "tool0", s0, err, &names));
        CHECK(names == JointNames{{"joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"}});
        CHECK(s0.joints[5].lower == -6.9813);
        CHECK(s0.joints[3].velocity == 6.2832);
        REQUIRE(load_urdf(data("abb_irb2400.urdf"), "base_link", "camera_optical_frame", s1, err));
        s1.camera = Pose{};
        const RobotModel m0 = model_of(s0), m1 = model_of(s1);
        const Eigen::Matrix4d mount = trans(0, 0, 0.10);
        const Eigen::Matrix4d optical = tf(rpy_ref(Vec3(0, 0, 0.5)), Vec3(0.03, -0.04, 0.06)) *
                                        tf(rpy_ref(Vec3(-kHalfPi, 0, -kHalfPi)), Vec3(0, 0, 0.02));
        std::mt19937 rng(7);
        double d0 = 0.0, d1 = 0.0;
        for (int k = 0; k < 300; ++k) {
            const VecJ q = random_q(rng, m0);
            d0 = std::max(d0, (camera_transform(m0, q) - reference_fk(kAbbRows, q, mount)).cwiseAbs().maxCoeff());
            d1 = std::max(d1, (camera_transform(m1, q) - reference_fk(kAbbRows, q, optical)).cwiseAbs().maxCoeff());
        }
        CHECK(d0 < 1e-12);
        CHECK(d1 < 1e-12);
    }
}

TEST_CASE("general axes, rpy everywhere and fixed joints before, between and after", "[urdf]") {
    RobotSpec s;
    std::string err;
    JointNames names;
    REQUIRE(load_urdf(data("general_axes.urdf"), "world", "tcp", s, err, &names));
    CHECK(names == JointNames{{"j1", "j2", "j3", "j4", "j5", "j6"}});
    CHECK((s.base.t == Vec3(0.5, -0.2, 0.1)));
    CHECK((s.joints[3].axis == Vec3(1, 1, 0)));  // as written; build_model normalises
    CHECK(s.joints[1].velocity == 2.5);
    CHECK(s.joints[1].lower == -2.0);
    CHECK(s.joints[1].upper == 1.5);
    s.camera = Pose{};
    const RobotModel m = model_of(s);
    std::mt19937 rng(3);
    double d = 0.0, dm = 0.0;
    RobotSpec with_mount = s;
    with_mount.camera = default_camera_mount();
    const RobotModel mm = model_of(with_mount);
    for (int k = 0; k < 500; ++k) {
        const VecJ q = random_q(rng, m, 1.0);
        d = std::max(d, (camera_transform(m, q) - reference_fk(kGeneralRows, q, Eigen::Matrix4d::Identity()))
                            .cwiseAbs()
                            .maxCoeff());
        dm = std::max(
            dm, (camera_transform(mm, q) - reference_fk(kGeneralRows, q, trans(0, 0, 0.10))).cwiseAbs().maxCoeff());
    }
    CHECK(d < 1e-12);
    CHECK(dm < 1e-12);

    SECTION("a sub-chain: base_link -> link_6") {
        RobotSpec t;
        REQUIRE(load_urdf(data("general_axes.urdf"), "base_link", "link_6", t, err));
        CHECK((t.base.t == Vec3::Zero()));
        CHECK((t.flange.t == Vec3::Zero()));
        CHECK((t.flange.R == Mat3::Identity()));
    }
}

TEST_CASE("rpy_from_matrix inverts rot_rpy, also at pitch +-pi/2", "[urdf]") {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> a(-kPi, kPi);
    double worst = 0.0;
    for (int k = 0; k < 2000; ++k) {
        Vec3 rpy(a(rng), a(rng) / 2, a(rng));
        if (k % 4 == 1) rpy.y() = kHalfPi;
        if (k % 4 == 2) rpy.y() = -kHalfPi;
        if (k % 4 == 3) rpy.y() = kHalfPi - 1e-9;
        const Mat3 R = rot_rpy(rpy.x(), rpy.y(), rpy.z());
        const Vec3 back = rpy_from_matrix(R);
        worst = std::max(worst, (rot_rpy(back.x(), back.y(), back.z()) - R).cwiseAbs().maxCoeff());
    }
    CHECK(worst < 1e-14);
}

TEST_CASE("minimal valid arm loads", "[urdf]") {
    RobotSpec s;
    std::string err;
    REQUIRE(load_urdf(data("minimal_6r.urdf"), "base_link", "tool0", s, err));
}

TEST_CASE("broken URDFs are refused with the file, the joint and the reason", "[urdf]") {
    expect_refused("broken_prismatic.urdf", "base_link", "tool0", {"joint 'joint_3'", "prismatic"});
    expect_refused("broken_five_joints.urdf", "base_link", "tool0", {"5 movable joints", "joint_5", "exactly 6"});
    expect_refused("broken_seven_joints.urdf", "base_link", "tool0", {"7 movable joints", "joint_7", "exactly 6"});
    expect_refused("broken_no_limits.urdf", "base_link", "tool0", {"joint_2", "limits"});
    expect_refused("broken_zero_velocity.urdf", "base_link", "tool0",
                   {"joint 'joint_5'", "velocity limit must be > 0"});
    expect_refused("broken_inverted_limits.urdf", "base_link", "tool0", {"joint 'joint_4'", "lower < upper"});
    expect_refused("broken_missing_link.urdf", "base_link", "tool0", {"joint_4", "link_33"});
    expect_refused("broken_malformed.urdf", "base_link", "tool0", {"not a valid URDF"});
    expect_refused("broken_xacro.urdf", "base_link", "tool0", {"xacro"});
}

TEST_CASE("a file that is not exactly one URDF document is refused", "[urdf]") {
    std::ifstream in(data("minimal_6r.urdf"));
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string one = ss.str();
    RobotSpec s;
    std::string err;
    REQUIRE(load_urdf_string(one, "one.urdf", "base_link", "tool0", s, err));
    // comments, an XML declaration and white space around the robot are fine
    REQUIRE(load_urdf_string("<?xml version=\"1.0\"?>\n<!-- an arm -->\n" + one + "\n<!-- end -->\n\n", "c.urdf",
                             "base_link", "tool0", s, err));
    const std::string second = one + "\n<robot name=\"other\"><link name=\"base_link\"/></robot>\n";
    CHECK_FALSE(load_urdf_string(second, "two.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Catch::Contains("two.urdf") && Catch::Contains("2 top-level elements"));
    CHECK_FALSE(load_urdf_string(one + "\ntrailing words\n", "text.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Catch::Contains("text.urdf") && Catch::Contains("text after </robot>"));
}

TEST_CASE("links that are missing or not on one chain are refused", "[urdf]") {
    expect_refused("kuka_kr16_2.urdf", "base_link", "tool9", {"tip link 'tool9' not found", "'tool0'"});
    expect_refused("kuka_kr16_2.urdf", "base_lnk", "tool0", {"base link 'base_lnk' not found"});
    // the extra 'base' frame is a sibling branch: tool0 is not below it
    expect_refused("kuka_kr16_2.urdf", "base", "tool0", {"tip link 'tool0' is not below base link 'base'"});
    expect_refused("kuka_kr16_2.urdf", "link_6", "link_1", {"not below"});
    expect_refused("kuka_kr16_2.urdf", "tool0", "tool0", {"both 'tool0'"});
    expect_refused("kuka_kr16_2.urdf", "link_1", "tool0", {"5 movable joints"});
    expect_refused("does_not_exist.urdf", "base_link", "tool0", {"cannot open", "No such file"});
}

TEST_CASE("other joint types and degenerate values on the chain are refused", "[urdf]") {
    const std::string xml = read_text(data("minimal_6r.urdf"));
    auto variant = [&](const std::string& from, const std::string& to) {
        std::string x = xml;
        const auto at = x.find(from);
        REQUIRE(at != std::string::npos);
        x.replace(at, from.size(), to);
        return x;
    };
    RobotSpec s;
    std::string err;
    CHECK_FALSE(load_urdf_string(variant("name=\"joint_2\" type=\"revolute\"", "name=\"joint_2\" type=\"floating\""),
                                 "floating.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Contains("floating.urdf: joint 'joint_2': floating"));
    CHECK_FALSE(load_urdf_string(variant("name=\"joint_2\" type=\"revolute\"", "name=\"joint_2\" type=\"planar\""),
                                 "planar.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Contains("planar.urdf: joint 'joint_2': planar"));
    CHECK_FALSE(load_urdf_string(variant("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>"), "zero_axis.urdf",
                                 "base_link", "tool0", s, err));
    CHECK_THAT(err, Contains("zero_axis.urdf: joint 'joint_2': axis"));
    CHECK_FALSE(
        load_urdf_string(variant("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 1 0\"/>\n    <mimic joint=\"joint_1\"/>"),
                         "mimic.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Contains("mimic.urdf: joint 'joint_2': mimic"));
    CHECK_FALSE(load_urdf_string("", "empty.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err, Contains("empty.urdf: not a valid URDF"));
    // several problems: all reported, one line each
    // (a continuous joint is accepted now: joint_6's is refused for its <limit> with lower but no upper)
    std::string two = variant("name=\"joint_2\" type=\"revolute\"", "name=\"joint_2\" type=\"prismatic\"");
    const auto at = two.find("name=\"joint_6\" type=\"revolute\"");
    REQUIRE(at != std::string::npos);
    two.replace(at, 30, "name=\"joint_6\" type=\"continuous\"");
    const std::string lim6 = "<limit lower=\"-6\" upper=\"6\" effort=\"100\" velocity=\"6\"/>";
    const auto at6 = two.find(lim6);
    REQUIRE(at6 != std::string::npos);
    two.replace(at6, lim6.size(), "<limit lower=\"-6\" effort=\"100\" velocity=\"6\"/>");
    CHECK_FALSE(load_urdf_string(two, "two.urdf", "base_link", "tool0", s, err));
    CHECK_THAT(err,
               Contains("two.urdf: joint 'joint_2': prismatic") &&
                   Contains("\ntwo.urdf: joint 'joint_6': continuous joint whose <limit> gives lower but no upper"));
}
