// camtrack-follower: the follower daemon.  Runs the firmware's control cycle
// on a SocketCAN interface at the configured period, in real time.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>

#include "cli_numbers.hpp"
#include "cli_profile.hpp"
#include "config/app_config.hpp"
#include "config/program.hpp"
#include "cycle_log.hpp"
#include "rt_runtime.hpp"
#include "run_summary.hpp"
#include "socketcan.hpp"

using namespace camtrack;

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
    std::string iface, config_path, log_path, summary_path, profile;
    double duration = 0;
    int priority = -1, cpu = -2;
    bool no_mlock = false, no_ff = false;
};

/// The command line; false with the exit status in `status` (--help, --version, a usage error).
bool parse(int argc, char** argv, Options& o, int& status) {
    CLI::App app{
        "camtrack-follower: the camera-tracking follower.  Runs the control cycle on a SocketCAN "
        "interface: reads drive feedback and leader positions, sends joint increments and SYNC.  "
        "SIGINT/SIGTERM stop it in a controlled way (ramp to rest) before it exits."};
    app.set_version_flag("--version", std::string("camtrack-follower ") + CAMTRACK_VERSION);
    app.add_option("--can", o.iface, "CAN interface (default: can.interface from the configuration, else vcan0)");
    app.add_option("--config", o.config_path, "YAML configuration file (default: built-in KR16-2 defaults)")
        ->check(CLI::ExistingFile);
    app.add_option("--duration", o.duration,
                   "stop (in a controlled way) after this many seconds; 0 = run until a signal")
        ->check(CLI::NonNegativeNumber);
    app.add_option("--log", o.log_path, "write every cycle to this CSV (real-time safe ring buffer)");
    app.add_option("--summary", o.summary_path, "write the exit summary as JSON to this file");
    app.add_option("--priority", o.priority, "SCHED_FIFO priority 1..99 (0 = do not change scheduling)")
        ->check(CLI::Range(0, 99));
    app.add_option("--cpu", o.cpu, "pin the control thread to this CPU (-1 = no pinning)")->check(CLI::Range(-1, 1023));
    app.add_flag("--no-mlock", o.no_mlock, "do not lock memory");
    app.add_flag("--no-feedforward", o.no_ff, "the paper's variant: no leader velocity feedforward");
    platform::add_profile_option(app, o.profile);
    platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        status = platform::exit_status(app, e);
        return false;
    }
    return true;
}

/// The SocketCAN interface with exactly the frames the follower takes as its
/// kernel filter (docs/protocol.md, docs/cia402.md); false after printing why.
bool open_bus(const Follower& follower, const std::string& iface, platform::SocketCanBus& bus) {
    RxFilter rx[64];
    const int nrx = follower.rx_filters(rx, 64);
    if (nrx > 64) {  // (27 at most today)
        std::fprintf(stderr, "camtrack-follower: %d receive filters, room for 64\n", nrx);
        return false;
    }
    std::vector<platform::CanFilter> filters;
    for (int i = 0; i < nrx; ++i) filters.push_back({rx[i].id, rx[i].mask});
    std::string err;
    platform::SocketCanOptions so;
    so.allow_down = false;
    if (platform::SocketCanBus::open(iface.c_str(), filters.data(), filters.size(), bus, err, so) != 0) {
        std::fprintf(stderr, "camtrack-follower: %s\n", err.c_str());
        return false;
    }
    return true;
}

void say_how_faults_end(const config::AppConfig& cfg) {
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
}

/// The real-time loop until the follower finished its controlled stop (or gave
/// up on it); returns the program's exit status.
int run(Follower& follower, const DriveBuses& buses, const config::AppConfig& cfg, const Options& o,
        platform::SocketCanBus& bus, platform::CycleLog& log, platform::FollowerRunInfo& info) {
    platform::MonotonicClock clock;
    const std::uint64_t period = static_cast<std::uint64_t>(cfg.follower.control.cycle_s * 1e9 + 0.5);
    const std::uint64_t start = clock.now_ns();
    std::uint64_t deadline = start + period;
    const std::uint64_t stop_at = o.duration > 0 ? start + static_cast<std::uint64_t>(o.duration * 1e9) : 0;
    std::uint64_t stop_deadline = 0;  // give up waiting for the controlled stop after this
    std::fprintf(stderr, "camtrack-follower: running on %s, cycle %.3f ms, bus profile %s\n", cfg.can_interface.c_str(),
                 static_cast<double>(period) * 1e-6, to_string(cfg.follower.profile));
    say_how_faults_end(cfg);
    int startup_failed_cycles = -1;  // the bring-up failed: quick stop for a few cycles, then exit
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
        // the first bring-up failed (no drive ever followed; cia402): refuse to start
        if (startup_failed_cycles < 0 && follower.fault() == FaultCode::DriveStartup && follower.acknowledges() == 0)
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
    if (!o.summary_path.empty() && !write_follower_json(o.summary_path, follower, bus, info)) {
        std::perror(("camtrack-follower: cannot write " + o.summary_path).c_str());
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
}  // namespace

int main(int argc, char** argv) {
    Options o;
    int status = 0;
    if (!parse(argc, argv, o, status)) return status;
    config::AppConfig cfg;
    if (!platform::load_config("camtrack-follower", o.config_path, o.profile, cfg)) return 2;
    if (!o.iface.empty()) cfg.can_interface = o.iface;
    if (o.priority >= 0) cfg.rt_priority = o.priority;
    if (o.cpu >= -1) cfg.cpu = o.cpu;
    if (o.no_mlock) cfg.lock_memory = false;
    if (o.no_ff) cfg.follower.estimator.feedforward = false;
    RobotModel model;
    if (!platform::build_model("camtrack-follower", cfg, model)) return 2;
    static DriveBuses buses;  // the drive bus of the configured profile (static: outlives the loop)
    Follower follower;
    if (!platform::configure_follower("camtrack-follower", follower, model, cfg.follower, buses)) return 2;

    platform::SocketCanBus bus;
    if (!open_bus(follower, cfg.can_interface, bus)) return 1;
    platform::CycleLog log;
    std::string err;
    if (!o.log_path.empty() && !log.open(o.log_path, err)) {
        std::fprintf(stderr, "camtrack-follower: %s\n", err.c_str());
        return 1;
    }
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    platform::StderrDiag diag;
    platform::RtOptions rt;
    rt.priority = cfg.rt_priority;
    rt.cpu = cfg.cpu;
    rt.lock_memory = cfg.lock_memory;
    const platform::RtStatus rs = platform::apply_rt(rt, &diag);
    platform::FollowerRunInfo info;
    info.iface = cfg.can_interface;
    info.rt_fifo = rs.fifo;
    info.rt_locked = rs.memory_locked;
    if (cfg.follower.profile == BusProfile::Cia402) info.master = &buses.cia402.master();
    return run(follower, buses, cfg, o, bus, log, info);
}
