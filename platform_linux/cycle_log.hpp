// Logging that never blocks the loop: the real-time thread push()es one
// CycleRecord per cycle into a fixed-size single-producer/single-consumer ring;
// a non-real-time thread drains it to CSV.  A full ring drops the record and
// counts it; push() never waits, locks or allocates.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <string>
#include <thread>

#include "camtrack/follower.hpp"

namespace camtrack::platform {

/// The ring itself (exposed for tests): capacity must be a power of two.
template <typename T, std::size_t N>
class SpscRing {
    static_assert((N & (N - 1)) == 0, "capacity must be a power of two");

  public:
    /// Producer side.  false (and nothing stored) when full.
    bool push(const T& v) noexcept {
        const std::size_t h = head_.load(std::memory_order_relaxed);
        if (h - tail_.load(std::memory_order_acquire) == N) return false;
        buf_[h & (N - 1)] = v;
        head_.store(h + 1, std::memory_order_release);
        return true;
    }
    /// Consumer side.  false when empty.
    bool pop(T& out) noexcept {
        const std::size_t t = tail_.load(std::memory_order_relaxed);
        if (t == head_.load(std::memory_order_acquire)) return false;
        out = buf_[t & (N - 1)];
        tail_.store(t + 1, std::memory_order_release);
        return true;
    }
    static constexpr std::size_t capacity() { return N; }

  private:
    T buf_[N];
    alignas(64) std::atomic<std::size_t> head_{0};
    alignas(64) std::atomic<std::size_t> tail_{0};
};

class CycleLog {
  public:
    static constexpr std::size_t kCapacity = 4096;  ///< 16 s at 4 ms before anything is dropped

    /// Open `path` for writing (header line included) and start the drain
    /// thread.  Returns false with a message if the file cannot be created.
    bool open(const std::string& path, std::string& error);
    /// Real-time side: never blocks.  Returns false if the record was dropped.
    bool push(const CycleRecord& r) noexcept {
        if (!file_) return true;
        if (ring_.push(r)) return true;
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    /// Stop the thread after draining everything; close the file.
    void close();
    ~CycleLog() { close(); }

    std::uint64_t dropped() const { return dropped_.load(); }
    std::uint64_t written() const { return written_.load(); }

  private:
    void run();
    void drain();
    std::FILE* file_ = nullptr;
    SpscRing<CycleRecord, kCapacity> ring_;
    std::atomic<bool> stop_{false};
    std::atomic<std::uint64_t> dropped_{0}, written_{0};
    std::thread thread_;
};

}  // namespace camtrack::platform
