// camtrack-bench: host benchmark of the control step and of the whole cycle
// (decode 6 DRIVE_FB + LEADER_A + LEADER_B, step, encode CMD_A, CMD_B, SYNC),
// side by side with the KDL + dynamic Eigen + JacobiSVD peer (peer_kdl.hpp).
//
// Each timed call is bracketed by clock_gettime(CLOCK_MONOTONIC) (vDSO); the
// median cost of an empty bracket is measured first and subtracted from every
// sample.  Per class: median, 99.9th percentile and maximum over --steps calls
// (cycling through --inputs distinct inputs), and the worst case of the code
// itself: for every input the minimum of --reps back-to-back repetitions, then
// the maximum of those minima over the inputs.
//
// --count-only N executes exactly N calls of one class and mode and nothing
// else timed: platform_linux/bench/callgrind.sh runs it under callgrind with
// --toggle-collect on the function of the mode to count instructions per call.
//
// The bench only measures.  That the step equals the peer on every input class
// is a test: tests/test_bench_peer.cpp ("bench peer: " in ctest).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <nlohmann/json.hpp>
#include <sched.h>
#include <string>
#include <unistd.h>
#include <vector>

#include "camtrack/controller.hpp"
#include "camtrack/fastmath.hpp"
#include "camtrack/protocol.hpp"
#include "cli_numbers.hpp"
#include "inputs.hpp"
#ifdef CAMTRACK_BENCH_HAVE_KDL
#include "peer_kdl.hpp"
#endif
#ifdef CAMTRACK_BENCH_HAVE_CALLGRIND
#include <valgrind/callgrind.h>
#endif

using namespace camtrack;
using namespace camtrack::bench;

namespace camtrack::bench {

/// The received frames of one cycle, pre-encoded, and the commanded state.
struct CycleInput {
    hal::CanFrame rx[8];
    VecJ q_cmd;
    VecJ dq_prev;
    Vec3 leader_v;
};

struct CycleOutput {
    hal::CanFrame tx[3];
    VecJ q_fb;
    StepOutput step;
    int rejected = 0;
};

/// One firmware cycle without the bus: decode what arrived, run the step on the
/// decoded leader position, encode the commands and SYNC.
__attribute__((noinline)) void control_cycle(const Controller& c, const proto::Ids& ids, const CycleInput& ci,
                                             std::uint8_t counter, CycleOutput& co) {
    proto::Message m;
    StepInput in;
    in.q = ci.q_cmd;
    in.dq_prev = ci.dq_prev;
    in.target.v = ci.leader_v;
    co.rejected = 0;
    for (const hal::CanFrame& f : ci.rx) {
        if (proto::decode(ids, f, m) != proto::DecodeResult::Ok) {
            ++co.rejected;
            continue;
        }
        switch (m.kind) {
            case proto::Kind::DriveFeedback: co.q_fb[m.feedback.drive] = m.feedback.position; break;
            case proto::Kind::LeaderA:
                in.target.p.x() = m.leader_a.x;
                in.target.p.y() = m.leader_a.y;
                break;
            case proto::Kind::LeaderB: in.target.p.z() = m.leader_b.z; break;
            default: ++co.rejected; break;
        }
    }
    c.step(in, co.step);
    proto::Command cmd;
    cmd.enable = true;
    for (int j = 0; j < 3; ++j) cmd.dq[j] = co.step.dq[j];
    if (proto::encode_command(ids, proto::CommandGroup::A, cmd, counter, co.tx[0]) != proto::EncodeResult::Ok)
        ++co.rejected;
    for (int j = 0; j < 3; ++j) cmd.dq[j] = co.step.dq[3 + j];
    if (proto::encode_command(ids, proto::CommandGroup::B, cmd, counter, co.tx[1]) != proto::EncodeResult::Ok)
        ++co.rejected;
    proto::Sync sync;
    sync.state = proto::ControllerState::Tracking;
    sync.cycle = counter;
    if (proto::encode_sync(ids, sync, counter, co.tx[2]) != proto::EncodeResult::Ok) ++co.rejected;
}

}  // namespace camtrack::bench

