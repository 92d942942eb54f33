#include "camtrack/protocol.hpp"

namespace camtrack::proto {
namespace {

// ------------------------------------------------------------ bit packing
// A frame's payload as one little-endian 64-bit word: DBC Intel bit k is bit k.

std::uint64_t load(const hal::CanFrame& f) {
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < f.len && i < 8; ++i) v |= std::uint64_t{f.data[i]} << (8 * i);
    return v;
}

std::uint32_t get(std::uint64_t v, unsigned start, unsigned len) {
    return static_cast<std::uint32_t>((v >> start) & ((std::uint64_t{1} << len) - 1));
}

std::int32_t get_signed(std::uint64_t v, unsigned start, unsigned len) {
    const std::uint32_t u = get(v, start, len);
    const std::int64_t s = static_cast<std::int64_t>(u);
    return static_cast<std::int32_t>((u >> (len - 1)) != 0 ? s - (std::int64_t{1} << len) : s);
}

void put(std::uint64_t& v, unsigned start, unsigned len, std::uint32_t value) {
    v |= (std::uint64_t{value} & ((std::uint64_t{1} << len) - 1)) << start;
}

void put_signed(std::uint64_t& v, unsigned start, unsigned len, std::int32_t value) {
    put(v, start, len, static_cast<std::uint32_t>(value));  // two's complement, masked to len
}

/// CRC-8/SAE-J1850 byte table (poly 0x1D, MSB first), built at compile time.
struct CrcTable {
    std::uint8_t t[256];
    constexpr CrcTable() : t{} {
        for (unsigned i = 0; i < 256; ++i) {
            unsigned c = i;
            for (int b = 0; b < 8; ++b) c = (c & 0x80U) != 0 ? ((c << 1) ^ 0x1DU) & 0xFFU : (c << 1) & 0xFFU;
            t[i] = static_cast<std::uint8_t>(c);
        }
    }
};
constexpr CrcTable kCrcTable{};

std::uint8_t crc_update(std::uint8_t crc, const std::uint8_t* data, std::size_t size) {
    for (std::size_t i = 0; i < size; ++i) crc = kCrcTable.t[crc ^ data[i]];
    return crc;
}

std::uint8_t id_crc_state(std::uint32_t id) {
    const std::uint8_t data_id[2] = {static_cast<std::uint8_t>(id & 0xFFU),
                                     static_cast<std::uint8_t>((id >> 8) & 0xFFU)};
    return crc_update(0xFF, data_id, 2);
}

/// Finish a frame: counter into bits 8-11, bytes out, CRC into byte 0.
EncodeResult finish(std::uint32_t id, std::uint8_t len, std::uint64_t payload, std::uint8_t counter,
                    hal::CanFrame& out) {
    if (counter >= kCounterModulo) return EncodeResult::OutOfRange;
    put(payload, 8, 4, counter);
    hal::CanFrame f;
    f.id = id;
    f.len = len;
    for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(payload >> (8 * i));
    f.data[0] = frame_crc(f);
    out = f;
    return EncodeResult::Ok;
}

/// High-water marks and counters: saturate at the top, but never accept NaN or < 0.
bool quantize_saturating(const Scale& s, double value, std::int32_t& raw) {
    if (!(value >= 0.0)) return false;
    const double scaled = value * s.counts_per_unit;
    if (scaled >= static_cast<double>(s.raw_max)) {
        raw = s.raw_max;
        return true;
    }
    return quantize(s, value, raw) == EncodeResult::Ok;
}

std::uint32_t saturate_u16(std::uint32_t v) { return v > 0xFFFFU ? 0xFFFFU : v; }

bool in_range(const Scale& s, std::int32_t raw) { return raw >= s.raw_min && raw <= s.raw_max; }

}  // namespace

// ------------------------------------------------------------------ ids, CRC

bool valid(const Ids& ids) {
    const std::uint32_t all[kStreams] = {ids.sync,        ids.cmd_a,       ids.cmd_b,       ids.drive_fb[0],
                                         ids.drive_fb[1], ids.drive_fb[2], ids.drive_fb[3], ids.drive_fb[4],
                                         ids.drive_fb[5], ids.leader_a,    ids.leader_b,    ids.ctrl_status,
                                         ids.ctrl_diag,   ids.operator_cmd};
    for (std::size_t i = 0; i < kStreams; ++i) {
        if (all[i] > 0x7FFU) return false;
        for (std::size_t j = 0; j < i; ++j) {
            // Equal CRC states after the data ID stay equal over equal payloads (and
            // unequal ones stay unequal), so this catches duplicates and aliases.
            if (id_crc_state(all[i]) == id_crc_state(all[j])) return false;
        }
    }
    return true;
}

