// CANopen (CiA 301) frames and the CiA 402 drive profile's power state machine,
// as the camtrack master needs them: the building blocks of the cia402 bus
// profile (docs/cia402.md).  Portable, allocation-free, no OS headers: every
// function is a pure encode/decode or table lookup; the services' state
// machines (NMT bring-up, SDO client, heartbeat consumer) are built on these.
//
// Identifiers of the predefined connection set (CiA 301, 7.3.5), node id n in
// 1..127:
//   NMT 0x000, SYNC 0x080, EMCY 0x080 + n, TIME 0x100,
//   TPDO1..4 0x180/0x280/0x380/0x480 + n, RPDO1..4 0x200/0x300/0x400/0x500 + n,
//   SDO server->client 0x580 + n, client->server 0x600 + n,
//   NMT error control (heartbeat, boot-up) 0x700 + n.
// Multi-byte values are little-endian (CiA 301, 7.1).
#pragma once

#include <cstdint>

#include "camtrack/hal/can.hpp"

namespace camtrack::canopen {

constexpr std::uint8_t kMaxNode = 127;

// ---------------------------------------------------------------- identifiers
constexpr std::uint16_t kIdNmt = 0x000;
constexpr std::uint16_t kIdSync = 0x080;
constexpr std::uint16_t kIdEmcyBase = 0x080;
constexpr std::uint16_t kIdTime = 0x100;
constexpr std::uint16_t kIdTpdo1 = 0x180;
constexpr std::uint16_t kIdRpdo1 = 0x200;
constexpr std::uint16_t kIdSdoTx = 0x580;  ///< server -> client (the drive's answer)
constexpr std::uint16_t kIdSdoRx = 0x600;  ///< client -> server (the master's request)
constexpr std::uint16_t kIdHeartbeat = 0x700;

/// What an identifier is in the predefined connection set of node `node`
/// (1..127), or None.  NMT, SYNC and TIME belong to every node.
enum class PredefinedUse : std::uint8_t {
    None = 0,
    Nmt,
    Sync,
    Time,
    Emcy,
    Tpdo1,
    Rpdo1,
    Tpdo2,
    Rpdo2,
    Tpdo3,
    Rpdo3,
    Tpdo4,
    Rpdo4,
    SdoTx,
    SdoRx,
    Heartbeat,
};
PredefinedUse predefined_use(std::uint16_t id, std::uint8_t node);
const char* to_string(PredefinedUse u);

// ---------------------------------------------------------------- NMT
enum class NmtCommand : std::uint8_t {
    Start = 0x01,
    Stop = 0x02,
    EnterPreOperational = 0x80,
    ResetNode = 0x81,
    ResetCommunication = 0x82,
};
/// NMT states as the heartbeat reports them (CiA 301, 7.2.8.3.2.1).
enum class NmtState : std::uint8_t { BootUp = 0x00, Stopped = 0x04, Operational = 0x05, PreOperational = 0x7F };
const char* to_string(NmtState s);

/// NMT command to `node` (0 = all nodes): id 0x000, DLC 2 (command, node).
/// false (frame untouched) if node > 127.
bool encode_nmt(NmtCommand c, std::uint8_t node, hal::CanFrame& f);
/// Heartbeat / boot-up of `node` (1..127): id 0x700 + node, DLC 1 (the state).
bool encode_heartbeat(std::uint8_t node, NmtState s, hal::CanFrame& f);
/// An NMT error-control frame: node and state; false if it is not one (id not
/// 0x701..0x77F, DLC not 1, or a state value CiA 301 does not define; a toggle
/// bit is not used by the heartbeat protocol and is refused).  (hal::CanFrame
/// carries no remote frames: the backend drops them.)
bool decode_heartbeat(const hal::CanFrame& f, std::uint8_t& node, NmtState& s);
/// A SYNC: id 0x080, DLC 0 (no counter: object 0x1019 = 0).
void encode_sync(hal::CanFrame& f);

// ---------------------------------------------------------------- SDO (expedited)
/// An expedited SDO request, client -> server (0x600 + node), DLC 8:
/// download (write) of `size` bytes (1..4) of `value`, or upload (read).
bool encode_sdo_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                         std::uint8_t size, hal::CanFrame& f);
bool encode_sdo_upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, hal::CanFrame& f);
/// An SDO abort, either direction (the client aborts with 0x600 + node).
bool encode_sdo_abort(std::uint16_t id, std::uint16_t index, std::uint8_t sub, std::uint32_t code, hal::CanFrame& f);

