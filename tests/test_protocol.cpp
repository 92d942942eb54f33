// Host tests of the drive-bus protocol encoder/decoder (firmware/src/protocol.cpp).
// (The alive-counter checker: test_alive_counter.cpp.)
#include <catch2/catch.hpp>

#include <cstring>
#include <initializer_list>
#include <limits>
#include <vector>

#include "camtrack/protocol.hpp"
#include "protocol_samples.hpp"

using namespace camtrack;
using namespace camtrack::proto;
using namespace camtrack::test;

namespace {

const Ids kIds{};

hal::CanFrame make(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
    hal::CanFrame f;
    f.id = id;
    for (std::uint8_t b : bytes) f.data[f.len++] = b;
    return f;
}

bool same(const hal::CanFrame& a, const hal::CanFrame& b) {
    return a.id == b.id && a.len == b.len && std::memcmp(a.data, b.data, 8) == 0 && a.timestamp_ns == b.timestamp_ns;
}

/// Set a bit field of a frame by hand (DBC Intel layout) and re-seal its CRC.
hal::CanFrame with_field(hal::CanFrame f, unsigned start, unsigned len, std::uint64_t value) {
    std::uint64_t v = 0;
    for (unsigned i = 0; i < 8; ++i) v |= std::uint64_t{f.data[i]} << (8 * i);
    const std::uint64_t mask = ((std::uint64_t{1} << len) - 1) << start;
    v = (v & ~mask) | ((value << start) & mask);
    for (unsigned i = 0; i < f.len; ++i) f.data[i] = static_cast<std::uint8_t>(v >> (8 * i));
    f.data[0] = frame_crc(f);
    return f;
}

Message round_trip(const Message& in) {
    hal::CanFrame f;
    REQUIRE(encode(kIds, in, f) == EncodeResult::Ok);
    Message out;
    REQUIRE(decode(kIds, f, out) == DecodeResult::Ok);
    CHECK(out.kind == in.kind);
    CHECK(out.counter == in.counter);
    return out;
}

std::vector<std::uint32_t> all_ids(const Ids& ids) {
    return {ids.sync,        ids.cmd_a,       ids.cmd_b,       ids.drive_fb[0], ids.drive_fb[1],
            ids.drive_fb[2], ids.drive_fb[3], ids.drive_fb[4], ids.drive_fb[5], ids.leader_a,
            ids.leader_b,    ids.ctrl_status, ids.ctrl_diag,   ids.operator_cmd};
}

}  // namespace

// ----------------------------------------------------------------------- CRC

TEST_CASE("CRC-8/SAE-J1850 matches the catalogue check value", "[protocol][crc]") {
    const char* check = "123456789";
    // reveng catalogue, CRC-8/SAE-J1850: width=8 poly=0x1d init=0xff refin=false
    // refout=false xorout=0xff check=0x4b.
    CHECK(crc8(reinterpret_cast<const std::uint8_t*>(check), 9) == 0x4B);
    CHECK(crc8(nullptr, 0) == 0x00);  // init 0xFF xor xorout 0xFF
}

TEST_CASE("frame CRC covers the data ID and bytes 1..len-1", "[protocol][crc]") {
    hal::CanFrame f = make(0x123, {0x00, 0xAA, 0xBB});
    const std::uint8_t bytes[4] = {0x23, 0x01, 0xAA, 0xBB};
    CHECK(frame_crc(f) == crc8(bytes, 4));
    f.data[0] = 0x55;  // byte 0 itself is not covered
    CHECK(frame_crc(f) == crc8(bytes, 4));
}

