// One valid message of every kind, for the tests of the protocol's encoder and
// decoder (test_protocol.cpp) and of the alive-counter checker (test_alive_counter.cpp).
#pragma once

#include <vector>

#include "camtrack/protocol.hpp"

namespace camtrack::test {

/// One valid message of every kind (and every feedback id).
inline std::vector<proto::Message> samples() {
    using namespace camtrack::proto;
    std::vector<Message> v;
    Message m;
    m.counter = 6;
    m.kind = Kind::Sync;
    m.sync = {ControllerState::Tracking, 42};
    v.push_back(m);
    m.kind = Kind::CommandA;
    m.command = {true, {0.01, -0.02, 0.03}};
    v.push_back(m);
    m.kind = Kind::CommandB;
    v.push_back(m);
    m.kind = Kind::DriveFeedback;
    // One per id, covering the drive-state nibble's disabled, enabled and fault ends.
    const DriveStatus status[kDrives] = {DriveStatus::Disabled, DriveStatus::Enabled, DriveStatus::Fault,
                                         DriveStatus::Fault,    DriveStatus::Fault,   DriveStatus::Enabled};
    const std::uint8_t fault[kDrives] = {0, 0, 1, 14, 7, 0};
    for (std::uint8_t d = 0; d < kDrives; ++d) {
        m.feedback = {d, status[d], 1.0 + d, fault[d]};
        v.push_back(m);
    }
    m.kind = Kind::LeaderA;
    m.leader_a = {true, 1.0, -2.0};
    v.push_back(m);
    m.kind = Kind::LeaderB;
    m.leader_b = {3.0, 0.004};
    v.push_back(m);
    m.kind = Kind::CtrlStatus;
    m.status = {ControllerState::Holding, 7, 3, 4, kStatusAwaitingAck, 0.0005};
    v.push_back(m);
    m.kind = Kind::CtrlDiag;
    m.diag = {2, {1, 2, 3}};
    v.push_back(m);
    m.kind = Kind::OperatorCmd;
    m.operator_cmd = {OperatorAction::Stop};
    v.push_back(m);
    return v;
}

}  // namespace camtrack::test