enum class SdoReplyKind : std::uint8_t {
    DownloadDone,     ///< scs 3: the write was accepted
    UploadDone,       ///< scs 2, expedited, with value and size
    Abort,            ///< cs 4: abort_code says why
    UploadSegmented,  ///< scs 2 without the expedited bit (more than 4 bytes): not used here
    Malformed,        ///< not an SDO server response (DLC, command specifier)
};
struct SdoReply {
    SdoReplyKind kind = SdoReplyKind::Malformed;
    std::uint8_t node = 0;
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::uint32_t value = 0;  ///< UploadDone: the value (unused bytes zero)
    std::uint8_t size = 0;    ///< UploadDone: bytes (1..4; 4 when the size bit is clear)
    std::uint32_t abort_code = 0;
};
/// Decode a server -> client frame (0x581..0x5FF).  false if the id is not one.
bool decode_sdo_reply(const hal::CanFrame& f, SdoReply& r);

/// SDO abort codes (CiA 301, 7.2.4.3.17).
namespace abort_code {
constexpr std::uint32_t kToggleBit = 0x05030000;
constexpr std::uint32_t kTimeout = 0x05040000;
constexpr std::uint32_t kCommandSpecifier = 0x05040001;
constexpr std::uint32_t kUnsupportedAccess = 0x06010000;
constexpr std::uint32_t kWriteOnly = 0x06010001;
constexpr std::uint32_t kReadOnly = 0x06010002;
constexpr std::uint32_t kNoObject = 0x06020000;
constexpr std::uint32_t kCannotMap = 0x06040041;
constexpr std::uint32_t kPdoLength = 0x06040042;
constexpr std::uint32_t kIncompatible = 0x06040043;
constexpr std::uint32_t kHardware = 0x06060000;
constexpr std::uint32_t kLengthMismatch = 0x06070010;
constexpr std::uint32_t kLengthHigh = 0x06070012;
constexpr std::uint32_t kLengthLow = 0x06070013;
constexpr std::uint32_t kNoSubIndex = 0x06090011;
constexpr std::uint32_t kValueRange = 0x06090030;
constexpr std::uint32_t kValueHigh = 0x06090031;
constexpr std::uint32_t kValueLow = 0x06090032;
constexpr std::uint32_t kGeneral = 0x08000000;
constexpr std::uint32_t kCannotStore = 0x08000020;
constexpr std::uint32_t kDeviceState = 0x08000022;
}  // namespace abort_code
/// The abort code's name as CiA 301 gives it ("object does not exist in the
/// object dictionary", ...); "unknown abort code" for a code it does not list.
const char* abort_name(std::uint32_t code);

// ---------------------------------------------------------------- EMCY
struct Emcy {
    std::uint8_t node = 0;
    std::uint16_t error_code = 0;     ///< 0x0000: error reset / no error
    std::uint8_t error_register = 0;  ///< object 0x1001
    std::uint8_t vendor[5] = {};
};
/// An EMCY frame (0x081..0x0FF, DLC 8).  false if it is not one.
bool decode_emcy(const hal::CanFrame& f, Emcy& e);
bool encode_emcy(const Emcy& e, hal::CanFrame& f);

// ---------------------------------------------------------------- CiA 402
/// The power state machine's states (CiA 402-2, 8.1.3), from the statusword.
enum class PowerState : std::uint8_t {
    NotReadyToSwitchOn,
    SwitchOnDisabled,
    ReadyToSwitchOn,
    SwitchedOn,
    OperationEnabled,
    QuickStopActive,
    FaultReactionActive,
    Fault,
    Unknown,  ///< a bit pattern the profile does not define
};
const char* to_string(PowerState s);

/// Statusword bits (0x6041).
namespace sw {
constexpr std::uint16_t kReadyToSwitchOn = 1u << 0;
constexpr std::uint16_t kSwitchedOn = 1u << 1;
constexpr std::uint16_t kOperationEnabled = 1u << 2;
constexpr std::uint16_t kFault = 1u << 3;
constexpr std::uint16_t kVoltageEnabled = 1u << 4;
constexpr std::uint16_t kQuickStop = 1u << 5;  ///< 0 = quick stop active
constexpr std::uint16_t kSwitchOnDisabled = 1u << 6;
constexpr std::uint16_t kWarning = 1u << 7;
constexpr std::uint16_t kRemote = 1u << 9;
constexpr std::uint16_t kTargetReached = 1u << 10;
constexpr std::uint16_t kInternalLimit = 1u << 11;
constexpr std::uint16_t kFollowingError = 1u << 13;  ///< in cyclic synchronous position mode
}  // namespace sw

