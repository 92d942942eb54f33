// The camtrack bare-metal image: proves that the whole firmware (every
// firmware/src/*.cpp) builds and links freestanding for a Cortex-M7 -- no
// heap, no exceptions, no RTTI, no OS -- and keeps all of it reachable so the
// linker cannot discard it: main() configures a Controller and a Follower
// with the KUKA KR16 default, runs one full Follower::cycle against the
// minimal in-image bus and clock below (decoding drive feedback and a leader
// sample, encoding and sending the commands), then runs the control step
// forever on a moving target.
//
// Nothing here is a driver: ImageBus and ImageClock only satisfy the HAL.
//
// Built with CAMTRACK_IMAGE_SEMIHOSTING (the camtrack-cortex-m7-qemu.elf
// variant only), the loop stops after kSmokeSteps steps, having checked every
// increment against the motion limits, and reports through Arm semihosting
// (tests/baremetal/run_qemu.sh runs it on QEMU's Cortex-M7 board).
#include <cstddef>
#include <cstdint>

#include "camtrack/follower.hpp"
#include "camtrack/robot.hpp"
#include "camtrack/task.hpp"

using namespace camtrack;

namespace {

/// A tick counter standing in for a hardware timer: every read moves it on by
/// 100 ns, so the follower's timing paths see time pass.
class ImageClock final : public hal::Clock {
  public:
    std::uint64_t now_ns() override { return now_ += 100u; }
    std::uint64_t sleep_until(std::uint64_t deadline_ns) override {
        if (deadline_ns > now_) now_ = deadline_ns;
        return now_;
    }
    // Never heap-allocated.  The class-specific deallocation function keeps the
    // vtable's deleting destructor away from the global operator delete (and
    // so from free()); it is unreachable.
    static void operator delete(void*, std::size_t) {}

  private:
    std::uint64_t now_ = 0;
};

/// A receive queue that the image fills itself, and a transmit counter.
class ImageBus final : public hal::CanBus {
  public:
    static constexpr int kCapacity = 16;

    hal::IoResult send(const hal::CanFrame& frame) override {
        if (frame.id > 0x7FFu || frame.len > 8) return hal::IoResult::Invalid;
        last_tx_ = frame;
        ++counters_.tx_frames;
        return hal::IoResult::Ok;
    }
    hal::IoResult receive(hal::CanFrame& out) override {
        if (head_ == count_) return hal::IoResult::WouldBlock;
        out = rx_[head_++];
        ++counters_.rx_frames;
        return hal::IoResult::Ok;
    }
    hal::BusState state() const override { return hal::BusState::ErrorActive; }
    hal::BusCounters counters() const override { return counters_; }
    static void operator delete(void*, std::size_t) {}  // as ImageClock's

    bool inject(const hal::CanFrame& f) {
        if (count_ == kCapacity) return false;
        rx_[count_++] = f;
        return true;
    }
    const hal::CanFrame& last_tx() const { return last_tx_; }

  private:
    hal::CanFrame rx_[kCapacity];
    int head_ = 0, count_ = 0;
    hal::CanFrame last_tx_{};
    hal::BusCounters counters_{};
};

// Static storage with dynamic initialisation: run from .init_array by Reset_Handler.
RobotModel g_model;
Controller g_controller;
DriveBuses g_buses;
Follower g_follower;

}  // namespace

// Linker symbols (sections.ld): the top of the main stack, and its size as an address.
extern "C" std::uint32_t _estack;
extern "C" std::uint32_t __stack_size__;

// Read by a debugger; volatile so the results of every step are kept.
volatile std::uint32_t g_camtrack_status = 0;  // 0 running; else the failing step
volatile double g_camtrack_sink = 0.0;
volatile std::uint32_t g_camtrack_steps = 0;

