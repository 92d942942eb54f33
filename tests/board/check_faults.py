#!/usr/bin/python3
"""Fault injection in the closed loop over SocketCAN (issue: faults and bad input).

Runs one closed loop per fault class (camtrack-follower and camtrack-bus-sim as
separate processes on vcan0, via run_closed_loop.sh: on the emulated board or
on a host with vcan0) and checks, from what crossed the bus (the simulated
drives' record of every SYNC and command) and the follower's own counters:
the state machine reacts within the bound of docs/safety.md, the motion
invariants hold throughout, a fault stays latched (no motion) until the
operator's acknowledge (camtrack-ack, an OPERATOR_CMD frame) and tracking
resumes after it, and the rejection counters equal the number of faults
injected.  Prints 'N passed, M failed'.
"""
import argparse
import csv
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import board_config  # noqa: E402

TRACKING, HOLDING, STOPPING, FAULT = 1, 2, 3, 4
results = []
summary_rows = []


def check(name, ok, detail=""):
    results.append(bool(ok))
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""), flush=True)
    return ok


def load(path):
    with open(path) as f:
        return json.load(f)


def bus_rows(d):
    with open(os.path.join(d, "tracking.csv")) as f:
        return [(float(r["t"]), int(r["state"])) for r in csv.DictReader(f)]


def follower_rows(d):
    with open(os.path.join(d, "follower-cycles.csv")) as f:
        return [(float(r["t"]), int(r["state"]), int(r["fault"])) for r in csv.DictReader(f) if not r["cycle"].startswith("#")]


def first_unanswered(d, fb_id, start=0, sync_id=0x080):
    """Index (0 = the first SYNC) of the first SYNC from index `start` on in
    candump.log that no frame of fb_id with its alive counter answered, or None."""
    n, pending = -1, None
    with open(os.path.join(d, "candump.log")) as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            ident, data = parts[2].split("#", 1)
            can_id = int(ident, 16)
            if can_id == sync_id and len(data) >= 4:
                if pending is not None and not pending[1] and n >= start:
                    return n
                n += 1
                pending = [int(data[2:4], 16) & 0x0F, False]
            elif can_id == fb_id and pending is not None and len(data) >= 4 and \
                    (int(data[2:4], 16) & 0x0F) == pending[0]:
                pending[1] = True
    return None


def first(rows, pred, start=0):
    for i in range(start, len(rows)):
        if pred(rows[i]):
            return i
    return None


ACK = "camtrack-ack --can vcan0"


def marked(name, command):
    """COMMAND between two readings of /proc/uptime (the shell's own read: no
    process started), logged as 'mark NAME BEFORE AFTER' in inject.log."""
    return ("read a _ </proc/uptime; %s; read b _ </proc/uptime; echo \"mark %s $a $b\"" % (command, name))


def mark(d, name):
    """(before, after) of the marked command NAME: CLOCK_MONOTONIC seconds, 10 ms resolution."""
    with open(os.path.join(d, "inject.log")) as f:
        for line in f:
            w = line.split()
            if len(w) == 4 and w[0] == "mark" and w[1] == name:
                return float(w[2]), float(w[3])
    return None


