// camtrack on Linux: the drive bus through SocketCAN (CAN_RAW).
//
// SocketCanBus implements hal::CanBus on one CAN network interface (can0,
// vcan0, ...).  This header includes no Linux header: <linux/can.h> and its
// friends are confined to socketcan.cpp.
//
// What it does
//   * One CAN_RAW socket, non-blocking (SOCK_NONBLOCK and MSG_DONTWAIT), bound
//     to the interface, with the caller's kernel filters (CAN_RAW_FILTER).  Every
//     mask gets CAN_EFF_FLAG | CAN_RTR_FLAG added with both flags clear in the id,
//     so only classic standard data frames pass (docs/protocol.md, "SocketCAN
//     kernel filters").  Zero filters = no data frames at all (send-only).
//   * Error frames (CAN_RAW_ERR_FILTER, default: bus-off, controller problems
//     (warning/passive/active), restarted, TX timeout) are consumed inside
//     receive(): they never reach the caller, they move state() and count in
//     counters().  See decode_error_frame() / bus_state_after().
//   * Kernel receive timestamps (SO_TIMESTAMPNS, taken when the frame entered
//     the CAN stack) converted to CLOCK_MONOTONIC, the time base of the
//     platform's MonotonicClock (rt_runtime.hpp).  The kernel stamps frames with
//     CLOCK_REALTIME; the two clocks run at exactly the same rate (NTP slewing is
//     applied to both), so realtime - monotonic is a constant that changes only
//     when the wall clock is stepped (settimeofday, clock_settime, leap second).
//     The offset is sampled at open (best of 3 bracketed readings, about 100 ns
//     on real hardware), re-sampled every SocketCanOptions::offset_refresh_ns,
//     and at once when a cheap per-frame check (one CLOCK_REALTIME reading next
//     to the CLOCK_MONOTONIC reading taken anyway) sees it moved by more than
//     SocketCanOptions::offset_step_ns.  A converted stamp is never later than
//     the monotonic time at which receive() returns.  Limitation: a frame
//     already queued when the wall clock is stepped is converted with the new
//     offset (forward steps are then clamped to "now").
//   * SO_RXQ_OVFL: the kernel's drop count for this socket (receive queue full)
//     arrives with the next frame that is read; its increase is added to
//     counters().rx_overflow.  A controller RX overflow reported in an error
//     frame (CAN_ERR_CRTL_RX_OVERFLOW) counts one more.
//   * Interface down / gone: ENETDOWN, ENODEV or ENXIO on send/receive -> Down
//     (counted in counters().down).  While Down, send()/receive() return Down
//     without a system call, except every SocketCanOptions::probe_every-th call,
//     which probes the interface (SIOCGIFINDEX, SIOCGIFFLAGS, getsockname).  If
//     the interface was deleted and re-created (ifindex changed, or the socket
//     lost its binding) the socket is re-created with the same options; once the
//     interface is up, the call proceeds, and the state returns to ErrorActive
//     when that send/receive succeeds (for receive, "no frame pending" counts as
//     success).  Note: the kernel answers a probe of a *missing* interface from a
//     root process by trying to load a module "netdev-NAME" (dev_load), so keep
//     probe_every large enough for the call rate.
//   * BusOff: send() returns BusOff without a system call (a real controller's
//     TX queue is stopped; its frames would be dropped silently).  BusOff ends
//     with a "restarted" or "recovered to error-active" error frame seen by
//     receive(), with an interface down/up (Down, then ErrorActive), or, as a
//     fallback for a lost restart frame, when a probe sees the link lose and
//     regain IFF_RUNNING (carrier) during BusOff.  vcan's carrier never drops,
//     so on vcan only error frames end an injected BusOff.
//
// Testing on vcan: vcan has no controller, no qdisc and never refuses a frame,
// so send() never sees ENOBUFS there (WouldBlock is untestable on vcan) and no
// bus error ever happens by itself; error frames for fault tests are injected
// from user space (tools/can_inject_error.cpp), which the kernel accepts and
// loops back to every socket with a matching error filter.
//
// Real-time contract: send(), receive(), state(), counters() are noexcept,
// allocate nothing and make at most one socket system call in the normal case
// (receive() reads at most kMaxFramesPerReceive frames in one call, skipping
// error frames; after that many it returns WouldBlock so that an error-frame
// flood cannot hold the caller).  open() and the re-open path are not
// real-time (socket(), setsockopt(), std::string on error).  One SocketCanBus
// belongs to one thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "camtrack/hal/can.hpp"

