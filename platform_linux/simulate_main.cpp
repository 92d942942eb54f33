// camtrack-simulate: the controller against simulated drives and a scripted
// leader, no bus.  Writes DIR/NAME.csv and DIR/NAME.json; the leader-speed
// sweep (--scenario speed-sweep) writes DIR/speed-sweep.json.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sys/stat.h>

#include "cli_numbers.hpp"
#include "config/app_config.hpp"
#include "config/program.hpp"
#include "sim/simulation.hpp"
#include "sim/speed_sweep.hpp"

using namespace camtrack;

namespace {

const char* const kProgram = "camtrack-simulate";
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

struct Options {
    std::string scenario, out_dir = "results", task, config_path, start, speeds;
    bool list = false, no_ff = false;
    double servo_tau = -1, delay = -1, kp = -1, lead = 0;
    bool lead_given = false;
};

/// The command line; false with the exit status in `status` (--help,
/// --version, --list, a usage error).
bool parse(int argc, char** argv, Options& o, int& status) {
    CLI::App app{
        "camtrack-simulate: run a scenario of the camera-tracking controller against simulated drives "
        "(no bus) and write DIR/NAME.csv and DIR/NAME.json; --scenario speed-sweep runs a leader at "
        "constant speed on a circle at several speeds, each with and without feedforward, and writes "
        "DIR/speed-sweep.json"};
    app.set_version_flag("--version", std::string("camtrack-simulate ") + CAMTRACK_VERSION);
    app.add_flag("--list", o.list, "list the scenarios and exit");
    app.add_option("--config", o.config_path, "YAML configuration file (robot, control, estimator, simulator)")
        ->check(CLI::ExistingFile);
    app.add_option("--scenario", o.scenario, "scenario to run (see --list), or speed-sweep");
    app.add_option("--speeds", o.speeds,
                   "with --scenario speed-sweep: the leader's speeds, m/s, comma-separated, each in (0, 10] "
                   "(default 0.1,0.2,0.5,1,1.5,2; the host simulation bounds the estimate's speed at 2 m/s)");
    app.add_option("--out", o.out_dir, "output directory (created if missing)")->capture_default_str();
    app.add_option("--start", o.start,
                   "start at rest at Q1,...,Q6 rad instead of the scenario's KR16-2 pose; the leader's path "
                   "moves with the camera (another arm: a pose inside its range)");
    app.add_flag("--no-feedforward", o.no_ff, "the paper's variant: P omitted, latest leader position used as is");
    app.add_option("--task", o.task,
                   "override the scenario's task: stereographic, stereographic-unscaled, perspective, euler, "
                   "orthographic, inertial-stereographic");
    app.add_option("--servo-tau", o.servo_tau, "drive servo lag time constant, s (default 0.006)");
    app.add_option("--delay", o.delay, "override the leader measurement delay, s");
    const CLI::Option* lead_opt =
        app.add_option("--lead", o.lead,
                       "the feedforward's lead (estimator.lead_s), s, in [0, 0.5]: how far ahead of the leader the "
                       "commanded camera looks (default 0.006, the drives' servo lag; docs/lead.md)");
    app.add_option("--kp", o.kp, "override the task gain K_p, 1/s");
    platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        status = platform::exit_status(app, e);
        return false;
    }
    o.lead_given = lead_opt->count() > 0;
    if (o.list) {
        for (const sim::Scenario& s : sim::scenarios())
            std::printf("%-22s %s\n", s.name.c_str(), s.description.c_str());
        std::printf("%-22s %s\n", kSweep,
                    "leader at constant speed on a horizontal 0.5 m circle 1.5-2.5 m from the lens, 0.1 to 2 m/s, "
                    "each with and without feedforward: a table of the view error (DIR/speed-sweep.json)");
        status = 0;
        return false;
    }
    return true;
}

/// The scenario as scripted, or the sweep's circle with the sweep's speeds;
/// false after printing why.
bool choose_scenario(const Options& o, sim::Scenario& s, sim::SweepOptions& sweep_opt) {
    if (o.scenario.empty()) {
        std::fprintf(stderr, "%s: --scenario NAME is required (or --list)\n", kProgram);
        return false;
    }
    const bool sweep = o.scenario == kSweep;
    const sim::Scenario* sc = sweep ? nullptr : sim::find_scenario(o.scenario);
    if (!sweep && !sc) {
        std::fprintf(stderr, "%s: unknown scenario '%s' (see --list)\n", kProgram, o.scenario.c_str());
        return false;
    }
    if (!o.speeds.empty() && !sweep) {
        std::fprintf(stderr, "%s: --speeds is for --scenario %s only\n", kProgram, kSweep);
        return false;
    }
    if (!o.speeds.empty() && !parse_speeds(o.speeds, sweep_opt.speeds_mps)) {
        std::fprintf(stderr,
                     "%s: --speeds needs 1 to 32 plain decimal speeds in (0, 10] m/s, "
                     "comma-separated, got '%s'\n",
                     kProgram, o.speeds.c_str());
        return false;
    }
    if (sweep && o.no_ff) {
        std::fprintf(stderr,
                     "%s: --scenario %s runs every speed with and without feedforward: "
                     "no --no-feedforward\n",
                     kProgram, kSweep);
        return false;
    }
    s = sweep ? sim::circle_scenario(sweep_opt.path) : *sc;
    return true;
}

