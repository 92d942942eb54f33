// The configuration's robot from a URDF file (robot.urdf, base_link, tip_link,
// position_limits; platform_linux/config/app_config): a file relative to the
// configuration's directory, its problems named with the key and the file,
// continuous joints and their ranges, and the refusal in a build without URDF
// support.  (Moved from test_config.cpp.)
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "camtrack/kinematics.hpp"
#include "config/app_config.hpp"
#include "config_helpers.hpp"

using namespace camtrack;
using namespace camtrack::config;
using namespace camtrack::config_test;
using Catch::Contains;

#ifdef CAMTRACK_HAVE_URDF  // platform_linux/config/config.cmake: CAMTRACK_CONFIG_URDF
TEST_CASE("a URDF robot from the configuration, relative to its directory", "[config]") {
    SECTION("other tip link, camera mount and accelerations") {
        const AppConfig c = load_ok(
            "robot:\n  urdf: kuka_kr16_2.urdf\n  tip_link: link_6\n"
            "  camera: {xyz: [0.2, 0, 0]}\n  acceleration: [5, 5, 5, 10, 10, 20]\n",
            kData);
        CHECK(c.urdf == kData + "/kuka_kr16_2.urdf");
        CHECK(c.tip_link == "link_6");
        CHECK(c.joint_names[0] == "joint_a1");
        CHECK(c.robot.joints[0].lower == -3.22885911619);
        CHECK((c.robot.flange.t == Vec3::Zero()));
        CHECK((c.robot.camera.t == Vec3(0.2, 0, 0)));
        CHECK(c.robot.joints[5].acceleration == 20.0);
    }
    SECTION("an absolute path") {
        const AppConfig c = load_ok("robot:\n  urdf: " + kData + "/abb_irb2400.urdf\n", "/nonexistent");
        CHECK(c.joint_names[5] == "joint_6");
    }
    const AppConfig c = load_ok("robot:\n  urdf: kuka_kr16_2.urdf\n", kData);
    CHECK(c.urdf == kData + "/kuka_kr16_2.urdf");
    CHECK(c.base_link == "base_link");
    CHECK(c.tip_link == "tool0");
    // camera mount default: as the built-in model; acceleration default 2 x velocity
    CHECK((c.robot.camera.t == Vec3(0, 0, 0.10)));
    CHECK(c.robot.joints[3].acceleration == 2.0 * c.robot.joints[3].velocity);
    RobotModel a, b;
    REQUIRE(build_model(c.robot, a) == ModelError::Ok);
    REQUIRE(build_model(kr16_spec(), b) == ModelError::Ok);
    const VecJ q = (VecJ() << 0.3, -1.1, 0.7, 1.9, -0.4, 2.2).finished();
    CHECK((camera_transform(a, q) - camera_transform(b, q)).cwiseAbs().maxCoeff() < 1e-12);
    // and the same limits, to every digit the URDF gives
    for (int i = 0; i < kJoints; ++i) {
        CAPTURE(i);
        CHECK(a.limits.q_min[i] == b.limits.q_min[i]);
        CHECK(a.limits.q_max[i] == b.limits.q_max[i]);
        CHECK(a.limits.v_max[i] == b.limits.v_max[i]);
        CHECK(a.limits.a_max[i] == b.limits.a_max[i]);
    }
}

TEST_CASE("robot.urdf problems name the key and the file", "[config]") {
    SECTION("missing file") {
        const auto e = errors_of("robot:\n  urdf: nowhere/arm.urdf\n", kData);
        CHECK_THAT(message_for(e, "robot.urdf"), Contains(kData + "/nowhere/arm.urdf: cannot open URDF file") &&
                                                     Contains("No such file") && Contains("test.yaml:2"));
    }
    SECTION("broken URDF") {
        const auto e = errors_of("robot:\n  urdf: broken_prismatic.urdf\n", kData);
        CHECK_THAT(message_for(e, "robot.urdf"), Contains("broken_prismatic.urdf: joint 'joint_3': prismatic"));
    }
    SECTION("several URDF problems: one message each") {
        const auto e = errors_of("robot:\n  urdf: kuka_kr16_2.urdf\n  base_link: nope\n  tip_link: nada\n", kData);
        REQUIRE(e.size() == 2);
        CHECK_THAT(e[0], Contains("robot.urdf: ") && Contains("base link 'nope' not found"));
        CHECK_THAT(e[1], Contains("robot.urdf: ") && Contains("tip link 'nada' not found"));
    }
}