namespace camtrack::platform {

/// One receive filter on 11-bit identifiers: a frame with id `x` passes when
/// (x & mask) == (id & mask).  Both id and mask must be within 0x7FF and id must
/// have no bit outside mask (so a window is written as its base: 0x180/0x7F8).
struct CanFilter {
    std::uint32_t id = 0;
    std::uint32_t mask = 0x7FF;
};

/// Filter sets for the default ids (docs/protocol.md, "SocketCAN kernel filters"), used by the
/// SocketCAN self-test and the host tests.  kController is the table's first two entries only
/// (no OPERATOR_CMD); camtrack-follower installs its own set from the configured ids, with
/// OPERATOR_CMD (follower_main.cpp).
namespace filters {
inline constexpr CanFilter kController[] = {{0x180, 0x7F8}, {0x200, 0x7FE}};  ///< DRIVE_FB window, LEADER_A/B
inline constexpr CanFilter kDrive[] = {{0x080, 0x7FF}, {0x100, 0x7FE}};       ///< SYNC, CMD_A/B
inline constexpr CanFilter kMonitor[] = {{0x300, 0x7FE}};                     ///< CTRL_STATUS, CTRL_DIAG
inline constexpr CanFilter kAll[] = {{0x000, 0x000}};                         ///< every standard data frame
}  // namespace filters

/// Layout of the kernel's struct can_filter (checked in socketcan.cpp).
struct KernelFilter {
    std::uint32_t can_id = 0;
    std::uint32_t can_mask = 0;
};

inline constexpr std::size_t kMaxFilters = 32;  ///< per bus (the kernel allows 512)

/// Build CAN_RAW_FILTER entries from 11-bit filters: mask |= CAN_EFF_FLAG |
/// CAN_RTR_FLAG, id without either flag.  Returns the number written (n), or -1
/// if n > cap, `in` is null with n > 0, or a filter is invalid (id or mask above
/// 0x7FF, or id with bits outside mask); then *bad_index (if given) is the index
/// of the offending filter (n for a capacity error).  Pure; no allocation.
int build_kernel_filters(const CanFilter* in, std::size_t n, KernelFilter* out, std::size_t cap,
                         std::size_t* bad_index = nullptr) noexcept;

/// Error classes (the can_id bits of an error frame) received by default:
/// CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_BUSOFF | CAN_ERR_RESTARTED.
/// (Not CAN_ERR_BUSERROR: it may flood.)  Checked against <linux/can/error.h>.
inline constexpr std::uint32_t kDefaultErrorMask = 0x001u | 0x004u | 0x040u | 0x100u;

/// Controller error level carried by a CAN_ERR_CRTL error frame (data[1]).
enum class ControllerLevel : std::uint8_t { None, Active, Warning, Passive };

/// One error frame, decoded (linux/can/error.h).
struct ErrorFrameEvent {
    std::uint32_t classes = 0;                      ///< can_id & CAN_ERR_MASK
    bool tx_timeout = false;                        ///< CAN_ERR_TX_TIMEOUT
    bool lost_arbitration = false;                  ///< CAN_ERR_LOSTARB
    bool controller = false;                        ///< CAN_ERR_CRTL
    bool protocol = false;                          ///< CAN_ERR_PROT
    bool transceiver = false;                       ///< CAN_ERR_TRX
    bool no_ack = false;                            ///< CAN_ERR_ACK
    bool bus_off = false;                           ///< CAN_ERR_BUSOFF
    bool bus_error = false;                         ///< CAN_ERR_BUSERROR
    bool restarted = false;                         ///< CAN_ERR_RESTARTED
    ControllerLevel level = ControllerLevel::None;  ///< from data[1] when controller
    bool controller_rx_overflow = false;            ///< data[1] & CAN_ERR_CRTL_RX_OVERFLOW
    bool controller_tx_overflow = false;            ///< data[1] & CAN_ERR_CRTL_TX_OVERFLOW
    bool has_error_counts = false;                  ///< CAN_ERR_CNT: data[6] TX, data[7] RX error counter
    std::uint8_t tx_errors = 0;
    std::uint8_t rx_errors = 0;
};

/// Decode an error frame's can_id (CAN_ERR_FLAG may be set or not) and payload
/// (len bytes of data; missing bytes read as 0; data may be null if len is 0).
/// A CRTL frame's level is the highest one flagged in data[1] for either
/// direction: *_PASSIVE > *_WARNING > CAN_ERR_CRTL_ACTIVE.  Pure.
ErrorFrameEvent decode_error_frame(std::uint32_t can_id, const std::uint8_t* data, std::uint8_t len) noexcept;

/// The bus state after an error frame, given the state before it:
///   bus_off                         -> BusOff (wins over anything else in the frame)
///   restarted                       -> ErrorActive
///   controller level Passive/Warning/Active -> ErrorPassive/ErrorWarning/ErrorActive
///   anything else (TX timeout, lost arbitration, protocol, overflow only,
///   error counters only)            -> unchanged
/// Down stays Down (only a working interface ends Down).  Pure.
hal::BusState bus_state_after(hal::BusState current, const ErrorFrameEvent& e) noexcept;

/// Convert a CLOCK_REALTIME time (ns since the epoch, e.g. a kernel RX stamp)
/// to CLOCK_MONOTONIC ns with offset = realtime - monotonic, clamped to
/// [0, now_monotonic_ns] (a receive time cannot be in the future).  Pure.
std::uint64_t realtime_to_monotonic_ns(std::int64_t realtime_ns, std::int64_t offset_ns,
                                       std::uint64_t now_monotonic_ns) noexcept;

/// realtime - monotonic, measured now.
struct ClockOffset {
    std::int64_t realtime_minus_monotonic_ns = 0;
    std::uint64_t sampled_at_ns = 0;  ///< CLOCK_MONOTONIC time of the sample
    std::uint64_t window_ns = 0;      ///< the bracketing monotonic readings' distance (uncertainty)
};
/// Best (narrowest window) of `tries` readings monotonic/realtime/monotonic.
ClockOffset sample_clock_offset(int tries = 3) noexcept;

const char* to_string(hal::BusState s) noexcept;
const char* to_string(hal::IoResult r) noexcept;

struct SocketCanOptions {
    std::uint32_t error_mask = kDefaultErrorMask;  ///< CAN_RAW_ERR_FILTER classes; 0 = none
    int rcvbuf_bytes = 0;       ///< SO_RCVBUF request (the kernel doubles it, min ~4.6 KB); 0 = default
    unsigned probe_every = 16;  ///< while Down/BusOff: probe the interface every N-th call (>= 1)
    std::uint64_t offset_refresh_ns = 100'000'000;  ///< re-sample realtime - monotonic this often
    std::uint64_t offset_step_ns = 500'000;         ///< re-sample at once if it moved more than this
    bool allow_down = false;                        ///< open() succeeds on a down or missing interface (state Down)
    bool loopback = true;                           ///< CAN_RAW_LOOPBACK: other sockets on this host see our frames
};

/// Diagnostics of the Linux backend beyond hal::BusCounters.
struct SocketCanStats {
    std::uint32_t probes = 0;                  ///< interface probes (ioctl) made
    std::uint32_t reopened = 0;                ///< sockets re-created after the interface came back
    std::uint32_t tx_timeout = 0;              ///< CAN_ERR_TX_TIMEOUT error frames
    std::uint32_t restarted = 0;               ///< CAN_ERR_RESTARTED error frames
    std::uint32_t carrier_restarts = 0;        ///< BusOff ended by the carrier-regained fallback
    std::uint32_t lost_arbitration = 0;        ///< CAN_ERR_LOSTARB error frames
    std::uint32_t bus_errors = 0;              ///< CAN_ERR_BUSERROR / PROT / ACK error frames
    std::uint32_t controller_rx_overflow = 0;  ///< CAN_ERR_CRTL_RX_OVERFLOW error frames
    std::uint32_t rx_skipped = 0;              ///< non-classic / extended / remote frames ignored
    std::uint32_t rx_no_timestamp = 0;         ///< frames without a kernel stamp (read time used)
    std::uint32_t offset_samples = 0;          ///< realtime - monotonic samples taken
    std::uint32_t offset_steps = 0;            ///< of which after a detected wall-clock step
    std::uint32_t kernel_drops = 0;            ///< last SO_RXQ_OVFL value seen (cumulative, this socket)
    std::uint8_t tx_error_counter = 0;         ///< last CAN_ERR_CNT values seen
    std::uint8_t rx_error_counter = 0;
    int rcvbuf_bytes = 0;  ///< SO_RCVBUF as the kernel set it
    std::int64_t realtime_minus_monotonic_ns = 0;
    std::uint64_t offset_window_ns = 0;
};

class SocketCanBus final : public hal::CanBus {
  public:
    using Filter = CanFilter;
    static constexpr int kMaxFramesPerReceive = 16;
    static constexpr int kRxBatch = 16;  ///< frames fetched per recvmmsg() system call

