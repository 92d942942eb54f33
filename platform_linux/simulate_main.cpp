// camtrack-simulate: the controller against simulated drives and a scripted
// leader, no bus.  Writes DIR/NAME.csv and DIR/NAME.json.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sys/stat.h>

#include "cli_numbers.hpp"
#include "config/app_config.hpp"
#include "sim/simulation.hpp"

using namespace camtrack;

int main(int argc, char** argv) {
    CLI::App app{
        "camtrack-simulate: run a scenario of the camera-tracking controller against simulated drives "
        "(no bus) and write DIR/NAME.csv and DIR/NAME.json"};
    app.set_version_flag("--version", std::string("camtrack-simulate ") + CAMTRACK_VERSION);
    std::string scenario, out_dir = "results", task_name, config_path, start_opt;
    bool list = false, no_ff = false;
    double servo_tau = -1, delay = -1, kp = -1;
    app.add_flag("--list", list, "list the scenarios and exit");
    app.add_option("--config", config_path, "YAML configuration file (robot, control, estimator, simulator)")
        ->check(CLI::ExistingFile);
    app.add_option("--scenario", scenario, "scenario to run (see --list)");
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
        return 0;
    }
    if (scenario.empty()) {
        std::fprintf(stderr, "camtrack-simulate: --scenario NAME is required (or --list)\n");
        return 2;
    }
    const sim::Scenario* sc = sim::find_scenario(scenario);
    if (!sc) {
        std::fprintf(stderr, "camtrack-simulate: unknown scenario '%s' (see --list)\n", scenario.c_str());
        return 2;
    }
    sim::Scenario s = *sc;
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
    {
        // the scenarios are scripted for the KR16-2: another robot's start must lie inside its range
        VecJ q_start;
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
    if (delay >= 0) s.delay_s = delay;
    if (kp >= 0) o.params.kp = kp;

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