namespace {

#ifdef CAMTRACK_BENCH_HAVE_KDL
__attribute__((noinline)) void peer_step(PeerKdl& peer, const StepInput& in, Eigen::VectorXd& qdot,
                                         Eigen::VectorXd& dq) {
    peer.step(in, qdot, dq);
}
#endif

struct Options {
    long steps = 100000;
    int reps = 20;
    int inputs = 4096;
    std::uint64_t seed = 1;
    std::vector<InputClass> classes;
    long count_only = -1;
    std::string mode = "step";  // count-only: step | cycle | peer
    std::string json;
    std::string ir_file;
    int cpu = -1;
    bool peer = true;
    bool no_peer = false;
    std::string model = "kr16";
    double distance_min = ControllerParams{}.distance_min;
};

/// The command line (CLI11, as the other programs): false with the exit code
/// in `rc` when the program is to stop (0 after --help or --version, 2 on an error).
bool parse(int argc, char** argv, Options& o, int& rc) {
    CLI::App app{
        "camtrack-bench: host benchmark of the control step, of the whole cycle (decode 8 frames, step, "
        "encode 3) and of the KDL + dynamic Eigen + JacobiSVD peer (docs/performance.md)"};
    app.set_version_flag("--version", std::string("camtrack-bench ") + CAMTRACK_VERSION);
    app.add_option("--steps", o.steps, "timed calls per class and mode")
        ->capture_default_str()
        ->check(CLI::Range(1L, 1000000000L));
    app.add_option("--reps", o.reps, "repetitions per input for the min-of-K worst case")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000000));
    app.add_option("--inputs", o.inputs, "distinct inputs per class")
        ->capture_default_str()
        ->check(CLI::Range(1, 100000000));
    std::vector<std::string> classes;
    app.add_option("--class", classes,
                   "only this class (repeatable): random projection singular limits saturated saturating")
        ->allow_extra_args(false)
        ->check(CLI::IsMember({"random", "projection", "singular", "limits", "saturated", "saturating"}));
    app.add_option("--seed", o.seed, "input seed")->capture_default_str();
    app.add_option("--json", o.json, "write the results as JSON to this file");
    app.add_option("--ir", o.ir_file, "instruction counts from callgrind.sh (class mode ir lines) to add to the table");
    app.add_option("--cpu", o.cpu, "pin to this CPU (-1 = no pinning)")
        ->capture_default_str()
        ->check(CLI::Range(-1, 1023));
    app.add_option("--model", o.model,
                   "kr16, or kr16-tilted: the KR16 on a base tilted by 0.3 rad about (1, 2, 3) and a camera mount "
                   "rotated too, so the model has fixed rotations and the step takes its general-model code")
        ->capture_default_str()
        ->check(CLI::IsMember({"kr16", "kr16-tilted"}));
    app.add_option("--distance-min", o.distance_min,
                   "ControllerParams::distance_min, m (0: the distance band off; its cost apart)")
        ->capture_default_str()
        ->check(CLI::Range(0.0, 10.0));
    app.add_flag("--no-peer", o.no_peer, "do not time the KDL peer");
    app.add_option("--count-only", o.count_only,
                   "execute exactly N calls of one --class in --mode, no timing (for callgrind.sh), then exit")
        ->check(CLI::Range(1L, 1000000000L));
    app.add_option("--mode", o.mode, "with --count-only: step, cycle or peer")
        ->capture_default_str()
        ->check(CLI::IsMember({"step", "cycle", "peer"}));
    platform::strict_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        rc = platform::exit_status(app, e);
        return false;
    }
    for (const std::string& name : classes) {
        InputClass c;
        if (!parse_class(name, c)) {  // (IsMember has already refused it)
            std::fprintf(stderr, "camtrack-bench: unknown class '%s'\n", name.c_str());
            rc = 2;
            return false;
        }
        o.classes.push_back(c);
    }
    o.peer = !o.no_peer;
    if (o.classes.empty())
        for (int i = 0; i < kClasses; ++i) o.classes.push_back(static_cast<InputClass>(i));
    return true;
}