TEST_CASE("encoder output matches hand-packed golden frames", "[protocol][golden]") {
    // The same frames are hand-packed in tests/tools/test_candump_decode.py.
    hal::CanFrame f;
    REQUIRE(encode_sync(kIds, {ControllerState::Tracking, 0x1234, true}, 5, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x080, {0xBF, 0x15, 0x34, 0x12, 0x01})));

    REQUIRE(encode_command(kIds, CommandGroup::A, {true, {0.13, -0.13, 2e-6}}, 7, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x100, {0xAF, 0x17, 0xBD, 0x1F, 0x86, 0xC0, 0x00, 0x00})));

    // Fault code 9 = drive-state nibble 10.
    REQUIRE(encode_drive_feedback(kIds, {2, DriveStatus::Fault, -1.5, 9}, 15, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x183, {0x95, 0xAF, 0xA0, 0x1C, 0xE9})));

    REQUIRE(encode_leader_a(kIds, {true, 1.25, -0.5}, 3, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x200, {0x6B, 0x13, 0xD0, 0x12, 0x13, 0xE0, 0x5E, 0xF8})));

    REQUIRE(encode_leader_b(kIds, {2.0, 0.012}, 3, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x201, {0x63, 0x03, 0x80, 0x84, 0x1E, 0xB0, 0x04, 0x00})));

    // fault 0x11 active, last fault 7, 300 faults (sent saturated at 255), awaiting acknowledge
    REQUIRE(encode_ctrl_status(kIds, {ControllerState::Holding, 0x11, 7, 300, kStatusAwaitingAck, 0.001234}, 9, f) ==
            EncodeResult::Ok);
    CHECK(same(f, make(0x300, {0xFA, 0x29, 0x11, 0x07, 0xFF, 0x02, 0xD2, 0x04})));

    REQUIRE(encode_operator_cmd(kIds, {OperatorAction::Acknowledge}, 3, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x302, {0xEA, 0x13, 0x00, 0x00})));
    REQUIRE(encode_operator_cmd(kIds, {OperatorAction::Stop}, 2, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x302, {0x4D, 0x22, 0x00, 0x00})));

    REQUIRE(encode_ctrl_diag(kIds, {1, {1, 2, 65535}}, 0, f) == EncodeResult::Ok);
    CHECK(same(f, make(0x301, {0xA5, 0x10, 0x01, 0x00, 0x02, 0x00, 0xFF, 0xFF})));
}

TEST_CASE("the data ID CRC separates all id pairs but 7 differences", "[protocol][crc]") {
    // docs/protocol.md lists the id XOR patterns an 8-bit CRC cannot see.
    const std::vector<std::uint32_t> blind = {0x183, 0x21B, 0x398, 0x436, 0x5B5, 0x62D, 0x7AE};
    hal::CanFrame good;
    REQUIRE(encode_ctrl_diag(kIds, {3, {11, 22, 33}}, 4, good) == EncodeResult::Ok);
    std::vector<std::uint32_t> undetected;
    for (std::uint32_t d = 1; d <= 0x7FF; ++d) {
        hal::CanFrame f = good;
        f.id = good.id ^ d;
        if (frame_crc(f) == good.data[0]) undetected.push_back(d);
    }
    CHECK(undetected == blind);
}

// ----------------------------------------------------------------------- ids

TEST_CASE("Ids validity", "[protocol][ids]") {
    CHECK(valid(Ids{}));
    Ids ids;
    ids.leader_b = ids.cmd_a;
    CHECK_FALSE(valid(ids));
    ids = Ids{};
    ids.ctrl_diag = 0x800;
    CHECK_FALSE(valid(ids));
    ids = Ids{};
    ids.ctrl_diag = 0x7FF;
    CHECK(valid(ids));
    ids = Ids{};
    ids.sync = 0x083;  // 0x083 ^ 0x100 = 0x183: the CRC cannot tell these data IDs apart
    CHECK_FALSE(valid(ids));
}

// -------------------------------------------------------------- round trips

