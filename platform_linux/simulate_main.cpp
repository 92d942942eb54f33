// camtrack-simulate: the controller against simulated drives and a scripted
// leader, no bus.  Writes DIR/NAME.csv and DIR/NAME.json; the leader-speed
// sweep (--scenario speed-sweep) writes DIR/speed-sweep.json.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sys/stat.h>

#include "cli_numbers.hpp"
#include "config/app_config.hpp"
#include "sim/simulation.hpp"
#include "sim/speed_sweep.hpp"

using namespace camtrack;

namespace {

const char* const kSweep = "speed-sweep";

/// "0.1,0.2,2" into speeds: 1 to 32 plain decimals in (0, 10] m/s.
bool parse_speeds(const std::string& text, std::vector<double>& speeds) {
    speeds.clear();
    std::size_t from = 0;
    while (from <= text.size()) {
        const std::size_t comma = text.find(',', from);
        const std::string item = text.substr(from, comma == std::string::npos ? std::string::npos : comma - from);
        double v = 0;
        if (!platform::plain_decimal(item, &v) || !(v > 0.0 && v <= 10.0) || speeds.size() >= 32) return false;
        speeds.push_back(v);
        if (comma == std::string::npos) break;
        from = comma + 1;
    }
    return !speeds.empty();
}

/// The leader-speed sweep: every speed with and without feedforward, a table on
/// stdout and DIR/speed-sweep.json.
int speed_sweep(const sim::SweepOptions& so, const sim::SimOptions& o, TaskKind task, const std::string& out_dir) {
    std::vector<sim::SweepRow> rows;
    std::string err;
    if (!sim::run_speed_sweep(so, o, rows, err)) {
        std::fprintf(stderr, "camtrack-simulate: %s\n", err.c_str());
        return 2;
    }
    ::mkdir(out_dir.c_str(), 0777);
    const std::string json = out_dir + "/" + kSweep + ".json";
    const nlohmann::ordered_json j = {
        {"scenario", kSweep},
        {"task", to_string(task)},
        {"cycle_s", sim::json_number(o.params.cycle_s)},
        {"kp", sim::json_number(o.params.kp)},
        {"lead_s", sim::json_number(o.estimator.lead_s)},
        {"servo_tau_s", sim::json_number(o.drives.servo_tau_s)},
        {"leader_delay_s", sim::json_number(so.delay_s)},
        {"leader_period_s", sim::json_number(so.leader_period_s)},
        {"circle_radius_m", sim::json_number(so.path.radius_m)},
        {"ramp_s", sim::json_number(so.path.ramp_s)},
        {"laps", sim::json_number(so.path.laps)},
        {"errors_over", "the laps at constant speed, after the ramp"},
        {"rows", sim::sweep_rows_json(rows)},
        {"version", CAMTRACK_VERSION},
    };
    const std::string text = j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
    std::FILE* f = std::fopen(json.c_str(), "w");
    const bool ok = f && std::fwrite(text.data(), 1, text.size(), f) == text.size();
    if (!f || std::fclose(f) != 0 || !ok) {
        std::perror(("camtrack-simulate: cannot write " + json).c_str());
        return 1;
    }
    std::printf(
        "%s (%s, lead %.4g s, servo lag %.4g s, leader positions %.4g s old): view error over %g lap(s) of "
        "a %.3g m circle at constant speed\n",
        kSweep, to_string(task), o.estimator.lead_s, o.drives.servo_tau_s, so.delay_s, so.path.laps, so.path.radius_m);
    std::printf("  speed m/s | with feedforward: max deg   rms deg | without: max deg   rms deg\n");
    for (std::size_t i = 0; i + 1 < rows.size(); i += 2)
        std::printf("  %9.3g | %21.4f %9.4f | %16.4f %9.4f\n", rows[i].speed_mps, rows[i].steady.max_error_deg,
                    rows[i].steady.rms_error_deg, rows[i + 1].steady.max_error_deg, rows[i + 1].steady.rms_error_deg);
    bool inv = true;
    long scaled = 0;
    for (const sim::SweepRow& r : rows) {
        inv = inv && r.invariants_ok;
        scaled += r.speed_scaled_cycles;
    }
    std::printf("  invariants %s, %ld speed-scaled cycles\n  wrote %s\n", inv ? "held" : "VIOLATED", scaled,
                json.c_str());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-simulate: run a scenario of the camera-tracking controller against simulated drives "
        "(no bus) and write DIR/NAME.csv and DIR/NAME.json; --scenario speed-sweep runs a leader at "
        "constant speed on a circle at several speeds, each with and without feedforward, and writes "
        "DIR/speed-sweep.json"};
    app.set_version_flag("--version", std::string("camtrack-simulate ") + CAMTRACK_VERSION);
    std::string scenario, out_dir = "results", task_name, config_path, start_opt, speeds_opt;
    bool list = false, no_ff = false;
    double servo_tau = -1, delay = -1, kp = -1, lead = 0;
    app.add_flag("--list", list, "list the scenarios and exit");
    app.add_option("--config", config_path, "YAML configuration file (robot, control, estimator, simulator)")
        ->check(CLI::ExistingFile);
    app.add_option("--scenario", scenario, "scenario to run (see --list), or speed-sweep");
    app.add_option("--speeds", speeds_opt,
                   "with --scenario speed-sweep: the leader's speeds, m/s, comma-separated, each in (0, 10] "
                   "(default 0.1,0.2,0.5,1,1.5,2; the host simulation bounds the estimate's speed at 2 m/s)");
    app.add_option("--out", out_dir, "output directory (created if missing)")->capture_default_str();
    app.add_option("--start", start_opt,
                   "start at rest at Q1,...,Q6 rad instead of the scenario's KR16-2 pose; the leader's path "
                   "moves with the camera (another arm: a pose inside its range)");
    app.add_flag("--no-feedforward", no_ff, "the paper's variant: P omitted, latest leader position used as is");
    app.add_option("--task", task_name,
                   "override the scenario's task: stereographic, stereographic-unscaled, perspective, euler, "
                   "orthographic, inertial-stereographic");
    app.add_option("--servo-tau", servo_tau, "drive servo lag time constant, s (default 0.006)");
    app.add_option("--delay", delay, "override the leader measurement delay, s");
    const CLI::Option* lead_opt =
        app.add_option("--lead", lead,
                       "the feedforward's lead (estimator.lead_s), s, in [0, 0.5]: how far ahead of the leader the "
                       "commanded camera looks (default 0.006, the drives' servo lag; docs/lead.md)");
    app.add_option("--kp", kp, "override the task gain K_p, 1/s");
    platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return platform::exit_status(app, e);
    }

    if (list) {
        for (const sim::Scenario& s : sim::scenarios())
            std::printf("%-22s %s\n", s.name.c_str(), s.description.c_str());
        std::printf("%-22s %s\n", kSweep,
                    "leader at constant speed on a horizontal 0.5 m circle 1.5-2.5 m from the lens, 0.1 to 2 m/s, "
                    "each with and without feedforward: a table of the view error (DIR/speed-sweep.json)");
        return 0;
    }
    if (scenario.empty()) {
        std::fprintf(stderr, "camtrack-simulate: --scenario NAME is required (or --list)\n");
        return 2;
    }
    const bool sweep = scenario == kSweep;
    const sim::Scenario* sc = sweep ? nullptr : sim::find_scenario(scenario);
    if (!sweep && !sc) {
        std::fprintf(stderr, "camtrack-simulate: unknown scenario '%s' (see --list)\n", scenario.c_str());
        return 2;
    }
    sim::SweepOptions sweep_opt;
    if (!speeds_opt.empty() && !sweep) {
        std::fprintf(stderr, "camtrack-simulate: --speeds is for --scenario %s only\n", kSweep);
        return 2;
    }
    if (!speeds_opt.empty() && !parse_speeds(speeds_opt, sweep_opt.speeds_mps)) {
        std::fprintf(stderr,
                     "camtrack-simulate: --speeds needs 1 to 32 plain decimal speeds in (0, 10] m/s, "
                     "comma-separated, got '%s'\n",
                     speeds_opt.c_str());
        return 2;
    }
    if (sweep && no_ff) {
        std::fprintf(stderr,
                     "camtrack-simulate: --scenario %s runs every speed with and without feedforward: "
                     "no --no-feedforward\n",
                     kSweep);
        return 2;
    }
    sim::Scenario s = sweep ? sim::circle_scenario(sweep_opt.path) : *sc;
    sim::SimOptions o;
    if (!config_path.empty()) {
        config::AppConfig cfg;
        std::vector<std::string> errors;
        if (!config::load_config(config_path, cfg, errors)) {
            for (const std::string& e : errors) std::fprintf(stderr, "camtrack-simulate: %s\n", e.c_str());
            return 2;
        }
        for (const std::string& n : cfg.notes) std::fprintf(stderr, "camtrack-simulate: note: %s\n", n.c_str());
        int bad = -1;
        if (build_model(cfg.robot, o.model, &bad) != ModelError::Ok) {
            std::fprintf(stderr, "camtrack-simulate: robot model refused (joint %d)\n", bad + 1);
            return 2;
        }
        o.params = cfg.follower.control;
        o.estimator = cfg.follower.estimator;
        o.drives.servo_tau_s = cfg.simulator.servo_tau_s;
        s.leader_period_s = cfg.simulator.leader_period_s;
        s.delay_s = cfg.simulator.leader_delay_s;
    }
    VecJ q_start = VecJ::Zero();
    {
        // the scenarios are scripted for the KR16-2: another robot's start must lie inside its range
        if (!start_opt.empty() && !platform::parse_decimal_list(start_opt, q_start.data(), kJoints)) {
            std::fprintf(stderr, "camtrack-simulate: --start needs 6 plain decimal joint angles in rad, got '%s'\n",
                         start_opt.c_str());
            return 2;
        }
        std::string err;
        const sim::Scenario scripted = s;
        if (!sim::scenario_for(scripted, o.model, start_opt.empty() ? nullptr : &q_start, s, err)) {
            std::fprintf(stderr, "camtrack-simulate: %s\n", err.c_str());
            return 2;
        }
    }
    if (no_ff) o.estimator.feedforward = false;
    if (!task_name.empty()) {
        if (!parse_task_kind(task_name.c_str(), o.params.task)) {
            std::fprintf(stderr, "camtrack-simulate: unknown task '%s'\n", task_name.c_str());
            return 2;
        }
        o.task_override = true;
    }
    if (servo_tau >= 0) {
        if (!(servo_tau > 0 && servo_tau < 1)) {
            std::fprintf(stderr, "camtrack-simulate: --servo-tau must be in (0, 1) s\n");
            return 2;
        }
        o.drives.servo_tau_s = servo_tau;
    }
    if (lead_opt->count() > 0) {
        if (!(lead >= 0.0 && lead <= 0.5)) {
            std::fprintf(stderr, "camtrack-simulate: --lead must be in [0, 0.5] s\n");
            return 2;
        }
        o.estimator.lead_s = lead;
    }
    if (delay >= 0) s.delay_s = delay;
    if (kp >= 0) o.params.kp = kp;
    if (sweep) {
        sweep_opt.delay_s = s.delay_s;
        sweep_opt.leader_period_s = s.leader_period_s;
        sweep_opt.has_start = !start_opt.empty();
        sweep_opt.start = q_start;
        return speed_sweep(sweep_opt, o, o.task_override ? o.params.task : s.task, out_dir);
    }

    sim::SimResult r;
    std::string err;
    if (!sim::run(s, o, r, err)) {
        std::fprintf(stderr, "camtrack-simulate: %s\n", err.c_str());
        return 2;
    }
    ::mkdir(out_dir.c_str(), 0777);
    const std::string csv = out_dir + "/" + s.name + ".csv", json = out_dir + "/" + s.name + ".json";
    if (!r.recorder.write_csv(csv)) {
        std::perror(("camtrack-simulate: cannot write " + csv).c_str());
        return 1;
    }
    const TaskKind task = o.task_override ? o.params.task : s.task;
    const nlohmann::ordered_json extra = {
        {"scenario", s.name},
        {"task", to_string(task)},
        {"feedforward", !no_ff},
        {"lead_s", sim::json_number(o.estimator.lead_s)},
        {"cycle_s", sim::json_number(o.params.cycle_s)},
        {"kp", sim::json_number(o.params.kp)},
        {"servo_tau_s", sim::json_number(o.drives.servo_tau_s)},
        {"leader_delay_s", sim::json_number(s.delay_s)},
        {"leader_peak_speed_mps", sim::json_number(r.leader_peak_speed)},
        {"leader_peak_accel_mps2", sim::json_number(r.leader_peak_accel)},
        {"leader_min_distance_m", sim::json_number(r.min_distance)},
        {"leader_max_distance_m", sim::json_number(r.max_distance)},
        {"task_undefined_cycles", r.undefined_cycles},
        {"escaped_cycles", r.escaped_cycles},
        {"damped_cycles", r.damped_cycles},
        {"speed_scaled_cycles", r.speed_scaled_cycles},
        {"invariants_ok", r.invariants_ok},
        {"version", CAMTRACK_VERSION},
    };
    if (!sim::Recorder::write_json(json, r.summary, extra)) {
        std::perror(("camtrack-simulate: cannot write " + json).c_str());
        return 1;
    }
    std::printf(
        "%s (%s, feedforward %s): max error %.4f deg, rms %.4f deg, settle %s s, final %.4f deg, "
        "max speed ratio %.3f\n  wrote %s and %s\n",
        s.name.c_str(), to_string(task), no_ff ? "off" : "on", r.summary.max_error_deg, r.summary.rms_error_deg,
        r.summary.settle_time_s < 0 ? "never" : std::to_string(r.summary.settle_time_s).c_str(),
        r.summary.final_error_deg, r.summary.max_joint_speed_ratio, csv.c_str(), json.c_str());
    return 0;
}