    SocketCanBus() noexcept;
    ~SocketCanBus() override;
    SocketCanBus(const SocketCanBus&) = delete;
    SocketCanBus& operator=(const SocketCanBus&) = delete;

    /// Open `ifname` into `out` (closing whatever `out` had open).  Returns 0, or
    /// a negative errno with a one-line explanation in `error`, e.g.
    ///   -ENODEV  "socketcan: vcan9: no such network interface (SIOCGIFINDEX: ENODEV) ..."
    ///   -ENETDOWN "socketcan: vcan0: interface is down (ip link set vcan0 up) ..."
    ///   -ENOTTY  "socketcan: eth0: not a CAN interface (ARP type 1)"
    ///   -EAFNOSUPPORT / -EPROTONOSUPPORT  kernel without CAN / CAN_RAW
    ///   -EPERM / -EACCES  not permitted (seccomp, LSM, SO_RCVBUF limits ...)
    ///   -EINVAL  bad name, bad filter (names the filter), bad option
    /// With options.allow_down a down or missing interface is not an error: the
    /// bus opens in state Down and comes up by itself.
    static int open(const char* ifname, const Filter* filters, std::size_t n, SocketCanBus& out, std::string& error,
                    const SocketCanOptions& options = {});

    void close() noexcept;
    bool is_open() const noexcept { return fd_ >= 0; }

