// CANopen (CiA 301) frames and the CiA 402 state decoding of
// firmware/include/camtrack/canopen.hpp, against frames packed by hand here
// from the standards' layouts (expedited SDO command bytes 0x2F/0x2B/0x23/0x40,
// NMT, heartbeat, EMCY, the statusword masks of CiA 402-2).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "camtrack/canopen.hpp"

using namespace camtrack;
using namespace camtrack::canopen;

namespace {
std::string hex(const hal::CanFrame& f) {
    static const char* d = "0123456789ABCDEF";
    std::string s;
    for (int i = 0; i < f.len; ++i) {
        s += d[f.data[i] >> 4];
        s += d[f.data[i] & 15];
    }
    return s;
}
hal::CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
    hal::CanFrame f;
    f.id = id;
    for (std::uint8_t b : bytes) f.data[f.len++] = b;
    return f;
}
}  // namespace

TEST_CASE("SDO expedited requests: the bytes CiA 301 prescribes", "[canopen][sdo]") {
    hal::CanFrame f;
    // modes of operation 0x6060 = 8 (cyclic synchronous position), one byte, node 1
    REQUIRE(encode_sdo_download(1, 0x6060, 0, 8, 1, f));
    CHECK(f.id == 0x601);
    CHECK(hex(f) == "2F60600008000000");
    // heartbeat producer time 0x1017 = 100 ms, two bytes, node 6
    REQUIRE(encode_sdo_download(6, 0x1017, 0, 100, 2, f));
    CHECK(f.id == 0x606);
    CHECK(hex(f) == "2B17100064000000");
    // RPDO1 COB-ID 0x1400 sub 1 = 0x00000201, four bytes
    REQUIRE(encode_sdo_download(1, 0x1400, 1, 0x00000201, 4, f));
    CHECK(hex(f) == "2300140101020000");
    // three bytes: n = 1
    REQUIRE(encode_sdo_download(2, 0x2000, 3, 0x123456, 3, f));
    CHECK(hex(f) == "2700200356341200");
    // upload (read) of the device type 0x1000
    REQUIRE(encode_sdo_upload(1, 0x1000, 0, f));
    CHECK(hex(f) == "4000100000000000");
    // refused: node 0 or 128, a size outside 1..4, a value wider than its size
    const hal::CanFrame before = f;
    CHECK_FALSE(encode_sdo_download(0, 0x6060, 0, 8, 1, f));
    CHECK_FALSE(encode_sdo_download(128, 0x6060, 0, 8, 1, f));
    CHECK_FALSE(encode_sdo_download(1, 0x6060, 0, 8, 0, f));
    CHECK_FALSE(encode_sdo_download(1, 0x6060, 0, 8, 5, f));
    CHECK_FALSE(encode_sdo_download(1, 0x6060, 0, 0x100, 1, f));
    CHECK(std::memcmp(&before, &f, sizeof f) == 0);
    // the client's abort
    REQUIRE(encode_sdo_abort(0x601, 0x6060, 0, abort_code::kTimeout, f));
    CHECK(hex(f) == "8060600000000405");
}