inline std::int64_t now_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

struct Stats {
    double median = 0, p99 = 0, p999 = 0, max = 0, min = 0, worst_min_of_k = 0;
    double batch_median = 0;  // median over batches of kBatch back-to-back calls of the mean per call
    bool valid = false;
};
constexpr int kBatch = 64;

double percentile(const std::vector<double>& sorted, double p) {
    if (sorted.empty()) return 0.0;
    std::size_t idx = static_cast<std::size_t>(std::ceil(p * static_cast<double>(sorted.size())));
    if (idx > 0) --idx;
    if (idx >= sorted.size()) idx = sorted.size() - 1;
    return sorted[idx];
}

Stats summarize(std::vector<double> v, double worst) {
    Stats s;
    std::sort(v.begin(), v.end());
    s.median = percentile(v, 0.5);
    s.p99 = percentile(v, 0.99);
    s.p999 = percentile(v, 0.999);
    s.max = v.back();
    s.min = v.front();
    s.worst_min_of_k = worst;
    s.valid = true;
    return s;
}

/// Time `f(i)` for `steps` calls cycling over n inputs, and the min-of-K worst case.
template <typename F>
Stats time_calls(long steps, int reps, int n, double overhead, F&& f) {
    std::vector<double> t(static_cast<std::size_t>(steps));
    // warm-up
    for (int i = 0; i < std::min(n, 2000); ++i) f(i);
    for (long s = 0; s < steps; ++s) {
        const int i = static_cast<int>(s % n);
        const std::int64_t t0 = now_ns();
        f(i);
        const std::int64_t t1 = now_ns();
        t[static_cast<std::size_t>(s)] = static_cast<double>(t1 - t0) - overhead;
    }
    // batches: the clock's granularity (kvm-clock: ~10 ns) and the bracket's
    // cost divide by kBatch, so their median is the sharper central figure
    std::vector<double> b(static_cast<std::size_t>(std::max(1L, steps / kBatch)));
    long s = 0;
    for (double& x : b) {
        const std::int64_t t0 = now_ns();
        for (int k = 0; k < kBatch; ++k, ++s) f(static_cast<int>(s % n));
        const std::int64_t t1 = now_ns();
        x = (static_cast<double>(t1 - t0) - overhead) / kBatch;
    }
    std::sort(b.begin(), b.end());
    const double batch_median = percentile(b, 0.5);
    double worst = 0.0;
    for (int i = 0; i < n; ++i) {
        double best = 1e30;
        for (int k = 0; k < reps; ++k) {
            const std::int64_t t0 = now_ns();
            f(i);
            const std::int64_t t1 = now_ns();
            best = std::min(best, static_cast<double>(t1 - t0) - overhead);
        }
        worst = std::max(worst, best);
    }
    Stats st = summarize(std::move(t), worst);
    st.batch_median = batch_median;
    return st;
}

/// Mean cost of an empty clock_gettime bracket (the mean, not the median: the
/// clock ticks in steps of about 10 ns here, and only the mean of the
/// quantised readings is unbiased); readings above 1 us (interrupts) left out.
double timer_overhead() {
    double sum = 0.0;
    long cnt = 0;
    for (int i = 0; i < 400000; ++i) {
        const std::int64_t t0 = now_ns();
        const std::int64_t t1 = now_ns();
        const double d = static_cast<double>(t1 - t0);
        if (d < 1000.0) {
            sum += d;
            ++cnt;
        }
    }
    return cnt ? sum / static_cast<double>(cnt) : 0.0;
}

