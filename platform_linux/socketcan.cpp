// SocketCAN backend of hal::CanBus.  The only camtrack library file that
// includes <linux/can.h>; see socketcan.hpp for the behaviour.
#include "socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace camtrack::platform {

/// The receive batch: recvmmsg() fills up to kRxBatch frames with their
/// control data in one system call; receive() hands them out one by one.
struct SocketCanBus::RxBatch {
    mmsghdr msgs[kRxBatch];
    iovec iov[kRxBatch];
    can_frame frames[kRxBatch];
    alignas(
        cmsghdr) unsigned char control[kRxBatch][CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64];
    int count = 0;
    int next = 0;
};

using hal::BusState;
using hal::CanFrame;
using hal::IoResult;

static_assert(sizeof(KernelFilter) == sizeof(struct can_filter), "KernelFilter must match struct can_filter");
static_assert(offsetof(KernelFilter, can_mask) == offsetof(struct can_filter, can_mask), "KernelFilter layout");
static_assert(kDefaultErrorMask == (CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED),
              "kDefaultErrorMask must match <linux/can/error.h>");
static_assert(IFNAMSIZ == 16, "ifname_ is sized for IFNAMSIZ");
static_assert(kMaxFilters <= CAN_RAW_FILTER_MAX, "too many filters for the kernel");

namespace {

constexpr std::uint32_t kIdMask = CAN_SFF_MASK;  // 0x7FF

std::uint64_t clock_ns(clockid_t id) noexcept {
    timespec ts{};
    clock_gettime(id, &ts);
    return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull + static_cast<std::uint64_t>(ts.tv_nsec);
}

const char* err_name(int e) noexcept {
    const char* n = strerrorname_np(e);
    return n ? n : "E?";
}

std::string describe(const char* ifname, const char* what, int e) {
    std::string s = "socketcan: ";
    s += ifname;
    s += ": ";
    s += what;
    s += " (";
    s += err_name(e);
    s += ": ";
    s += std::strerror(e);
    s += ")";
    return s;
}

std::string hex(std::uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%X", v);
    return b;
}

bool copy_name(ifreq& ifr, const char* name) noexcept {
    std::memset(&ifr, 0, sizeof ifr);
    const std::size_t len = ::strnlen(name, IFNAMSIZ);
    if (len == 0 || len >= IFNAMSIZ) return false;
    std::memcpy(ifr.ifr_name, name, len);
    return true;
}

// Set every option of a fresh CAN_RAW socket.  Returns 0 or an errno, with the
// failing step in *what.
int configure(int fd, const KernelFilter* f, std::size_t n, const SocketCanOptions& o, const char** what) noexcept {
    can_filter kf[kMaxFilters];
    for (std::size_t i = 0; i < n; ++i) {
        kf[i].can_id = f[i].can_id;
        kf[i].can_mask = f[i].can_mask;
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, n ? kf : nullptr, static_cast<socklen_t>(n * sizeof(can_filter))) <
        0) {
        *what = "setsockopt(CAN_RAW_FILTER)";
        return errno;
    }
    can_err_mask_t em = o.error_mask & CAN_ERR_MASK;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof em) < 0) {
        *what = "setsockopt(CAN_RAW_ERR_FILTER)";
        return errno;
    }
    int loop = o.loopback ? 1 : 0;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_LOOPBACK, &loop, sizeof loop) < 0) {
        *what = "setsockopt(CAN_RAW_LOOPBACK)";
        return errno;
    }
    int off = 0;  // never see our own frames (docs/protocol.md)
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &off, sizeof off) < 0) {
        *what = "setsockopt(CAN_RAW_RECV_OWN_MSGS)";
        return errno;
    }
    int on = 1;
    if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0) {
        *what = "setsockopt(SO_TIMESTAMPNS)";
        return errno;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0) {
        *what = "setsockopt(SO_RXQ_OVFL)";
        return errno;
    }
    if (o.rcvbuf_bytes > 0 && setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &o.rcvbuf_bytes, sizeof o.rcvbuf_bytes) < 0) {
        *what = "setsockopt(SO_RCVBUF)";
        return errno;
    }
    return 0;
}