namespace {

#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
// Arm semihosting (bkpt 0xAB): only in the QEMU variant; a real target without
// a debugger attached would fault on it.
int semihost(int op, const void* arg) {
    register int r0 __asm("r0") = op;
    register const void* r1 __asm("r1") = arg;
    __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}
void put(const char* s) { semihost(0x04, s); }  // SYS_WRITE0
void put_int(long long v) {
    char b[24];
    int i = 23;
    b[i] = 0;
    const bool neg = v < 0;
    unsigned long long u = neg ? 0ull - static_cast<unsigned long long>(v) : static_cast<unsigned long long>(v);
    do {
        b[--i] = static_cast<char>('0' + u % 10u);
        u /= 10u;
    } while (u != 0u && i > 1);
    if (neg) b[--i] = '-';
    put(b + i);
}
[[noreturn]] void finish(bool ok) {
    // SYS_EXIT with ADP_Stopped_ApplicationExit (QEMU exits 0) or ADP_Stopped_RunTimeErrorUnknown (exits 1)
    static const std::uint32_t reason[2] = {0x20023u, 0x20026u};
    semihost(0x18, reinterpret_cast<const void*>(static_cast<std::uintptr_t>(reason[ok ? 1 : 0])));
    for (;;) __asm volatile("" ::: "memory");
}
constexpr std::uint32_t kSmokeSteps = 2500;  // 10 s of control at 4 ms

// Stack high-water mark: main() paints the free part of the main stack (from
// the bottom of its __stack_size__ region up to a little below its own stack
// pointer) with a pattern first; at the end the lowest word that no longer
// holds the pattern is the deepest the stack has been (the follower cycle, the
// control steps and the checks around them; no interrupts run in this image).
constexpr std::uint32_t kPaint = 0x5AC3A55Cu;
std::uintptr_t stack_bottom() {
    return reinterpret_cast<std::uintptr_t>(&_estack) - reinterpret_cast<std::uintptr_t>(&__stack_size__);
}
__attribute__((noinline)) void paint_stack() {
    std::uintptr_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    // volatile: a plain loop could become a memset call, which would use the stack being painted
    for (volatile std::uint32_t* w = reinterpret_cast<std::uint32_t*>(stack_bottom());
         reinterpret_cast<std::uintptr_t>(w) + 256u < sp; ++w)
        *w = kPaint;
}
std::uint32_t stack_used() {
    const volatile std::uint32_t* w = reinterpret_cast<const std::uint32_t*>(stack_bottom());
    const volatile std::uint32_t* top = reinterpret_cast<const std::uint32_t*>(&_estack);
    while (w < top && *w == kPaint) ++w;
    return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(top) - reinterpret_cast<std::uintptr_t>(w));
}
#endif

[[noreturn]] void halt(std::uint32_t why) {
    g_camtrack_status = why;
#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
    put("camtrack-cortex-m7: FAILED at check ");
    put_int(why);
    put("\n");
    finish(false);
#endif
    for (;;) __asm volatile("" ::: "memory");
}

}  // namespace