TEST_CASE("quantization: rounding, limits and exact re-quantization", "[protocol][quant]") {
    std::int32_t raw = 99;
    CHECK(quantize_increment(0.13, raw) == EncodeResult::Ok);
    CHECK(raw == 65000);
    CHECK(quantize_increment(-0.13, raw) == EncodeResult::Ok);
    CHECK(raw == -65000);
    CHECK(quantize_increment(2e-6, raw) == EncodeResult::Ok);
    CHECK(raw == 1);
    CHECK(quantize_increment(0.9e-6, raw) == EncodeResult::Ok);
    CHECK(raw == 0);
    CHECK(quantize_increment(1e-6, raw) == EncodeResult::Ok);  // half a step: away from zero
    CHECK(raw == 1);
    CHECK(quantize_increment(-1e-6, raw) == EncodeResult::Ok);
    CHECK(raw == -1);
    raw = 99;
    CHECK(quantize_increment(0.13 + 2e-6, raw) == EncodeResult::OutOfRange);
    CHECK(quantize_increment(-0.13 - 2e-6, raw) == EncodeResult::OutOfRange);
    CHECK(quantize_increment(std::numeric_limits<double>::quiet_NaN(), raw) == EncodeResult::OutOfRange);
    CHECK(quantize_increment(std::numeric_limits<double>::infinity(), raw) == EncodeResult::OutOfRange);
    CHECK(quantize_increment(-1e300, raw) == EncodeResult::OutOfRange);
    CHECK(raw == 99);
    CHECK(quantize_increment(0.1300009, raw) == EncodeResult::Ok);  // the check is on the quantized value
    CHECK(raw == 65000);
    CHECK(quantize_increment(0.1300015, raw) == EncodeResult::OutOfRange);
    CHECK(increment_from_raw(65000) == 0.13);
    CHECK(increment_from_raw(-1) == -2e-6);

    // Every valid raw increment survives from_raw -> quantize unchanged.
    bool all_exact = true;
    for (std::int32_t r = kIncrementScale.raw_min; r <= kIncrementScale.raw_max; ++r) {
        std::int32_t back = 0;
        all_exact = all_exact && quantize_increment(increment_from_raw(r), back) == EncodeResult::Ok && back == r;
    }
    CHECK(all_exact);
}

