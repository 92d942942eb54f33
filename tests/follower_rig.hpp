// The follower against the simulated drives and leader over the in-memory
// loopback bus, one cycle at a time (host tests).  Hooks let a test inject
// frames before a cycle, see every frame the follower sends, and stall the loop.
#pragma once

#include <catch2/catch.hpp>

#include <algorithm>
#include <functional>
#include <string>
#include <vector>

#include "camtrack/follower.hpp"
#include "alloc_counter.hpp"
#include "camtrack/hal/loopback.hpp"
#include "sim/bus_peers.hpp"

namespace camtrack::test {

/// A clock that moves `step_ns` every time it is read (to provoke overruns).
class CreepingClock final : public hal::Clock {
  public:
    std::uint64_t now_ns() override { return now_ += step_; }
    std::uint64_t sleep_until(std::uint64_t d) override { return now_ = std::max(now_, d); }
    void set(std::uint64_t t) { now_ = t; }
    std::uint64_t step_ = 0;

  private:
    std::uint64_t now_ = 0;
};

struct Rig {
    CreepingClock clock;         ///< the follower's clock (creeps on each read when told to)
    hal::ManualClock bus_clock;  ///< stamps frames: nominal cycle time (the peers run on it)
    hal::LoopbackBus fbus{&bus_clock}, pbus{&bus_clock};
    DriveBuses buses;  ///< the follower's drive bus: buses.of(cfg.profile)
    Follower follower;
    sim::BusPeers peers;
    FollowerConfig cfg;
    double T;
    long k = 0;
    std::vector<ControllerState> states;
    /// Heap allocations inside Follower::cycle and inside the peers' poll() and
    /// on_frame() (tests/alloc_counter.hpp), summed over run().
    long follower_allocs = 0, peer_allocs = 0;
    static long alloc_count() { return test::alloc_count(); }

    static sim::PeerOptions peer_options(const std::string& scenario, const sim::FaultPlan& fp,
                                         const RobotSpec& spec = kr16_spec()) {
        sim::PeerOptions o;
        o.scenario = *sim::find_scenario(scenario);
        REQUIRE(build_model(spec, o.model) == ModelError::Ok);
        o.faults = fp;
        return o;
    }
    Rig(const std::string& scenario, const FollowerConfig& c, const sim::FaultPlan& fp = {})
        : Rig(peer_options(scenario, fp), c) {}
    Rig(const sim::PeerOptions& po, const FollowerConfig& c, const RobotSpec& spec = kr16_spec())
        : peers(po), cfg(c), T(c.control.cycle_s) {
        REQUIRE(fbus.connect(pbus));
        RobotModel m;
        REQUIRE(build_model(spec, m) == ModelError::Ok);
        REQUIRE(follower.configure(m, cfg, buses.of(cfg.profile)) == ConfigError::Ok);
    }
    /// Called before each cycle with the cycle index and its nominal time: send
    /// extra frames into `pbus` here (they reach the follower in this cycle).
    std::function<void(long, std::uint64_t)> before_cycle;
    /// Called with every frame the follower sent, before the peers see it.
    std::function<void(const hal::CanFrame&, long)> on_sent;
    /// Called after on_sent: change the frame, or return false to drop it (the peers never see it).
    std::function<bool(hal::CanFrame&, long)> tamper;
    /// Called after each cycle.
    std::function<void(long)> after_cycle;

    std::uint64_t tns_of(long i) const {
        return static_cast<std::uint64_t>(i) * static_cast<std::uint64_t>(T * 1e9 + 0.5);
    }
    /// Run n cycles.
    void run(long n) {
        for (long i = 0; i < n; ++i, ++k) {
            const double t = static_cast<double>(k) * T;
            const std::uint64_t tns = tns_of(k);
            clock.set(tns);
            bus_clock.set(tns);
            long a0 = alloc_count();
            peers.poll(t, pbus);
            peer_allocs += alloc_count() - a0;
            if (before_cycle) before_cycle(k, tns);
            a0 = alloc_count();
            follower.cycle(tns, fbus, clock);
            follower_allocs += alloc_count() - a0;
            hal::CanFrame f;
            while (pbus.receive(f) == hal::IoResult::Ok) {
                if (on_sent) on_sent(f, k);
                if (tamper && !tamper(f, k)) continue;
                a0 = alloc_count();
                peers.on_frame(f, t, pbus);
                peer_allocs += alloc_count() - a0;
            }
            states.push_back(follower.state());
            if (after_cycle) after_cycle(k);
        }
    }
    /// The loop stalls for n periods: no cycle runs (as follower_main skips
    /// missed periods), the leader goes on publishing, the drives see no SYNC.
    void stall(long n) {
        for (long i = 0; i < n; ++i, ++k) {
            bus_clock.set(tns_of(k));
            peers.poll(static_cast<double>(k) * T, pbus);
            states.push_back(follower.state());
        }
    }
    /// An operator's OPERATOR_CMD (acknowledge or stop), received in the next cycle.
    void send_operator(proto::OperatorAction a = proto::OperatorAction::Acknowledge) {
        proto::OperatorCommand c;
        c.action = a;
        hal::CanFrame f;
        REQUIRE(proto::encode_operator_cmd(cfg.ids, c, operator_counter, f) == proto::EncodeResult::Ok);
        REQUIRE(pbus.send(f) == hal::IoResult::Ok);
        operator_counter = static_cast<std::uint8_t>((operator_counter + 1) % proto::kCounterModulo);
    }
    std::uint8_t operator_counter = 0;
    /// Cycles in [from, to) in state s.
    long count(ControllerState s, long from, long to) const {
        long n = 0;
        for (long i = from; i < to && i < static_cast<long>(states.size()); ++i)
            n += states[static_cast<std::size_t>(i)] == s ? 1 : 0;
        return n;
    }
    /// First cycle index >= from in state s, or -1.
    long first(ControllerState s, long from = 0) const {
        for (long i = from; i < static_cast<long>(states.size()); ++i)
            if (states[static_cast<std::size_t>(i)] == s) return i;
        return -1;
    }
};

}  // namespace camtrack::test