int bind_to(int fd, int ifindex) noexcept {
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifindex;
    if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) < 0) return errno;
    return 0;
}

void clear_socket_error(int fd) noexcept {
    int e = 0;
    socklen_t len = sizeof e;
    (void)getsockopt(fd, SOL_SOCKET, SO_ERROR, &e, &len);  // reading SO_ERROR clears it
}

// The interface the socket is bound to (0 after the kernel unbound it because
// the interface was unregistered), or -1.
int bound_ifindex(int fd) noexcept {
    sockaddr_can addr{};
    socklen_t len = sizeof addr;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) < 0) return -1;
    return addr.can_ifindex;
}

int open_socket() noexcept {
    const int fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    return fd < 0 ? -errno : fd;
}

}  // namespace

// ---------------------------------------------------------------------------
// Pure helpers

int build_kernel_filters(const CanFilter* in, std::size_t n, KernelFilter* out, std::size_t cap,
                         std::size_t* bad_index) noexcept {
    if (n > cap || n > kMaxFilters || (n > 0 && (in == nullptr || out == nullptr))) {
        if (bad_index) *bad_index = n;
        return -1;
    }
    for (std::size_t i = 0; i < n; ++i) {
        const CanFilter& f = in[i];
        if (f.id > kIdMask || f.mask > kIdMask || (f.id & ~f.mask) != 0) {
            if (bad_index) *bad_index = i;
            return -1;
        }
        out[i].can_id = f.id;  // EFF and RTR clear: standard data frames
        out[i].can_mask = f.mask | CAN_EFF_FLAG | CAN_RTR_FLAG;
    }
    return static_cast<int>(n);
}

ErrorFrameEvent decode_error_frame(std::uint32_t can_id, const std::uint8_t* data, std::uint8_t len) noexcept {
    std::uint8_t d[CAN_MAX_DLEN] = {};
    if (data) std::memcpy(d, data, len < CAN_MAX_DLEN ? len : CAN_MAX_DLEN);
    ErrorFrameEvent e;
    e.classes = can_id & CAN_ERR_MASK;
    e.tx_timeout = (can_id & CAN_ERR_TX_TIMEOUT) != 0;
    e.lost_arbitration = (can_id & CAN_ERR_LOSTARB) != 0;
    e.controller = (can_id & CAN_ERR_CRTL) != 0;
    e.protocol = (can_id & CAN_ERR_PROT) != 0;
    e.transceiver = (can_id & CAN_ERR_TRX) != 0;
    e.no_ack = (can_id & CAN_ERR_ACK) != 0;
    e.bus_off = (can_id & CAN_ERR_BUSOFF) != 0;
    e.bus_error = (can_id & CAN_ERR_BUSERROR) != 0;
    e.restarted = (can_id & CAN_ERR_RESTARTED) != 0;
    if (e.controller) {
        const std::uint8_t c = d[1];
        if (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))
            e.level = ControllerLevel::Passive;
        else if (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING))
            e.level = ControllerLevel::Warning;
        else if (c & CAN_ERR_CRTL_ACTIVE)
            e.level = ControllerLevel::Active;
        e.controller_rx_overflow = (c & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
        e.controller_tx_overflow = (c & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
    }
    if (can_id & CAN_ERR_CNT) {
        e.has_error_counts = true;
        e.tx_errors = d[6];
        e.rx_errors = d[7];
    }
    return e;
}