std::uint8_t crc8(const std::uint8_t* data, std::size_t size) {
    return static_cast<std::uint8_t>(crc_update(0xFF, data, size) ^ 0xFFU);
}

std::uint8_t frame_crc(const hal::CanFrame& frame) {
    const std::size_t len = frame.len > 8 ? 8 : frame.len;
    const std::uint8_t crc = id_crc_state(frame.id);
    return static_cast<std::uint8_t>(crc_update(crc, frame.data + 1, len > 1 ? len - 1 : 0) ^ 0xFFU);
}

// ------------------------------------------------------------- quantization

EncodeResult quantize(const Scale& scale, double value, std::int32_t& raw) {
    const double scaled = value * scale.counts_per_unit;
    if (!(scaled > -1e9 && scaled < 1e9)) return EncodeResult::OutOfRange;  // also NaN, inf
    std::int64_t r = static_cast<std::int64_t>(scaled);                     // toward zero
    const double frac = scaled - static_cast<double>(r);                    // exact here
    if (frac >= 0.5) ++r;
    if (frac <= -0.5) --r;
    if (r < scale.raw_min || r > scale.raw_max) return EncodeResult::OutOfRange;
    raw = static_cast<std::int32_t>(r);
    return EncodeResult::Ok;
}

double from_raw(const Scale& scale, std::int32_t raw) { return static_cast<double>(raw) / scale.counts_per_unit; }

EncodeResult quantize_increment(double rad, std::int32_t& raw) { return quantize(kIncrementScale, rad, raw); }

double increment_from_raw(std::int32_t raw) { return from_raw(kIncrementScale, raw); }

// ----------------------------------------------------------------- encoders

EncodeResult encode_sync(const Ids& ids, const Sync& msg, std::uint8_t counter, hal::CanFrame& out) {
    const auto state = static_cast<std::uint8_t>(msg.state);
    if (state > 4) return EncodeResult::OutOfRange;
    std::uint64_t v = 0;
    put(v, 12, 4, state);
    put(v, 16, 16, msg.cycle);
    put(v, 32, 1, msg.fault_reset ? 1U : 0U);
    return finish(ids.sync, kLenSync, v, counter, out);
}

EncodeResult encode_command(const Ids& ids, CommandGroup group, const Command& msg, std::uint8_t counter,
                            hal::CanFrame& out) {
    if (group != CommandGroup::A && group != CommandGroup::B) return EncodeResult::OutOfRange;
    std::uint64_t v = 0;
    put(v, 12, 1, msg.enable ? 1U : 0U);
    for (unsigned j = 0; j < 3; ++j) {
        std::int32_t raw = 0;
        if (quantize(kIncrementScale, msg.dq[j], raw) != EncodeResult::Ok) return EncodeResult::OutOfRange;
        put_signed(v, 13 + 17 * j, 17, raw);
    }
    return finish(group == CommandGroup::A ? ids.cmd_a : ids.cmd_b, kLenCommand, v, counter, out);
}

EncodeResult encode_drive_feedback(const Ids& ids, const DriveFeedback& msg, std::uint8_t counter, hal::CanFrame& out) {
    // Drive-state nibble: 0 disabled, 1 enabled, 2..15 fault with code = nibble - 1.
    std::uint32_t state = 0;
    switch (msg.status) {
        case DriveStatus::Disabled:
        case DriveStatus::Enabled:
            if (msg.fault_code != 0) return EncodeResult::OutOfRange;
            state = static_cast<std::uint32_t>(msg.status);
            break;
        case DriveStatus::Fault:
            if (msg.fault_code < kDriveFaultCodeMin || msg.fault_code > kDriveFaultCodeMax) {
                return EncodeResult::OutOfRange;
            }
            state = std::uint32_t{msg.fault_code} + 1U;
            break;
        default: return EncodeResult::OutOfRange;
    }
    std::int32_t raw = 0;
    if (msg.drive >= kDrives || quantize(kPositionScale, msg.position, raw) != EncodeResult::Ok) {
        return EncodeResult::OutOfRange;
    }
    std::uint64_t v = 0;
    put(v, 12, 4, state);
    put_signed(v, 16, 24, raw);
    return finish(ids.drive_fb[msg.drive], kLenDriveFeedback, v, counter, out);
}