std::vector<CycleInput> make_cycle_inputs(const std::vector<StepInput>& in, const proto::Ids& ids) {
    std::vector<CycleInput> out(in.size());
    for (std::size_t n = 0; n < in.size(); ++n) {
        CycleInput& c = out[n];
        const std::uint8_t counter = static_cast<std::uint8_t>(n % proto::kCounterModulo);
        for (int j = 0; j < kJoints; ++j) {
            proto::DriveFeedback fb;
            fb.drive = static_cast<std::uint8_t>(j);
            fb.status = proto::DriveStatus::Enabled;
            fb.position = in[n].q[j];
            if (proto::encode_drive_feedback(ids, fb, counter, c.rx[j]) != proto::EncodeResult::Ok) {
                std::fprintf(stderr, "camtrack-bench: cannot encode drive feedback %g\n", fb.position);
                std::exit(3);
            }
        }
        proto::LeaderA la;
        la.valid = true;
        la.x = in[n].target.p.x();
        la.y = in[n].target.p.y();
        proto::LeaderB lb;
        lb.z = in[n].target.p.z();
        lb.age = 0.002;
        if (proto::encode_leader_a(ids, la, counter, c.rx[6]) != proto::EncodeResult::Ok ||
            proto::encode_leader_b(ids, lb, counter, c.rx[7]) != proto::EncodeResult::Ok) {
            std::fprintf(stderr, "camtrack-bench: cannot encode leader sample\n");
            std::exit(3);
        }
        c.q_cmd = in[n].q;
        c.dq_prev = in[n].dq_prev;
        c.leader_v = in[n].target.v;
    }
    return out;
}

struct ClassResult {
    InputClass cls = InputClass::Random;
    Stats step, cycle, peer;
    double ratio = 0.0;  // peer batch median / step batch median
    double flag_frac[7] = {};
    double ir_step = -1, ir_cycle = -1, ir_peer = -1;
};

const char* const kFlagNames[7] = {"task_undefined", "escaped",          "damped",       "speed_scaled",
                                   "accel_limited",  "position_limited", "input_invalid"};

std::map<std::string, double> read_ir(const std::string& file) {
    std::map<std::string, double> m;
    if (file.empty()) return m;
    FILE* f = std::fopen(file.c_str(), "r");
    if (!f) {
        std::fprintf(stderr, "camtrack-bench: cannot read %s\n", file.c_str());
        return m;
    }
    char cls[64], mode[64];
    double ir = 0;
    while (std::fscanf(f, "%63s %63s %lf", cls, mode, &ir) == 3) m[std::string(cls) + "/" + mode] = ir;
    std::fclose(f);
    return m;
}

/// v rounded to `decimals` places, the precision the bench has always written
/// (%.1f, %.2f, %.4f): the same value, written by nlohmann-json in the shortest
/// form that reads back as it.  NaN and infinity stay and are written as null.
double rounded(double v, int decimals) {
    if (!std::isfinite(v)) return v;
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    return std::strtod(b, nullptr);
}

nlohmann::ordered_json json_stats(const Stats& s) {
    if (!s.valid) return nullptr;  // not measured (no peer)
    return {{"median_ns", rounded(s.median, 1)},
            {"p99_ns", rounded(s.p99, 1)},
            {"p999_ns", rounded(s.p999, 1)},
            {"max_ns", rounded(s.max, 1)},
            {"min_ns", rounded(s.min, 1)},
            {"worst_min_of_k_ns", rounded(s.worst_min_of_k, 1)},
            {"batch_median_ns", rounded(s.batch_median, 2)}};
}

std::string read_first_line(const char* cmd) {
    std::string out;
    FILE* p = popen(cmd, "r");
    if (!p) return out;
    char buf[256];
    if (std::fgets(buf, sizeof buf, p)) out = buf;
    pclose(p);
    while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
    return out;
}

/// The KDL peer and its outputs (nothing in a build without Orocos KDL).
struct Peer {
#ifdef CAMTRACK_BENCH_HAVE_KDL
    Peer(const RobotSpec& spec, const Controller& ctl) : kdl(spec, ctl), q(kJoints), dq(kJoints) {}
    PeerKdl kdl;
    Eigen::VectorXd q, dq;
#else
    Peer(const RobotSpec&, const Controller&) {}
#endif
};

void pin_to_cpu(int cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(static_cast<std::size_t>(cpu), &set);
    if (sched_setaffinity(0, sizeof set, &set) != 0) std::perror("camtrack-bench: sched_setaffinity");
}