BusState bus_state_after(BusState current, const ErrorFrameEvent& e) noexcept {
    if (current == BusState::Down) return BusState::Down;
    if (e.bus_off) return BusState::BusOff;
    if (e.restarted) return BusState::ErrorActive;
    switch (e.level) {
        case ControllerLevel::Passive: return BusState::ErrorPassive;
        case ControllerLevel::Warning: return BusState::ErrorWarning;
        case ControllerLevel::Active: return BusState::ErrorActive;
        case ControllerLevel::None: break;
    }
    return current;
}

std::uint64_t realtime_to_monotonic_ns(std::int64_t realtime_ns, std::int64_t offset_ns,
                                       std::uint64_t now_monotonic_ns) noexcept {
    // Subtract in unsigned arithmetic to avoid signed overflow on nonsense input.
    const std::int64_t mono =
        static_cast<std::int64_t>(static_cast<std::uint64_t>(realtime_ns) - static_cast<std::uint64_t>(offset_ns));
    if (mono <= 0) return 0;
    const auto m = static_cast<std::uint64_t>(mono);
    return m > now_monotonic_ns ? now_monotonic_ns : m;
}

ClockOffset sample_clock_offset(int tries) noexcept {
    ClockOffset best;
    best.window_ns = ~0ull;
    if (tries < 1) tries = 1;
    for (int i = 0; i < tries; ++i) {
        const std::uint64_t a = clock_ns(CLOCK_MONOTONIC);
        const std::uint64_t r = clock_ns(CLOCK_REALTIME);
        const std::uint64_t b = clock_ns(CLOCK_MONOTONIC);
        const std::uint64_t w = b - a;
        if (w < best.window_ns) {
            best.window_ns = w;
            best.sampled_at_ns = a + w / 2;
            best.realtime_minus_monotonic_ns = static_cast<std::int64_t>(r - best.sampled_at_ns);
        }
    }
    return best;
}

const char* to_string(BusState s) noexcept {
    switch (s) {
        case BusState::ErrorActive: return "ErrorActive";
        case BusState::ErrorWarning: return "ErrorWarning";
        case BusState::ErrorPassive: return "ErrorPassive";
        case BusState::BusOff: return "BusOff";
        case BusState::Down: return "Down";
    }
    return "?";
}

const char* to_string(IoResult r) noexcept {
    switch (r) {
        case IoResult::Ok: return "Ok";
        case IoResult::WouldBlock: return "WouldBlock";
        case IoResult::BusOff: return "BusOff";
        case IoResult::Down: return "Down";
        case IoResult::Invalid: return "Invalid";
        case IoResult::IoError: return "IoError";
    }
    return "?";
}

// ---------------------------------------------------------------------------
// SocketCanBus: open / close

SocketCanBus::SocketCanBus() noexcept = default;
SocketCanBus::~SocketCanBus() { close(); }

void SocketCanBus::close() noexcept {
    if (fd_ >= 0) ::close(fd_);
    if (rx_) rx_->count = rx_->next = 0;
    fd_ = -1;
    ifindex_ = 0;
    state_ = BusState::Down;
}

