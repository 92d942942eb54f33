#!/usr/bin/python3
"""Check the results of closed-loop runs over SocketCAN (board or vcan host).

Reads what camtrack-bus-sim computed from the bus (NAME.json), the follower's
exit summary (follower.json) and the candump -L log, decoded independently of
the firmware by tests/tools/candump_decode.py against docs/camtrack.dbc.
Prints one line per check and 'N passed, M failed'; exit 1 on any failure.
"""
import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
DECODER = os.path.join(ROOT, "tests", "tools", "candump_decode.py")

results = []


def check(name, ok, detail=""):
    results.append(ok)
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""))


def load(path):
    with open(path) as f:
        return json.load(f)


def bus_log(run_dir, cycle_s=0.004, status_period=25):
    log = os.path.join(run_dir, "candump.log")
    out = subprocess.run([sys.executable, DECODER, log], capture_output=True, text=True)
    if out.returncode not in (0, 1):
        check("candump log decodes", False, out.stderr.strip())
        return None
    s = json.loads(out.stdout)
    return s


def report_follower(run_dir, label):
    f = load(os.path.join(run_dir, "follower.json"))
    print("INFO %s follower: %d cycles, %d deadline overruns, %d missed periods, step max %.1f us, "
          "receive-to-send max %.1f us, wake-up latency max %.1f us (p99.9 <= %.0f us)" % (
              label, f["cycles"], f["deadline_overruns"], f["missed_periods"], f["step_ns_max"] / 1e3,
              f["cycle_ns_max"] / 1e3, f["wake_late_ns_max"] / 1e3, f["wake_late_ns_p999"] / 1e3))
    return f


def common(run_dir, name, label):
    r = load(os.path.join(run_dir, name + ".json"))
    check("%s: no motion invariant violated on the bus" % label, r["invariant_violations"] == 0,
          "%d violations" % r["invariant_violations"])
    check("%s: no command refused by a drive" % label, r["commands_refused"] == 0, "%d refused" % r["commands_refused"])
    check("%s: the follower tracked" % label, r["cycles_tracking"] > 100, "%d tracking cycles" % r["cycles_tracking"])
    return r


def cmd_tracking(a):
    paper = common(a.noff, "tracking", "tracking without feedforward")
    ff = common(a.ff, "tracking", "tracking with feedforward")
    fp = report_follower(a.noff, "no-feedforward")
    ff_f = report_follower(a.ff, "feedforward")
    check("tracking without feedforward within 1 deg", paper["max_error_deg"] < 1.0,
          "max %.4f deg" % paper["max_error_deg"])
    check("feedforward at least 5 times smaller", ff["max_error_deg"] * 5 <= paper["max_error_deg"],
          "max %.4f vs %.4f deg (ratio %.1f)" % (ff["max_error_deg"], paper["max_error_deg"],
                                                 paper["max_error_deg"] / max(ff["max_error_deg"], 1e-12)))
    for run, label in ((a.noff, "no-feedforward"), (a.ff, "feedforward")):
        s = bus_log(run)
        if s is None:
            continue
        msgs = s["messages"] if "messages" in s else s
        def rate(m):
            return msgs.get(m, {}).get("rate_hz", 0.0)
        def count(m, k):
            return msgs.get(m, {}).get(k, 0)
        for m, hz in (("SYNC", 250), ("CMD_A", 250), ("CMD_B", 250), ("DRIVE_FB_1", 250), ("DRIVE_FB_6", 250),
                      ("LEADER_A", 250), ("LEADER_B", 250), ("CTRL_STATUS", 10), ("CTRL_DIAG", 10)):
            check("%s: candump sees %s at %d Hz" % (label, m, hz), abs(rate(m) - hz) < 0.1 * hz,
                  "%.1f Hz, %d frames" % (rate(m), count(m, "count")))
        bad = sum(count(m, "crc_failures") + count(m, "wrong_length") + count(m, "out_of_range") for m in msgs)
        check("%s: every recorded frame passes the DBC decoder's checks" % label, bad == 0, "%d bad" % bad)


def cmd_approach(a):
    r = common(a.dir, "approach", "approach")
    report_follower(a.dir, "approach")
    check("approach starts at least 170 deg off", r["max_error_deg"] >= 170.0, "max %.2f deg" % r["max_error_deg"])
    check("approach ends below 0.5 deg", r["final_error_deg"] < 0.5, "final %.4f deg" % r["final_error_deg"])


def main():
    p = argparse.ArgumentParser(description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("tracking")
    t.add_argument("--noff", required=True)
    t.add_argument("--ff", required=True)
    ap = sub.add_parser("approach")
    ap.add_argument("--dir", required=True)
    a = p.parse_args()
    try:
        {"tracking": cmd_tracking, "approach": cmd_approach}[a.cmd](a)
    except (OSError, KeyError, ValueError) as e:
        check("results readable", False, repr(e))
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