namespace {

const std::string kKinovaYaml =
    "robot:\n  urdf: kinova_j2s6s200.urdf\n  base_link: root\n  tip_link: j2s6s200_end_effector\n";

}  // namespace

TEST_CASE("continuous joints: the protocol's range by default, told in the notes", "[config]") {
    const AppConfig c = load_ok(kKinovaYaml, kData);
    const double pmax = proto::from_raw(proto::kPositionScale, proto::kPositionScale.raw_max);
    for (int i : {0, 3, 4, 5}) {
        CAPTURE(i);
        CHECK(c.joint_ranges[static_cast<std::size_t>(i)].continuous);
        CHECK(c.joint_ranges[static_cast<std::size_t>(i)].source == RangeSource::Protocol);
        CHECK(c.robot.joints[i].lower == -pmax);
        CHECK(c.robot.joints[i].upper == pmax);
    }
    CHECK_FALSE(c.joint_ranges[1].continuous);
    CHECK(c.joint_ranges[1].source == RangeSource::Model);
    // one note per continuous joint, naming the file, the joint, the range and its source
    REQUIRE(c.notes.size() == 4);
    CHECK_THAT(c.notes[0], Contains(kData + "/kinova_j2s6s200.urdf: joint 1 'j2s6s200_joint_1' (continuous): "
                                            "position range [-7, 7] rad, the drive protocol's position range"));
    CHECK_THAT(c.notes[3], Contains("joint 6 'j2s6s200_joint_6' (continuous)"));
    // the built-in KR16-2 and a URDF of revolute joints: nothing to tell
    CHECK(load_ok("").notes.empty());
    CHECK(load_ok("robot:\n  urdf: kuka_kr16_2.urdf\n", kData).notes.empty());
}

