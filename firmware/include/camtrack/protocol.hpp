// camtrack drive-bus protocol v2: a pure encoder/decoder of the frames that
// docs/protocol.md specifies (and docs/camtrack.dbc describes for tools).
//
// Nothing here touches a bus, allocates, throws, or calls libm: every function
// maps values to a hal::CanFrame or back.  Physical values are SI doubles
// (rad, m, s); the raw integer quantization is exposed as well, because the
// controller must integrate exactly the increments that cross the bus.
//
// Result conventions (as in libcanard): every fallible function returns a
// result code and writes its output argument only on success, so a rejected
// frame or value never leaves anything partial behind.
#pragma once

#include <cstddef>
#include <cstdint>

#include "camtrack/hal/can.hpp"

namespace camtrack::proto {

constexpr std::size_t kDrives = 6;           ///< drives on the bus (joints 1..6)
constexpr std::uint8_t kCounterModulo = 16;  ///< alive counter: 0..15, +1 mod 16

// ---------------------------------------------------------------- identifiers

/// The 11-bit identifiers of all frames.  The defaults are those of docs/protocol.md (version 2).
struct Ids {
    std::uint32_t sync = 0x080;
    std::uint32_t cmd_a = 0x100;  ///< joints 1-3
    std::uint32_t cmd_b = 0x101;  ///< joints 4-6
    std::uint32_t drive_fb[kDrives] = {0x181, 0x182, 0x183, 0x184, 0x185, 0x186};
    std::uint32_t leader_a = 0x200;
    std::uint32_t leader_b = 0x201;
    std::uint32_t ctrl_status = 0x300;
    std::uint32_t ctrl_diag = 0x301;
    std::uint32_t operator_cmd = 0x302;  ///< OPERATOR_CMD: an operator's / cell PLC's acknowledge or stop
};

constexpr int kProtocolVersion = 2;

/// True if every id is 11-bit (<= 0x7FF), no two ids are equal, and no two ids
/// give the same CRC over their data ID (the CRC-8 covers the id as two bytes;
/// for 7 of the 2047 possible id differences, e.g. 0x100 vs 0x083, it cannot tell
/// the ids apart, and then a frame re-sent under the other id would pass).
/// The encoders and decode() assume valid(ids); check it once at configuration.
bool valid(const Ids& ids);

/// Data length (DLC) of each frame; decode() requires exactly these.
constexpr std::uint8_t kLenSync = 5;
constexpr std::uint8_t kLenCommand = 8;
constexpr std::uint8_t kLenDriveFeedback = 5;
constexpr std::uint8_t kLenLeader = 8;
constexpr std::uint8_t kLenCtrlStatus = 8;
constexpr std::uint8_t kLenCtrlDiag = 8;
constexpr std::uint8_t kLenOperatorCmd = 4;

// ----------------------------------------------------------------------- CRC

/// CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected) of
/// `size` bytes at `data`.  crc8("123456789", 9) == 0x4B.  Cannot fail.
std::uint8_t crc8(const std::uint8_t* data, std::size_t size);

/// The CRC byte a frame must carry in data[0]: CRC-8/SAE-J1850 over the data ID
/// (id & 0xFF, id >> 8 & 0xFF), then data[1] .. data[len-1].  A len above 8 is
/// treated as 8.  Cannot fail.
std::uint8_t frame_crc(const hal::CanFrame& frame);

// -------------------------------------------------------------- quantization

/// A signal's scale: physical = raw / counts_per_unit, valid raw range
/// [raw_min, raw_max] (the valid physical range, quantized).
struct Scale {
    double counts_per_unit;  ///< 1 / factor
    std::int32_t raw_min;
    std::int32_t raw_max;
};

constexpr Scale kIncrementScale{500000.0, -65000, 65000};       ///< 2e-6 rad, +-0.13 rad
constexpr Scale kPositionScale{1000000.0, -7000000, 7000000};   ///< 1e-6 rad, +-7 rad
constexpr Scale kLeaderPosScale{1000000.0, -8000000, 8000000};  ///< 1e-6 m, +-8 m
constexpr Scale kSampleAgeScale{100000.0, 0, 50000};            ///< 10e-6 s, 0..0.5 s
constexpr Scale kCycleTimeScale{1000000.0, 0, 65535};           ///< 1e-6 s, saturating

enum class EncodeResult : std::uint8_t {
    Ok = 0,
    OutOfRange = 1,  ///< a value (or counter, drive index, page, enum) outside its valid range
};

/// Round value * counts_per_unit to the nearest integer (halves away from zero).
/// Returns Ok and sets raw if the result lies in [raw_min, raw_max]; returns
/// OutOfRange (raw untouched) otherwise, and for NaN and infinities.  The range
/// check applies to the quantized value, so from_raw() of any valid raw always
/// quantizes back to the same raw.
EncodeResult quantize(const Scale& scale, double value, std::int32_t& raw);

/// raw / counts_per_unit: the physical value a raw signal stands for.  Cannot fail.
double from_raw(const Scale& scale, std::int32_t raw);

/// quantize()/from_raw() for the CMD joint increments (rad): the controller
/// integrates increment_from_raw(raw), i.e. exactly what the drive receives.
EncodeResult quantize_increment(double rad, std::int32_t& raw);
double increment_from_raw(std::int32_t raw);

// ------------------------------------------------------------------ messages

enum class ControllerState : std::uint8_t { Startup = 0, Tracking = 1, Holding = 2, Stopping = 3, Fault = 4 };
enum class DriveStatus : std::uint8_t { Disabled = 0, Enabled = 1, Fault = 2 };
enum class CommandGroup : std::uint8_t { A = 0, B = 1 };  ///< CMD_A: joints 1-3, CMD_B: joints 4-6

/// SYNC, controller -> all: start of cycle `cycle` (the cycle index mod 65536).
struct Sync {
    ControllerState state = ControllerState::Startup;
    std::uint16_t cycle = 0;
    /// Drive fault reset: the drives clear a fault on this bit's rising edge (sent
    /// only after an operator's acknowledge; disabling a drive does not reset it).
    bool fault_reset = false;
};

/// CMD_A / CMD_B, controller -> drives: position increments for this cycle.
struct Command {
    bool enable = false;
    double dq[3] = {};  ///< rad, each in [-0.13, 0.13], resolution 2e-6 rad
};

/// Drive fault codes that DRIVE_FB can carry: 1..14 (in its drive-state nibble).
constexpr std::uint8_t kDriveFaultCodeMin = 1;
constexpr std::uint8_t kDriveFaultCodeMax = 14;

/// DRIVE_FB_n, drive n -> controller.  On the bus, status and fault_code share
/// one 4-bit drive-state nibble: 0 = Disabled, 1 = Enabled, 2..15 = Fault with
/// fault_code = nibble - 1.  The encoder refuses (OutOfRange) a Fault with a
/// fault_code outside 1..14 and a Disabled/Enabled with a fault_code other than 0.
struct DriveFeedback {
    std::uint8_t drive = 0;  ///< 0..5 = joint 1..6; selects the id
    DriveStatus status = DriveStatus::Disabled;
    double position = 0.0;        ///< rad, [-7, 7], resolution 1e-6 rad
    std::uint8_t fault_code = 0;  ///< Fault: 1..14; Disabled/Enabled: 0
};

/// LEADER_A, leader -> controller; first half of a sample (same counter as B).
struct LeaderA {
    bool valid = false;  ///< tracking data valid
    double x = 0.0;      ///< m, [-8, 8], resolution 1e-6 m, follower base frame
    double y = 0.0;
};

/// LEADER_B, leader -> controller; second half of a sample.
struct LeaderB {
    double z = 0.0;    ///< m, [-8, 8], resolution 1e-6 m
    double age = 0.0;  ///< s, [0, 0.5], resolution 10e-6 s: measurement to transmission
};

/// CTRL_STATUS flags.
constexpr std::uint8_t kStatusAutoRecovery = 1u << 0;    ///< faults restart by themselves (configured; off by default)
constexpr std::uint8_t kStatusAwaitingAck = 1u << 1;     ///< in fault, waiting for an operator's acknowledge
constexpr std::uint8_t kStatusViewErrorStuck = 1u << 2;  ///< tracking: the view error is large and not decreasing
constexpr std::uint8_t kStatusFlags = kStatusAutoRecovery | kStatusAwaitingAck | kStatusViewErrorStuck;

/// CTRL_STATUS, controller -> bus, every N cycles.
struct CtrlStatus {
    ControllerState state = ControllerState::Startup;
    std::uint8_t fault_code = 0;    ///< the active fault (0 = none)
    std::uint8_t last_fault = 0;    ///< the last fault since start, kept after an acknowledge (0 = none yet)
    std::uint32_t fault_count = 0;  ///< faults since start; sent saturated at 255
    std::uint8_t flags = 0;         ///< kStatus* bits; the others are sent as 0
    double cycle_time_hwm = 0.0;    ///< s, receive-to-send; 1e-6 s, sent saturated at 65.535 ms
};

/// CTRL_DIAG, controller -> bus, multiplexed by page; each value sent saturated at 65535.
///   page 0: [0] rejected unknown id, [1] wrong length, [2] CRC mismatch
///   page 1: [0] counter repeated, [1] counter skipped, [2] value out of range
///   page 2: [0] leader jumps rejected, [1] drive feedback timeouts, [2] bus error events
///   page 3: [0] RX overflow, [1] TX would-block, [2] step time high-water in ns
///   page 4: [0] deadline overruns, [1] loop stalls, [2] step time high-water in us
///   page 5: [0] counter out of window, [1] feedback not answering the last SYNC, [2] feedback implausible
///   page 6: [0] leader time rejected, [1] leader outside workspace (cycles), [2] operator commands refused
struct CtrlDiag {
    std::uint8_t page = 0;  ///< 0..6
    std::uint32_t value[3] = {};
};
constexpr std::uint8_t kDiagPages = 7;

/// OPERATOR_CMD actions.
enum class OperatorAction : std::uint8_t {
    Acknowledge = 1,  ///< leave fault (reset the drives' faults, then start-up re-reads the positions)
    Stop = 2,         ///< controlled stop, then fault (latched until acknowledged)
};

/// OPERATOR_CMD, operator / cell PLC -> controller.
struct OperatorCommand {
    OperatorAction action = OperatorAction::Acknowledge;
};

enum class Kind : std::uint8_t {
    Sync,
    CommandA,
    CommandB,
    DriveFeedback,
    LeaderA,
    LeaderB,
    CtrlStatus,
    CtrlDiag,
    OperatorCmd
};

/// A decoded frame: `kind` says which one member holds the payload (the other
/// members keep their defaults); `counter` is the frame's alive counter.
struct Message {
    Kind kind = Kind::Sync;
    std::uint8_t counter = 0;  ///< 0..15
    Sync sync;
    Command command;  ///< Kind::CommandA and Kind::CommandB
    DriveFeedback feedback;
    LeaderA leader_a;
    LeaderB leader_b;
    CtrlStatus status;
    CtrlDiag diag;
    OperatorCommand operator_cmd;
};

// ------------------------------------------------------------------ encoding
//
// Each encoder fills `out` (id, len, data with CRC and counter, bytes >= len
// zero, timestamp_ns = 0) and returns Ok, or returns OutOfRange and leaves `out`
// untouched if counter > 15 or any value lies outside its valid range (nothing
// is saturated except the documented saturating counters and high-water marks,
// which must still be >= 0 and not NaN).  Reserved bits are sent as 0.

EncodeResult encode_sync(const Ids& ids, const Sync& msg, std::uint8_t counter, hal::CanFrame& out);
EncodeResult encode_command(const Ids& ids, CommandGroup group, const Command& msg, std::uint8_t counter,
                            hal::CanFrame& out);
EncodeResult encode_drive_feedback(const Ids& ids, const DriveFeedback& msg, std::uint8_t counter,
                                   hal::CanFrame& out);  ///< also OutOfRange if msg.drive > 5
EncodeResult encode_leader_a(const Ids& ids, const LeaderA& msg, std::uint8_t counter, hal::CanFrame& out);
EncodeResult encode_leader_b(const Ids& ids, const LeaderB& msg, std::uint8_t counter, hal::CanFrame& out);
EncodeResult encode_ctrl_status(const Ids& ids, const CtrlStatus& msg, std::uint8_t counter, hal::CanFrame& out);
EncodeResult encode_ctrl_diag(const Ids& ids, const CtrlDiag& msg, std::uint8_t counter,
                              hal::CanFrame& out);  ///< also OutOfRange if msg.page > 6
EncodeResult encode_operator_cmd(const Ids& ids, const OperatorCommand& msg, std::uint8_t counter,
                                 hal::CanFrame& out);  ///< also OutOfRange for an undefined action

/// Encode whichever payload msg.kind names, with msg.counter.  Same results.
EncodeResult encode(const Ids& ids, const Message& msg, hal::CanFrame& out);

// ------------------------------------------------------------------ decoding

enum class DecodeResult : std::uint8_t {
    Ok = 0,
    UnknownId = 1,    ///< the id is none of `ids`
    WrongLength = 2,  ///< len differs from the frame's DLC
    CrcMismatch = 3,  ///< data[0] != frame_crc(frame) (also: a valid frame under another id)
    OutOfRange = 4,   ///< a signal outside its valid range, an undefined enum value or
                      ///< diag page, or a reserved bit set
};

/// Check and decode one received frame, in this order: id, length, CRC, ranges.
/// Returns Ok and overwrites `out` entirely; on any other result `out` is
/// untouched.  Bytes at index >= len are ignored.  The alive counter is only
/// reported (out.counter); checking it is AliveCounterCheck's job.
DecodeResult decode(const Ids& ids, const hal::CanFrame& frame, Message& out);

// ------------------------------------------------------------- alive counter

/// One counter stream per id: 0 SYNC, 1 CMD_A, 2 CMD_B, 3..8 DRIVE_FB_1..6,
/// 9 LEADER_A, 10 LEADER_B, 11 CTRL_STATUS, 12 CTRL_DIAG, 13 OPERATOR_CMD.
constexpr std::size_t kStreamSync = 0;
constexpr std::size_t kStreamCommandA = 1;
constexpr std::size_t kStreamCommandB = 2;
constexpr std::size_t kStreamFeedback1 = 3;  ///< DRIVE_FB of drive i: kStreamFeedback1 + i
constexpr std::size_t kStreamLeaderA = 9;
constexpr std::size_t kStreamLeaderB = 10;
constexpr std::size_t kStreamCtrlStatus = 11;
constexpr std::size_t kStreamCtrlDiag = 12;
constexpr std::size_t kStreamOperatorCmd = 13;
constexpr std::size_t kStreams = 14;

/// The stream of a message (its kind, and for feedback its drive).  Returns
/// kStreams for a feedback with drive > 5.
std::size_t stream_of(const Message& msg);

enum class AliveStatus : std::uint8_t {
    Accepted = 0,     ///< first frame since reset, or counter = last + 1 (mod 16)
    Repeated = 1,     ///< counter = last accepted: reject the frame
    Skipped = 2,      ///< counter = last + 2 .. last + max_step: accept the frame, count the frames lost
    OutOfWindow = 3,  ///< any other step (more than max_step ahead, or behind): a replayed, reordered or
                      ///< foreign frame, rejected; the stream resynchronises only through reset(stream)
};

struct AliveResult {
    AliveStatus status = AliveStatus::Accepted;
    std::uint8_t missed = 0;  ///< Skipped: frames missing, (counter - last - 1) mod 16, 1..max_step-1; else 0
};

/// Receiver-side alive-counter supervision, one slot per stream, fixed storage.
///
/// A step of 1 is accepted, a step of 2 .. max_step is accepted as a gap of
/// step - 1 lost frames, a step of 0 is a repeat, and every other step
/// (including any step backwards, which mod 16 is a step of 16 - n) is out of
/// the window: never used, and the stream's last counter stays as it was, so
/// a replayed frame cannot move the window either.  A sender that really
/// lost more than max_step - 1 frames is resynchronised by the receiver's
/// stream timeout (reset(stream)), not by the frame itself.
class AliveCounterCheck {
  public:
    static constexpr std::uint8_t kDefaultMaxStep = 5;
    static constexpr std::uint8_t kMaxMaxStep = 8;  ///< above, a step back could not be told from a gap

