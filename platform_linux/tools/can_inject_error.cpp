// camtrack-can-inject: write SocketCAN error frames on a CAN interface, for
// fault tests on vcan (which has no controller and never reports bus errors).
//
// The frames look like the ones the kernel's CAN drivers generate
// (drivers/net/can/dev: can_change_state(), can_bus_off(), can_restart()):
// CAN_ERR_FLAG plus the class bits in can_id, len CAN_ERR_DLC (8), data per
// <linux/can/error.h>.  The kernel does not refuse them from user space: a raw
// socket's frame is looped back by the CAN core to every other socket on the
// interface whose CAN_RAW_ERR_FILTER matches (CAN_RAW_LOOPBACK, on by default).
// On a real controller the frame would also be put on the wire, where it is
// meaningless; use this on vcan only.
#include <CLI/CLI.hpp>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "cli_numbers.hpp"

namespace {

const char* const kProg = "camtrack-can-inject";

std::string candump(const can_frame& f) {
    char b[64];
    int n = std::snprintf(b, sizeof b, "%08X#", f.can_id & (CAN_EFF_MASK | CAN_ERR_FLAG | CAN_RTR_FLAG));
    for (int i = 0; i < f.len && n < static_cast<int>(sizeof b) - 3; ++i)
        n += std::snprintf(b + n, sizeof b - static_cast<std::size_t>(n), "%02X", f.data[i]);
    return b;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-can-inject: write SocketCAN error frames (CAN_ERR_FLAG set, class bits in can_id, data as "
        "in <linux/can/error.h>) on a raw socket, as a CAN driver would report them, so that fault handling "
        "can be tested on vcan. Every other socket on IFACE with a matching CAN_RAW_ERR_FILTER receives them. "
        "Prints each frame in candump -L notation (e.g. 20000004#0020000000008000). "
        "Exit status: 0 written, 1 error, 2 usage, 3 --verify failed."};
    std::string iface, type, side = "tx";
    unsigned count = 1, interval_ms = 0, txe = 0, rxe = 0;
    bool verify = false, quiet = false;
    app.add_option("--can", iface, "interface (e.g. vcan0); required");
    app.add_option("--type", type,
                   "busoff: CAN_ERR_BUSOFF. passive: CAN_ERR_CRTL, data[1] = TX/RX_PASSIVE (error counter >= 128). "
                   "warning: CAN_ERR_CRTL, data[1] = TX/RX_WARNING (error counter >= 96). active: CAN_ERR_CRTL, "
                   "data[1] = CAN_ERR_CRTL_ACTIVE (recovered). restarted: CAN_ERR_RESTARTED (controller restarted "
                   "after bus-off). tx-timeout: CAN_ERR_TX_TIMEOUT. rx-overflow: CAN_ERR_CRTL, data[1] = "
                   "CAN_ERR_CRTL_RX_OVERFLOW; required")
        ->check(CLI::IsMember({"busoff", "passive", "warning", "active", "restarted", "tx-timeout", "rx-overflow"}));
    app.add_option("--count", count, "frames to write")->check(CLI::Range(1u, 1000000u))->capture_default_str();
    app.add_option("--interval-ms", interval_ms, "pause between frames, ms")
        ->check(CLI::Range(0u, 60000u))
        ->capture_default_str();
    app.add_option("--side", side, "which counter passive/warning report")
        ->check(CLI::IsMember({"tx", "rx", "both"}))
        ->capture_default_str();
    auto* o_txe = app.add_option("--tx-errors", txe, "TX error counter in data[6] (sets CAN_ERR_CNT; default per type)")
                      ->check(CLI::Range(0u, 255u));
    auto* o_rxe = app.add_option("--rx-errors", rxe, "RX error counter in data[7] (sets CAN_ERR_CNT)")
                      ->check(CLI::Range(0u, 255u));
    app.add_flag("--verify", verify,
                 "also read the frame back (CAN_RAW_RECV_OWN_MSGS) to check that the kernel loops error frames "
                 "back; exit 3 if it does not within 1 s");
    app.add_flag("--quiet", quiet, "print nothing on success");
    app.set_version_flag("--version", std::string(kProg) + " " + CAMTRACK_VERSION);
    camtrack::platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return camtrack::platform::exit_status(app, e);
    }
    // (checked here, not by CLI11's required(): an unknown option is then reported first)
    if (iface.empty() || type.empty()) {
        std::fprintf(stderr, "%s: --can and --type are required (see --help)\n", kProg);
        return 2;
    }
    const char* const ifname = iface.c_str();
    const bool have_txe = o_txe->count() > 0, have_rxe = o_rxe->count() > 0;
    const bool tx = side != "rx", rx = side != "tx";