TEST_CASE("robot.position_limits: the configured range wins, named and checked per joint", "[config]") {
    SECTION("continuous joints anywhere in the protocol range, revolute ones narrowed") {
        const AppConfig c = load_ok(kKinovaYaml +
                                        "  position_limits:\n    j2s6s200_joint_4: [-3, 3.5]\n"
                                        "    j2s6s200_joint_2: [1, 5]\n    j2s6s200_joint_6: [-7, 7]\n",
                                    kData);
        CHECK(c.robot.joints[3].lower == -3.0);
        CHECK(c.robot.joints[3].upper == 3.5);
        CHECK(c.joint_ranges[3].source == RangeSource::Config);
        CHECK(c.joint_ranges[3].continuous);
        CHECK(c.robot.joints[1].lower == 1.0);
        CHECK(c.robot.joints[1].upper == 5.0);
        CHECK(c.joint_ranges[1].source == RangeSource::Config);
        CHECK(c.joint_ranges[5].source == RangeSource::Config);
        CHECK(c.joint_ranges[0].source == RangeSource::Protocol);  // not overridden
        // the controller's joint box is the configured one
        RobotModel m;
        REQUIRE(build_model(c.robot, m) == ModelError::Ok);
        CHECK(m.limits.q_min[3] == -3.0);
        CHECK(m.limits.q_max[3] == 3.5);
        // notes: the 4 continuous joints and the revolute joint 2, in joint order
        REQUIRE(c.notes.size() == 5);
        CHECK_THAT(c.notes[1], Contains("joint 2 'j2s6s200_joint_2': position range [1, 5] rad, "
                                        "robot.position_limits of the configuration"));
        CHECK_THAT(c.notes[2], Contains("joint 4 'j2s6s200_joint_4' (continuous): position range [-3, 3.5] rad, "
                                        "robot.position_limits"));
    }
    SECTION("it wins over a continuous joint's own <limit lower upper> too") {
        // continuous_6r.urdf's joint_6 with lower/upper from the file
        const AppConfig a = load_ok("robot:\n  urdf: continuous_6r.urdf\n", kData);
        CHECK(a.joint_ranges[5].source == RangeSource::Protocol);
        const AppConfig b =
            load_ok("robot:\n  urdf: continuous_6r.urdf\n  position_limits: {joint_6: [-0.5, 6.5]}\n", kData);
        CHECK(b.robot.joints[5].lower == -0.5);
        CHECK(b.robot.joints[5].upper == 6.5);
        CHECK(b.joint_ranges[5].source == RangeSource::Config);
    }
    SECTION("the built-in KR16-2's joints by their names") {
        const AppConfig c = load_ok("robot:\n  position_limits:\n    A1: [-1, 1]\n");
        CHECK(c.robot.joints[0].lower == -1.0);
        CHECK(c.robot.joints[0].upper == 1.0);
        REQUIRE(c.notes.size() == 1);
        CHECK_THAT(c.notes[0], Contains("built-in KR16-2: joint 1 'A1': position range [-1, 1] rad"));
        const auto e = errors_of("robot:\n  position_limits:\n    A1: [-4, 1]\n");
        CHECK_THAT(message_for(e, "robot.position_limits.A1"),
                   Contains("joint 1 'A1': [-4, 1] rad is wider than its built-in limits") && Contains("test.yaml:3"));
    }
    SECTION("out of the protocol range, empty, or wider than a revolute joint: refused") {
        const auto e = errors_of(kKinovaYaml +
                                     "  position_limits:\n"
                                     "    j2s6s200_joint_1: [-7.5, 7]\n"
                                     "    j2s6s200_joint_4: [2, 2]\n"
                                     "    j2s6s200_joint_5: [3, -3]\n"
                                     "    j2s6s200_joint_6: [-180, 180]\n"
                                     "    j2s6s200_joint_2: [0.5, 5]\n"
                                     "    j2s6s200_joint_3: [1, 9]\n",
                                 kData);
        CHECK(e.size() == 6);
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_1"),
                   Contains("joint 1 'j2s6s200_joint_1': [-7.5, 7] rad lies outside the drive protocol's position "
                            "range [-7, 7] rad (what DRIVE_FB can carry)") &&
                       !Contains("did you mean") && Contains("test.yaml:6"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_4"),
                   Contains("joint 4 'j2s6s200_joint_4': lower must be < upper, got [2, 2] rad"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_5"),
                   Contains("joint 5 'j2s6s200_joint_5': lower must be < upper, got [3, -3] rad"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_6"),
                   Contains("outside the drive protocol's position range") &&
                       Contains("did you mean [-3.141592654, 3.141592654], i.e. [-180, 180] deg?"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_2"),
                   Contains("joint 2 'j2s6s200_joint_2': [0.5, 5] rad is wider than its URDF limits") &&
                       Contains("may only narrow"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_3"), Contains("outside the drive protocol's"));
    }
    SECTION("unknown joints, wrong shapes and types") {
        const auto e = errors_of(kKinovaYaml +
                                     "  position_limits:\n"
                                     "    j2s6s200_joint_44: [-1, 1]\n"
                                     "    j2s6s200_joint_1: 3\n"
                                     "    j2s6s200_joint_4: [-1, 1, 2]\n"
                                     "    j2s6s200_joint_5: [-1 rad, 1]\n",
                                 kData);
        CHECK(e.size() == 4);
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_44"),
                   Contains("unknown key (did you mean 'j2s6s200_joint_4'?)"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_1"),
                   Contains("joint 1 'j2s6s200_joint_1': must be a list of 2 numbers [lower, upper] in rad"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_4"), Contains("got a list of 3"));
        CHECK_THAT(message_for(e, "robot.position_limits.j2s6s200_joint_5[0]"), Contains("must be a number in rad"));
        const auto m = errors_of("robot:\n  position_limits: [1, 2]\n");
        CHECK_THAT(message_for(m, "robot.position_limits"), Contains("must be a mapping"));
    }
    SECTION("a URDF that does not load: no second message") {
        const auto e =
            errors_of("robot:\n  urdf: broken_prismatic.urdf\n  position_limits: {joint_1: [-9, 9]}\n", kData);
        CHECK(e.size() == 1);
        CHECK_THAT(e[0], Contains("robot.urdf: "));
    }
}

#else
TEST_CASE("robot.urdf is refused in a build without URDF support", "[config]") {
    const auto e = errors_of("robot:\n  urdf: kuka_kr16_2.urdf\n", kData);
    CHECK_THAT(message_for(e, "robot.urdf"), Contains("no URDF support"));
}
#endif  // CAMTRACK_HAVE_URDF