int SocketCanBus::open(const char* ifname, const Filter* filters, std::size_t n, SocketCanBus& out, std::string& error,
                       const SocketCanOptions& options) {
    out.close();
    error.clear();
    if (!out.rx_) out.rx_.reset(new RxBatch);  // not real-time: before the loop
    ifreq ifr{};
    if (ifname == nullptr || !copy_name(ifr, ifname)) {
        error = "socketcan: interface name must be 1..15 characters";
        return -EINVAL;
    }
    if (options.probe_every == 0) {
        error = std::string("socketcan: ") + ifname + ": probe_every must be >= 1";
        return -EINVAL;
    }
    if (options.rcvbuf_bytes < 0) {
        error = std::string("socketcan: ") + ifname + ": rcvbuf_bytes must be >= 0";
        return -EINVAL;
    }
    KernelFilter kf[kMaxFilters];
    std::size_t bad = 0;
    if (build_kernel_filters(filters, n, kf, kMaxFilters, &bad) < 0) {
        if (bad >= n)
            error = std::string("socketcan: ") + ifname + ": " + std::to_string(n) + " filters given, at most " +
                    std::to_string(kMaxFilters);
        else
            error = std::string("socketcan: ") + ifname + ": filter " + std::to_string(bad) + " (id " +
                    hex(filters[bad].id) + ", mask " + hex(filters[bad].mask) +
                    ") is invalid: id and mask must be <= 0x7FF and the id must have no bit outside the mask";
        return -EINVAL;
    }

    const int fd = open_socket();
    if (fd < 0) {
        const int e = -fd;
        if (e == EAFNOSUPPORT)
            error = describe(ifname,
                             "this kernel has no CAN support (socket(PF_CAN)); load the can and can-raw modules", e);
        else if (e == EPROTONOSUPPORT)
            error = describe(ifname, "this kernel has no CAN_RAW protocol; load the can-raw module", e);
        else if (e == EPERM || e == EACCES)
            error = describe(ifname, "not permitted to create a CAN_RAW socket (seccomp/LSM policy?)", e);
        else
            error = describe(ifname, "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed", e);
        return -e;
    }

    // The interface: exists?  CAN?  up?
    bool missing = false, down = false;
    int ifindex = 0;
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        const int e = errno;
        if (e != ENODEV || !options.allow_down) {
            error = e == ENODEV
                        ? describe(ifname,
                                   "no such network interface (SIOCGIFINDEX); check the name with 'ip link show'", e)
                        : describe(ifname, "SIOCGIFINDEX failed", e);
            ::close(fd);
            return -e;
        }
        missing = true;
    } else {
        ifindex = ifr.ifr_ifindex;
        copy_name(ifr, ifname);
        if (ioctl(fd, SIOCGIFHWADDR, &ifr) == 0 && ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
            error = std::string("socketcan: ") + ifname + ": not a CAN interface (ARP type " +
                    std::to_string(ifr.ifr_hwaddr.sa_family) + ", CAN is " + std::to_string(ARPHRD_CAN) + ")";
            ::close(fd);
            return -ENOTTY;
        }
    }

    std::memset(out.ifname_, 0, sizeof out.ifname_);
    std::memcpy(out.ifname_, ifname, ::strnlen(ifname, IFNAMSIZ - 1));
    out.opt_ = options;
    std::memcpy(out.kfilters_, kf, n * sizeof(KernelFilter));
    out.nfilters_ = n;

    const char* what = "";
    if (const int e = configure(fd, kf, n, options, &what); e != 0) {
        error = describe(ifname, what, e);
        if (e == EPERM || e == EACCES) error += "; not permitted";
        ::close(fd);
        return -e;
    }
    if (!missing) {
        if (const int e = bind_to(fd, ifindex); e != 0) {
            error = describe(ifname, "bind() failed", e);
            ::close(fd);
            return -e;
        }
        copy_name(ifr, ifname);
        if (ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) {
            const int e = errno;
            error = describe(ifname, "SIOCGIFFLAGS failed", e);
            ::close(fd);
            return -e;
        }
        down = (ifr.ifr_flags & IFF_UP) == 0;
        if (down && !options.allow_down) {
            error = std::string("socketcan: ") + ifname +
                    ": interface is down (ENETDOWN); bring it up with 'ip link set " + ifname +
                    " up' (a real CAN controller needs 'type can bitrate 1000000' first)";
            ::close(fd);
            return -ENETDOWN;
        }
        clear_socket_error(fd);  // bind() to a down interface leaves ENETDOWN pending
    }
    int rcvbuf = 0;
    socklen_t len = sizeof rcvbuf;
    (void)getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, &len);

    out.fd_ = fd;
    out.ifindex_ = ifindex;
    out.counters_ = {};
    out.stats_ = SocketCanStats{};
    out.stats_.rcvbuf_bytes = rcvbuf;
    out.calls_since_probe_ = 0;
    out.binding_lost_ = missing;
    out.carrier_lost_in_busoff_ = false;
    out.state_ = (missing || down) ? BusState::Down : BusState::ErrorActive;
    out.refresh_offset();
    return 0;
}