    can_frame f;
    std::memset(&f, 0, sizeof f);
    f.can_id = CAN_ERR_FLAG;
    f.len = CAN_ERR_DLC;
    unsigned def_txe = 0, def_rxe = 0;
    bool counts = false;
    if (type == "busoff") {
        f.can_id |= CAN_ERR_BUSOFF;
    } else if (type == "passive") {
        f.can_id |= CAN_ERR_CRTL;
        f.data[1] = static_cast<__u8>((tx ? CAN_ERR_CRTL_TX_PASSIVE : 0) | (rx ? CAN_ERR_CRTL_RX_PASSIVE : 0));
        def_txe = tx ? 128 : 0;
        def_rxe = rx ? 128 : 0;
        counts = true;
    } else if (type == "warning") {
        f.can_id |= CAN_ERR_CRTL;
        f.data[1] = static_cast<__u8>((tx ? CAN_ERR_CRTL_TX_WARNING : 0) | (rx ? CAN_ERR_CRTL_RX_WARNING : 0));
        def_txe = tx ? 96 : 0;
        def_rxe = rx ? 96 : 0;
        counts = true;
    } else if (type == "active") {
        f.can_id |= CAN_ERR_CRTL;
        f.data[1] = CAN_ERR_CRTL_ACTIVE;
        counts = true;
    } else if (type == "restarted") {
        f.can_id |= CAN_ERR_RESTARTED;
    } else if (type == "tx-timeout") {
        f.can_id |= CAN_ERR_TX_TIMEOUT;
    } else if (type == "rx-overflow") {
        f.can_id |= CAN_ERR_CRTL;
        f.data[1] = CAN_ERR_CRTL_RX_OVERFLOW;
    }
    if (counts || have_txe || have_rxe) {
        f.can_id |= CAN_ERR_CNT;
        f.data[6] = static_cast<__u8>(have_txe ? txe : def_txe);
        f.data[7] = static_cast<__u8>(have_rxe ? rxe : def_rxe);
    }

    const int fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        const int e = errno;
        std::fprintf(stderr, "%s: socket(PF_CAN, SOCK_RAW, CAN_RAW): %s (%s)%s\n", kProg, std::strerror(e),
                     strerrorname_np(e) ? strerrorname_np(e) : "?",
                     e == EAFNOSUPPORT ? "; this kernel has no CAN support" : "");
        return 1;
    }
    ifreq ifr;
    std::memset(&ifr, 0, sizeof ifr);
    if (iface.size() == 0 || iface.size() >= IFNAMSIZ) {
        std::fprintf(stderr, "%s: bad interface name '%s'\n", kProg, ifname);
        return 2;
    }
    std::strncpy(ifr.ifr_name, ifname, IFNAMSIZ - 1);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        const int e = errno;
        std::fprintf(stderr, "%s: %s: %s\n", kProg, ifname, e == ENODEV ? "no such interface" : std::strerror(e));
        return 1;
    }
    // Send only: receive no data frames; with --verify our own error frames.
    (void)setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0);
    can_err_mask_t em = verify ? CAN_ERR_MASK : 0;
    (void)setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof em);
    if (verify) {
        int on = 1;
        (void)setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &on, sizeof on);
    }
    sockaddr_can addr;
    std::memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) {
        std::fprintf(stderr, "%s: bind to %s: %s\n", kProg, ifname, std::strerror(errno));
        return 1;
    }

    for (unsigned long i = 0; i < count; ++i) {
        const ssize_t w = write(fd, &f, sizeof f);
        if (w != static_cast<ssize_t>(sizeof f)) {
            const int e = errno;
            std::fprintf(stderr, "%s: %s: writing error frame %s: %s (%s)%s\n", kProg, ifname, candump(f).c_str(),
                         w < 0 ? std::strerror(e) : "short write",
                         w < 0 && strerrorname_np(e) ? strerrorname_np(e) : "",
                         e == ENETDOWN ? "; the interface is down" : "");
            return 1;
        }
        if (!quiet) std::printf("%s %s\n", ifname, candump(f).c_str());
        if (verify) {
            bool seen = false;
            timespec t0;
            clock_gettime(CLOCK_MONOTONIC, &t0);
            for (;;) {
                pollfd p{fd, POLLIN, 0};
                if (poll(&p, 1, 1000) <= 0) break;
                can_frame r;
                if (read(fd, &r, sizeof r) == static_cast<ssize_t>(sizeof r) && r.can_id == f.can_id &&
                    std::memcmp(r.data, f.data, CAN_ERR_DLC) == 0) {
                    seen = true;
                    break;
                }
                timespec t1;
                clock_gettime(CLOCK_MONOTONIC, &t1);
                if (t1.tv_sec - t0.tv_sec > 1) break;
            }
            if (!seen) {
                std::fprintf(stderr, "%s: %s: the error frame was NOT looped back within 1 s\n", kProg, ifname);
                return 3;
            }
            if (!quiet) std::printf("%s: looped back: yes\n", ifname);
        }
        if (interval_ms > 0 && i + 1 < count) {
            timespec d{static_cast<time_t>(interval_ms / 1000), static_cast<long>(interval_ms % 1000) * 1000000L};
            while (nanosleep(&d, &d) != 0 && errno == EINTR) {
            }
        }
    }
    close(fd);
    return 0;
}
