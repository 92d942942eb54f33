// The installed-package check: build the built-in KR16-2 model, run one
// Controller::step and one proto::encode_sync (+ decode), check the results.
// Exit status 0 when everything holds, 1 otherwise (each failure is printed).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include <camtrack/controller.hpp>
#include <camtrack/hal/loopback.hpp>
#include <camtrack/protocol.hpp>

// usage requirement of camtrack::firmware: the firmware is built with it, and
// so must every user of its headers be (one definition of Eigen's types)
#ifndef EIGEN_NO_IO
#error "EIGEN_NO_IO is not set: camtrack::firmware did not bring its usage requirements"
#endif
#if __cplusplus < 201703L
#error "camtrack::firmware must bring C++17"
#endif

namespace {
int g_failed = 0;
void check(bool ok, const char* what) {
    std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
    if (!ok) ++g_failed;
}
}  // namespace

int main() {
    using namespace camtrack;
    std::printf("camtrack consumer: package version %s, data in %s\n", CONSUMER_FOUND_VERSION, CONSUMER_DATA_DIR);
    check(std::string(CONSUMER_FOUND_VERSION).rfind("0.1", 0) == 0, "find_package(camtrack 0.1) found a 0.1.x");

    // the model and the controller
    RobotModel model;
    int bad = -1;
    check(build_model(kr16_spec(), model, &bad) == ModelError::Ok, "build_model(kr16_spec())");
    Controller controller;
    const ControllerParams params;
    check(controller.configure(model, params) == ParamError::Ok, "Controller::configure with the defaults");

    // a mid-range pose, the target 1 m off the camera axis: the step must move
    StepInput in;
    in.q << 0.0, -1.2, 1.5, 0.0, 0.8, 0.0;
    Kinematics k;
    forward_kinematics(model, in.q, k);
    in.target.p = Vec3(1.5, 0.8, 0.6);
    const double err_before = view_error(k, in.target);
    StepOutput out;
    controller.step(in, out);
    bool finite = true, within = true;
    const VecJ dq_max = controller.max_increment_change();  // from rest: bounded by a_max T^2
    for (int i = 0; i < kJoints; ++i) {
        finite = finite && std::isfinite(out.dq[i]);
        within = within && std::fabs(out.dq[i]) <= dq_max[i] + 1e-12;
    }
    check(finite, "Controller::step: finite increment");
    check(within, "Controller::step: |dq_i - 0| <= a_max,i T^2 from rest");
    check(out.dq.norm() > 0.0, "Controller::step: the arm moves toward the target");
    check(std::fabs(out.dq[5]) == 0.0, "Controller::step: A6 (mobility 0 by default) does not move");
    check(std::isfinite(err_before) && err_before > 0.1, "view_error: the target is off the view axis");
    // the direction is right: stepping a few cycles reduces the view error
    StepInput s = in;
    for (int n = 0; n < 50; ++n) {
        controller.step(s, out);
        s.q += out.dq;
        s.dq_prev = out.dq;
    }
    forward_kinematics(model, s.q, k);
    check(view_error(k, in.target) < err_before, "50 steps reduce the view error");

    // the protocol: SYNC for cycle 0x1234 in Tracking, counter 5
    const proto::Ids ids;
    check(proto::valid(ids), "proto::valid(default ids)");
    hal::CanFrame f;
    proto::Sync sync;
    sync.state = proto::ControllerState::Tracking;
    sync.cycle = 0x1234;
    check(proto::encode_sync(ids, sync, 5, f) == proto::EncodeResult::Ok, "proto::encode_sync");
    check(f.id == 0x080 && f.len == proto::kLenSync, "SYNC: id 0x080, DLC 4");
    check(f.data[0] == proto::frame_crc(f), "SYNC: data[0] is the frame CRC");
    proto::Message m;
    check(proto::decode(ids, f, m) == proto::DecodeResult::Ok, "proto::decode(SYNC)");
    check(m.kind == proto::Kind::Sync && m.counter == 5 && m.sync.cycle == 0x1234 &&
              m.sync.state == proto::ControllerState::Tracking,
          "decode(encode_sync(x)) == x");
    check(proto::encode_sync(ids, sync, 16, f) == proto::EncodeResult::OutOfRange, "encode_sync refuses counter 16");

    // the header-only HAL: two loopback endpoints carry the frame
    hal::ManualClock clock;
    hal::LoopbackBus a(&clock), b(&clock);
    check(a.connect(b), "LoopbackBus::connect");
    check(proto::encode_sync(ids, sync, 5, f) == proto::EncodeResult::Ok && a.send(f) == hal::IoResult::Ok,
          "LoopbackBus::send");
    hal::CanFrame r;
    check(b.receive(r) == hal::IoResult::Ok && r.id == f.id && r.data[0] == f.data[0], "LoopbackBus::receive");

    // the installed data files
    const std::string dbc = std::string(CONSUMER_DATA_DIR) + "/camtrack.dbc";
    std::ifstream in_dbc(dbc);
    std::string line;
    bool has_sync = false;
    while (std::getline(in_dbc, line)) has_sync = has_sync || line.find("SYNC") != std::string::npos;
    check(has_sync, "camtrack_DATA_DIR/camtrack.dbc describes SYNC");

    std::printf("camtrack consumer: %s\n", g_failed == 0 ? "all checks passed" : "FAILED");
    return g_failed == 0 ? 0 : 1;
}