EncodeResult encode_leader_a(const Ids& ids, const LeaderA& msg, std::uint8_t counter, hal::CanFrame& out) {
    std::int32_t x = 0;
    std::int32_t y = 0;
    if (quantize(kLeaderPosScale, msg.x, x) != EncodeResult::Ok ||
        quantize(kLeaderPosScale, msg.y, y) != EncodeResult::Ok) {
        return EncodeResult::OutOfRange;
    }
    std::uint64_t v = 0;
    put(v, 12, 1, msg.valid ? 1U : 0U);
    put_signed(v, 16, 24, x);
    put_signed(v, 40, 24, y);
    return finish(ids.leader_a, kLenLeader, v, counter, out);
}

EncodeResult encode_leader_b(const Ids& ids, const LeaderB& msg, std::uint8_t counter, hal::CanFrame& out) {
    std::int32_t z = 0;
    std::int32_t age = 0;
    if (quantize(kLeaderPosScale, msg.z, z) != EncodeResult::Ok ||
        quantize(kSampleAgeScale, msg.age, age) != EncodeResult::Ok) {
        return EncodeResult::OutOfRange;
    }
    std::uint64_t v = 0;
    put_signed(v, 16, 24, z);
    put(v, 40, 16, static_cast<std::uint32_t>(age));
    return finish(ids.leader_b, kLenLeader, v, counter, out);
}

EncodeResult encode_ctrl_status(const Ids& ids, const CtrlStatus& msg, std::uint8_t counter, hal::CanFrame& out) {
    const auto state = static_cast<std::uint8_t>(msg.state);
    std::int32_t cycle = 0;
    if (state > 4 || (msg.flags & ~kStatusFlags) != 0 ||
        !quantize_saturating(kCycleTimeScale, msg.cycle_time_hwm, cycle)) {
        return EncodeResult::OutOfRange;
    }
    std::uint64_t v = 0;
    put(v, 12, 4, state);
    put(v, 16, 8, msg.fault_code);
    put(v, 24, 8, msg.last_fault);
    put(v, 32, 8, msg.fault_count > 0xFFU ? 0xFFU : msg.fault_count);
    put(v, 40, 8, msg.flags);
    put(v, 48, 16, static_cast<std::uint32_t>(cycle));
    return finish(ids.ctrl_status, kLenCtrlStatus, v, counter, out);
}

EncodeResult encode_ctrl_diag(const Ids& ids, const CtrlDiag& msg, std::uint8_t counter, hal::CanFrame& out) {
    if (msg.page >= kDiagPages) return EncodeResult::OutOfRange;
    std::uint64_t v = 0;
    put(v, 12, 4, msg.page);
    for (unsigned i = 0; i < 3; ++i) put(v, 16 + 16 * i, 16, saturate_u16(msg.value[i]));
    return finish(ids.ctrl_diag, kLenCtrlDiag, v, counter, out);
}

EncodeResult encode_operator_cmd(const Ids& ids, const OperatorCommand& msg, std::uint8_t counter, hal::CanFrame& out) {
    const auto a = static_cast<std::uint8_t>(msg.action);
    if (a != static_cast<std::uint8_t>(OperatorAction::Acknowledge) &&
        a != static_cast<std::uint8_t>(OperatorAction::Stop))
        return EncodeResult::OutOfRange;
    std::uint64_t v = 0;
    put(v, 12, 4, a);
    return finish(ids.operator_cmd, kLenOperatorCmd, v, counter, out);
}

EncodeResult encode(const Ids& ids, const Message& msg, hal::CanFrame& out) {
    switch (msg.kind) {
        case Kind::Sync: return encode_sync(ids, msg.sync, msg.counter, out);
        case Kind::CommandA: return encode_command(ids, CommandGroup::A, msg.command, msg.counter, out);
        case Kind::CommandB: return encode_command(ids, CommandGroup::B, msg.command, msg.counter, out);
        case Kind::DriveFeedback: return encode_drive_feedback(ids, msg.feedback, msg.counter, out);
        case Kind::LeaderA: return encode_leader_a(ids, msg.leader_a, msg.counter, out);
        case Kind::LeaderB: return encode_leader_b(ids, msg.leader_b, msg.counter, out);
        case Kind::CtrlStatus: return encode_ctrl_status(ids, msg.status, msg.counter, out);
        case Kind::CtrlDiag: return encode_ctrl_diag(ids, msg.diag, msg.counter, out);
        case Kind::OperatorCmd: return encode_operator_cmd(ids, msg.operator_cmd, msg.counter, out);
    }
    return EncodeResult::OutOfRange;
}