TEST_CASE("round trips at minimum, maximum and one resolution step", "[protocol][roundtrip]") {
    Message m;
    m.counter = 15;

    SECTION("SYNC") {
        m.kind = Kind::Sync;
        for (auto state : {ControllerState::Startup, ControllerState::Fault}) {
            for (std::uint16_t c : {std::uint16_t{0}, std::uint16_t{1}, std::uint16_t{65535}}) {
                m.sync = {state, c};
                const Message r = round_trip(m);
                CHECK(r.sync.state == state);
                CHECK(r.sync.cycle == c);
            }
        }
    }
    SECTION("CMD_A / CMD_B") {
        for (Kind k : {Kind::CommandA, Kind::CommandB}) {
            m.kind = k;
            for (double a : {-0.13, -2e-6, 0.0, 2e-6, 0.13}) {
                for (bool en : {false, true}) {
                    m.command = {en, {a, -a, a}};
                    const Message r = round_trip(m);
                    CHECK(r.command.enable == en);
                    CHECK(r.command.dq[0] == a);
                    CHECK(r.command.dq[1] == -a);
                    CHECK(r.command.dq[2] == a);
                }
            }
        }
    }
    SECTION("DRIVE_FB") {
        m.kind = Kind::DriveFeedback;
        struct State {
            DriveStatus status;
            std::uint8_t fault;
            std::uint8_t nibble;  // bits 12-15 on the bus
        };
        const State states[] = {{DriveStatus::Disabled, 0, 0}, {DriveStatus::Enabled, 0, 1},
                                {DriveStatus::Fault, 1, 2},    {DriveStatus::Fault, 2, 3},
                                {DriveStatus::Fault, 13, 14},  {DriveStatus::Fault, 14, 15}};
        for (std::uint8_t d = 0; d < kDrives; ++d) {
            for (double p : {-7.0, -1e-6, 0.0, 1e-6, 7.0}) {
                for (const State& st : states) {
                    m.feedback = {d, st.status, p, st.fault};
                    hal::CanFrame f;
                    REQUIRE(encode(kIds, m, f) == EncodeResult::Ok);
                    CHECK(f.len == 5);
                    CHECK((f.data[1] >> 4) == st.nibble);
                    const Message r = round_trip(m);
                    CHECK(r.feedback.drive == d);
                    CHECK(r.feedback.status == st.status);
                    CHECK(r.feedback.position == p);
                    CHECK(r.feedback.fault_code == st.fault);
                }
            }
        }
    }
    SECTION("LEADER_A / LEADER_B") {
        for (double p : {-8.0, -1e-6, 0.0, 1e-6, 8.0}) {
            m.kind = Kind::LeaderA;
            m.leader_a = {true, p, -p};
            Message r = round_trip(m);
            CHECK(r.leader_a.valid);
            CHECK(r.leader_a.x == p);
            CHECK(r.leader_a.y == -p);
            m.kind = Kind::LeaderB;
            m.leader_b = {p, 0.0};
            r = round_trip(m);
            CHECK(r.leader_b.z == p);
        }
        for (double age : {0.0, 1e-5, 0.49999, 0.5}) {
            m.kind = Kind::LeaderB;
            m.leader_b = {0.0, age};
            CHECK(round_trip(m).leader_b.age == age);
        }
    }
    SECTION("CTRL_STATUS") {
        m.kind = Kind::CtrlStatus;
        m.status = {ControllerState::Fault, 255, 254, 255, kStatusAutoRecovery | kStatusAwaitingAck, 0.065535};
        Message r = round_trip(m);
        CHECK(r.status.state == ControllerState::Fault);
        CHECK(r.status.fault_code == 255);
        CHECK(r.status.last_fault == 254);
        CHECK(r.status.fault_count == 255);
        CHECK(r.status.flags == (kStatusAutoRecovery | kStatusAwaitingAck));
        CHECK(r.status.cycle_time_hwm == 0.065535);
        m.status = {ControllerState::Startup, 0, 0, 0, 0, 1e-6};
        r = round_trip(m);
        CHECK(r.status.fault_count == 0);
        CHECK(r.status.flags == 0);
        CHECK(r.status.cycle_time_hwm == 1e-6);
        // Saturating fields.
        m.status = {ControllerState::Tracking, 0, 0, 1000000, 0, 1.0};
        r = round_trip(m);
        CHECK(r.status.fault_count == 255);
        CHECK(r.status.cycle_time_hwm == 0.065535);
    }
    SECTION("OPERATOR_CMD, both actions; SYNC fault reset") {
        m.kind = Kind::OperatorCmd;
        for (OperatorAction a : {OperatorAction::Acknowledge, OperatorAction::Stop}) {
            m.operator_cmd = {a};
            CHECK(round_trip(m).operator_cmd.action == a);
        }
        m.kind = Kind::Sync;
        for (bool reset : {false, true}) {
            m.sync = {ControllerState::Fault, 77, reset};
            CHECK(round_trip(m).sync.fault_reset == reset);
        }
    }
    SECTION("CTRL_DIAG, every page") {
        m.kind = Kind::CtrlDiag;
        for (std::uint8_t page = 0; page < kDiagPages; ++page) {
            m.diag = {page, {0, 1, 65535}};
            Message r = round_trip(m);
            CHECK(r.diag.page == page);
            CHECK(r.diag.value[0] == 0);
            CHECK(r.diag.value[1] == 1);
            CHECK(r.diag.value[2] == 65535);
            m.diag = {page, {65536, 0xFFFFFFFFU, 70000}};  // saturating counters
            r = round_trip(m);
            CHECK(r.diag.value[0] == 65535);
            CHECK(r.diag.value[1] == 65535);
            CHECK(r.diag.value[2] == 65535);
        }
    }
    SECTION("every alive counter value") {
        m.kind = Kind::Sync;
        for (std::uint8_t c = 0; c < kCounterModulo; ++c) {
            m.counter = c;
            CHECK(round_trip(m).counter == c);
        }
    }
}

// ------------------------------------------------------- encoder rejection