    /// Set the window (clamped to 1 .. kMaxMaxStep).  Keeps the streams.
    void set_max_step(std::uint8_t max_step) {
        max_step_ = max_step < 1 ? std::uint8_t{1} : max_step > kMaxMaxStep ? kMaxMaxStep : max_step;
    }
    std::uint8_t max_step() const { return max_step_; }

    /// What check() would answer, storing nothing.  A stream >= kStreams or a
    /// counter > 15 is answered Repeated (rejected).
    AliveResult classify(std::size_t stream, std::uint8_t counter) const;
    /// Store counter as the stream's last (after classify() said Accepted or
    /// Skipped and every other check of the frame passed).  No effect for a
    /// stream >= kStreams or a counter > 15.
    void accept(std::size_t stream, std::uint8_t counter) {
        if (stream < kStreams && counter < kCounterModulo) {
            last_[stream] = counter;
            resync_[stream] = false;
        }
    }
    /// classify(), then accept() if Accepted or Skipped.
    AliveResult check(std::size_t stream, std::uint8_t counter);
    AliveResult check(const Message& msg) { return check(stream_of(msg), msg.counter); }

    /// Forget every stream's last counter: the next frame of each is Accepted.
    void reset();
    /// Forget one stream's last counter (no effect for stream >= kStreams).
    void reset(std::size_t stream);
    /// Resynchronise one stream after its timeout: its next frame is taken
    /// whatever its step (a sender that lost more than max_step - 1 frames comes
    /// back), and the frames missing since the last one are still counted, as
    /// Skipped with missed = (counter - last - 1) mod 16 (15 for a step of 0:
    /// after a silence the same counter means 15 frames lost).  No effect for
    /// stream >= kStreams or a stream without a last counter.
    void resync(std::size_t stream) {
        if (stream < kStreams) resync_[stream] = true;
    }
    /// True if the stream has a last counter (a frame was accepted since its reset).
    bool synchronised(std::size_t stream) const { return stream < kStreams && last_[stream] != kNone; }

  private:
    static constexpr std::uint8_t kNone = 0xFF;
    std::uint8_t max_step_ = kDefaultMaxStep;
    std::uint8_t last_[kStreams] = {kNone, kNone, kNone, kNone, kNone, kNone, kNone,
                                    kNone, kNone, kNone, kNone, kNone, kNone, kNone};
    bool resync_[kStreams] = {};
};

}  // namespace camtrack::proto
