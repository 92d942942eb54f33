#include "camtrack/canopen.hpp"

#include <cmath>

namespace camtrack::canopen {

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

void clear(hal::CanFrame& f, std::uint32_t id, std::uint8_t len) {
    f = hal::CanFrame{};
    f.id = id;
    f.len = len;
}
void put16(std::uint8_t* p, std::uint16_t v) {
    p[0] = static_cast<std::uint8_t>(v & 0xFFu);
    p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put32(std::uint8_t* p, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
std::uint16_t get16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
std::uint32_t get32(const std::uint8_t* p) {
    return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
           (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
bool node_ok(std::uint8_t node) { return node >= 1 && node <= kMaxNode; }
/// The node of id = base + node (node 1..127), or 0.
std::uint8_t node_of(std::uint32_t id, std::uint16_t base) {
    if (id <= base || id > static_cast<std::uint32_t>(base) + kMaxNode) return 0;
    return static_cast<std::uint8_t>(id - base);
}
bool sdo_request(std::uint8_t node, std::uint8_t command, std::uint16_t index, std::uint8_t sub, std::uint32_t data,
                 hal::CanFrame& f) {
    if (!node_ok(node)) return false;
    clear(f, static_cast<std::uint32_t>(kIdSdoRx + node), 8);
    f.data[0] = command;
    put16(f.data + 1, index);
    f.data[3] = sub;
    put32(f.data + 4, data);
    return true;
}

}  // namespace

PredefinedUse predefined_use(std::uint16_t id, std::uint8_t node) {
    if (id == kIdNmt) return PredefinedUse::Nmt;
    if (id == kIdSync) return PredefinedUse::Sync;
    if (id == kIdTime) return PredefinedUse::Time;
    if (!node_ok(node)) return PredefinedUse::None;
    struct Slot {
        std::uint16_t base;
        PredefinedUse use;
    };
    static constexpr Slot kSlots[] = {
        {0x080, PredefinedUse::Emcy},  {0x180, PredefinedUse::Tpdo1}, {0x200, PredefinedUse::Rpdo1},
        {0x280, PredefinedUse::Tpdo2}, {0x300, PredefinedUse::Rpdo2}, {0x380, PredefinedUse::Tpdo3},
        {0x400, PredefinedUse::Rpdo3}, {0x480, PredefinedUse::Tpdo4}, {0x500, PredefinedUse::Rpdo4},
        {0x580, PredefinedUse::SdoTx}, {0x600, PredefinedUse::SdoRx}, {0x700, PredefinedUse::Heartbeat},
    };
    for (const Slot& s : kSlots)
        if (id == static_cast<std::uint32_t>(s.base) + node) return s.use;
    return PredefinedUse::None;
}

const char* to_string(PredefinedUse u) {
    switch (u) {
        case PredefinedUse::None: return "none";
        case PredefinedUse::Nmt: return "NMT";
        case PredefinedUse::Sync: return "SYNC";
        case PredefinedUse::Time: return "TIME";
        case PredefinedUse::Emcy: return "EMCY";
        case PredefinedUse::Tpdo1: return "TPDO1";
        case PredefinedUse::Rpdo1: return "RPDO1";
        case PredefinedUse::Tpdo2: return "TPDO2";
        case PredefinedUse::Rpdo2: return "RPDO2";
        case PredefinedUse::Tpdo3: return "TPDO3";
        case PredefinedUse::Rpdo3: return "RPDO3";
        case PredefinedUse::Tpdo4: return "TPDO4";
        case PredefinedUse::Rpdo4: return "RPDO4";
        case PredefinedUse::SdoTx: return "SDO (server to client)";
        case PredefinedUse::SdoRx: return "SDO (client to server)";
        case PredefinedUse::Heartbeat: return "NMT error control (heartbeat)";
    }
    return "unknown";
}

const char* to_string(NmtState s) {
    switch (s) {
        case NmtState::BootUp: return "boot-up";
        case NmtState::Stopped: return "stopped";
        case NmtState::Operational: return "operational";
        case NmtState::PreOperational: return "pre-operational";
    }
    return "unknown";
}

bool encode_nmt(NmtCommand c, std::uint8_t node, hal::CanFrame& f) {
    if (node > kMaxNode) return false;
    clear(f, kIdNmt, 2);
    f.data[0] = static_cast<std::uint8_t>(c);
    f.data[1] = node;
    return true;
}

bool encode_heartbeat(std::uint8_t node, NmtState s, hal::CanFrame& f) {
    if (!node_ok(node)) return false;
    clear(f, static_cast<std::uint32_t>(kIdHeartbeat + node), 1);
    f.data[0] = static_cast<std::uint8_t>(s);
    return true;
}

bool decode_heartbeat(const hal::CanFrame& f, std::uint8_t& node, NmtState& s) {
    const std::uint8_t n = node_of(f.id, kIdHeartbeat);
    if (n == 0 || f.len != 1) return false;
    const std::uint8_t v = f.data[0];
    if (v != 0x00 && v != 0x04 && v != 0x05 && v != 0x7F) return false;
    node = n;
    s = static_cast<NmtState>(v);
    return true;
}

void encode_sync(hal::CanFrame& f) { clear(f, kIdSync, 0); }

bool encode_sdo_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                         std::uint8_t size, hal::CanFrame& f) {
    if (size < 1 || size > 4) return false;
    if (size < 4 && (value >> (8 * size)) != 0) return false;  // more bits than the size carries
    // ccs 1 (initiate download), n = 4 - size unused bytes, e = 1, s = 1
    const auto cmd = static_cast<std::uint8_t>(0x20 | ((4 - size) << 2) | 0x03);
    return sdo_request(node, cmd, index, sub, value, f);
}

bool encode_sdo_upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, hal::CanFrame& f) {
    return sdo_request(node, 0x40, index, sub, 0, f);  // ccs 2 (initiate upload)
}

bool encode_sdo_abort(std::uint16_t id, std::uint16_t index, std::uint8_t sub, std::uint32_t code, hal::CanFrame& f) {
    if (node_of(id, kIdSdoRx) == 0 && node_of(id, kIdSdoTx) == 0) return false;
    clear(f, id, 8);
    f.data[0] = 0x80;  // cs 4
    put16(f.data + 1, index);
    f.data[3] = sub;
    put32(f.data + 4, code);
    return true;
}

bool decode_sdo_reply(const hal::CanFrame& f, SdoReply& r) {
    const std::uint8_t n = node_of(f.id, kIdSdoTx);
    if (n == 0) return false;
    r = SdoReply{};
    r.node = n;
    if (f.len != 8) return true;  // Malformed: an SDO is always 8 bytes
    r.index = get16(f.data + 1);
    r.sub = f.data[3];
    const std::uint8_t c = f.data[0];
    const unsigned scs = c >> 5;
    if (scs == 4) {
        if (c != 0x80) return true;  // abort: the other bits are reserved (0)
        r.kind = SdoReplyKind::Abort;
        r.abort_code = get32(f.data + 4);
    } else if (scs == 3) {
        if (c != 0x60) return true;  // initiate download response: bits 0-4 reserved
        r.kind = SdoReplyKind::DownloadDone;
    } else if (scs == 2) {
        if (c & 0x10) return true;  // bit 4 reserved
        if (!(c & 0x02)) {
            r.kind = SdoReplyKind::UploadSegmented;
            return true;
        }
        const unsigned size = (c & 0x01) ? 4u - ((c >> 2) & 0x03u) : 4u;
        std::uint32_t v = get32(f.data + 4);
        if (size < 4) v &= (1u << (8 * size)) - 1u;
        r.kind = SdoReplyKind::UploadDone;
        r.value = v;
        r.size = static_cast<std::uint8_t>(size);
    }
    return true;
}

const char* abort_name(std::uint32_t code) {
    switch (code) {
        case abort_code::kToggleBit: return "toggle bit not alternated";
        case abort_code::kTimeout: return "SDO protocol timed out";
        case abort_code::kCommandSpecifier: return "client/server command specifier not valid or unknown";
        case 0x05040002: return "invalid block size";
        case 0x05040003: return "invalid sequence number";
        case 0x05040004: return "CRC error";
        case 0x05040005: return "out of memory";
        case abort_code::kUnsupportedAccess: return "unsupported access to an object";
        case abort_code::kWriteOnly: return "attempt to read a write only object";
        case abort_code::kReadOnly: return "attempt to write a read only object";
        case abort_code::kNoObject: return "object does not exist in the object dictionary";
        case abort_code::kCannotMap: return "object cannot be mapped to the PDO";
        case abort_code::kPdoLength: return "the number and length of the objects to be mapped would exceed PDO length";
        case abort_code::kIncompatible: return "general parameter incompatibility reason";
        case 0x06040047: return "general internal incompatibility in the device";
        case abort_code::kHardware: return "access failed due to an hardware error";
        case abort_code::kLengthMismatch: return "data type does not match, length of service parameter does not match";
        case abort_code::kLengthHigh: return "data type does not match, length of service parameter too high";
        case abort_code::kLengthLow: return "data type does not match, length of service parameter too low";
        case abort_code::kNoSubIndex: return "sub-index does not exist";
        case abort_code::kValueRange: return "invalid value for parameter (download only)";
        case abort_code::kValueHigh: return "value of parameter written too high (download only)";
        case abort_code::kValueLow: return "value of parameter written too low (download only)";
        case 0x06090036: return "maximum value is less than minimum value";
        case 0x060A0023: return "resource not available: SDO connection";
        case abort_code::kGeneral: return "general error";
        case abort_code::kCannotStore: return "data cannot be transferred or stored to the application";
        case 0x08000021: return "data cannot be transferred or stored to the application because of local control";
        case abort_code::kDeviceState:
            return "data cannot be transferred or stored to the application because of the present device state";
        case 0x08000023: return "object dictionary dynamic generation fails or no object dictionary is present";
        case 0x08000024: return "no data available";
    }
    return "unknown abort code";
}

bool decode_emcy(const hal::CanFrame& f, Emcy& e) {
    const std::uint8_t n = node_of(f.id, kIdEmcyBase);
    if (n == 0 || f.len != 8) return false;
    e.node = n;
    e.error_code = get16(f.data);
    e.error_register = f.data[2];
    for (int i = 0; i < 5; ++i) e.vendor[i] = f.data[3 + i];
    return true;
}

bool encode_emcy(const Emcy& e, hal::CanFrame& f) {
    if (!node_ok(e.node)) return false;
    clear(f, static_cast<std::uint32_t>(kIdEmcyBase + e.node), 8);
    put16(f.data, e.error_code);
    f.data[2] = e.error_register;
    for (int i = 0; i < 5; ++i) f.data[3 + i] = e.vendor[i];
    return true;
}

const char* to_string(PowerState s) {
    switch (s) {
        case PowerState::NotReadyToSwitchOn: return "not ready to switch on";
        case PowerState::SwitchOnDisabled: return "switch on disabled";
        case PowerState::ReadyToSwitchOn: return "ready to switch on";
        case PowerState::SwitchedOn: return "switched on";
        case PowerState::OperationEnabled: return "operation enabled";
        case PowerState::QuickStopActive: return "quick stop active";
        case PowerState::FaultReactionActive: return "fault reaction active";
        case PowerState::Fault: return "fault";
        case PowerState::Unknown: return "undefined statusword";
    }
    return "undefined statusword";
}

PowerState power_state(std::uint16_t statusword) {
    const std::uint16_t w = statusword;
    switch (w & 0x004Fu) {
        case 0x0000: return PowerState::NotReadyToSwitchOn;
        case 0x0040: return PowerState::SwitchOnDisabled;
        case 0x000F: return PowerState::FaultReactionActive;
        case 0x0008: return PowerState::Fault;
        default: break;
    }
    switch (w & 0x006Fu) {
        case 0x0021: return PowerState::ReadyToSwitchOn;
        case 0x0023: return PowerState::SwitchedOn;
        case 0x0027: return PowerState::OperationEnabled;
        case 0x0007: return PowerState::QuickStopActive;
        default: break;
    }
    return PowerState::Unknown;
}

std::uint16_t controlword_toward_enabled(PowerState s) {
    switch (s) {
        case PowerState::SwitchOnDisabled: return cw::kShutdown;
        case PowerState::ReadyToSwitchOn: return cw::kSwitchOn;
        case PowerState::SwitchedOn:
        case PowerState::OperationEnabled: return cw::kEnableOperation;
        default: return cw::kDisableVoltage;
    }
}

void describe_not_enabled(std::uint16_t statusword, char* out, unsigned n) {
    const std::uint16_t w = statusword;
    if (n == 0) return;
    const PowerState s = power_state(w);
    const char* missing = nullptr;
    if (s == PowerState::SwitchOnDisabled || s == PowerState::ReadyToSwitchOn || s == PowerState::SwitchedOn) {
        if (!(w & sw::kRemote))
            missing = "remote bit not set";
        else if ((s == PowerState::SwitchedOn || s == PowerState::ReadyToSwitchOn) && !(w & sw::kVoltageEnabled))
            missing = "voltage not enabled";
    }
    // "<state>" or "<state> (<missing>)", truncated to n - 1 characters
    unsigned k = 0;
    auto put = [&](const char* t) {
        for (; *t && k + 1 < n; ++t) out[k++] = *t;
    };
    put(to_string(s));
    if (missing) {
        put(" (");
        put(missing);
        put(")");
    }
    out[k] = '\0';
}

double counts_per_rad(const DriveScaling& s) { return s.counts_per_rev * s.gear_ratio / kTwoPi; }

bool scaling_valid(const DriveScaling& s, double max_rad) {
    if (!(s.counts_per_rev > 0.0) || !(s.gear_ratio > 0.0) || !std::isfinite(s.counts_per_rev) ||
        !std::isfinite(s.gear_ratio) || (s.sign != 1 && s.sign != -1) || !(max_rad >= 0.0) || !std::isfinite(max_rad))
        return false;
    const double span = counts_per_rad(s) * max_rad;
    const double lo = static_cast<double>(s.zero_offset) - span, hi = static_cast<double>(s.zero_offset) + span;
    return lo >= -2147483648.0 && hi <= 2147483647.0;
}

bool to_counts(const DriveScaling& s, double rad, std::int32_t& out) {
    const double c = static_cast<double>(s.sign) * rad * counts_per_rad(s) + static_cast<double>(s.zero_offset);
    const double r = std::nearbyint(c);
    if (!(r >= -2147483648.0 && r <= 2147483647.0)) return false;  // NaN fails too
    out = static_cast<std::int32_t>(r);
    return true;
}

double to_rad(const DriveScaling& s, std::int32_t counts) {
    return static_cast<double>(s.sign) * (static_cast<double>(counts) - static_cast<double>(s.zero_offset)) /
           counts_per_rad(s);
}

bool encode_rpdo_csp(std::uint8_t node, std::uint16_t controlword, std::int32_t target, hal::CanFrame& f) {
    if (!node_ok(node)) return false;
    clear(f, static_cast<std::uint32_t>(kIdRpdo1 + node), 6);
    put16(f.data, controlword);
    put32(f.data + 2, static_cast<std::uint32_t>(target));
    return true;
}

bool decode_rpdo_csp(const hal::CanFrame& f, std::uint8_t& node, std::uint16_t& controlword, std::int32_t& target) {
    const std::uint8_t n = node_of(f.id, kIdRpdo1);
    if (n == 0 || f.len != 6) return false;
    node = n;
    controlword = get16(f.data);
    target = static_cast<std::int32_t>(get32(f.data + 2));
    return true;
}

bool encode_tpdo_csp(std::uint8_t node, std::uint16_t statusword, std::int32_t actual, hal::CanFrame& f) {
    if (!node_ok(node)) return false;
    clear(f, static_cast<std::uint32_t>(kIdTpdo1 + node), 6);
    put16(f.data, statusword);
    put32(f.data + 2, static_cast<std::uint32_t>(actual));
    return true;
}

bool decode_tpdo_csp(const hal::CanFrame& f, std::uint8_t& node, std::uint16_t& statusword, std::int32_t& actual) {
    const std::uint8_t n = node_of(f.id, kIdTpdo1);
    if (n == 0 || f.len != 6) return false;
    node = n;
    statusword = get16(f.data);
    actual = static_cast<std::int32_t>(get32(f.data + 2));
    return true;
}

}  // namespace camtrack::canopen