TEST_CASE("encoders reject out-of-range values and leave the frame untouched", "[protocol][encode]") {
    const hal::CanFrame sentinel = make(0x7AB, {1, 2, 3});
    hal::CanFrame f = sentinel;
    const double nan = std::numeric_limits<double>::quiet_NaN();

    CHECK(encode_sync(kIds, {ControllerState::Tracking, 0}, 16, f) == EncodeResult::OutOfRange);
    CHECK(encode_sync(kIds, {static_cast<ControllerState>(5), 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_command(kIds, CommandGroup::B, {true, {0.0, 0.130002, 0.0}}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_command(kIds, CommandGroup::A, {true, {0.0, 0.0, nan}}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_command(kIds, static_cast<CommandGroup>(2), {}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {6, DriveStatus::Enabled, 0.0, 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, static_cast<DriveStatus>(3), 0.0, 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, static_cast<DriveStatus>(3), 0.0, 1}, 0, f) == EncodeResult::OutOfRange);
    // The fault code must match the status: 1..14 with Fault, 0 otherwise.
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Fault, 0.0, 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Fault, 0.0, 15}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Fault, 0.0, 255}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Enabled, 0.0, 1}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Disabled, 0.0, 14}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Disabled, 0.0, 255}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Fault, 7.000001, 1}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Enabled, 7.000001, 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_drive_feedback(kIds, {0, DriveStatus::Enabled, -7.000001, 0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_leader_a(kIds, {true, 8.000001, 0.0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_leader_a(kIds, {true, 0.0, -8.000001}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_leader_b(kIds, {8.000001, 0.0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_leader_b(kIds, {0.0, 0.50001}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_leader_b(kIds, {0.0, -1e-5}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_ctrl_status(kIds, {ControllerState::Fault, 0, 0, 0, 0, -1e-6}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_ctrl_status(kIds, {ControllerState::Fault, 0, 0, 0, 0, nan}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_ctrl_status(kIds, {ControllerState::Fault, 0, 0, 0, 0x08, 0.0}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_ctrl_status(kIds, {static_cast<ControllerState>(5), 0, 0, 0, 0, 0.0}, 0, f) ==
          EncodeResult::OutOfRange);
    CHECK(encode_ctrl_diag(kIds, {kDiagPages, {0, 0, 0}}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_operator_cmd(kIds, {static_cast<OperatorAction>(0)}, 0, f) == EncodeResult::OutOfRange);
    CHECK(encode_operator_cmd(kIds, {static_cast<OperatorAction>(3)}, 0, f) == EncodeResult::OutOfRange);
    CHECK(same(f, sentinel));
}

// ------------------------------------------------------- decoder rejection

TEST_CASE("decode rejects wrong lengths", "[protocol][decode]") {
    for (const Message& m : samples()) {
        hal::CanFrame good;
        REQUIRE(encode(kIds, m, good) == EncodeResult::Ok);
        for (std::uint8_t len = 0; len <= 8; ++len) {
            if (len == good.len) continue;
            hal::CanFrame f = good;
            f.len = len;
            for (unsigned i = len; i < 8; ++i) f.data[i] = 0;
            if (len > 0) f.data[0] = frame_crc(f);  // a sealed CRC does not help
            Message out;
            out.counter = 99;
            CHECK(decode(kIds, f, out) == DecodeResult::WrongLength);
            CHECK(out.counter == 99);
        }
    }
}

TEST_CASE("decode rejects every single-bit error", "[protocol][decode]") {
    for (const Message& m : samples()) {
        hal::CanFrame good;
        REQUIRE(encode(kIds, m, good) == EncodeResult::Ok);
        Message out;
        REQUIRE(decode(kIds, good, out) == DecodeResult::Ok);
        for (unsigned bit = 0; bit < 8U * good.len; ++bit) {
            hal::CanFrame f = good;
            f.data[bit / 8] = static_cast<std::uint8_t>(f.data[bit / 8] ^ (1U << (bit % 8)));
            out.counter = 99;
            INFO("id " << good.id << " bit " << bit);
            CHECK(decode(kIds, f, out) == DecodeResult::CrcMismatch);
            CHECK(out.counter == 99);
        }
    }
}

TEST_CASE("decode rejects a valid frame re-sent under another id", "[protocol][decode]") {
    for (const Message& m : samples()) {
        hal::CanFrame good;
        REQUIRE(encode(kIds, m, good) == EncodeResult::Ok);
        for (std::uint32_t id : all_ids(kIds)) {
            if (id == good.id) continue;
            hal::CanFrame f = good;
            f.id = id;
            Message out;
            const DecodeResult r = decode(kIds, f, out);
            INFO("frame of " << good.id << " under " << id);
            CHECK((r == DecodeResult::CrcMismatch || r == DecodeResult::WrongLength));
        }
    }
}

TEST_CASE("decode rejects unknown ids", "[protocol][decode]") {
    // Unused ids inside the filter windows, and elsewhere.
    for (std::uint32_t id : {0x000U, 0x081U, 0x102U, 0x180U, 0x187U, 0x202U, 0x303U, 0x7FFU, 0x800U}) {
        hal::CanFrame f = make(id, {0, 0, 0, 0, 0, 0, 0, 0});
        f.data[0] = frame_crc(f);
        Message out;
        CHECK(decode(kIds, f, out) == DecodeResult::UnknownId);
    }
}

TEST_CASE("decode rejects out-of-range values and set reserved bits", "[protocol][decode]") {
    hal::CanFrame f;
    Message out;
    auto reject = [&](const hal::CanFrame& bad) {
        out.counter = 99;
        const DecodeResult r = decode(kIds, bad, out);
        CHECK(out.counter == 99);
        return r;
    };
    auto accept = [&](const hal::CanFrame& ok) { return decode(kIds, ok, out); };

    REQUIRE(encode_sync(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(accept(with_field(f, 12, 4, 4)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 12, 4, 5)) == DecodeResult::OutOfRange);
    CHECK(reject(with_field(f, 12, 4, 15)) == DecodeResult::OutOfRange);

    REQUIRE(encode_command(kIds, CommandGroup::A, {}, 0, f) == EncodeResult::Ok);
    for (unsigned start : {13U, 30U, 47U}) {
        CHECK(accept(with_field(f, start, 17, 65000)) == DecodeResult::Ok);
        CHECK(accept(with_field(f, start, 17, 0x20000 - 65000)) == DecodeResult::Ok);
        CHECK(reject(with_field(f, start, 17, 65001)) == DecodeResult::OutOfRange);
        CHECK(reject(with_field(f, start, 17, 0x20000 - 65001)) == DecodeResult::OutOfRange);
        CHECK(reject(with_field(f, start, 17, 0x10000)) == DecodeResult::OutOfRange);  // raw -65536
    }

    REQUIRE(encode_drive_feedback(kIds, {5, DriveStatus::Enabled, 0.0, 0}, 0, f) == EncodeResult::Ok);
    CHECK(accept(with_field(f, 16, 24, 7000000)) == DecodeResult::Ok);
    CHECK(accept(with_field(f, 16, 24, 0x1000000 - 7000000)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 16, 24, 7000001)) == DecodeResult::OutOfRange);
    CHECK(reject(with_field(f, 16, 24, 0x1000000 - 7000001)) == DecodeResult::OutOfRange);

    REQUIRE(encode_leader_a(kIds, {}, 0, f) == EncodeResult::Ok);
    for (unsigned start : {16U, 40U}) {
        CHECK(accept(with_field(f, start, 24, 0x1000000 - 8000000)) == DecodeResult::Ok);
        CHECK(reject(with_field(f, start, 24, 8000001)) == DecodeResult::OutOfRange);
        CHECK(reject(with_field(f, start, 24, 0x1000000 - 8000001)) == DecodeResult::OutOfRange);
    }
    CHECK(reject(with_field(f, 13, 3, 1)) == DecodeResult::OutOfRange);  // reserved

    REQUIRE(encode_leader_b(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(reject(with_field(f, 16, 24, 8000001)) == DecodeResult::OutOfRange);
    CHECK(accept(with_field(f, 40, 16, 50000)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 40, 16, 50001)) == DecodeResult::OutOfRange);
    CHECK(reject(with_field(f, 12, 4, 1)) == DecodeResult::OutOfRange);  // reserved
    CHECK(reject(with_field(f, 56, 8, 1)) == DecodeResult::OutOfRange);  // reserved

    REQUIRE(encode_ctrl_status(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(reject(with_field(f, 12, 4, 5)) == DecodeResult::OutOfRange);
    CHECK(accept(with_field(f, 40, 8, 7)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 40, 8, 8)) == DecodeResult::OutOfRange);  // undefined flag

    REQUIRE(encode_ctrl_diag(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(accept(with_field(f, 12, 4, 6)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 12, 4, 7)) == DecodeResult::OutOfRange);

    REQUIRE(encode_sync(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(accept(with_field(f, 32, 1, 1)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 33, 7, 1)) == DecodeResult::OutOfRange);  // reserved

    REQUIRE(encode_operator_cmd(kIds, {}, 0, f) == EncodeResult::Ok);
    CHECK(accept(with_field(f, 12, 4, 2)) == DecodeResult::Ok);
    CHECK(reject(with_field(f, 12, 4, 0)) == DecodeResult::OutOfRange);
    CHECK(reject(with_field(f, 12, 4, 3)) == DecodeResult::OutOfRange);
    CHECK(reject(with_field(f, 16, 16, 1)) == DecodeResult::OutOfRange);  // reserved
}

TEST_CASE("DRIVE_FB drive-state nibble: every value decodes and re-encodes", "[protocol][decode]") {
    hal::CanFrame f;
    REQUIRE(encode_drive_feedback(kIds, {3, DriveStatus::Disabled, -2.5, 0}, 11, f) == EncodeResult::Ok);
    for (std::uint8_t nibble = 0; nibble < 16; ++nibble) {
        const hal::CanFrame in = with_field(f, 12, 4, nibble);
        Message out;
        INFO("nibble " << int{nibble});
        REQUIRE(decode(kIds, in, out) == DecodeResult::Ok);
        CHECK(out.feedback.drive == 3);
        CHECK(out.feedback.position == -2.5);
        CHECK(out.counter == 11);
        if (nibble == 0) {
            CHECK(out.feedback.status == DriveStatus::Disabled);
            CHECK(out.feedback.fault_code == 0);
        } else if (nibble == 1) {
            CHECK(out.feedback.status == DriveStatus::Enabled);
            CHECK(out.feedback.fault_code == 0);
        } else {
            CHECK(out.feedback.status == DriveStatus::Fault);
            CHECK(out.feedback.fault_code == nibble - 1);
        }
        hal::CanFrame back;
        REQUIRE(encode(kIds, out, back) == EncodeResult::Ok);
        CHECK(same(back, in));
    }
}

TEST_CASE("decode rejects DRIVE_FB in the old 6-byte layout", "[protocol][decode]") {
    // Before the change: DLC 6, status 0..2 in bits 12-15, fault code in byte 5.
    // Sealed with a correct CRC over all 6 bytes: still only the length decides.
    for (std::uint8_t d = 0; d < kDrives; ++d) {
        for (std::uint8_t fault : {std::uint8_t{0}, std::uint8_t{0x2A}}) {
            hal::CanFrame f = make(kIds.drive_fb[d], {0x00, 0x1F, 0xA0, 0x1C, 0xE9, fault});
            f.data[0] = frame_crc(f);
            Message out;
            out.counter = 99;
            CHECK(decode(kIds, f, out) == DecodeResult::WrongLength);
            CHECK(out.counter == 99);
        }
    }
}

TEST_CASE("decode with configured ids", "[protocol][ids]") {
    Ids ids;
    ids.drive_fb[4] = 0x555;
    REQUIRE(valid(ids));
    hal::CanFrame f;
    REQUIRE(encode_drive_feedback(ids, {4, DriveStatus::Enabled, 0.5, 0}, 1, f) == EncodeResult::Ok);
    CHECK(f.id == 0x555);
    Message out;
    REQUIRE(decode(ids, f, out) == DecodeResult::Ok);
    CHECK(out.kind == Kind::DriveFeedback);
    CHECK(out.feedback.drive == 4);
    CHECK(stream_of(out) == 7);
    CHECK(decode(kIds, f, out) == DecodeResult::UnknownId);
}