// ---------------------------------------------------------------------------
// State keeping

void SocketCanBus::set_state(BusState s) noexcept {
    if (s == state_) return;
    switch (s) {
        case BusState::BusOff:
            ++counters_.bus_off;
            carrier_lost_in_busoff_ = false;
            break;
        case BusState::ErrorPassive: ++counters_.error_passive; break;
        case BusState::Down: ++counters_.down; break;
        default: break;
    }
    state_ = s;
}

void SocketCanBus::enter_down(bool binding_lost) noexcept {
    set_state(BusState::Down);
    binding_lost_ = binding_lost_ || binding_lost;
    calls_since_probe_ = 0;
}

bool SocketCanBus::probe_due() noexcept {
    if (++calls_since_probe_ < opt_.probe_every) return false;
    calls_since_probe_ = 0;
    return true;
}

bool SocketCanBus::reopen(int ifindex) noexcept {
    const int fd = open_socket();
    if (fd < 0) return false;
    const char* what = "";
    if (configure(fd, kfilters_, nfilters_, opt_, &what) != 0 || bind_to(fd, ifindex) != 0) {
        ::close(fd);
        return false;
    }
    ::close(fd_);
    rx_->count = rx_->next = 0;  // frames of the old socket are gone with it
    fd_ = fd;
    ifindex_ = ifindex;
    binding_lost_ = false;
    stats_.kernel_drops = 0;  // the new socket's drop counter starts at 0
    ++stats_.reopened;
    return true;
}

bool SocketCanBus::probe_recover() noexcept {
    ++stats_.probes;
    ifreq ifr;
    if (!copy_name(ifr, ifname_)) return false;
    if (ioctl(fd_, SIOCGIFINDEX, &ifr) < 0) {
        binding_lost_ = true;  // the interface is gone; the kernel unbinds our socket
        return false;
    }
    const int idx = ifr.ifr_ifindex;
    if (!binding_lost_ && bound_ifindex(fd_) != ifindex_) binding_lost_ = true;
    if ((idx != ifindex_ || binding_lost_) && !reopen(idx)) return false;
    copy_name(ifr, ifname_);
    if (ioctl(fd_, SIOCGIFFLAGS, &ifr) < 0 || (ifr.ifr_flags & IFF_UP) == 0) return false;
    clear_socket_error(fd_);  // the ENETDOWN/ENODEV left from going down is stale now
    return true;
}

void SocketCanBus::probe_busoff() noexcept {
    ++stats_.probes;
    ifreq ifr;
    if (!copy_name(ifr, ifname_)) return;
    if (ioctl(fd_, SIOCGIFFLAGS, &ifr) < 0) {
        enter_down(true);
        return;
    }
    if ((ifr.ifr_flags & IFF_UP) == 0) {
        enter_down(false);
        return;
    }
    // A controller that went bus-off turns its carrier off (can_bus_off());
    // IFF_RUNNING follows the carrier (through linkwatch, within about 1 s).
    if ((ifr.ifr_flags & IFF_RUNNING) == 0) {
        carrier_lost_in_busoff_ = true;
    } else if (carrier_lost_in_busoff_) {
        ++stats_.carrier_restarts;
        set_state(BusState::ErrorActive);
    }
}

