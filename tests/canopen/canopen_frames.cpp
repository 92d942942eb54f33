// Writes frames of every CANopen service that firmware/src/canopen.cpp encodes,
// as a candump -L log, and what each frame is meant to be, for the check
// against Wireshark's CANopen dissector (tests/canopen/check_tshark.py):
//   canopen_frames LOG EXPECTED
// EXPECTED: one line per frame, tab-separated: service, node, SDO index,
// sub-index, abort code (hex), and for an abort the firmware's name of it.
#include <cstdio>
#include <cstdint>

#include "camtrack/canopen.hpp"

using namespace camtrack;
using namespace camtrack::canopen;

namespace {
std::FILE* g_log = nullptr;
std::FILE* g_exp = nullptr;
int g_n = 0;

void put(const hal::CanFrame& f, const char* service, unsigned node, unsigned index = 0, unsigned sub = 0,
         std::uint32_t abort = 0) {
    std::fprintf(g_log, "(%d.%06d) vcan0 %03X#", 1000 + g_n / 1000, (g_n % 1000) * 1000, static_cast<unsigned>(f.id));
    for (int i = 0; i < f.len; ++i) std::fprintf(g_log, "%02X", f.data[i]);
    std::fprintf(g_log, "\n");
    std::fprintf(g_exp, "%s\t%u\t0x%04X\t0x%02X\t0x%08X\t%s\n", service, node, index, sub, static_cast<unsigned>(abort),
                 abort ? abort_name(abort) : "");
    ++g_n;
}

// every abort code abort_name() names
const std::uint32_t kAborts[] = {
    0x05030000, 0x05040000, 0x05040001, 0x05040002, 0x05040003, 0x05040004, 0x05040005, 0x06010000,
    0x06010001, 0x06010002, 0x06020000, 0x06040041, 0x06040042, 0x06040043, 0x06040047, 0x06060000,
    0x06070010, 0x06070012, 0x06070013, 0x06090011, 0x06090030, 0x06090031, 0x06090032, 0x06090036,
    0x060A0023, 0x08000000, 0x08000020, 0x08000021, 0x08000022, 0x08000023, 0x08000024,
};
}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: canopen_frames LOG EXPECTED\n");
        return 2;
    }
    g_log = std::fopen(argv[1], "w");
    g_exp = std::fopen(argv[2], "w");
    if (!g_log || !g_exp) {
        std::perror("canopen_frames");
        return 1;
    }
    hal::CanFrame f;
    // bring-up of six drives, as the master will do it
    encode_nmt(NmtCommand::ResetCommunication, 0, f);
    put(f, "NMT", 0);
    struct Obj {
        std::uint16_t index;
        std::uint8_t sub;
        std::uint32_t value;
        std::uint8_t size;
    };
    const Obj config[] = {
        {0x6060, 0, 8, 1},          {0x60C2, 1, 4, 1},          {0x60C2, 2, 0xFD, 1},  // 4 x 10^-3 s
        {0x1017, 0, 100, 2},        {0x1016, 1, 0x007F00C8, 4}, {0x1400, 1, 0x80000201, 4}, {0x1600, 0, 0, 1},
        {0x1600, 1, 0x60400010, 4}, {0x1600, 2, 0x607A0020, 4}, {0x1600, 0, 2, 1},          {0x1400, 2, 1, 1},
        {0x1800, 2, 1, 1},          {0x1A00, 1, 0x60410010, 4}, {0x1A00, 2, 0x60640020, 4}, {0x6065, 0, 50000, 4},
    };
    for (unsigned node = 1; node <= 6; ++node) {
        encode_heartbeat(static_cast<std::uint8_t>(node), NmtState::BootUp, f);
        put(f, "NMT Error Control", node);
        for (const Obj& o : config) {
            encode_sdo_download(static_cast<std::uint8_t>(node), o.index, o.sub, o.value, o.size, f);
            put(f, "SDO request", node, o.index, o.sub);
            encode_sdo_upload(static_cast<std::uint8_t>(node), o.index, o.sub, f);
            put(f, "SDO request", node, o.index, o.sub);
        }
        encode_nmt(NmtCommand::Start, static_cast<std::uint8_t>(node), f);
        put(f, "NMT", node);
    }
    for (int k = 0; k < 3; ++k) {
        encode_sync(f);
        put(f, "SYNC", 0);
        for (unsigned node = 1; node <= 6; ++node) {
            encode_rpdo_csp(static_cast<std::uint8_t>(node), cw::kEnableOperation, -123456 + 1000 * k, f);
            put(f, "PDO rx", node);
            encode_tpdo_csp(static_cast<std::uint8_t>(node), 0x1237, 98765 - k, f);
            put(f, "PDO tx", node);
            encode_heartbeat(static_cast<std::uint8_t>(node), NmtState::Operational, f);
            put(f, "NMT Error Control", node);
        }
    }
    Emcy e;
    e.node = 4;
    e.error_code = 0x8611;  // following error
    e.error_register = 0x20;
    encode_emcy(e, f);
    put(f, "EMCY", 4);
    // every abort code, from a server (0x580 + node) and from the client (0x600 + node)
    for (const std::uint32_t code : kAborts) {
        encode_sdo_abort(0x583, 0x6060, 0, code, f);
        put(f, "SDO response", 3, 0x6060, 0, code);
        encode_sdo_abort(0x603, 0x6060, 0, code, f);
        put(f, "SDO request", 3, 0x6060, 0, code);
    }
    std::fclose(g_log);
    std::fclose(g_exp);
    return 0;
}