TEST_CASE("SDO replies: done, expedited upload of each size, abort by its CiA 301 name, malformed", "[canopen][sdo]") {
    SdoReply r;
    REQUIRE(decode_sdo_reply(frame(0x581, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0}), r));
    CHECK(r.kind == SdoReplyKind::DownloadDone);
    CHECK(r.node == 1);
    CHECK(r.index == 0x6060);
    CHECK(r.sub == 0);
    REQUIRE(decode_sdo_reply(frame(0x585, {0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00}), r));
    CHECK(r.kind == SdoReplyKind::UploadDone);
    CHECK(r.node == 5);
    CHECK(r.value == 0x00020192u);  // device type: CiA 402 drive (0x0192), servo (0x0002)
    CHECK(r.size == 4);
    REQUIRE(decode_sdo_reply(frame(0x581, {0x4F, 0x61, 0x60, 0x00, 0x08, 0xAA, 0xBB, 0xCC}), r));
    CHECK(r.kind == SdoReplyKind::UploadDone);
    CHECK(r.value == 8);  // the unused bytes are not part of the value
    CHECK(r.size == 1);
    REQUIRE(decode_sdo_reply(frame(0x581, {0x4B, 0x17, 0x10, 0x00, 0x64, 0x00, 0xEE, 0xEE}), r));
    CHECK((r.value == 100 && r.size == 2));
    REQUIRE(decode_sdo_reply(frame(0x581, {0x42, 0x00, 0x10, 0x00, 1, 2, 3, 4}), r));  // size not indicated
    CHECK((r.kind == SdoReplyKind::UploadDone && r.size == 4 && r.value == 0x04030201u));
    REQUIRE(decode_sdo_reply(frame(0x582, {0x80, 0x60, 0x60, 0x00, 0x00, 0x00, 0x02, 0x06}), r));
    CHECK(r.kind == SdoReplyKind::Abort);
    CHECK(r.abort_code == abort_code::kNoObject);
    CHECK(std::string(abort_name(r.abort_code)) == "object does not exist in the object dictionary");
    CHECK(std::string(abort_name(abort_code::kValueHigh)) == "value of parameter written too high (download only)");
    CHECK(std::string(abort_name(abort_code::kReadOnly)) == "attempt to write a read only object");
    CHECK(std::string(abort_name(0x12345678)) == "unknown abort code");
    // segmented upload (more than 4 bytes): recognised, not used
    REQUIRE(decode_sdo_reply(frame(0x581, {0x41, 0x08, 0x10, 0x00, 0x0A, 0, 0, 0}), r));
    CHECK(r.kind == SdoReplyKind::UploadSegmented);
    // malformed: short, reserved bits set, another command specifier
    REQUIRE(decode_sdo_reply(frame(0x581, {0x60, 0x60, 0x60, 0x00, 0, 0, 0}), r));
    CHECK(r.kind == SdoReplyKind::Malformed);
    REQUIRE(decode_sdo_reply(frame(0x581, {0x61, 0x60, 0x60, 0x00, 0, 0, 0, 0}), r));
    CHECK(r.kind == SdoReplyKind::Malformed);
    REQUIRE(decode_sdo_reply(frame(0x581, {0x81, 0x60, 0x60, 0x00, 0, 0, 2, 6}), r));
    CHECK(r.kind == SdoReplyKind::Malformed);
    REQUIRE(decode_sdo_reply(frame(0x581, {0x20, 0x60, 0x60, 0x00, 0, 0, 0, 0}), r));
    CHECK(r.kind == SdoReplyKind::Malformed);
    // not a server -> client id at all
    CHECK_FALSE(decode_sdo_reply(frame(0x601, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0}), r));
    CHECK_FALSE(decode_sdo_reply(frame(0x580, {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0}), r));
}

TEST_CASE("NMT, SYNC, heartbeat and boot-up frames", "[canopen][nmt]") {
    hal::CanFrame f;
    REQUIRE(encode_nmt(NmtCommand::Start, 0, f));
    CHECK((f.id == 0x000 && hex(f) == "0100"));
    REQUIRE(encode_nmt(NmtCommand::ResetCommunication, 5, f));
    CHECK(hex(f) == "8205");
    CHECK_FALSE(encode_nmt(NmtCommand::Start, 128, f));
    encode_sync(f);
    CHECK((f.id == 0x080 && f.len == 0));
    REQUIRE(encode_heartbeat(3, NmtState::Operational, f));
    CHECK((f.id == 0x703 && hex(f) == "05"));
    std::uint8_t node = 0;
    NmtState s = NmtState::Stopped;
    REQUIRE(decode_heartbeat(frame(0x701, {0x00}), node, s));
    CHECK((node == 1 && s == NmtState::BootUp));
    REQUIRE(decode_heartbeat(frame(0x77F, {0x7F}), node, s));
    CHECK((node == 127 && s == NmtState::PreOperational));
    CHECK_FALSE(decode_heartbeat(frame(0x700, {0x05}), node, s));        // node 0
    CHECK_FALSE(decode_heartbeat(frame(0x705, {0x06}), node, s));        // undefined state
    CHECK_FALSE(decode_heartbeat(frame(0x705, {0x85}), node, s));        // node guarding's toggle bit
    CHECK_FALSE(decode_heartbeat(frame(0x705, {0x05, 0x00}), node, s));  // DLC 2
    CHECK_FALSE(decode_heartbeat(frame(0x685, {0x05}), node, s));
}