/// The controller on --model with the default parameters (--distance-min);
/// false after printing why, with the exit status in `rc`.
bool make_controller(const Options& o, RobotSpec& spec, Controller& ctl, int& rc) {
    if (!model_spec(o.model, spec)) {
        std::fprintf(stderr, "camtrack-bench: unknown model '%s'\n", o.model.c_str());
        rc = 2;
        return false;
    }
    RobotModel model;
    if (build_model(spec, model) != ModelError::Ok) {
        std::fprintf(stderr, "camtrack-bench: KR16 model refused\n");
        rc = 3;
        return false;
    }
    ControllerParams params{};
    params.distance_min = o.distance_min;
    if (ctl.configure(model, params) != ParamError::Ok) {
        std::fprintf(stderr, "camtrack-bench: default parameters refused\n");
        rc = 3;
        return false;
    }
    return true;
}

/// --count-only: exactly N calls of one class in one mode, nothing else
/// instrumented (callgrind.sh); the exit status.
int count_only(const Options& o, const Controller& ctl, Peer& peer) {
    if (o.classes.size() != 1) {
        std::fprintf(stderr, "camtrack-bench: --count-only needs exactly one --class\n");
        return 2;
    }
    const proto::Ids ids{};
    const std::vector<StepInput> in = make_inputs(ctl, o.classes[0], o.inputs, o.seed);
    const std::vector<CycleInput> cin = make_cycle_inputs(in, ids);
    const int n = static_cast<int>(in.size());
    StepOutput out;
    CycleOutput co;
    double sink = 0.0;
    // callgrind.sh: --instr-atstart=no; instrumentation starts here, and
    // --toggle-collect counts only inside the mode's function.
#ifdef CAMTRACK_BENCH_HAVE_CALLGRIND
    CALLGRIND_START_INSTRUMENTATION;
#endif
    if (o.mode == "step") {
        for (long s = 0; s < o.count_only; ++s) {
            ctl.step(in[static_cast<std::size_t>(s % n)], out);
            sink += out.dq[0];
        }
    } else if (o.mode == "cycle") {
        for (long s = 0; s < o.count_only; ++s) {
            control_cycle(ctl, ids, cin[static_cast<std::size_t>(s % n)], static_cast<std::uint8_t>(s & 15), co);
            sink += co.step.dq[0];
        }
    } else {
#ifdef CAMTRACK_BENCH_HAVE_KDL
        for (long s = 0; s < o.count_only; ++s) {
            peer_step(peer.kdl, in[static_cast<std::size_t>(s % n)], peer.q, peer.dq);
            sink += peer.dq[0];
        }
#else
        (void)peer;
        std::fprintf(stderr, "camtrack-bench: no peer in this build\n");
        return 3;
#endif
    }
#ifdef CAMTRACK_BENCH_HAVE_CALLGRIND
    CALLGRIND_STOP_INSTRUMENTATION;
#endif
    std::printf("%s %s %ld calls (checksum %.9g)\n", to_string(o.classes[0]), o.mode.c_str(), o.count_only, sink);
    return 0;
}

