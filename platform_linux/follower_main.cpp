// camtrack-follower: the follower daemon.  Runs the firmware's control cycle
// on a SocketCAN interface at the configured period, in real time.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>

#include "cli_numbers.hpp"
#include "config/app_config.hpp"
#include "cycle_log.hpp"
#include "rt_runtime.hpp"
#include "run_summary.hpp"
#include "socketcan.hpp"

using namespace camtrack;

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-follower: the camera-tracking follower.  Runs the control cycle on a SocketCAN "
        "interface: reads drive feedback and leader positions, sends joint increments and SYNC.  "
        "SIGINT/SIGTERM stop it in a controlled way (ramp to rest) before it exits."};
    app.set_version_flag("--version", std::string("camtrack-follower ") + CAMTRACK_VERSION);
    std::string iface, config_path, log_path, summary_path;
    double duration = 0;
    int priority = -1, cpu = -2;
    bool no_mlock = false, no_ff = false;
    app.add_option("--can", iface, "CAN interface (default: can.interface from the configuration, else vcan0)");
    app.add_option("--config", config_path, "YAML configuration file (default: built-in KR16-2 defaults)")
        ->check(CLI::ExistingFile);
    app.add_option("--duration", duration, "stop (in a controlled way) after this many seconds; 0 = run until a signal")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--log", log_path, "write every cycle to this CSV (real-time safe ring buffer)");
    app.add_option("--summary", summary_path, "write the exit summary as JSON to this file");
    app.add_option("--priority", priority, "SCHED_FIFO priority 1..99 (0 = do not change scheduling)")
        ->check(CLI::Range(0, 99));
    app.add_option("--cpu", cpu, "pin the control thread to this CPU (-1 = no pinning)")->check(CLI::Range(-1, 1023));
    app.add_flag("--no-mlock", no_mlock, "do not lock memory");
    app.add_flag("--no-feedforward", no_ff, "the paper's variant: no leader velocity feedforward");
    std::string profile_opt;
    app.add_option(
           "--profile", profile_opt,
           "drive bus protocol: camtrack-v1 or cia402 (default: bus.profile from the configuration, else camtrack-v1)")
        ->check(CLI::IsMember({"camtrack-v1", "cia402"}));
    platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return platform::exit_status(app, e);
    }

    config::AppConfig cfg;
    if (!config_path.empty()) {
        std::vector<std::string> errors;
        if (!config::load_config(config_path, cfg, errors)) {
            for (const std::string& e : errors) std::fprintf(stderr, "camtrack-follower: %s\n", e.c_str());
            return 2;
        }
        for (const std::string& n : cfg.notes) std::fprintf(stderr, "camtrack-follower: note: %s\n", n.c_str());
    }
    if (!iface.empty()) cfg.can_interface = iface;
    if (priority >= 0) cfg.rt_priority = priority;
    if (cpu >= -1) cfg.cpu = cpu;
    if (no_mlock) cfg.lock_memory = false;
    if (no_ff) cfg.follower.estimator.feedforward = false;
    if (!profile_opt.empty())
        config::select_profile(cfg, profile_opt == "cia402" ? BusProfile::Cia402 : BusProfile::CamtrackV1);

    RobotModel model;
    int bad = -1;
    const ModelError me = build_model(cfg.robot, model, &bad);
    if (me != ModelError::Ok) {
        std::fprintf(stderr, "camtrack-follower: robot model refused (joint %d): %s\n", bad + 1, to_string(me));
        return 2;
    }
    static DriveBuses buses;  // the drive bus of the configured profile (static: outlives the loop)
    Follower follower;
    const ConfigError ce = follower.configure(model, cfg.follower, buses.of(cfg.follower.profile));
    if (ce != ConfigError::Ok) {
        std::string why;
        if (ce == ConfigError::Controller) why = std::string(": ") + to_string(follower.controller_error());
        if (ce == ConfigError::Canopen) why = std::string(": ") + canopen::to_string(buses.cia402.canopen_error());
        if (ce == ConfigError::IdCollision) {
            const IdCollision& k = buses.cia402.collision();
            char b[160];
            std::snprintf(b, sizeof b, ": %s 0x%03X is %s of node %u", k.frame, k.id, canopen::to_string(k.use),
                          static_cast<unsigned>(k.node));
            why = b;
        }
        std::fprintf(stderr, "camtrack-follower: configuration refused: %s%s\n", to_string(ce), why.c_str());
        return 2;
    }
    const bool cia402 = cfg.follower.profile == BusProfile::Cia402;

    // kernel filters: exactly the frames the follower takes (docs/protocol.md, docs/cia402.md)
    RxFilter rx[64];
    const int nrx = follower.rx_filters(rx, 64);
    if (nrx > 64) {  // (27 at most today)
        std::fprintf(stderr, "camtrack-follower: %d receive filters, room for 64\n", nrx);
        return 1;
    }
    std::vector<platform::CanFilter> filters;
    for (int i = 0; i < nrx; ++i) filters.push_back({rx[i].id, rx[i].mask});

    platform::StderrDiag diag;
    platform::SocketCanBus bus;
    std::string err;
    platform::SocketCanOptions so;
    so.allow_down = false;
    if (platform::SocketCanBus::open(cfg.can_interface.c_str(), filters.data(), filters.size(), bus, err, so) != 0) {
        std::fprintf(stderr, "camtrack-follower: %s\n", err.c_str());
        return 1;
    }
    platform::CycleLog log;
    if (!log_path.empty() && !log.open(log_path, err)) {
        std::fprintf(stderr, "camtrack-follower: %s\n", err.c_str());
        return 1;
    }
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    platform::RtOptions rt;
    rt.priority = cfg.rt_priority;
    rt.cpu = cfg.cpu;
    rt.lock_memory = cfg.lock_memory;
    const platform::RtStatus rs = platform::apply_rt(rt, &diag);

    platform::MonotonicClock clock;
    const std::uint64_t period = static_cast<std::uint64_t>(cfg.follower.control.cycle_s * 1e9 + 0.5);
    const std::uint64_t start = clock.now_ns();
    std::uint64_t deadline = start + period;
    const std::uint64_t stop_at = duration > 0 ? start + static_cast<std::uint64_t>(duration * 1e9) : 0;
    std::uint64_t stop_deadline = 0;  // give up waiting for the controlled stop after this
    platform::FollowerRunInfo info;
    info.iface = cfg.can_interface;
    info.rt_fifo = rs.fifo;
    info.rt_locked = rs.memory_locked;
    if (cia402) info.master = &buses.cia402.master();
    std::fprintf(stderr, "camtrack-follower: running on %s, cycle %.3f ms, bus profile %s\n", cfg.can_interface.c_str(),
                 static_cast<double>(period) * 1e-6, to_string(cfg.follower.profile));
    int startup_failed_cycles = -1;  // cia402: bring-up failed; quick stop for a few cycles, then exit
    if (cfg.follower.watchdog.auto_recovery)
        std::fprintf(stderr,
                     "camtrack-follower: AUTOMATIC FAULT RECOVERY IS ON (watchdog.auto_recovery): after %d "
                     "healthy cycles a fault restarts by itself, drive faults are reset without an "
                     "acknowledge\n",
                     cfg.follower.watchdog.recovery_cycles);
    else
        std::fprintf(stderr,
                     "camtrack-follower: faults latch; restart with an acknowledge (OPERATOR_CMD 0x%03X, "
                     "e.g. camtrack-ack --can %s)\n",
                     cfg.follower.ids.operator_cmd, cfg.can_interface.c_str());
    for (;;) {
        clock.sleep_until(deadline);
        const bool want_stop = g_stop || (stop_at && deadline >= stop_at);
        if (want_stop && stop_deadline == 0) {
            follower.request_stop();
            stop_deadline = deadline + 5000000000ull;
        }
        follower.cycle(deadline, bus, clock);
        log.push(follower.last_record());
        if (follower.finished() || (stop_deadline && deadline >= stop_deadline)) break;
        // the first bring-up failed (no drive ever followed): refuse to start
        if (cia402 && startup_failed_cycles < 0 && follower.fault() == FaultCode::DriveStartup &&
            follower.acknowledges() == 0)
            startup_failed_cycles = 0;
        if (startup_failed_cycles >= 0 && ++startup_failed_cycles > 5) break;
        deadline += period;
        const std::uint64_t now = clock.now_ns();
        if (now > deadline + period) {  // fell behind by whole periods: skip them, count them
            const std::uint64_t missed = (now - deadline) / period;
            info.missed_cycles += missed;
            deadline += missed * period;
        }
    }
    info.duration_s = static_cast<double>(clock.now_ns() - start) * 1e-9;
    log.close();
    info.log_dropped = log.dropped();
    print_follower_summary(stdout, follower, bus, info);
    if (!summary_path.empty() && !write_follower_json(summary_path, follower, bus, info)) {
        std::perror(("camtrack-follower: cannot write " + summary_path).c_str());
        return 1;
    }
    if (startup_failed_cycles >= 0) {
        char b[256];
        canopen::describe(buses.cia402.master().fault(), b, sizeof b);
        std::fprintf(stderr, "camtrack-follower: drive bring-up failed, not starting: %s\n", b);
        return 4;
    }
    return follower.finished() ? 0 : 3;
}