    /// Ok, WouldBlock (ENOBUFS/EAGAIN: TX queue full; counted), BusOff, Down
    /// (ENETDOWN/ENODEV/ENXIO, or still down), Invalid (id > 0x7FF or len > 8),
    /// IoError (anything else).
    hal::IoResult send(const hal::CanFrame& frame) noexcept override;
    /// Ok (a data frame, timestamp_ns on CLOCK_MONOTONIC), WouldBlock (EAGAIN:
    /// nothing pending), Down, IoError.
    hal::IoResult receive(hal::CanFrame& out) noexcept override;
    hal::BusState state() const noexcept override { return state_; }
    hal::BusCounters counters() const noexcept override { return counters_; }

    const SocketCanStats& stats() const noexcept { return stats_; }
    const char* ifname() const noexcept { return ifname_; }
    int ifindex() const noexcept { return ifindex_; }
    /// The socket, for poll()/epoll (POLLIN).  It changes after a re-open.
    int fd() const noexcept { return fd_; }

  private:
    struct RxBatch;  // socketcan.cpp: recvmmsg() storage (allocated by open(), before the loop)
    bool probe_due() noexcept;
    bool probe_recover() noexcept;  // Down: true once the interface is usable again
    void probe_busoff() noexcept;
    bool reopen(int ifindex) noexcept;
    void enter_down(bool binding_lost) noexcept;
    void set_state(hal::BusState s) noexcept;
    void handle_error_frame(std::uint32_t can_id, const std::uint8_t* data, std::uint8_t len) noexcept;
    std::uint64_t stamp(std::int64_t realtime_ns, bool have) noexcept;
    void refresh_offset() noexcept;

    std::unique_ptr<RxBatch> rx_;
    int fd_ = -1;
    int ifindex_ = 0;
    char ifname_[16] = {};
    SocketCanOptions opt_{};
    KernelFilter kfilters_[kMaxFilters] = {};
    std::size_t nfilters_ = 0;
    hal::BusState state_ = hal::BusState::Down;
    hal::BusCounters counters_{};
    SocketCanStats stats_{};
    unsigned calls_since_probe_ = 0;
    bool binding_lost_ = false;
    bool carrier_lost_in_busoff_ = false;
    std::int64_t offset_ns_ = 0;
    std::uint64_t offset_at_ns_ = 0;
};

}  // namespace camtrack::platform