/// One input class timed: the step, the whole cycle and (--no-peer not given)
/// the peer, with its flags and the instruction counts of --ir; false after
/// printing why if the cycle rejected a frame.
bool time_class(const Options& o, const Controller& ctl, Peer& peer, InputClass cls, double overhead,
                const std::map<std::string, double>& ir, ClassResult& r) {
    const proto::Ids ids{};
    r.cls = cls;
    const std::vector<StepInput> in = make_inputs(ctl, cls, o.inputs, o.seed);
    const std::vector<CycleInput> cin = make_cycle_inputs(in, ids);
    const int n = static_cast<int>(in.size());
    StepOutput out;
    CycleOutput co;
    // flags of the class (what makes it hard)
    long fc[7] = {};
    for (const StepInput& s : in) {
        ctl.step(s, out);
        for (int b = 0; b < 7; ++b)
            if (out.flags & (1u << b)) ++fc[b];
    }
    for (int b = 0; b < 7; ++b) r.flag_frac[b] = static_cast<double>(fc[b]) / n;
    r.step = time_calls(o.steps, o.reps, n, overhead, [&](int i) { ctl.step(in[static_cast<std::size_t>(i)], out); });
    std::uint8_t counter = 0;
    r.cycle = time_calls(o.steps, o.reps, n, overhead, [&](int i) {
        control_cycle(ctl, ids, cin[static_cast<std::size_t>(i)], counter, co);
        counter = static_cast<std::uint8_t>((counter + 1) & 15);
    });
    if (co.rejected != 0) {
        std::fprintf(stderr, "camtrack-bench: FAIL: the cycle rejected %d frames\n", co.rejected);
        return false;
    }
#ifdef CAMTRACK_BENCH_HAVE_KDL
    if (o.peer) {
        r.peer = time_calls(o.steps, std::max(1, o.reps / 4), n, overhead,
                            [&](int i) { peer_step(peer.kdl, in[static_cast<std::size_t>(i)], peer.q, peer.dq); });
        r.ratio = r.peer.batch_median / r.step.batch_median;
    }
#else
    (void)peer;
#endif
    const std::string cn = to_string(cls);
    if (ir.count(cn + "/step")) r.ir_step = ir.at(cn + "/step");
    if (ir.count(cn + "/cycle")) r.ir_cycle = ir.at(cn + "/cycle");
    if (ir.count(cn + "/peer")) r.ir_peer = ir.at(cn + "/peer");
    return true;
}

/// The two tables on stdout: the times per class and mode, the instruction
/// counts and flags per class.
void print_tables(const Options& o, const std::vector<ClassResult>& results) {
    auto ir_str = [](double v) {
        static char b[8][32];
        static int k = 0;
        k = (k + 1) % 8;
        if (v < 0)
            std::snprintf(b[k], sizeof b[k], "%s", "-");
        else
            std::snprintf(b[k], sizeof b[k], "%.0f", v);
        return b[k];
    };
    std::printf("\n%-11s | %-46s | %-46s | %-33s\n", "", "control step (ns)",
                "whole cycle: decode 8, step, encode 3 (ns)", "KDL + JacobiSVD peer (ns)");
    std::printf("%-11s | %7s %7s %7s %8s %12s | %7s %7s %7s %8s %12s | %7s %7s %8s %7s\n", "class", "median", "batch",
                "p99.9", "max", "min-of-K max", "median", "batch", "p99.9", "max", "min-of-K max", "median", "batch",
                "p99.9", "ratio");
    for (const ClassResult& r : results) {
        std::printf("%-11s | %7.1f %7.1f %7.1f %8.0f %12.1f | %7.1f %7.1f %7.1f %8.0f %12.1f | ", to_string(r.cls),
                    r.step.median, r.step.batch_median, r.step.p999, r.step.max, r.step.worst_min_of_k, r.cycle.median,
                    r.cycle.batch_median, r.cycle.p999, r.cycle.max, r.cycle.worst_min_of_k);
        if (r.ratio > 0)
            std::printf("%7.1f %7.1f %8.1f %6.1fx\n", r.peer.median, r.peer.batch_median, r.peer.p999, r.ratio);
        else
            std::printf("%7s %7s %8s %7s\n", "-", "-", "-", "-");  // no peer in this build or run
    }
    std::printf(
        "(median, p99.9, max: single calls, %ld per class; batch: median of the mean per call over batches of "
        "%d calls; min-of-K max: the largest over the inputs of the fastest of K repetitions; ratio: peer "
        "batch / step batch)\n",
        o.steps, kBatch);
    std::printf("\n%-11s | %10s %10s %10s | %s\n", "class", "Ir step", "Ir cycle", "Ir peer",
                "flags (fraction of inputs)");
    for (const ClassResult& r : results) {
        std::string fl;
        for (int b = 0; b < 7; ++b) {
            if (r.flag_frac[b] <= 0.0) continue;
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s%s %.2f", fl.empty() ? "" : ", ", kFlagNames[b], r.flag_frac[b]);
            fl += buf;
        }
        std::printf("%-11s | %10s %10s %10s | %s\n", to_string(r.cls), ir_str(r.ir_step), ir_str(r.ir_cycle),
                    ir_str(r.ir_peer), fl.c_str());
    }
}