class Runner:
    def __init__(self, a):
        self.a = a

    def run(self, name, seconds, bus_args=(), inject=None, inject_after=3):
        d = os.path.join(self.a.work, name)
        env = dict(os.environ)
        env.pop("CAMTRACK_INJECT", None)
        if inject:
            env["CAMTRACK_INJECT"] = inject
            env["CAMTRACK_INJECT_AFTER"] = str(inject_after)
        cmd = ["bash", self.a.run, "--out", d, "--board-bin", self.a.board_bin, "--host-bin", self.a.host_bin]
        if self.a.config:
            cmd += ["--config", self.a.config]
        cmd += ["tracking", str(seconds)] + list(bus_args)
        with open(d + ".log", "w") as log:
            rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        check("%s: closed loop ran" % name, rc == 0, "exit %d (log %s.log)" % (rc, d))
        return d

    def common(self, name, d):
        r = load(os.path.join(d, "tracking.json"))
        f = load(os.path.join(d, "follower.json"))
        check("%s: motion invariants hold on the bus throughout" % name, r["invariant_violations"] == 0,
              "%d violations over %d SYNCs" % (r["invariant_violations"], r["syncs"]))
        check("%s: no increment refused by a drive" % name, r["commands_refused"] == 0)
        # a second time, from the increments the independent decoder reads in candump.log
        try:
            inv = board_config.independent_invariants(d, self.a.config)
            check("%s: motion invariants hold, computed by the independent decoder" % name,
                  inv["violations"] == 0 and inv["cycles_checked"] > 0,
                  "%d violations over %d enabled cycles (max ratios: speed %.3f, acceleration %.3f, jerk %.3f)%s" % (
                      inv["violations"], inv["cycles_checked"], inv["max_speed_ratio"], inv["max_accel_ratio"],
                      inv["max_jerk_ratio"], "; " + "; ".join(inv["first_violations"]) if inv["first_violations"] else ""))
        except (OSError, ValueError) as e:
            check("%s: the independent decoder computes the motion invariants" % name, False, str(e))
        print("INFO %s: follower %d cycles, %d deadline overruns, %d missed periods, states startup/tracking/"
              "holding/stopping/fault = %d/%d/%d/%d/%d" % (name, f["cycles"], f["deadline_overruns"], f["missed_periods"],
                                                         r["cycles_startup"], r["cycles_tracking"], r["cycles_holding"],
                                                         r["cycles_stopping"], r["cycles_fault"]))
        return r, f

    def latched(self, name, d, codes):
        """From the fault (one of codes) to the acknowledge: fault in every cycle, enable
        off (no motion); after it: start-up, then tracking; the summary keeps the fault."""
        rows = follower_rows(d)
        m = mark(d, "ack")
        k = first(rows, lambda x: x[2] in codes and x[1] == FAULT)
        if m is None or k is None:
            check("%s: fault, then the acknowledge" % name, False, "fault row %s, ack mark %s" % (k, m))
            return
        before = [x for x in rows[k:] if x[0] < m[0] - 0.011]
        bad = sum(1 for x in before if x[1] != FAULT)
        check("%s: the fault stays latched until the acknowledge (%.2f s)" % (name, m[0] - rows[k][0]),
              before and bad == 0, "%d of %d cycles before the acknowledge not in fault" % (bad, len(before)))
        back = first(rows, lambda x: x[1] == TRACKING and x[0] >= m[0] - 0.011, k)
        check("%s: tracking again after the acknowledge" % name, back is not None,
              "%.3f s after it" % (rows[back][0] - m[1]) if back is not None else "never")
        f = load(os.path.join(d, "follower.json"))
        check("%s: the summary keeps the fault after the acknowledge" % name,
              f["acknowledges"] >= 1 and f["fault_count"] >= 1 and f["last_fault"] != "none",
              "acknowledges %d, faults %d, last fault %s" % (f["acknowledges"], f["fault_count"], f["last_fault"]))


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--run", required=True)
    p.add_argument("--config")
    p.add_argument("--board-bin", default="")
    p.add_argument("--host-bin", default="")
    p.add_argument("--work", required=True)
    p.add_argument("--only", help="run only this fault class")
    a = p.parse_args()
    os.makedirs(a.work, exist_ok=True)
    R = Runner(a)
    cfg = board_config.load(a.config)
    cycle = cfg[("control", "cycle_s")]
    stale = int(cfg[("watchdog", "leader_stale_cycles")])
    timeout = int(cfg[("watchdog", "drive_timeout_cycles")])
    print("INFO bounds from %s: cycle %g s, leader stale %d cycles, drive timeout %d cycles"
          % (a.config or "the built-in defaults", cycle, stale, timeout))
    want = lambda n: a.only in (None, n)

    if want("loss"):
        d = R.run("loss", 8, ["--seed", "5", "--shares-window", "0.5:7", "--drop-feedback", "0.01", "--drop-leader", "0.05", "--corrupt-feedback",
                              "0.01", "--corrupt-leader", "0.02", "--duplicate-feedback", "0.02", "--duplicate-leader", "0.02"])
        r, f = R.common("loss", d)
        check("loss: every corrupted frame rejected as a CRC mismatch", f["rejected_crc"] == r["injected_corrupt"],
              "%d counted, %d injected" % (f["rejected_crc"], r["injected_corrupt"]))
        check("loss: every duplicated frame rejected as a repeated counter",
              f["rejected_counter_repeated"] == r["injected_duplicate"],
              "%d counted, %d injected" % (f["rejected_counter_repeated"], r["injected_duplicate"]))
        check("loss: every dropped or corrupted frame seen as a gap in the alive counters",
              f["counter_gaps_frames"] == r["injected_drop"] + r["injected_corrupt"],
              "%d gaps counted, %d dropped + %d corrupted" % (f["counter_gaps_frames"], r["injected_drop"],
                                                              r["injected_corrupt"]))
        check("loss: frames were really injected", r["injected_corrupt"] > 10 and r["injected_duplicate"] > 10
              and r["injected_drop"] > 10, "drop %d corrupt %d duplicate %d" % (r["injected_drop"], r["injected_corrupt"],
                                                                                  r["injected_duplicate"]))
        summary_rows.append(("frames dropped (5 % leader, 1 % feedback)", r["injected_drop"],
                             f["counter_gaps_frames"] - f["rejected_crc"], "counter gaps, counted exactly"))
        summary_rows.append(("frames corrupted, one bit (2 % leader, 1 % feedback)", r["injected_corrupt"],
                             f["rejected_crc"], "CRC mismatch, counted exactly"))
        summary_rows.append(("frames duplicated (2 % each)", r["injected_duplicate"], f["rejected_counter_repeated"],
                             "repeated counter, counted exactly"))

    if want("leader-stop"):
        d = R.run("leader-stop", 8, ["--leader-stop", "2:3"])
        r, f = R.common("leader-stop", d)
        rows = bus_rows(d)
        arrive = first(rows, lambda x: x[0] >= 2.0 + 0.008)
        hold = first(rows, lambda x: x[1] == HOLDING, arrive or 0)
        ok = arrive is not None and hold is not None and hold - arrive <= stale + 2
        check("leader-stop: holding within %d cycles of the last sample" % (stale + 1), ok,
              "after %s cycles" % (hold - arrive if ok or (hold is not None and arrive is not None) else "?"))
        back = first(rows, lambda x: x[1] == TRACKING and x[0] > 3.0, hold or 0)
        check("leader-stop: tracking again when the leader returns", back is not None,
              "at %.3f s" % rows[back][0] if back is not None else "never")
        summary_rows.append(("leader silent 1 s", 1, 1, "holding after %s cycles" % (hold - arrive if ok else "?")))

    if want("silent-drive"):
        d = R.run("silent-drive", 8, ["--silent-drive", "3:2:2.5"], inject=marked("ack", ACK), inject_after=5)
        r, f = R.common("silent-drive", d)
        rows = bus_rows(d)
        # the first SYNC drive 3 left unanswered, from the bus (candump), as an index
        # into the simulator's rows (one per SYNC, in the same order; the rows'
        # rounded times cannot tell whether the SYNC at 2.000 s was answered)
        gone = first_unanswered(d, 0x183, first(rows, lambda x: x[0] >= 1.9) or 0)
        stop = first(rows, lambda x: x[1] in (STOPPING, FAULT), gone or 0)
        ok = gone is not None and stop is not None and stop - gone <= timeout
        check("silent-drive: controlled stop on the bus within %d SYNCs of the first unanswered one" % timeout, ok,
              "after %s cycles" % (stop - gone if gone is not None and stop is not None else "?"))
        flt = first(rows, lambda x: x[1] == FAULT, stop or 0)
        check("silent-drive: then fault", flt is not None)
        R.latched("silent-drive", d, (1,))
        summary_rows.append(("drive 3 silent 0.5 s", 1, 1, "stopping after %s cycles" % (stop - gone if ok else "?")))

    if want("drive-fault"):
        d = R.run("drive-fault", 8, ["--fault-drive", "5:2"], inject=marked("ack", ACK), inject_after=5)
        r, f = R.common("drive-fault", d)
        rows = bus_rows(d)
        at = first(rows, lambda x: x[0] >= 2.0)
        stop = first(rows, lambda x: x[1] in (STOPPING, FAULT), at or 0)
        ok = at is not None and stop is not None and stop - at <= 2
        check("drive-fault: controlled stop within 2 cycles", ok,
              "after %s cycles" % (stop - at if at is not None and stop is not None else "?"))
        R.latched("drive-fault", d, (2,))
        check("drive-fault: the drive was reset by the acknowledge's SYNC fault-reset bit, once",
              r.get("fault_reset_edges") == 1, "%s rising edges" % r.get("fault_reset_edges"))
        summary_rows.append(("drive 5 reports a fault", 1, 1, "stopping after %s cycles" % (stop - at if ok else "?")))

    if want("jump"):
        d = R.run("jump", 6, ["--leader-jump", "2"])
        r, f = R.common("jump", d)
        check("jump: the jump was rejected and counted once", f["rejected_leader_jump"] == r["injected_jump"] == 1,
              "%d counted, %d injected" % (f["rejected_leader_jump"], r["injected_jump"]))
        summary_rows.append(("leader position jumps 1 m", r["injected_jump"], f["rejected_leader_jump"], "rejected"))

    # The follower's fault must come within 2 cycles of the moment the fault is
    # on the bus.  That moment lies between the two /proc/uptime readings around
    # the command that makes it (10 ms resolution): the check takes the later
    # one (when the command has returned, the fault is there) and prints both.
    def reaction(d, name, codes):
        rows = follower_rows(d)
        m = mark(d, name)
        k = first(rows, lambda x: x[2] in codes and x[1] in (STOPPING, FAULT) and m is not None and x[0] >= m[0] - 0.011)
        if k is None or m is None:
            return None, "never (mark %s)" % (m,)
        late = rows[k][0] - m[1]
        return late, "fault %.1f ms after the command started, %.1f ms after it returned (it ran %.1f ms)" % (
            (rows[k][0] - m[0]) * 1e3, late * 1e3, (m[1] - m[0]) * 1e3)

    if want("iface-down"):
        d = R.run("iface-down", 10, [], inject=marked("down", "ip link set vcan0 down") + "; sleep 0.5; ip link set vcan0 up"
                  "; sleep 2; " + marked("ack", ACK))
        r, f = R.common("iface-down", d)
        check("iface-down: the follower saw the interface go down", f["bus_down_events"] >= 1)
        # the first symptom the cycle sees is either ENETDOWN on a send (BusDown, 5)
        # or the drives' feedback missing (DriveTimeout, 1): the frames stop first
        late, txt = reaction(d, "down", (5, 1))
        check("iface-down: stopping or fault within 2 cycles (+10 ms clock resolution)",
              late is not None and late <= 2 * cycle + 0.011, txt)
        R.latched("iface-down", d, (5, 1))
        summary_rows.append(("interface down 0.5 s", 1, f["bus_down_events"], txt))

    if want("error-frames"):
        inj = ("camtrack-can-inject --can vcan0 --type passive; sleep 0.3; " +
               marked("busoff", "camtrack-can-inject --can vcan0 --type busoff") + "; sleep 0.5; "
               "camtrack-can-inject --can vcan0 --type restarted; sleep 2; " + marked("ack", ACK))
        d = R.run("error-frames", 10, [], inject=inj)
        r, f = R.common("error-frames", d)
        check("error-frames: error-passive counted", f["bus_passive_events"] >= 1)
        check("error-frames: bus-off counted", f["bus_off_events"] >= 1)
        late, txt = reaction(d, "busoff", (4,))  # FaultCode::BusOff
        check("error-frames: bus-off makes the follower fault within 2 cycles (+10 ms clock resolution)",
              late is not None and late <= 2 * cycle + 0.011, txt)
        R.latched("error-frames", d, (4,))
        summary_rows.append(("error-passive, bus-off, restart error frames", 3, f["bus_error_events"], txt))

    if want("babbler"):
        # a node babbling random 5-byte payloads on drive 1's feedback id (cangen from
        # can-utils: nobody here wrote it), 40,000 frames 0.1 ms apart plus cangen's own
        # time per frame (about 7.5 s of guest time in all), while tracking: none may be
        # used, every one counted.  The run lasts 20 s so that every frame arrives while
        # the follower runs, which is checked.
        n = 40000
        d = R.run("babbler", 20, [], inject=marked("babble", "cangen vcan0 -I 181 -L 5 -D r -g 0.1 -n %d" % n),
                  inject_after=3)
        r, f = R.common("babbler", d)
        m = mark(d, "babble")
        rows = follower_rows(d)
        check("babbler: cangen sent its frames while the follower ran", m is not None and rows and m[1] < rows[-1][0],
              "cangen %s, the follower's last cycle at %.2f s" % (m, rows[-1][0] if rows else -1))
        refused = (f["rejected_crc"] + f["rejected_out_of_range"] + f["rejected_counter_repeated"] +
                   f["rejected_counter_window"] + f["rejected_feedback_not_current"] +
                   f["rejected_feedback_implausible"])
        check("babbler: every babbled frame refused and counted, none used", refused == n,
              "%d refused of %d (CRC %d, range %d, repeated %d, window %d, not current %d, implausible %d)" % (
                  refused, n, f["rejected_crc"], f["rejected_out_of_range"], f["rejected_counter_repeated"],
                  f["rejected_counter_window"], f["rejected_feedback_not_current"], f["rejected_feedback_implausible"]))
        check("babbler: no fault (tracking throughout, to the operator stop at the end)",
              f["fault_count"] == 0 and r["cycles_fault"] == 0,
              "faults %d, last fault %s, %d fault cycles" % (f["fault_count"], f["last_fault"], r["cycles_fault"]))
        check("babbler: view error within the normal bound", r["max_error_deg"] < 0.5,
              "max %.3f deg" % r["max_error_deg"])
        check("babbler: the kernel dropped none of them", f["rx_overflow"] == 0, "%d dropped" % f["rx_overflow"])
        summary_rows.append(("babbling node: 40,000 random payloads on 0x181 (cangen)", n, refused,
                             "none used, tracking throughout, max %.3f deg" % r["max_error_deg"]))

    with open(os.path.join(a.work, "summary.json"), "w") as fjs:
        json.dump([{"fault": n, "injected": i, "detected": dd, "reaction": x} for n, i, dd, x in summary_rows], fjs, indent=1)
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