TEST_CASE("EMCY: error code, error register and vendor bytes", "[canopen][emcy]") {
    Emcy e;
    REQUIRE(decode_emcy(frame(0x083, {0x10, 0x23, 0x04, 1, 2, 3, 4, 5}), e));
    CHECK(e.node == 3);
    CHECK(e.error_code == 0x2310);  // continuous over-current
    CHECK(e.error_register == 0x04);
    CHECK(e.vendor[4] == 5);
    hal::CanFrame f;
    REQUIRE(encode_emcy(e, f));
    CHECK((f.id == 0x083 && hex(f) == "1023040102030405"));
    CHECK_FALSE(decode_emcy(frame(0x080, {0, 0, 0, 0, 0, 0, 0, 0}), e));  // SYNC's id
    CHECK_FALSE(decode_emcy(frame(0x083, {0x10, 0x23}), e));
}

TEST_CASE("CiA 402 power state from the statusword: the standard masks over all 65,536 values", "[canopen][cia402]") {
    CHECK(power_state(0x0000) == PowerState::NotReadyToSwitchOn);
    CHECK(power_state(0x0250) == PowerState::SwitchOnDisabled);
    CHECK(power_state(0x0231) == PowerState::ReadyToSwitchOn);
    CHECK(power_state(0x0233) == PowerState::SwitchedOn);
    CHECK(power_state(0x0237) == PowerState::OperationEnabled);
    CHECK(power_state(0x2637) == PowerState::OperationEnabled);  // following error and target reached do not matter
    CHECK(power_state(0x0217) == PowerState::QuickStopActive);
    CHECK(power_state(0x021F) == PowerState::FaultReactionActive);
    CHECK(power_state(0x0218) == PowerState::Fault);
    CHECK(power_state(0x0238) == PowerState::Fault);  // fault with the quick-stop bit set: mask 0x4F
    CHECK(power_state(0x0004) == PowerState::Unknown);
    CHECK(power_state(0x0067) == PowerState::Unknown);  // switch on disabled and operation enabled at once
    // bits 0-3, 5, 6 decide: 4 states with mask 0x4F (2 x 1024 values each), 4 with 0x6F (1024 each)
    long count[9] = {};
    for (unsigned w = 0; w <= 0xFFFF; ++w) {
        const PowerState s = power_state(static_cast<std::uint16_t>(w));
        ++count[static_cast<int>(s)];
        // changing a bit outside 0-3, 5, 6 never changes the state
        for (int b : {4, 7, 8, 9, 10, 11, 12, 13, 14, 15})
            REQUIRE(power_state(static_cast<std::uint16_t>(w ^ (1u << b))) == s);
    }
    CHECK(count[static_cast<int>(PowerState::NotReadyToSwitchOn)] == 2048);
    CHECK(count[static_cast<int>(PowerState::SwitchOnDisabled)] == 2048);
    CHECK(count[static_cast<int>(PowerState::FaultReactionActive)] == 2048);
    CHECK(count[static_cast<int>(PowerState::Fault)] == 2048);
    CHECK(count[static_cast<int>(PowerState::ReadyToSwitchOn)] == 1024);
    CHECK(count[static_cast<int>(PowerState::SwitchedOn)] == 1024);
    CHECK(count[static_cast<int>(PowerState::OperationEnabled)] == 1024);
    CHECK(count[static_cast<int>(PowerState::QuickStopActive)] == 1024);
    CHECK(count[static_cast<int>(PowerState::Unknown)] == 65536 - 4 * 2048 - 4 * 1024);
}

