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
#include <getopt.h>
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

namespace {

const char* const kProg = "camtrack-can-inject";

void usage(FILE* f) {
    std::fprintf(f,
                 "Usage: %s --can IFACE --type TYPE [--count N] [--interval-ms MS] [--side tx|rx|both]\n"
                 "                          [--tx-errors N] [--rx-errors N] [--verify] [--quiet]\n"
                 "\n"
                 "Write SocketCAN error frames (CAN_ERR_FLAG set, class bits in can_id, data as in\n"
                 "<linux/can/error.h>) on a raw socket, as a CAN driver would report them, so that\n"
                 "fault handling can be tested on vcan.  Every other socket on IFACE with a matching\n"
                 "CAN_RAW_ERR_FILTER receives them.\n"
                 "\n"
                 "  --can IFACE        interface (e.g. vcan0)\n"
                 "  --type TYPE        busoff      CAN_ERR_BUSOFF\n"
                 "                     passive     CAN_ERR_CRTL, data[1] = TX/RX_PASSIVE (error counter >= 128)\n"
                 "                     warning     CAN_ERR_CRTL, data[1] = TX/RX_WARNING (error counter >= 96)\n"
                 "                     active      CAN_ERR_CRTL, data[1] = CAN_ERR_CRTL_ACTIVE (recovered)\n"
                 "                     restarted   CAN_ERR_RESTARTED (controller restarted after bus-off)\n"
                 "                     tx-timeout  CAN_ERR_TX_TIMEOUT\n"
                 "                     rx-overflow CAN_ERR_CRTL, data[1] = CAN_ERR_CRTL_RX_OVERFLOW\n"
                 "  --count N          frames to write (default 1)\n"
                 "  --interval-ms MS   pause between frames (default 0)\n"
                 "  --side S           which counter passive/warning report: tx (default), rx or both\n"
                 "  --tx-errors N      TX error counter in data[6] (sets CAN_ERR_CNT; default per type)\n"
                 "  --rx-errors N      RX error counter in data[7] (sets CAN_ERR_CNT)\n"
                 "  --verify           also read the frame back (CAN_RAW_RECV_OWN_MSGS) to check that the\n"
                 "                     kernel loops error frames back; exit 3 if it does not within 1 s\n"
                 "  --quiet            print nothing on success\n"
                 "  -h, --help         this text\n"
                 "  --version          print the version and exit\n"
                 "\n"
                 "Prints each frame in candump -L notation (e.g. 20000004#0020000000008000).\n"
                 "Exit status: 0 written, 1 error, 2 usage, 3 --verify failed.\n",
                 kProg);
}

bool parse_uint(const char* s, unsigned long max, unsigned long& out) {
    if (s == nullptr || *s == '\0') return false;
    char* end = nullptr;
    errno = 0;
    const unsigned long v = std::strtoul(s, &end, 0);
    if (errno != 0 || *end != '\0' || v > max || s[0] == '-') return false;
    out = v;
    return true;
}

std::string candump(const can_frame& f) {
    char b[64];
    int n = std::snprintf(b, sizeof b, "%08X#", f.can_id & (CAN_EFF_MASK | CAN_ERR_FLAG | CAN_RTR_FLAG));
    for (int i = 0; i < f.len && n < static_cast<int>(sizeof b) - 3; ++i) n += std::snprintf(b + n, sizeof b - static_cast<std::size_t>(n), "%02X", f.data[i]);
    return b;
}

}  // namespace

int main(int argc, char** argv) {
    const char* ifname = nullptr;
    std::string type;
    unsigned long count = 1, interval_ms = 0, txe = 0, rxe = 0;
    bool have_txe = false, have_rxe = false, verify = false, quiet = false;
    std::string side = "tx";

    static const option longopts[] = {
        {"can", required_argument, nullptr, 'c'},       {"type", required_argument, nullptr, 't'},
        {"count", required_argument, nullptr, 'n'},     {"interval-ms", required_argument, nullptr, 'i'},
        {"side", required_argument, nullptr, 's'},      {"tx-errors", required_argument, nullptr, 'T'},
        {"rx-errors", required_argument, nullptr, 'R'}, {"verify", no_argument, nullptr, 'v'},
        {"quiet", no_argument, nullptr, 'q'},           {"help", no_argument, nullptr, 'h'},
        {"version", no_argument, nullptr, 'V'},
        {nullptr, 0, nullptr, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "h", longopts, nullptr)) != -1) {
        switch (c) {
            case 'c': ifname = optarg; break;
            case 't': type = optarg; break;
            case 'n':
                if (!parse_uint(optarg, 1000000, count) || count == 0) {
                    std::fprintf(stderr, "%s: --count must be 1..1000000\n", kProg);
                    return 2;
                }
                break;
            case 'i':
                if (!parse_uint(optarg, 60000, interval_ms)) {
                    std::fprintf(stderr, "%s: --interval-ms must be 0..60000\n", kProg);
                    return 2;
                }
                break;
            case 's': side = optarg; break;
            case 'T':
                if (!parse_uint(optarg, 255, txe)) {
                    std::fprintf(stderr, "%s: --tx-errors must be 0..255\n", kProg);
                    return 2;
                }
                have_txe = true;
                break;
            case 'R':
                if (!parse_uint(optarg, 255, rxe)) {
                    std::fprintf(stderr, "%s: --rx-errors must be 0..255\n", kProg);
                    return 2;
                }
                have_rxe = true;
                break;
            case 'v': verify = true; break;
            case 'q': quiet = true; break;
            case 'h': usage(stdout); return 0;
            case 'V': std::printf("%s %s\n", kProg, CAMTRACK_VERSION); return 0;
            default: usage(stderr); return 2;
        }
    }
    if (optind != argc) {
        std::fprintf(stderr, "%s: unexpected argument '%s'\n", kProg, argv[optind]);
        return 2;
    }
    if (ifname == nullptr || type.empty()) {
        std::fprintf(stderr, "%s: --can and --type are required (see --help)\n", kProg);
        return 2;
    }
    if (side != "tx" && side != "rx" && side != "both") {
        std::fprintf(stderr, "%s: --side must be tx, rx or both\n", kProg);
        return 2;
    }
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
    } else {
        std::fprintf(stderr, "%s: unknown --type '%s' (busoff, passive, warning, active, restarted, tx-timeout, rx-overflow)\n",
                     kProg, type.c_str());
        return 2;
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
    if (std::strlen(ifname) == 0 || std::strlen(ifname) >= IFNAMSIZ) {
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
                         w < 0 ? std::strerror(e) : "short write", w < 0 && strerrorname_np(e) ? strerrorname_np(e) : "",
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
