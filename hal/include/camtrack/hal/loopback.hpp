// An in-memory CAN bus for host tests: every frame one endpoint sends reaches
// the receive queue of every endpoint connected to it (not its own), stamped
// with the shared clock.  Portable, fixed storage, allocation-free.
#pragma once

#include "camtrack/hal/can.hpp"
#include "camtrack/hal/clock.hpp"

namespace camtrack::hal {

class LoopbackBus final : public CanBus {
  public:
    static constexpr int kCapacity = 512;  ///< receive queue length; beyond it frames are counted as rx_overflow
    static constexpr int kMaxPeers = 4;

    explicit LoopbackBus(Clock* clock = nullptr) : clock_(clock) {}

    /// Connect two endpoints both ways.  Returns false if either has kMaxPeers already.
    bool connect(LoopbackBus& other) {
        if (npeers_ >= kMaxPeers || other.npeers_ >= kMaxPeers) return false;
        peers_[npeers_++] = &other;
        other.peers_[other.npeers_++] = this;
        return true;
    }

    IoResult send(const CanFrame& frame) override {
        if (state_ == BusState::Down) return IoResult::Down;
        if (state_ == BusState::BusOff) return IoResult::BusOff;
        if (frame.id > 0x7FFu || frame.len > 8) return IoResult::Invalid;
        CanFrame f = frame;
        f.timestamp_ns = clock_ ? clock_->now_ns() : 0;
        for (int i = 0; i < npeers_; ++i) peers_[i]->deliver(f);
        ++counters_.tx_frames;
        return IoResult::Ok;
    }

    IoResult receive(CanFrame& out) override {
        if (state_ == BusState::Down) return IoResult::Down;
        if (count_ == 0) return IoResult::WouldBlock;
        out = queue_[head_];
        head_ = (head_ + 1) % kCapacity;
        --count_;
        ++counters_.rx_frames;
        return IoResult::Ok;
    }

    BusState state() const override { return state_; }
    BusCounters counters() const override { return counters_; }

    /// Test control: force a bus state (counts transitions like a backend would).
    void set_state(BusState s) {
        if (s == state_) return;
        if (s == BusState::BusOff) ++counters_.bus_off;
        if (s == BusState::ErrorPassive) ++counters_.error_passive;
        if (s == BusState::Down) ++counters_.down;
        if (s != BusState::ErrorActive) ++counters_.error_frames;
        state_ = s;
    }

    /// Put a frame into this endpoint's receive queue as if it had arrived.
    void deliver(const CanFrame& f) {
        if (state_ == BusState::Down) return;
        if (count_ == kCapacity) {
            ++counters_.rx_overflow;
            return;
        }
        queue_[(head_ + count_) % kCapacity] = f;
        ++count_;
    }

    int pending() const { return count_; }

  private:
    Clock* clock_;
    LoopbackBus* peers_[kMaxPeers] = {};
    int npeers_ = 0;
    CanFrame queue_[kCapacity];
    int head_ = 0, count_ = 0;
    BusState state_ = BusState::ErrorActive;
    BusCounters counters_{};
};

/// A clock for tests and simulations: time moves only when told to.
class ManualClock final : public Clock {
  public:
    std::uint64_t now_ns() override { return now_; }
    std::uint64_t sleep_until(std::uint64_t deadline_ns) override {
        if (deadline_ns > now_) now_ = deadline_ns;
        return now_;
    }
    void set(std::uint64_t t) { now_ = t; }
    void advance(std::uint64_t dt) { now_ += dt; }

  private:
    std::uint64_t now_ = 0;
};

}  // namespace camtrack::hal