/// Controlword (0x6040) commands (CiA 402-2, 8.1.4; bits 0-3 and 7).
namespace cw {
constexpr std::uint16_t kShutdown = 0x0006;          ///< -> ready to switch on
constexpr std::uint16_t kSwitchOn = 0x0007;          ///< -> switched on
constexpr std::uint16_t kEnableOperation = 0x000F;   ///< -> operation enabled
constexpr std::uint16_t kDisableVoltage = 0x0000;    ///< -> switch on disabled
constexpr std::uint16_t kQuickStop = 0x0002;         ///< -> quick stop active
constexpr std::uint16_t kDisableOperation = 0x0007;  ///< operation enabled -> switched on
constexpr std::uint16_t kFaultReset = 0x0080;        ///< fault -> switch on disabled, on the bit's rising edge
}  // namespace cw

/// The state from the statusword with the profile's masks: 0x004F for not ready
/// to switch on, switch on disabled, fault reaction active and fault, 0x006F
/// for the others.
PowerState power_state(std::uint16_t statusword);

/// The controlword that moves a drive in state `s` one transition toward
/// operation enabled (shutdown, switch on, enable operation; in operation
/// enabled it keeps it).  Fault, fault reaction active, not ready to switch on
/// and Unknown: disable voltage (a fault is reset only by cw::kFaultReset,
/// sent on the operator's acknowledge, never by this function); quick stop
/// active: disable voltage (the profile's way out, through switch on disabled).
std::uint16_t controlword_toward_enabled(PowerState s);

/// Why a drive is not in operation enabled, in words an integrator can act on:
/// the state's name, and for the states before it what the statusword says is
/// missing ("voltage not enabled", "remote bit not set"), e.g.
/// "switched on (voltage not enabled)".  Writes at most n bytes (NUL included).
void describe_not_enabled(std::uint16_t statusword, char* out, unsigned n);

// ---------------------------------------------------------------- scaling
/// A joint's position in drive counts: counts = sign * (rad / 2 pi) *
/// counts_per_rev * gear_ratio + zero_offset (the motor turns gear_ratio times
/// per joint turn).
struct DriveScaling {
    double counts_per_rev = 1048576.0;  ///< encoder counts per motor revolution (2^20)
    double gear_ratio = 100.0;          ///< motor revolutions per joint revolution
    int sign = 1;                       ///< +1 or -1: the drive's positive direction against the joint's
    std::int32_t zero_offset = 0;       ///< counts at joint position 0
};
/// True if the scaling is usable: finite, counts_per_rev and gear_ratio > 0,
/// sign +-1, and a joint range of +-`max_rad` maps inside int32 with the offset.
bool scaling_valid(const DriveScaling& s, double max_rad);
/// rad -> counts, rounded to the nearest count; false (out untouched) if the
/// value is not finite or does not fit int32.
bool to_counts(const DriveScaling& s, double rad, std::int32_t& out);
double to_rad(const DriveScaling& s, std::int32_t counts);
/// Counts per radian (> 0 for a valid scaling).
double counts_per_rad(const DriveScaling& s);

// ---------------------------------------------------------------- PDOs (CSP)
/// RPDO1 of the cia402 profile (0x200 + node, DLC 6): controlword, target
/// position 0x607A (int32 counts).
bool encode_rpdo_csp(std::uint8_t node, std::uint16_t controlword, std::int32_t target, hal::CanFrame& f);
/// TPDO1 (0x180 + node, DLC 6): statusword, position actual 0x6064.
bool decode_tpdo_csp(const hal::CanFrame& f, std::uint8_t& node, std::uint16_t& statusword, std::int32_t& actual);
bool encode_tpdo_csp(std::uint8_t node, std::uint16_t statusword, std::int32_t actual, hal::CanFrame& f);
bool decode_rpdo_csp(const hal::CanFrame& f, std::uint8_t& node, std::uint16_t& controlword, std::int32_t& target);

}  // namespace camtrack::canopen