void SocketCanBus::handle_error_frame(std::uint32_t can_id, const std::uint8_t* data, std::uint8_t len) noexcept {
    ++counters_.error_frames;
    const ErrorFrameEvent e = decode_error_frame(can_id, data, len);
    if (e.tx_timeout) ++stats_.tx_timeout;
    if (e.restarted) ++stats_.restarted;
    if (e.lost_arbitration) ++stats_.lost_arbitration;
    if (e.bus_error || e.protocol || e.no_ack) ++stats_.bus_errors;
    if (e.controller_rx_overflow) {
        ++stats_.controller_rx_overflow;
        ++counters_.rx_overflow;  // the controller lost at least one frame
    }
    if (e.has_error_counts) {
        stats_.tx_error_counter = e.tx_errors;
        stats_.rx_error_counter = e.rx_errors;
    }
    set_state(bus_state_after(state_, e));
}

void SocketCanBus::refresh_offset() noexcept {
    const ClockOffset o = sample_clock_offset(3);
    const std::int64_t moved = o.realtime_minus_monotonic_ns - offset_ns_;
    // A step of the wall clock, found by the periodic or the per-frame check
    // (a false alarm of the cheap check, e.g. preemption between its two
    // readings, re-samples without counting).
    const bool stepped =
        stats_.offset_samples > 0 && static_cast<std::uint64_t>(moved < 0 ? -moved : moved) > opt_.offset_step_ns;
    offset_ns_ = o.realtime_minus_monotonic_ns;
    offset_at_ns_ = o.sampled_at_ns;
    ++stats_.offset_samples;
    if (stepped) ++stats_.offset_steps;
    stats_.realtime_minus_monotonic_ns = offset_ns_;
    stats_.offset_window_ns = o.window_ns;
}

std::uint64_t SocketCanBus::stamp(std::int64_t realtime_ns, bool have) noexcept {
    std::uint64_t now = clock_ns(CLOCK_MONOTONIC);
    if (now - offset_at_ns_ >= opt_.offset_refresh_ns) {
        refresh_offset();
    } else {
        // Cheap step check: realtime read right after the monotonic reading.
        const auto quick = static_cast<std::int64_t>(clock_ns(CLOCK_REALTIME) - now);
        const std::int64_t d = quick - offset_ns_;
        if (static_cast<std::uint64_t>(d < 0 ? -d : d) > opt_.offset_step_ns) {
            refresh_offset();
            now = clock_ns(CLOCK_MONOTONIC);
        }
    }
    if (!have) {
        ++stats_.rx_no_timestamp;
        return now;
    }
    return realtime_to_monotonic_ns(realtime_ns, offset_ns_, now);
}

// ---------------------------------------------------------------------------
// I/O

IoResult SocketCanBus::send(const CanFrame& f) noexcept {
    if (f.id > kIdMask || f.len > CAN_MAX_DLEN) return IoResult::Invalid;
    if (fd_ < 0) return IoResult::Down;
    if (state_ == BusState::Down) {
        if (!probe_due() || !probe_recover()) return IoResult::Down;
    } else if (state_ == BusState::BusOff) {
        if (probe_due()) probe_busoff();
        if (state_ == BusState::Down) return IoResult::Down;
        if (state_ == BusState::BusOff) return IoResult::BusOff;
    }
    can_frame cf;
    std::memset(&cf, 0, sizeof cf);
    cf.can_id = f.id;
    cf.len = f.len;
    std::memcpy(cf.data, f.data, f.len);
    const ssize_t r = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
    if (r == static_cast<ssize_t>(sizeof cf)) {
        ++counters_.tx_frames;
        if (state_ == BusState::Down) set_state(BusState::ErrorActive);
        return IoResult::Ok;
    }
    if (r >= 0) return IoResult::IoError;  // short write: cannot happen on CAN_RAW
    switch (errno) {
        case EAGAIN:
#if EWOULDBLOCK != EAGAIN
        case EWOULDBLOCK:
#endif
        case ENOBUFS:
        case EINTR:
            ++counters_.tx_would_block;
            if (state_ == BusState::Down) set_state(BusState::ErrorActive);  // up, just full
            return IoResult::WouldBlock;
        case ENETDOWN: enter_down(false); return IoResult::Down;
        case ENODEV:
        case ENXIO: enter_down(true); return IoResult::Down;
        default: return IoResult::IoError;
    }
}

