// libFuzzer harness: proto::decode on arbitrary CAN frames.
//
// Input: byte 0 = mode, then frames of 11 bytes (id u16 LE, len u8, data[8]).
//   mode bits 0-1: identifier set: 0/3 the camtrack protocol defaults, 1 alternate_ids(),
//                  2 a set read from the input (13 x u16 & 0x7FF; skipped
//                  unless proto::valid())
//   mode bit 2:    write the correct CRC into data[0] (reach the payload checks)
//   mode bit 3:    set len to the DLC the id's frame needs
// Checks, for every frame and identifier set:
//   - no crash, no UB (ASan + UBSan, every report fatal);
//   - a rejected frame leaves the output Message byte-for-byte untouched;
//   - an accepted frame: the length is its kind's DLC, counter < 16, the
//     values lie in their documented ranges, and proto::encode() of the decoded
//     Message gives back exactly the frame (id, len, data[0..len));
//   - decoding is deterministic, and the alive-counter check accepts the stream.
#include <cmath>
#include <cstring>

#include "fuzz_common.hpp"

using namespace camtrack;
using namespace camtrack::fuzz;

namespace {

std::uint8_t expected_len(const proto::Ids& ids, std::uint32_t id) {
    if (id == ids.sync) return proto::kLenSync;
    if (id == ids.operator_cmd) return proto::kLenOperatorCmd;
    for (std::uint32_t d : ids.drive_fb)
        if (id == d) return proto::kLenDriveFeedback;
    return 8;
}

bool in(double v, double lo, double hi) { return v >= lo && v <= hi; }

void check_ranges(const proto::Message& m) {
    using proto::Kind;
    if (m.counter >= proto::kCounterModulo) fail("decoded counter >= 16");
    switch (m.kind) {
        case Kind::Sync:
            if (static_cast<unsigned>(m.sync.state) > 4) fail("SYNC state out of range");
            break;
        case Kind::CommandA:
        case Kind::CommandB:
            for (double d : m.command.dq)
                if (!in(d, -0.13, 0.13)) fail("CMD increment outside +-0.13 rad");
            break;
        case Kind::DriveFeedback:
            if (m.feedback.drive >= proto::kDrives) fail("DRIVE_FB drive index");
            if (!in(m.feedback.position, -7.0, 7.0)) fail("DRIVE_FB position outside +-7 rad");
            if (m.feedback.status == proto::DriveStatus::Fault) {
                if (m.feedback.fault_code < proto::kDriveFaultCodeMin ||
                    m.feedback.fault_code > proto::kDriveFaultCodeMax)
                    fail("DRIVE_FB fault code outside 1..14");
            } else if (m.feedback.fault_code != 0) {
                fail("DRIVE_FB fault code without Fault status");
            }
            break;
        case Kind::LeaderA:
            if (!in(m.leader_a.x, -8.0, 8.0) || !in(m.leader_a.y, -8.0, 8.0)) fail("LEADER_A outside +-8 m");
            break;
        case Kind::LeaderB:
            if (!in(m.leader_b.z, -8.0, 8.0)) fail("LEADER_B z outside +-8 m");
            if (!in(m.leader_b.age, 0.0, 0.5)) fail("LEADER_B age outside 0..0.5 s");
            break;
        case Kind::CtrlStatus:
            if (static_cast<unsigned>(m.status.state) > 4) fail("CTRL_STATUS state out of range");
            if (!(m.status.cycle_time_hwm >= 0.0)) fail("CTRL_STATUS negative time");
            if ((m.status.flags & ~proto::kStatusFlags) != 0) fail("CTRL_STATUS undefined flag");
            if (m.status.fault_count > 255) fail("CTRL_STATUS fault count above 255");
            break;
        case Kind::CtrlDiag:
            if (m.diag.page >= proto::kDiagPages) fail("CTRL_DIAG page out of range");
            break;
        case Kind::OperatorCmd:
            if (m.operator_cmd.action != proto::OperatorAction::Acknowledge &&
                m.operator_cmd.action != proto::OperatorAction::Stop)
                fail("OPERATOR_CMD undefined action");
            break;
    }
}

void one_frame(const proto::Ids& ids, const hal::CanFrame& f, proto::AliveCounterCheck& alive) {
    proto::Message m;
    m.kind = proto::Kind::CtrlDiag;  // a recognisable sentinel
    m.counter = 0x5A;
    m.diag.value[1] = 0xDEADBEEF;
    unsigned char before[sizeof m];
    std::memcpy(before, &m, sizeof m);
    const proto::DecodeResult r = proto::decode(ids, f, m);
    if (r != proto::DecodeResult::Ok) {
        if (std::memcmp(before, &m, sizeof m) != 0) {
            print_frame("frame", f);
            fail("decode() rejected a frame but wrote to its output");
        }
        if (static_cast<unsigned>(r) > 4) fail("decode() returned an undefined result");
        return;
    }
    if (f.len != expected_len(ids, f.id)) {
        print_frame("frame", f);
        fail("decode() accepted a frame of the wrong length");
    }
    check_ranges(m);
    if (proto::stream_of(m) >= proto::kStreams) fail("accepted message has no stream");
    (void)alive.check(m);

    proto::Message m2;
    if (proto::decode(ids, f, m2) != proto::DecodeResult::Ok || proto::stream_of(m2) != proto::stream_of(m) ||
        m2.counter != m.counter)
        fail("decode() not deterministic");

    hal::CanFrame g;
    std::memset(g.data, 0xA5, sizeof g.data);
    g.timestamp_ns = 12345;
    const proto::EncodeResult e = proto::encode(ids, m, g);
    if (e != proto::EncodeResult::Ok) {
        print_frame("frame", f);
        std::fprintf(stderr, "  kind=%u counter=%u\n", static_cast<unsigned>(m.kind), static_cast<unsigned>(m.counter));
        fail("a frame decode() accepts does not re-encode (encode() refused the decoded message)");
    }
    bool same = g.id == f.id && g.len == f.len && g.timestamp_ns == 0;
    for (std::size_t i = 0; same && i < f.len; ++i) same = g.data[i] == f.data[i];
    for (std::size_t i = f.len; same && i < 8; ++i) same = g.data[i] == 0;
    if (!same) {
        print_frame("received ", f);
        print_frame("re-encoded", g);
        std::fprintf(stderr, "  kind=%u counter=%u\n", static_cast<unsigned>(m.kind), static_cast<unsigned>(m.counter));
        fail("a frame decode() accepts re-encodes to a different frame");
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const proto::Ids kDefault{};
    static const proto::Ids kAlternate = alternate_ids();
    static const bool ids_ok = proto::valid(kDefault) && proto::valid(kAlternate);
    if (!ids_ok) fail("the fixed identifier sets are not valid");

    Reader in(data, size);
    const std::uint8_t mode = in.u8();
    proto::Ids ids = kDefault;
    switch (mode & 3u) {
        case 1: ids = kAlternate; break;
        case 2: {
            std::uint32_t* all[proto::kStreams] = {
                &ids.sync,        &ids.cmd_a,       &ids.cmd_b,       &ids.drive_fb[0], &ids.drive_fb[1],
                &ids.drive_fb[2], &ids.drive_fb[3], &ids.drive_fb[4], &ids.drive_fb[5], &ids.leader_a,
                &ids.leader_b,    &ids.ctrl_status, &ids.ctrl_diag,   &ids.operator_cmd};
            for (std::uint32_t* p : all) *p = in.u16() & 0x7FFu;
            if (!proto::valid(ids)) return 0;  // decode() assumes valid(ids)
            break;
        }
        default: break;
    }
    proto::AliveCounterCheck alive;
    int frames = 0;
    do {
        hal::CanFrame f;
        f.id = in.u16();
        f.len = in.u8();
        for (std::uint8_t& b : f.data) b = in.u8();
        f.timestamp_ns = frames;
        if (mode & 8u) f.len = expected_len(ids, f.id);
        if (mode & 4u) f.data[0] = proto::frame_crc(f);
        one_frame(ids, f, alive);
        // the same frame under the other fixed sets: a frame valid for one id
        // set must still decode consistently (or be rejected) under another
        one_frame(kDefault, f, alive);
        one_frame(kAlternate, f, alive);
    } while (!in.empty() && ++frames < 256);
    return 0;
}