TEST_CASE("CiA 402 controlwords toward operation enabled never reset a fault", "[canopen][cia402]") {
    CHECK(controlword_toward_enabled(PowerState::SwitchOnDisabled) == cw::kShutdown);
    CHECK(controlword_toward_enabled(PowerState::ReadyToSwitchOn) == cw::kSwitchOn);
    CHECK(controlword_toward_enabled(PowerState::SwitchedOn) == cw::kEnableOperation);
    CHECK(controlword_toward_enabled(PowerState::OperationEnabled) == cw::kEnableOperation);
    for (int s = 0; s <= static_cast<int>(PowerState::Unknown); ++s) {
        CAPTURE(s);
        // bit 7 (fault reset) is the operator's acknowledge alone
        CHECK((controlword_toward_enabled(static_cast<PowerState>(s)) & cw::kFaultReset) == 0);
    }
    CHECK(controlword_toward_enabled(PowerState::Fault) == cw::kDisableVoltage);
    CHECK(controlword_toward_enabled(PowerState::QuickStopActive) == cw::kDisableVoltage);
    // the sequence a drive goes through, each step with the profile's transition (statusword after it)
    std::uint16_t w = 0x0250;
    const std::uint16_t after[] = {0x0231, 0x0233, 0x0237};
    const std::uint16_t expect[] = {cw::kShutdown, cw::kSwitchOn, cw::kEnableOperation};
    for (int i = 0; i < 3; ++i) {
        CHECK(controlword_toward_enabled(power_state(w)) == expect[i]);
        w = after[i];
    }
    CHECK(power_state(w) == PowerState::OperationEnabled);
}

TEST_CASE("CiA 402: why a drive is not enabled, in words", "[canopen][cia402]") {
    char b[64];
    describe_not_enabled(0x0031, b, sizeof b);  // ready, voltage, no remote
    CHECK(std::string(b) == "ready to switch on (remote bit not set)");
    describe_not_enabled(0x0221, b, sizeof b);  // ready, remote, no voltage
    CHECK(std::string(b) == "ready to switch on (voltage not enabled)");
    describe_not_enabled(0x0250, b, sizeof b);
    CHECK(std::string(b) == "switch on disabled");
    describe_not_enabled(0x0050, b, sizeof b);
    CHECK(std::string(b) == "switch on disabled (remote bit not set)");
    describe_not_enabled(0x0218, b, sizeof b);
    CHECK(std::string(b) == "fault");
    describe_not_enabled(0x0250, b, 5);  // truncated, terminated
    CHECK(std::string(b) == "swit");
}

TEST_CASE("drive scaling: radians to counts and back, sign, offset, and the int32 range", "[canopen][scaling]") {
    DriveScaling s;  // 2^20 counts per motor turn, gear 100
    const double cpr = 1048576.0 * 100.0 / (2.0 * 3.14159265358979323846);
    CHECK(counts_per_rad(s) == Approx(cpr).epsilon(1e-15));
    std::int32_t c = 0;
    REQUIRE(to_counts(s, 1.0, c));
    CHECK(c == static_cast<std::int32_t>(std::lround(cpr)));
    for (double q : {-6.1, -1.0, -1e-7, 0.0, 3e-6, 0.5, 6.1}) {
        CAPTURE(q);
        REQUIRE(to_counts(s, q, c));
        CHECK(std::abs(to_rad(s, c) - q) <= 0.5 / cpr + 1e-15);  // within half a count
    }
    s.sign = -1;
    s.zero_offset = 1000;
    REQUIRE(to_counts(s, 1.0, c));
    CHECK(c == 1000 - static_cast<std::int32_t>(std::lround(cpr)));
    CHECK(to_rad(s, c) == Approx(1.0).epsilon(1e-7));
    // non-finite or beyond int32: refused, the output untouched
    c = 42;
    CHECK_FALSE(to_counts(s, std::nan(""), c));
    CHECK_FALSE(to_counts(s, std::numeric_limits<double>::infinity(), c));
    CHECK_FALSE(to_counts(s, 200.0, c));  // 200 rad = 3.3e9 counts
    CHECK(c == 42);
    // valid scalings: the joint range must map inside int32
    CHECK(scaling_valid(DriveScaling{}, 6.2));
    DriveScaling big;
    big.counts_per_rev = 16777216.0;  // 2^24
    big.gear_ratio = 1000.0;
    CHECK_FALSE(scaling_valid(big, 6.2));  // 1.7e10 counts
    DriveScaling bad;
    bad.sign = 0;
    CHECK_FALSE(scaling_valid(bad, 1.0));
    bad = DriveScaling{};
    bad.gear_ratio = 0.0;
    CHECK_FALSE(scaling_valid(bad, 1.0));
    bad = DriveScaling{};
    bad.counts_per_rev = std::nan("");
    CHECK_FALSE(scaling_valid(bad, 1.0));
}