/// --config: the robot, the control and estimator parameters, the drives' lag
/// and the leader's timing; false after printing why.
bool apply_config(const std::string& path, sim::SimOptions& so, sim::Scenario& s) {
    config::AppConfig cfg;
    if (!platform::load_config(kProgram, path, "", cfg)) return false;
    if (!platform::build_model(kProgram, cfg, so.model)) return false;
    so.params = cfg.follower.control;
    so.estimator = cfg.follower.estimator;
    so.drives.servo_tau_s = cfg.simulator.servo_tau_s;
    s.leader_period_s = cfg.simulator.leader_period_s;
    s.delay_s = cfg.simulator.leader_delay_s;
    return true;
}

/// --start: the scenario moved to start at rest there (q_start; the scenarios
/// are scripted for the KR16-2: another robot's start must lie inside its
/// range); false after printing why.
bool place_start(const std::string& start, const RobotModel& model, sim::Scenario& s, VecJ& q_start) {
    if (!start.empty() && !platform::parse_decimal_list(start, q_start.data(), kJoints)) {
        std::fprintf(stderr, "%s: --start needs 6 plain decimal joint angles in rad, got '%s'\n", kProgram,
                     start.c_str());
        return false;
    }
    std::string err;
    const sim::Scenario scripted = s;
    if (!sim::scenario_for(scripted, model, start.empty() ? nullptr : &q_start, s, err)) {
        std::fprintf(stderr, "%s: %s\n", kProgram, err.c_str());
        return false;
    }
    return true;
}

/// --no-feedforward, --task, --servo-tau, --lead, --delay, --kp over the
/// scenario's and the configuration's; false after printing why.
bool apply_overrides(const Options& o, sim::SimOptions& so, sim::Scenario& s) {
    if (o.no_ff) so.estimator.feedforward = false;
    if (!o.task.empty()) {
        if (!parse_task_kind(o.task.c_str(), so.params.task)) {
            std::fprintf(stderr, "%s: unknown task '%s'\n", kProgram, o.task.c_str());
            return false;
        }
        so.task_override = true;
    }
    if (o.servo_tau >= 0) {
        if (!(o.servo_tau > 0 && o.servo_tau < 1)) {
            std::fprintf(stderr, "%s: --servo-tau must be in (0, 1) s\n", kProgram);
            return false;
        }
        so.drives.servo_tau_s = o.servo_tau;
    }
    if (o.lead_given) {
        if (!(o.lead >= 0.0 && o.lead <= 0.5)) {
            std::fprintf(stderr, "%s: --lead must be in [0, 0.5] s\n", kProgram);
            return false;
        }
        so.estimator.lead_s = o.lead;
    }
    if (o.delay >= 0) s.delay_s = o.delay;
    if (o.kp >= 0) so.params.kp = o.kp;
    return true;
}

/// One scenario: DIR/NAME.csv, DIR/NAME.json and the summary line on stdout;
/// the exit status.
int run_scenario(const sim::Scenario& s, const sim::SimOptions& so, const Options& o) {
    sim::SimResult r;
    std::string err;
    if (!sim::run(s, so, r, err)) {
        std::fprintf(stderr, "%s: %s\n", kProgram, err.c_str());
        return 2;
    }
    ::mkdir(o.out_dir.c_str(), 0777);
    const std::string csv = o.out_dir + "/" + s.name + ".csv", json = o.out_dir + "/" + s.name + ".json";
    if (!r.recorder.write_csv(csv)) {
        std::perror((std::string(kProgram) + ": cannot write " + csv).c_str());
        return 1;
    }
    const TaskKind task = so.task_override ? so.params.task : s.task;
    const nlohmann::ordered_json extra = {
        {"scenario", s.name},
        {"task", to_string(task)},
        {"feedforward", !o.no_ff},
        {"lead_s", sim::json_number(so.estimator.lead_s)},
        {"cycle_s", sim::json_number(so.params.cycle_s)},
        {"kp", sim::json_number(so.params.kp)},
        {"servo_tau_s", sim::json_number(so.drives.servo_tau_s)},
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
        std::perror((std::string(kProgram) + ": cannot write " + json).c_str());
        return 1;
    }
    std::printf(
        "%s (%s, feedforward %s): max error %.4f deg, rms %.4f deg, settle %s s, final %.4f deg, "
        "max speed ratio %.3f\n  wrote %s and %s\n",
        s.name.c_str(), to_string(task), o.no_ff ? "off" : "on", r.summary.max_error_deg, r.summary.rms_error_deg,
        r.summary.settle_time_s < 0 ? "never" : std::to_string(r.summary.settle_time_s).c_str(),
        r.summary.final_error_deg, r.summary.max_joint_speed_ratio, csv.c_str(), json.c_str());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    int status = 0;
    if (!parse(argc, argv, o, status)) return status;
    sim::Scenario s;
    sim::SweepOptions sweep_opt;
    if (!choose_scenario(o, s, sweep_opt)) return 2;
    sim::SimOptions so;
    if (!o.config_path.empty() && !apply_config(o.config_path, so, s)) return 2;
    VecJ q_start = VecJ::Zero();
    if (!place_start(o.start, so.model, s, q_start)) return 2;
    if (!apply_overrides(o, so, s)) return 2;
    if (o.scenario == kSweep) {
        sweep_opt.delay_s = s.delay_s;
        sweep_opt.leader_period_s = s.leader_period_s;
        sweep_opt.has_start = !o.start.empty();
        sweep_opt.start = q_start;
        return speed_sweep(sweep_opt, so, so.task_override ? so.params.task : s.task, o.out_dir);
    }
    return run_scenario(s, so, o);
}
