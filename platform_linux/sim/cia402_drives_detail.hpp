// Internal to the emulated CiA 402 drives (cia402_drives.cpp, cia402_sdo.cpp):
// the identity, the EMCY codes, the statusword of each power state and the
// little-endian helpers.
#pragma once

#include <cstdint>

#include "camtrack/canopen.hpp"

namespace camtrack::sim::detail {

using canopen::NmtState;
using canopen::PowerState;
namespace ac = canopen::abort_code;

constexpr std::uint32_t kDeviceType = 0x00020192;  // CiA 402 (0x192 = 402), servo drive
constexpr std::uint32_t kVendorId = 0x43414D54;    // "CAMT": the emulator, not a vendor
constexpr std::uint16_t kEmcyFollowing = 0x8611;   // following error / command refused
constexpr std::uint16_t kEmcyHeartbeat = 0x8130;   // life guard / heartbeat error

inline std::uint16_t base_statusword(PowerState s) {
    switch (s) {
        case PowerState::NotReadyToSwitchOn: return 0x0000;
        case PowerState::SwitchOnDisabled: return 0x0040;
        case PowerState::ReadyToSwitchOn: return 0x0031;
        case PowerState::SwitchedOn: return 0x0033;
        case PowerState::OperationEnabled: return 0x0037;
        case PowerState::QuickStopActive: return 0x0017;
        case PowerState::FaultReactionActive: return 0x001F;
        case PowerState::Fault: return 0x0008;
        case PowerState::Unknown: break;
    }
    return 0x0000;
}

inline void put_le(std::uint8_t* p, std::uint32_t v, int bytes) {
    for (int b = 0; b < bytes && b < 4; ++b) p[b] = static_cast<std::uint8_t>((v >> (8 * b)) & 0xFFu);
}
inline std::uint32_t get_le(const std::uint8_t* p, int bytes) {
    std::uint32_t v = 0;
    for (int b = 0; b < bytes; ++b) v |= static_cast<std::uint32_t>(p[b]) << (8 * b);
    return v;
}
/// Objects a PDO may carry: RPDO (receive) or TPDO (transmit).
inline bool mappable(std::uint32_t entry, bool receive) {
    const std::uint32_t obj = entry >> 8;  // index, sub
    const std::uint32_t bits = entry & 0xFFu;
    if (receive)
        return (obj == 0x604000 && bits == 16) || (obj == 0x607A00 && bits == 32) || (obj == 0x606000 && bits == 8);
    return (obj == 0x604100 && bits == 16) || (obj == 0x606400 && bits == 32) || (obj == 0x606100 && bits == 8) ||
           (obj == 0x607A00 && bits == 32);
}

}  // namespace camtrack::sim::detail
