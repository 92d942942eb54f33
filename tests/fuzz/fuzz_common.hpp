// Shared helpers of the camtrack fuzz harnesses (tests/fuzz/run_fuzz.sh).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "camtrack/protocol.hpp"

namespace camtrack::fuzz {

/// Reads the fuzz input front to back; past the end every value is 0, so any
/// input is a complete program (the corpus files are easy to write by hand).
class Reader {
  public:
    Reader(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}
    bool empty() const { return i_ >= n_; }
    std::size_t left() const { return i_ < n_ ? n_ - i_ : 0; }
    std::uint8_t u8() { return i_ < n_ ? p_[i_++] : 0; }
    std::uint16_t u16() { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
    std::uint32_t u32() { return static_cast<std::uint32_t>(u16()) | (static_cast<std::uint32_t>(u16()) << 16); }
    std::uint64_t u64() { return static_cast<std::uint64_t>(u32()) | (static_cast<std::uint64_t>(u32()) << 32); }
    std::int16_t s16() { return static_cast<std::int16_t>(u16()); }
    std::int32_t s24() {  // sign-extended 24-bit value
        const std::uint32_t u = static_cast<std::uint32_t>(u16()) | (static_cast<std::uint32_t>(u8()) << 16);
        return (u & 0x800000u) ? static_cast<std::int32_t>(u) - 0x1000000 : static_cast<std::int32_t>(u);
    }

  private:
    const std::uint8_t* p_;
    std::size_t n_;
    std::size_t i_ = 0;
};

/// A second valid identifier set with the edge ids 0x000 and 0x7FF.
inline proto::Ids alternate_ids() {
    proto::Ids b;
    b.sync = 0x7F0;
    b.cmd_a = 0x7E0;
    b.cmd_b = 0x7E1;
    for (std::uint32_t i = 0; i < proto::kDrives; ++i) b.drive_fb[i] = 0x600 + 0x11 * i;
    b.leader_a = 0x001;
    b.leader_b = 0x002;
    b.ctrl_status = 0x7FF;
    b.ctrl_diag = 0x000;
    b.operator_cmd = 0x7E2;
    return b;
}

[[noreturn]] inline void fail(const char* what) {
    std::fprintf(stderr, "camtrack fuzz: invariant broken: %s\n", what);
    std::abort();
}

inline void print_frame(const char* tag, const hal::CanFrame& f) {
    std::fprintf(stderr, "  %s id=0x%03x len=%u data=", tag, static_cast<unsigned>(f.id), static_cast<unsigned>(f.len));
    for (int i = 0; i < 8; ++i) std::fprintf(stderr, "%02x", f.data[i]);
    std::fprintf(stderr, "\n");
}

}  // namespace camtrack::fuzz