TEST_CASE("CSP PDOs: controlword + target position, statusword + position actual", "[canopen][pdo]") {
    hal::CanFrame f;
    REQUIRE(encode_rpdo_csp(3, cw::kEnableOperation, -123456, f));
    CHECK((f.id == 0x203 && hex(f) == "0F00C01DFEFF"));
    std::uint8_t node = 0;
    std::uint16_t w = 0;
    std::int32_t v = 0;
    REQUIRE(decode_rpdo_csp(f, node, w, v));
    CHECK((node == 3 && w == 0x000F && v == -123456));
    REQUIRE(encode_tpdo_csp(6, 0x1237, 2147483647, f));
    CHECK((f.id == 0x186 && hex(f) == "3712FFFFFF7F"));
    REQUIRE(decode_tpdo_csp(f, node, w, v));
    CHECK((node == 6 && w == 0x1237 && v == 2147483647));
    CHECK_FALSE(decode_tpdo_csp(frame(0x186, {0x37, 0x12, 0xFF}), node, w, v));  // DLC 3
    CHECK_FALSE(decode_tpdo_csp(frame(0x206, {0, 0, 0, 0, 0, 0}), node, w, v));  // an RPDO
    CHECK_FALSE(encode_rpdo_csp(0, 0, 0, f));
}

TEST_CASE("the predefined connection set: what an identifier is for a node", "[canopen][ids]") {
    CHECK(predefined_use(0x000, 1) == PredefinedUse::Nmt);
    CHECK(predefined_use(0x080, 1) == PredefinedUse::Sync);
    CHECK(predefined_use(0x100, 9) == PredefinedUse::Time);
    CHECK(predefined_use(0x082, 2) == PredefinedUse::Emcy);
    CHECK(predefined_use(0x181, 1) == PredefinedUse::Tpdo1);
    CHECK(predefined_use(0x181, 2) == PredefinedUse::None);
    CHECK(predefined_use(0x201, 1) == PredefinedUse::Rpdo1);  // the camtrack protocol's LEADER_B
    CHECK(predefined_use(0x302, 2) == PredefinedUse::Rpdo2);  // protocol v2's OPERATOR_CMD
    CHECK(predefined_use(0x300, 2) == PredefinedUse::None);
    CHECK(predefined_use(0x485, 5) == PredefinedUse::Tpdo4);
    CHECK(predefined_use(0x581, 1) == PredefinedUse::SdoTx);
    CHECK(predefined_use(0x67F, 127) == PredefinedUse::SdoRx);
    CHECK(predefined_use(0x77F, 127) == PredefinedUse::Heartbeat);
    CHECK(predefined_use(0x7E5, 5) == PredefinedUse::None);  // LSS, not in the set
    CHECK(predefined_use(0x181, 0) == PredefinedUse::None);
    CHECK(std::string(to_string(PredefinedUse::Rpdo2)) == "RPDO2");
}