IoResult SocketCanBus::receive(CanFrame& out) noexcept {
    if (fd_ < 0) return IoResult::Down;
    if (state_ == BusState::Down) {
        if (!probe_due() || !probe_recover()) return IoResult::Down;
    } else if (state_ == BusState::BusOff && probe_due()) {
        probe_busoff();
        if (state_ == BusState::Down) return IoResult::Down;
    }
    for (int i = 0; i < kMaxFramesPerReceive; ++i) {
        // frames come from a batch that one recvmmsg() fills: one system call
        // for all the frames pending, not one per frame
        if (rx_->next >= rx_->count) {
            rx_->next = rx_->count = 0;
            for (int k = 0; k < kRxBatch; ++k) {
                rx_->iov[k] = iovec{&rx_->frames[k], sizeof(can_frame)};
                msghdr& msg = rx_->msgs[k].msg_hdr;
                msg = msghdr{};
                msg.msg_iov = &rx_->iov[k];
                msg.msg_iovlen = 1;
                msg.msg_control = rx_->control[k];
                msg.msg_controllen = sizeof rx_->control[k];
                rx_->msgs[k].msg_len = 0;
            }
            const int r = ::recvmmsg(fd_, rx_->msgs, kRxBatch, MSG_DONTWAIT, nullptr);
            if (r < 0) {
                switch (errno) {
                    case EAGAIN:
#if EWOULDBLOCK != EAGAIN
                    case EWOULDBLOCK:
#endif
                    case EINTR:
                        if (state_ == BusState::Down) set_state(BusState::ErrorActive);
                        return IoResult::WouldBlock;
                    case ENETDOWN: enter_down(false); return IoResult::Down;
                    case ENODEV:
                    case ENXIO: enter_down(true); return IoResult::Down;
                    default: return IoResult::IoError;
                }
            }
            if (r == 0) return IoResult::WouldBlock;
            rx_->count = r;
        }
        const int k = rx_->next++;
        msghdr& msg = rx_->msgs[k].msg_hdr;
        const ssize_t r = static_cast<ssize_t>(rx_->msgs[k].msg_len);
        const can_frame& cf = rx_->frames[k];
        if (state_ == BusState::Down) set_state(BusState::ErrorActive);

        std::int64_t rt_ns = 0;
        bool have_ts = false;
        for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
            if (c->cmsg_level != SOL_SOCKET) continue;
            if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(timespec))) {
                timespec ts;
                std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
                rt_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
                have_ts = true;
            } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
                std::uint32_t drops;
                std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
                // The kernel's count is cumulative for the socket (sk_drops when
                // this frame was queued; sent only when non-zero): add its increase.
                counters_.rx_overflow += drops - stats_.kernel_drops;
                stats_.kernel_drops = drops;
            }
        }
        if (r != static_cast<ssize_t>(CAN_MTU)) {
            ++stats_.rx_skipped;
            continue;
        }
        const std::uint8_t len = cf.len <= CAN_MAX_DLEN ? cf.len : CAN_MAX_DLEN;
        if (cf.can_id & CAN_ERR_FLAG) {
            handle_error_frame(cf.can_id, cf.data, len);
            continue;
        }
        if (cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) {  // the filters keep these out; be safe
            ++stats_.rx_skipped;
            continue;
        }
        out.id = cf.can_id & kIdMask;
        out.len = len;
        std::memset(out.data, 0, sizeof out.data);
        std::memcpy(out.data, cf.data, len);
        out.timestamp_ns = stamp(rt_ns, have_ts);
        ++counters_.rx_frames;
        return IoResult::Ok;
    }
    return IoResult::WouldBlock;  // only error/skipped frames this call; more may be pending
}

}  // namespace camtrack::platform