/// --json: the machine, the run's settings and every class's figures; false
/// after printing why.
bool write_json(const Options& o, double overhead, const std::vector<ClassResult>& results) {
    // after the timing; the machine's strings (lscpu's model name, uname -r)
    // are escaped by nlohmann-json whatever they contain
    const std::string cpu =
        read_first_line("{ lscpu 2>/dev/null | sed -n 's/^Model name: *//p'; uname -m; } | head -n 1");
    const std::string kernel = read_first_line("uname -r");
    nlohmann::ordered_json j;
    j["benchmark"] = "camtrack-bench";
    j["machine"] = {{"cpu", cpu}, {"kernel", kernel}, {"online_cpus", sysconf(_SC_NPROCESSORS_ONLN)}};
    j["config"] = {{"steps", o.steps},
                   {"reps", o.reps},
                   {"inputs", o.inputs},
                   {"seed", o.seed},
                   {"timer_overhead_ns", rounded(overhead, 1)},
                   {"model", o.model},
                   {"params", "default"}};
    nlohmann::ordered_json classes = nlohmann::ordered_json::object();
    for (const ClassResult& r : results) {
        nlohmann::ordered_json c;
        c["step"] = json_stats(r.step);
        c["cycle"] = json_stats(r.cycle);
        c["peer"] = json_stats(r.peer);
        c["peer_ratio"] = rounded(r.ratio, 2);
        c["peer_ratio_single_call_medians"] = rounded(r.step.median > 0 ? r.peer.median / r.step.median : 0.0, 2);
        // -1: no count given (--ir)
        c["ir_per_call"] = {
            {"step", rounded(r.ir_step, 1)}, {"cycle", rounded(r.ir_cycle, 1)}, {"peer", rounded(r.ir_peer, 1)}};
        nlohmann::ordered_json fl;
        for (int b = 0; b < 7; ++b) fl[kFlagNames[b]] = rounded(r.flag_frac[b], 4);
        c["flags"] = std::move(fl);
        classes[to_string(r.cls)] = std::move(c);
    }
    j["classes"] = std::move(classes);
    const std::string text = j.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
    FILE* f = std::fopen(o.json.c_str(), "w");
    const bool written = f && std::fwrite(text.data(), 1, text.size(), f) == text.size();
    if (!f || std::fclose(f) != 0 || !written) {
        std::fprintf(stderr, "camtrack-bench: cannot write %s\n", o.json.c_str());
        return false;
    }
    std::printf("\nwrote %s\n", o.json.c_str());
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    Options o;
    int rc = 0;
    if (!parse(argc, argv, o, rc)) return rc;
    if (o.cpu >= 0) pin_to_cpu(o.cpu);
    RobotSpec spec;
    Controller ctl;
    if (!make_controller(o, spec, ctl, rc)) return rc;
    Peer peer(spec, ctl);
#ifndef CAMTRACK_BENCH_HAVE_KDL
    if (o.peer) {
        std::fprintf(stderr, "camtrack-bench: built without Orocos KDL: no peer (install liborocos-kdl-dev)\n");
        o.peer = false;
    }
#endif
    if (o.count_only > 0) return count_only(o, ctl, peer);

    const double overhead = timer_overhead();
    const std::map<std::string, double> ir = read_ir(o.ir_file);
    std::printf(
        "camtrack-bench: %s, default ControllerParams (distance_min %g m); %ld timed calls per class and mode, %d "
        "inputs per class, min of %d repetitions per input; mean clock_gettime bracket %.1f ns subtracted\n",
        o.model == "kr16" ? "KR16" : "KR16 tilted (general-model code)", o.distance_min, o.steps, o.inputs, o.reps,
        overhead);
    std::vector<ClassResult> results;
    for (InputClass cls : o.classes) {
        ClassResult r;
        if (!time_class(o, ctl, peer, cls, overhead, ir, r)) return 1;
        results.push_back(r);
    }
    print_tables(o, results);
    if (!o.json.empty() && !write_json(o, overhead, results)) return 1;
    return 0;
}
