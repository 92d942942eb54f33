// camtrack-bus-sim: the drives and the leader on a SocketCAN interface, for
// closed-loop tests of camtrack-follower over vcan.  Writes DIR/NAME.csv and
// DIR/NAME.json (the same format as camtrack-simulate), computed from what
// crossed the bus.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <poll.h>
#include <time.h>
#include <sstream>
#include <sys/stat.h>

#include "cli_numbers.hpp"
#include "config/app_config.hpp"
#include "rt_runtime.hpp"
#include "sim/bus_peers.hpp"
#include "socketcan.hpp"

using namespace camtrack;

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

bool parse_window(const std::string& s, double& a, double& b) {
    const auto c = s.find(':');
    if (c == std::string::npos) return false;
    try {
        a = std::stod(s.substr(0, c));
        b = std::stod(s.substr(c + 1));
    } catch (...) {
        return false;
    }
    return a >= 0 && b > a;
}

/// key = value lines; '#' comments.  Keys as the command-line options without "--".
bool load_fault_file(const std::string& path, std::vector<std::string>& args, std::string& err) {
    std::ifstream in(path);
    if (!in) {
        err = "cannot read fault plan " + path;
        return false;
    }
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        const auto h = line.find('#');
        if (h != std::string::npos) line.erase(h);
        std::stringstream ss(line);
        std::string k, eq, v;
        if (!(ss >> k)) continue;
        if (!(ss >> eq >> v) || eq != "=") {
            err = path + ":" + std::to_string(n) + ": expected 'key = value'";
            return false;
        }
        args.push_back("--" + k);
        args.push_back(v);
    }
    return true;
}
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-bus-sim: simulate the six drives and the leader on a CAN interface (vcan) for "
        "closed-loop tests of camtrack-follower; inject faults; write DIR/NAME.csv and DIR/NAME.json"};
    app.set_version_flag("--version", std::string("camtrack-bus-sim ") + CAMTRACK_VERSION);
    std::string iface, scenario = "tracking", out_dir = "results", config_path, fault_file, start_opt;
    double duration = -1, wait_s = 30, leader_period = -1, leader_delay = -1, servo_tau = -1;
    int priority = 0, cpu = -1;
    bool list = false, no_leader = false;
    sim::FaultPlan fp;
    std::string leader_stop, silent_drive, fault_drive, shares_window;
    app.add_option("--can", iface, "CAN interface (default: can.interface from the configuration, else vcan0)");
    app.add_option("--scenario", scenario, "scenario (see --list)")->capture_default_str();
    app.add_flag("--list", list, "list the scenarios and exit");
    app.add_option("--out", out_dir, "output directory")->capture_default_str();
    app.add_option("--config", config_path, "YAML configuration file (robot, cycle, ids, simulator section)")
        ->check(CLI::ExistingFile);
    app.add_option("--duration", duration, "seconds of scenario time to run (default: the scenario's)");
    app.add_option("--start", start_opt,
                   "start the drives at rest at Q1,...,Q6 rad instead of the scenario's KR16-2 pose; the leader's "
                   "path moves with the camera (another arm: a pose inside its range)");
    app.add_option("--wait", wait_s, "seconds to wait for the follower's first SYNC")->capture_default_str();
    app.add_flag("--no-leader", no_leader,
                 "play the drives only: the leader's frames come from elsewhere (e.g. canplayer replaying a log)");
    app.add_option("--leader-period", leader_period, "leader publishing period, s");
    app.add_option("--leader-delay", leader_delay, "age of each leader sample when published, s");
    app.add_option("--servo-tau", servo_tau, "drive servo lag time constant, s");
    app.add_option("--priority", priority, "SCHED_FIFO priority 1..99 (0 = normal scheduling)")
        ->check(CLI::Range(0, 99));
    app.add_option("--cpu", cpu, "pin to this CPU (-1 = no pinning)")->check(CLI::Range(-1, 1023));
    auto* g = app.add_option_group("faults", "fault injection (also from --faults FILE with key = value lines)");
    g->add_option("--faults", fault_file, "fault plan file");
    g->add_option("--seed", fp.seed, "random seed of the fault plan");
    g->add_option("--drop-feedback", fp.drop_feedback, "share of DRIVE_FB frames not sent")
        ->check(CLI::Range(0.0, 1.0));
    g->add_option("--drop-leader", fp.drop_leader, "share of LEADER frames not sent")->check(CLI::Range(0.0, 1.0));
    g->add_option("--corrupt-feedback", fp.corrupt_feedback, "share of DRIVE_FB frames sent with a flipped bit")
        ->check(CLI::Range(0.0, 1.0));
    g->add_option("--corrupt-leader", fp.corrupt_leader, "share of LEADER frames sent with a flipped bit")
        ->check(CLI::Range(0.0, 1.0));
    g->add_option("--duplicate-feedback", fp.duplicate_feedback, "share of DRIVE_FB frames sent twice")
        ->check(CLI::Range(0.0, 1.0));
    g->add_option("--duplicate-leader", fp.duplicate_leader, "share of LEADER frames sent twice")
        ->check(CLI::Range(0.0, 1.0));
    g->add_option("--shares-window", shares_window,
                  "FROM:TO seconds: the drop, corrupt and duplicate shares apply only then (default: always)");
    g->add_option("--leader-stop", leader_stop, "FROM:TO seconds: the leader is silent");
    g->add_option("--silent-drive", silent_drive, "N:FROM:TO: drive N (1..6) does not answer");
    g->add_option(
        "--fault-drive", fault_drive,
        "N:AT: drive N (1..6) reports a fault once, at AT s, until the SYNC fault-reset bit (an acknowledge)");
    g->add_option("--leader-jump", fp.jump_at_s, "AT: one leader sample 1 m off");
    std::string profile_opt, emcy_drive, hb_stop, sdo_abort, reboot_drive;
    int stuck_drive = 0, silent_node = 0;
    sim::Cia402Faults cf;
    app.add_option(
           "--profile", profile_opt,
           "drive bus protocol: camtrack-v1 or cia402 (default: bus.profile from the configuration, else camtrack-v1)")
        ->check(CLI::IsMember({"camtrack-v1", "cia402"}));
    auto* gc =
        app.add_option_group("cia402 faults", "fault injection of the emulated CiA 402 drives (--profile cia402)");
    gc->add_option("--emcy-drive", emcy_drive,
                   "N:AT[:CODE]: drive N (1..6) faults with an EMCY (CODE hex, default 0x2310) at AT s");
    gc->add_option("--heartbeat-stop", hb_stop, "N:AT: drive N's heartbeat stops at AT s (its PDOs go on)");
    gc->add_option(
        "--sdo-abort", sdo_abort,
        "N:INDEX[:CODE]: drive N refuses SDO writes to object INDEX (hex) with abort CODE (hex, default 0x06090030)");
    gc->add_option("--stuck-drive", stuck_drive, "N: drive N stays in switch on disabled (remote bit clear)")
        ->check(CLI::Range(1, 6));
    gc->add_option("--reboot-drive", reboot_drive, "N:AT: drive N power-cycles at AT s");
    gc->add_option("--silent-node", silent_node, "N: drive N never boots and never answers")->check(CLI::Range(1, 6));
    std::string tpdo_stop;
    gc->add_option("--tpdo-stop", tpdo_stop, "N:AT: drive N's TPDO stops at AT s (its heartbeat goes on)");
    // a fault plan file contributes its lines as options, parsed together with the command line
    std::vector<std::string> args(argv + 1, argv + argc);
    for (std::size_t i = 0; i + 1 < args.size(); ++i) {
        if (args[i] == "--faults") {
            std::vector<std::string> extra;
            std::string err;
            if (!load_fault_file(args[i + 1], extra, err)) {
                std::fprintf(stderr, "camtrack-bus-sim: %s\n", err.c_str());
                return 2;
            }
            args.insert(args.end(), extra.begin(), extra.end());
            break;
        }
    }
    std::reverse(args.begin(), args.end());
    platform::strict_numbers(app);
    try {
        app.parse(args);
    } catch (const CLI::ParseError& e) {
        return platform::exit_status(app, e);
    }
    if (list) {
        for (const sim::Scenario& s : sim::scenarios())
            std::printf("%-22s %s\n", s.name.c_str(), s.description.c_str());
        return 0;
    }
    if (!shares_window.empty() && !parse_window(shares_window, fp.shares_from_s, fp.shares_to_s)) {
        std::fprintf(stderr, "camtrack-bus-sim: --shares-window needs FROM:TO seconds, got '%s'\n",
                     shares_window.c_str());
        return 2;
    }
    if (!leader_stop.empty() && !parse_window(leader_stop, fp.leader_stop_from_s, fp.leader_stop_to_s)) {
        std::fprintf(stderr, "camtrack-bus-sim: --leader-stop needs FROM:TO seconds, got '%s'\n", leader_stop.c_str());
        return 2;
    }
    if (!silent_drive.empty()) {
        const auto c = silent_drive.find(':');
        try {
            fp.silent_drive = std::stoi(silent_drive.substr(0, c)) - 1;
        } catch (...) {
            fp.silent_drive = -1;
        }
        if (c == std::string::npos || fp.silent_drive < 0 || fp.silent_drive > 5 ||
            !parse_window(silent_drive.substr(c + 1), fp.silent_from_s, fp.silent_to_s)) {
            std::fprintf(stderr, "camtrack-bus-sim: --silent-drive needs N:FROM:TO with N in 1..6\n");
            return 2;
        }
    }
    if (!fault_drive.empty()) {
        const auto c = fault_drive.find(':');
        try {
            fp.fault_drive = std::stoi(fault_drive.substr(0, c)) - 1;
            fp.fault_at_s = std::stod(fault_drive.substr(c + 1));
        } catch (...) {
            fp.fault_drive = -1;
        }
        if (c == std::string::npos || fp.fault_drive < 0 || fp.fault_drive > 5 || fp.fault_at_s < 0) {
            std::fprintf(stderr, "camtrack-bus-sim: --fault-drive needs N:AT with N in 1..6\n");
            return 2;
        }
    }
    // N:X[:Y] with N in 1..6 and X, Y parsed by the caller's rule
    auto drive_arg = [](const std::string& v, const char* opt, int& drive, std::vector<std::string>& rest) {
        std::vector<std::string> parts;
        std::stringstream ss(v);
        for (std::string p; std::getline(ss, p, ':');) parts.push_back(p);
        char* end = nullptr;
        const long n = parts.empty() ? 0 : std::strtol(parts[0].c_str(), &end, 10);
        if (parts.size() < 2 || !end || *end || n < 1 || n > 6) {
            std::fprintf(stderr, "camtrack-bus-sim: %s needs N:... with N in 1..6, got '%s'\n", opt, v.c_str());
            return false;
        }
        drive = static_cast<int>(n) - 1;
        rest.assign(parts.begin() + 1, parts.end());
        return true;
    };
    auto time_arg = [](const std::string& v, const char* opt, double& out) {
        char* end = nullptr;
        out = std::strtod(v.c_str(), &end);
        if (v.empty() || !end || *end || !(out >= 0) || !std::isfinite(out)) {
            std::fprintf(stderr, "camtrack-bus-sim: %s: '%s' is not a time in seconds\n", opt, v.c_str());
            return false;
        }
        return true;
    };
    auto hex_arg = [](const std::string& v, const char* opt, std::uint32_t& out) {
        char* end = nullptr;
        const unsigned long x = std::strtoul(v.c_str(), &end, 16);
        if (v.empty() || !end || *end || x > 0xFFFFFFFFul) {
            std::fprintf(stderr, "camtrack-bus-sim: %s: '%s' is not a hexadecimal number\n", opt, v.c_str());
            return false;
        }
        out = static_cast<std::uint32_t>(x);
        return true;
    };
    {
        std::vector<std::string> rest;
        std::uint32_t x = 0;
        if (!emcy_drive.empty()) {
            if (!drive_arg(emcy_drive, "--emcy-drive", cf.emcy_drive, rest) || rest.size() > 2 ||
                !time_arg(rest[0], "--emcy-drive", cf.emcy_at_s))
                return 2;
            if (rest.size() == 2) {
                if (!hex_arg(rest[1], "--emcy-drive", x) || x == 0 || x > 0xFFFF) return 2;
                cf.emcy_code = static_cast<std::uint16_t>(x);
            }
        }
        if (!hb_stop.empty() && (!drive_arg(hb_stop, "--heartbeat-stop", cf.heartbeat_stop_drive, rest) ||
                                 rest.size() != 1 || !time_arg(rest[0], "--heartbeat-stop", cf.heartbeat_stop_at_s)))
            return 2;
        if (!reboot_drive.empty() && (!drive_arg(reboot_drive, "--reboot-drive", cf.reboot_drive, rest) ||
                                      rest.size() != 1 || !time_arg(rest[0], "--reboot-drive", cf.reboot_at_s)))
            return 2;
        if (!sdo_abort.empty()) {
            if (!drive_arg(sdo_abort, "--sdo-abort", cf.sdo_abort_drive, rest) || rest.size() > 2 ||
                !hex_arg(rest[0], "--sdo-abort", x) || x > 0xFFFF)
                return 2;
            cf.sdo_abort_index = static_cast<std::uint16_t>(x);
            if (rest.size() == 2) {
                if (!hex_arg(rest[1], "--sdo-abort", x)) return 2;
                cf.sdo_abort_code = x;
            }
        }
        if (!tpdo_stop.empty() && (!drive_arg(tpdo_stop, "--tpdo-stop", cf.tpdo_stop_drive, rest) || rest.size() != 1 ||
                                   !time_arg(rest[0], "--tpdo-stop", cf.tpdo_stop_at_s)))
            return 2;
        cf.stuck_drive = stuck_drive - 1;
        cf.silent_drive = silent_node - 1;
    }
    const sim::Scenario* sc = sim::find_scenario(scenario);
    if (!sc) {
        std::fprintf(stderr, "camtrack-bus-sim: unknown scenario '%s' (see --list)\n", scenario.c_str());
        return 2;
    }
    config::AppConfig cfg;
    if (!config_path.empty()) {
        std::vector<std::string> errors;
        if (!config::load_config(config_path, cfg, errors)) {
            for (const std::string& e : errors) std::fprintf(stderr, "camtrack-bus-sim: %s\n", e.c_str());
            return 2;
        }
        for (const std::string& n : cfg.notes) std::fprintf(stderr, "camtrack-bus-sim: note: %s\n", n.c_str());
    }
    if (!iface.empty()) cfg.can_interface = iface;
    if (!profile_opt.empty())
        config::select_profile(cfg, profile_opt == "cia402" ? BusProfile::Cia402 : BusProfile::CamtrackV1);
    const bool cia402 = cfg.follower.profile == BusProfile::Cia402;
    if (!cia402 && cf.any()) {
        std::fprintf(stderr, "camtrack-bus-sim: the cia402 fault options need --profile cia402\n");
        return 2;
    }
    sim::PeerOptions po;
    if (build_model(cfg.robot, po.model) != ModelError::Ok) {
        std::fprintf(stderr, "camtrack-bus-sim: robot model refused\n");
        return 2;
    }
    {
        // the scenarios are scripted for the KR16-2: another robot's start must lie inside its range
        VecJ q_start;
        if (!start_opt.empty() && !platform::parse_decimal_list(start_opt, q_start.data(), kJoints)) {
            std::fprintf(stderr, "camtrack-bus-sim: --start needs 6 plain decimal joint angles in rad, got '%s'\n",
                         start_opt.c_str());
            return 2;
        }
        std::string err;
        if (!sim::scenario_for(*sc, po.model, start_opt.empty() ? nullptr : &q_start, po.scenario, err)) {
            std::fprintf(stderr, "camtrack-bus-sim: %s\n", err.c_str());
            return 2;
        }
    }
    po.cycle_s = cfg.follower.control.cycle_s;
    po.limit_margin = cfg.follower.control.limit_margin;
    po.drives.servo_tau_s = servo_tau > 0 ? servo_tau : cfg.simulator.servo_tau_s;
    po.leader_period_s = leader_period > 0 ? leader_period : cfg.simulator.leader_period_s;
    po.leader_delay_s = leader_delay >= 0 ? leader_delay : cfg.simulator.leader_delay_s;
    po.ids = cfg.follower.ids;
    po.faults = fp;
    po.publish_leader = !no_leader;
    po.profile = cfg.follower.profile;
    po.cia402 = cf;
    for (int i = 0; i < kJoints; ++i) {
        po.node[i] = cfg.follower.canopen.drives[i].node;
        po.scaling[i] = cfg.follower.canopen.drives[i].scaling;
    }
    if (cia402) {
        // the emulated drives: positions in counts must fit their scaling
        double range = 0;
        for (int i = 0; i < kJoints; ++i)
            range = std::max({range, std::abs(po.model.limits.q_min[i]), std::abs(po.model.limits.q_max[i])});
        if (canopen::check(cfg.follower.canopen, range) != canopen::MasterConfigError::Ok) {
            std::fprintf(stderr, "camtrack-bus-sim: bus.cia402 refused: %s\n",
                         canopen::to_string(canopen::check(cfg.follower.canopen, range)));
            return 2;
        }
    }
    if (duration <= 0) duration = sc->duration_s;
    sim::BusPeers peers(po);
    // one sample per SYNC for the whole run (and a margin): nothing allocates
    // while the drives answer (a growing recorder delayed the feedback by up to
    // 1.4 ms at each doubling of its storage)
    peers.reserve_samples(static_cast<std::size_t>(duration / po.cycle_s * 1.1) + 1000);

    // kernel filters: the frames the drives take (the follower's), and its CTRL_STATUS for the state
    std::vector<platform::CanFilter> filters;
    if (cia402) {
        filters.push_back({canopen::kIdNmt, 0x7FF});
        filters.push_back({canopen::kIdSync, 0x7FF});
        filters.push_back(
            {static_cast<std::uint32_t>(canopen::kIdHeartbeat + cfg.follower.canopen.master_node), 0x7FF});
        for (int i = 0; i < kJoints; ++i) {
            filters.push_back({static_cast<std::uint32_t>(canopen::kIdRpdo1 + po.node[i]), 0x7FF});
            filters.push_back({static_cast<std::uint32_t>(canopen::kIdSdoRx + po.node[i]), 0x7FF});
        }
        filters.push_back({po.ids.ctrl_status, 0x7FF});
    } else {
        filters = {{po.ids.sync, 0x7FF}, {po.ids.cmd_a, 0x7FF}, {po.ids.cmd_b, 0x7FF}};
    }
    platform::SocketCanBus bus;
    std::string err;
    if (platform::SocketCanBus::open(cfg.can_interface.c_str(), filters.data(), filters.size(), bus, err) != 0) {
        std::fprintf(stderr, "camtrack-bus-sim: %s\n", err.c_str());
        return 1;
    }
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);

    if (priority > 0 || cpu >= 0) {
        platform::RtOptions rt;
        rt.priority = priority;
        rt.cpu = cpu;
        platform::apply_rt(rt);
    }
    platform::MonotonicClock clock;
    const std::uint64_t t_start = clock.now_ns();
    std::uint64_t t0 = 0;  // scenario time zero: the follower's first SYNC
    bool started = false;
    double first_tracking = -1, last_tracking = -1;  // the summary covers the follower's tracking
    auto scen = [&](std::uint64_t ns) { return started && ns > t0 ? static_cast<double>(ns - t0) * 1e-9 : 0.0; };
    std::fprintf(stderr, "camtrack-bus-sim: %s on %s, waiting for the follower\n", sc->name.c_str(),
                 cfg.can_interface.c_str());
    while (!g_stop) {
        const std::uint64_t now = clock.now_ns();
        if (!started && now - t_start > static_cast<std::uint64_t>(wait_s * 1e9)) {
            std::fprintf(stderr, "camtrack-bus-sim: no SYNC from the follower within %.0f s\n", wait_s);
            return 1;
        }
        if (started && scen(now) > duration) break;
        hal::CanFrame f;
        bool bus_error = false;  // down, bus-off or an I/O error: the socket may stay readable
        for (;;) {
            const hal::IoResult r = bus.receive(f);
            if (r != hal::IoResult::Ok) {
                bus_error = r != hal::IoResult::WouldBlock;
                break;
            }
            // scenario time zero: the follower's first SYNC (v1), or its first
            // frame, the NMT reset communication (cia402: the drives power on then)
            if (!started && (cia402 || f.id == po.ids.sync)) {
                started = true;
                t0 = f.timestamp_ns ? f.timestamp_ns : now;
            }
            peers.on_frame(f, scen(f.timestamp_ns ? f.timestamp_ns : clock.now_ns()), bus);
        }
        if (started) peers.poll(scen(clock.now_ns()), bus);
        if (!peers.recorder().samples().empty() && peers.recorder().samples().back().state == 1) {
            if (first_tracking < 0) first_tracking = peers.recorder().samples().back().t;
            last_tracking = peers.recorder().samples().back().t;
        }
        // sleep until the next frame or the next leader sample
        double wait_ms = 50.0;
        if (started) wait_ms = std::min(wait_ms, (peers.next_due() - scen(clock.now_ns())) * 1e3);
        if (bus_error) {
            // a socket with a pending error polls readable at once: wait 1 ms
            // (or until the next leader sample) instead of spinning
            const timespec ts{0, static_cast<long>(std::clamp(wait_ms, 0.0, 1.0) * 1e6)};
            ::nanosleep(&ts, nullptr);
        } else if (wait_ms > 0) {
            pollfd pfd{bus.fd(), POLLIN, 0};
            ::poll(&pfd, 1, static_cast<int>(wait_ms + 0.999));
        }
    }
    ::mkdir(out_dir.c_str(), 0777);
    const std::string csv = out_dir + "/" + sc->name + ".csv", json = out_dir + "/" + sc->name + ".json";
    if (!peers.recorder().write_csv(csv)) {
        std::perror(("camtrack-bus-sim: cannot write " + csv).c_str());
        return 1;
    }
    const double from = first_tracking < 0 ? 0.0 : first_tracking;
    const double to = last_tracking < 0 ? 1e300 : last_tracking;
    const sim::Summary s = peers.recorder().summarize(from, to);
    const sim::PeerStats& ps = peers.stats();
    auto u = [](std::uint64_t v) { return v; };
    nlohmann::ordered_json all = {
        {"scenario", sc->name},
        {"source", "bus"},
        {"interface", cfg.can_interface},
        {"summary_from_s", sim::json_number(from)},
        {"summary_to_s", sim::json_number(last_tracking)},
        {"servo_tau_s", sim::json_number(po.drives.servo_tau_s)},
        {"leader_period_s", sim::json_number(po.leader_period_s)},
        {"leader_delay_s", sim::json_number(po.leader_delay_s)},
        {"syncs", u(ps.syncs)},
        {"commands_applied", u(ps.commands_applied)},
        {"commands_missing", u(ps.commands_missing)},
        {"commands_refused", u(ps.commands_refused)},
        {"frames_rejected_by_peers", u(ps.rejected_frames)},
        {"feedback_sent", u(ps.feedback_sent)},
        {"leader_samples_sent", u(ps.leader_samples_sent)},
        {"drive_watchdog_stops", u(ps.drive_watchdog_stops)},
        {"fault_reset_edges", u(ps.fault_reset_edges)},
        {"invariant_violations", u(ps.invariant_violations)},
        {"injected_drop", u(ps.injected_drop)},
        {"injected_corrupt", u(ps.injected_corrupt)},
        {"injected_duplicate", u(ps.injected_duplicate)},
        {"injected_jump", u(ps.injected_jump)},
        {"injected_silent_cycles", u(ps.injected_silent_cycles)},
        {"injected_leader_stop_samples", u(ps.injected_leader_stop_samples)},
        {"cycles_startup", u(ps.state_cycles[0])},
        {"cycles_tracking", u(ps.state_cycles[1])},
        {"cycles_holding", u(ps.state_cycles[2])},
        {"cycles_stopping", u(ps.state_cycles[3])},
        {"cycles_fault", u(ps.state_cycles[4])},
        {"version", CAMTRACK_VERSION},
        {"profile", to_string(po.profile)},
    };
    if (const sim::Cia402Drives* d = peers.cia402()) {
        const sim::Cia402Stats& cs = d->stats();
        const nlohmann::ordered_json c = {
            {"cia402_all_enabled_s", sim::json_number(d->all_enabled_s())},
            {"cia402_syncs", u(cs.syncs)},
            {"cia402_sdo_requests", u(cs.sdo_requests)},
            {"cia402_sdo_aborts", u(cs.sdo_aborts)},
            {"cia402_boot_ups", u(cs.boot_ups)},
            {"cia402_heartbeats", u(cs.heartbeats)},
            {"cia402_emcy", u(cs.emcy)},
            {"cia402_nmt_commands", u(cs.nmt_commands)},
            {"cia402_rpdos", u(cs.rpdos)},
            {"cia402_tpdos", u(cs.tpdos)},
            {"cia402_refused_targets", u(cs.refused_targets)},
            {"cia402_sync_watchdog_stops", u(cs.sync_watchdog_stops)},
            {"cia402_master_lost_stops", u(cs.master_lost_stops)},
            {"cia402_fault_resets", u(cs.fault_resets)},
            {"cia402_quick_stop_resumed", u(cs.quick_stop_resumed)},
            {"cia402_rejected_frames", u(cs.rejected_frames)},
            {"cia402_injected", u(cs.injected)},
            {"cia402_events", d->events()},
        };
        for (const auto& kv : c.items()) all[kv.key()] = kv.value();
        for (int i = 0; i < kJoints; ++i)
            all["cia402_power_" + std::to_string(i + 1)] = canopen::to_string(d->power(i));
    }
    if (!sim::Recorder::write_json(json, s, all)) {
        std::perror(("camtrack-bus-sim: cannot write " + json).c_str());
        return 1;
    }
    std::printf(
        "%s over %s: max error %.4f deg, rms %.4f deg, final %.4f deg, max speed ratio %.3f, "
        "SYNCs %llu, commands missing %llu, invariant violations %llu\n  wrote %s and %s\n",
        sc->name.c_str(), cfg.can_interface.c_str(), s.max_error_deg, s.rms_error_deg, s.final_error_deg,
        s.max_joint_speed_ratio, static_cast<unsigned long long>(ps.syncs),
        static_cast<unsigned long long>(ps.commands_missing), static_cast<unsigned long long>(ps.invariant_violations),
        csv.c_str(), json.c_str());
    return 0;
}