int main() {
#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
    paint_stack();
#endif
    if (build_model(kr16_spec(), g_model) != ModelError::Ok) halt(1);
    const ControllerParams cp;
    if (g_controller.configure(g_model, cp) != ParamError::Ok) halt(2);
    const FollowerConfig fc;
    if (g_follower.configure(g_model, fc, g_buses.of(fc.profile)) != ConfigError::Ok) halt(3);

    VecJ q0;
    q0 << 0.2, -1.3, 1.1, 0.5, 0.9, 0.4;
    Kinematics k;
    forward_kinematics(g_model, q0, k);
    const Vec3 p0 = k.x + 1.5 * k.R.col(2) + Vec3(0.2, -0.1, 0.05);  // ahead of the lens, a little off axis

    // One full cycle: drive feedback from all six drives and one leader sample
    // arrive, the follower decodes them, leaves start-up and commands a step.
    ImageClock clock;
    ImageBus bus;
    hal::CanFrame f;
    // cycle 0 sends SYNC 0 (start-up); the drives' feedback answers it (counter 0)
    g_follower.cycle(clock.sleep_until(4000000u), bus, clock);
    for (std::uint8_t i = 0; i < kJoints; ++i) {
        proto::DriveFeedback fb;
        fb.drive = i;
        fb.status = proto::DriveStatus::Enabled;
        fb.position = q0[i];
        if (proto::encode_drive_feedback(fc.ids, fb, 0, f) != proto::EncodeResult::Ok || !bus.inject(f)) halt(4);
    }
    proto::LeaderA la;
    la.valid = true;
    la.x = p0.x();
    la.y = p0.y();
    proto::LeaderB lb;
    lb.z = p0.z();
    lb.age = 0.002;
    if (proto::encode_leader_a(fc.ids, la, 0, f) != proto::EncodeResult::Ok || !bus.inject(f)) halt(5);
    if (proto::encode_leader_b(fc.ids, lb, 0, f) != proto::EncodeResult::Ok || !bus.inject(f)) halt(6);
    g_follower.cycle(clock.sleep_until(8000000u), bus, clock);
    if (g_follower.state() != ControllerState::Tracking) halt(7);
    proto::Message m;
    if (proto::decode(fc.ids, bus.last_tx(), m) != proto::DecodeResult::Ok) halt(8);  // the SYNC it sent
    g_camtrack_sink = g_follower.last_record().dq.sum();

    // The control step, forever: the target moves back and forth along a line.
    StepInput in;
    in.q = q0;
    in.target.p = p0;
    in.target.v = Vec3(0.3, 0.0, 0.0);
    StepOutput out;
    std::uint32_t n = 0;
#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
    const double err0 = view_error(k, in.target);
    double err_max_late = 0.0;  // over the last half of the run
    std::uint32_t breaches = 0;
    const JointLimits& lim = g_controller.model().limits;
#endif
    for (;;) {
        const double T = cp.cycle_s;
        if (++n % 500u == 0u) in.target.v = -in.target.v;  // reverse every 2 s
        in.target.p += in.target.v * T;
        g_controller.step(in, out);
#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
        for (int i = 0; i < kJoints; ++i) {
            const double d = out.dq[i], q = in.q[i] + d;
            if (!(d == d) || (d < 0 ? -d : d) > lim.v_max[i] * T + 1e-12) ++breaches;
            const double dd = d - in.dq_prev[i];
            if ((dd < 0 ? -dd : dd) > lim.a_max[i] * T * T + 1e-9) ++breaches;
            if (!(q >= g_controller.soft_min()[i] - 1e-9 && q <= g_controller.soft_max()[i] + 1e-9)) ++breaches;
        }
#endif
        in.q += out.dq;
        in.dq_prev = out.dq;
        g_camtrack_sink = out.dq.sum() + static_cast<double>(out.flags);
        g_camtrack_steps = n;
#if defined(CAMTRACK_IMAGE_SEMIHOSTING)
        if (n > kSmokeSteps / 2) {
            forward_kinematics(g_model, in.q, k);
            const double e = view_error(k, in.target);
            if (!(e <= err_max_late)) err_max_late = e;  // NaN is kept
        }
        if (n == kSmokeSteps) {
            const std::uint32_t stack = stack_used();
            const std::uint32_t stack_size =
                static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&__stack_size__));
            // all of the painted region used: the stack may have overflowed it
            const bool stack_ok = stack + 256u < stack_size;
            const bool ok = breaches == 0 && err_max_late < 0.5 * kPi / 180.0 && stack_ok;
            put("camtrack-cortex-m7: follower cycle ok (tracking); ");
            put_int(static_cast<long long>(n));
            put(" control steps, limit breaches ");
            put_int(static_cast<long long>(breaches));
            put(", view error ");
            put_int(static_cast<long long>(err0 * 180.0 / kPi * 1000.0));
            put(" mdeg at start, at most ");
            put_int(static_cast<long long>(err_max_late * 180.0 / kPi * 1000.0));
            put(" mdeg over the last 5 s (limit 500), main stack high-water ");
            put_int(static_cast<long long>(stack));
            put(" of ");
            put_int(static_cast<long long>(stack_size));
            put(" bytes: ");
            put(ok ? "PASS\n" : "FAIL\n");
            finish(ok);
        }
#endif
    }
}
