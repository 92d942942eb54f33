// camtrack hardware abstraction layer: the CAN bus as the firmware sees it.
//
// This header is the whole contract between the portable firmware and a bus
// backend (SocketCAN in platform_linux/, the in-memory loopback in hal/).  It
// includes no OS header.  Every call is non-blocking and allocation-free.
#pragma once

#include <cstdint>

namespace camtrack::hal {

/// One classic CAN 2.0 frame with an 11-bit identifier.
struct CanFrame {
    std::uint32_t id = 0;            ///< 11-bit identifier (0 .. 0x7FF)
    std::uint8_t len = 0;            ///< data length code, 0 .. 8
    std::uint8_t data[8] = {};       ///< payload; bytes at index >= len are zero
    std::uint64_t timestamp_ns = 0;  ///< receive time on the Clock's time base
                                     ///< (kernel timestamp where the backend has one); 0 on send
};

/// Controller state of the bus, as ISO 11898-1 defines it, plus "down".
enum class BusState : std::uint8_t {
    ErrorActive = 0,   ///< normal operation
    ErrorWarning = 1,  ///< an error counter passed 96; frames still flow
    ErrorPassive = 2,  ///< an error counter passed 127; frames still flow, no active error flags
    BusOff = 3,        ///< transmit error counter passed 255: the node is off the bus
    Down = 4,          ///< the interface is administratively down or gone
};

/// Results of send()/receive().  Negative values are errors.
enum class IoResult : std::int8_t {
    Ok = 1,          ///< one frame sent / received
    WouldBlock = 0,  ///< send: no room in the TX queue now; receive: no frame pending
    BusOff = -1,     ///< the controller is bus-off: nothing can be sent
    Down = -2,       ///< the interface is down or was removed
    Invalid = -3,    ///< send: the frame is malformed (id > 0x7FF or len > 8)
    IoError = -4,    ///< any other failure of the underlying device
};

/// Bus trouble, counted by the backend since it was opened.  Counters never decrease.
struct BusCounters {
    std::uint32_t rx_frames = 0;       ///< frames handed to the caller by receive()
    std::uint32_t tx_frames = 0;       ///< frames accepted by send()
    std::uint32_t rx_overflow = 0;     ///< frames the backend or kernel dropped on receive (queue full)
    std::uint32_t tx_would_block = 0;  ///< send() calls answered WouldBlock
    std::uint32_t error_frames = 0;    ///< bus error frames / error events seen
    std::uint32_t bus_off = 0;         ///< transitions into BusOff
    std::uint32_t error_passive = 0;   ///< transitions into ErrorPassive
    std::uint32_t down = 0;            ///< transitions into Down
};

/// A CAN bus.  Implementations: platform_linux SocketCanBus, hal LoopbackBus.
class CanBus {
  public:
    virtual ~CanBus() = default;

    /// Queue one frame for transmission without blocking.
    /// Returns Ok, WouldBlock (TX queue full; the frame was not queued), BusOff,
    /// Down, Invalid or IoError.  Allocates nothing.
    virtual IoResult send(const CanFrame& frame) = 0;

    /// Take the oldest received data frame, if any, without blocking.
    /// Returns Ok (out is filled, with its receive timestamp), WouldBlock (nothing
    /// pending; out is untouched), Down or IoError.  Error frames are not returned
    /// here: they update state() and counters().  Allocates nothing.
    virtual IoResult receive(CanFrame& out) = 0;

    /// The bus state as of the last send()/receive() call.
    virtual BusState state() const = 0;

    /// Counters since open.
    virtual BusCounters counters() const = 0;
};

}  // namespace camtrack::hal