// ------------------------------------------------------------------ decoder

namespace {

bool decode_payload(std::uint64_t v, Message& m) {
    switch (m.kind) {
        case Kind::Sync: {
            const std::uint32_t state = get(v, 12, 4);
            if (state > 4 || get(v, 33, 7) != 0) return false;
            m.sync.state = static_cast<ControllerState>(state);
            m.sync.cycle = static_cast<std::uint16_t>(get(v, 16, 16));
            m.sync.fault_reset = get(v, 32, 1) != 0;
            return true;
        }
        case Kind::CommandA:
        case Kind::CommandB: {
            m.command.enable = get(v, 12, 1) != 0;
            for (unsigned j = 0; j < 3; ++j) {
                const std::int32_t raw = get_signed(v, 13 + 17 * j, 17);
                if (!in_range(kIncrementScale, raw)) return false;
                m.command.dq[j] = from_raw(kIncrementScale, raw);
            }
            return true;
        }
        case Kind::DriveFeedback: {
            const std::uint32_t state = get(v, 12, 4);  // every nibble value is defined
            const std::int32_t raw = get_signed(v, 16, 24);
            if (!in_range(kPositionScale, raw)) return false;
            if (state >= 2) {
                m.feedback.status = DriveStatus::Fault;
                m.feedback.fault_code = static_cast<std::uint8_t>(state - 1U);
            } else {
                m.feedback.status = state == 1 ? DriveStatus::Enabled : DriveStatus::Disabled;
                m.feedback.fault_code = 0;
            }
            m.feedback.position = from_raw(kPositionScale, raw);
            return true;
        }
        case Kind::LeaderA: {
            const std::int32_t x = get_signed(v, 16, 24);
            const std::int32_t y = get_signed(v, 40, 24);
            if (get(v, 13, 3) != 0 || !in_range(kLeaderPosScale, x) || !in_range(kLeaderPosScale, y)) return false;
            m.leader_a.valid = get(v, 12, 1) != 0;
            m.leader_a.x = from_raw(kLeaderPosScale, x);
            m.leader_a.y = from_raw(kLeaderPosScale, y);
            return true;
        }
        case Kind::LeaderB: {
            const std::int32_t z = get_signed(v, 16, 24);
            const auto age = static_cast<std::int32_t>(get(v, 40, 16));
            if (get(v, 12, 4) != 0 || get(v, 56, 8) != 0 || !in_range(kLeaderPosScale, z) ||
                !in_range(kSampleAgeScale, age)) {
                return false;
            }
            m.leader_b.z = from_raw(kLeaderPosScale, z);
            m.leader_b.age = from_raw(kSampleAgeScale, age);
            return true;
        }
        case Kind::CtrlStatus: {
            const std::uint32_t state = get(v, 12, 4);
            if (state > 4) return false;
            const std::uint32_t flags = get(v, 40, 8);
            if ((flags & ~static_cast<std::uint32_t>(kStatusFlags)) != 0) return false;
            m.status.state = static_cast<ControllerState>(state);
            m.status.fault_code = static_cast<std::uint8_t>(get(v, 16, 8));
            m.status.last_fault = static_cast<std::uint8_t>(get(v, 24, 8));
            m.status.fault_count = get(v, 32, 8);
            m.status.flags = static_cast<std::uint8_t>(flags);
            m.status.cycle_time_hwm = from_raw(kCycleTimeScale, static_cast<std::int32_t>(get(v, 48, 16)));
            return true;
        }
        case Kind::CtrlDiag: {
            const std::uint32_t page = get(v, 12, 4);
            if (page >= kDiagPages) return false;
            m.diag.page = static_cast<std::uint8_t>(page);
            for (unsigned i = 0; i < 3; ++i) m.diag.value[i] = get(v, 16 + 16 * i, 16);
            return true;
        }
        case Kind::OperatorCmd: {
            const std::uint32_t a = get(v, 12, 4);
            if ((a != 1 && a != 2) || get(v, 16, 16) != 0) return false;
            m.operator_cmd.action = static_cast<OperatorAction>(a);
            return true;
        }
    }
    return false;
}

}  // namespace

DecodeResult decode(const Ids& ids, const hal::CanFrame& frame, Message& out) {
    Message m;
    std::uint8_t len = 0;
    const std::uint32_t id = frame.id;
    if (id == ids.sync) {
        m.kind = Kind::Sync;
        len = kLenSync;
    } else if (id == ids.cmd_a || id == ids.cmd_b) {
        m.kind = id == ids.cmd_a ? Kind::CommandA : Kind::CommandB;
        len = kLenCommand;
    } else if (id == ids.leader_a || id == ids.leader_b) {
        m.kind = id == ids.leader_a ? Kind::LeaderA : Kind::LeaderB;
        len = kLenLeader;
    } else if (id == ids.ctrl_status) {
        m.kind = Kind::CtrlStatus;
        len = kLenCtrlStatus;
    } else if (id == ids.ctrl_diag) {
        m.kind = Kind::CtrlDiag;
        len = kLenCtrlDiag;
    } else if (id == ids.operator_cmd) {
        m.kind = Kind::OperatorCmd;
        len = kLenOperatorCmd;
    } else {
        std::size_t d = 0;
        while (d < kDrives && ids.drive_fb[d] != id) ++d;
        if (d == kDrives) return DecodeResult::UnknownId;
        m.kind = Kind::DriveFeedback;
        m.feedback.drive = static_cast<std::uint8_t>(d);
        len = kLenDriveFeedback;
    }
    if (frame.len != len) return DecodeResult::WrongLength;
    if (frame.data[0] != frame_crc(frame)) return DecodeResult::CrcMismatch;
    const std::uint64_t v = load(frame);
    m.counter = static_cast<std::uint8_t>(get(v, 8, 4));
    if (!decode_payload(v, m)) return DecodeResult::OutOfRange;
    out = m;
    return DecodeResult::Ok;
}

// ------------------------------------------------------------ alive counter

std::size_t stream_of(const Message& msg) {
    switch (msg.kind) {
        case Kind::Sync: return kStreamSync;
        case Kind::CommandA: return kStreamCommandA;
        case Kind::CommandB: return kStreamCommandB;
        case Kind::DriveFeedback:
            return msg.feedback.drive < kDrives ? kStreamFeedback1 + std::size_t{msg.feedback.drive} : kStreams;
        case Kind::LeaderA: return kStreamLeaderA;
        case Kind::LeaderB: return kStreamLeaderB;
        case Kind::CtrlStatus: return kStreamCtrlStatus;
        case Kind::CtrlDiag: return kStreamCtrlDiag;
        case Kind::OperatorCmd: return kStreamOperatorCmd;
    }
    return kStreams;
}

AliveResult AliveCounterCheck::classify(std::size_t stream, std::uint8_t counter) const {
    AliveResult r;
    if (stream >= kStreams || counter >= kCounterModulo) {
        r.status = AliveStatus::Repeated;
        return r;
    }
    const std::uint8_t last = last_[stream];
    if (last == kNone) return r;  // first frame since reset
    const auto step = static_cast<std::uint8_t>((counter - last) & (kCounterModulo - 1));
    if (resync_[stream]) {  // after the stream's timeout: any step, the gap counted
        if (step != 1) {
            r.status = AliveStatus::Skipped;
            r.missed = static_cast<std::uint8_t>((step + kCounterModulo - 1) & (kCounterModulo - 1));
        }
        return r;
    }
    if (step == 0) {
        r.status = AliveStatus::Repeated;
    } else if (step > max_step_) {
        r.status = AliveStatus::OutOfWindow;
    } else if (step > 1) {
        r.status = AliveStatus::Skipped;
        r.missed = static_cast<std::uint8_t>(step - 1);
    }
    return r;
}

AliveResult AliveCounterCheck::check(std::size_t stream, std::uint8_t counter) {
    const AliveResult r = classify(stream, counter);
    if (r.status == AliveStatus::Accepted || r.status == AliveStatus::Skipped) accept(stream, counter);
    return r;
}

void AliveCounterCheck::reset() {
    for (std::uint8_t& c : last_) c = kNone;
    for (bool& b : resync_) b = false;
}

void AliveCounterCheck::reset(std::size_t stream) {
    if (stream < kStreams) {
        last_[stream] = kNone;
        resync_[stream] = false;
    }
}

}  // namespace camtrack::proto
