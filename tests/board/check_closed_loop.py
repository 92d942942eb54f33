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
sys.path.insert(0, HERE)
import board_config  # noqa: E402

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


def decoder_clean(run_dir, label):
    """The independent decoder with --fail-on-errors: every frame of the run passes
    its DBC checks and every alive counter advances by exactly 1 per frame of its id."""
    log = os.path.join(run_dir, "candump.log")
    out = subprocess.run([sys.executable, DECODER, "--fail-on-errors", log], capture_output=True, text=True)
    detail = "exit %d" % out.returncode
    try:
        s = json.loads(out.stdout)
        bad = {m: {k: v for k, v in st.items() if k in ("wrong_length", "crc_failures", "out_of_range",
                                                          "counter_repeated", "counter_gaps") and v}
               for m, st in s["messages"].items()}
        bad = {m: v for m, v in bad.items() if v}
        detail += ", %d frames; problems: %s" % (s["frames"], bad or "none")
    except ValueError:
        detail += ": " + out.stderr.strip()
    check("%s: the independent decoder passes the whole log with --fail-on-errors" % label, out.returncode == 0,
          detail)


def report_follower(run_dir, label):
    f = load(os.path.join(run_dir, "follower.json"))
    print("INFO %s follower: %d cycles, %d deadline overruns, %d missed periods, step max %.1f us, "
          "receive-to-send max %.1f us, wake-up latency max %.1f us (p99.9 <= %.0f us)" % (
              label, f["cycles"], f["deadline_overruns"], f["missed_periods"], f["step_ns_max"] / 1e3,
              f["cycle_ns_max"] / 1e3, f["wake_late_ns_max"] / 1e3, f["wake_late_ns_p999"] / 1e3))
    return f


def independent(run_dir, label, config=None):
    """The invariants a second time, from the independent decoder's decoded increments."""
    try:
        inv = board_config.independent_invariants(run_dir, config)
    except (OSError, ValueError) as e:
        check("%s: the independent decoder computes the motion invariants" % label, False, str(e))
        return
    check("%s: no motion invariant violated, computed by the independent decoder" % label,
          inv["violations"] == 0 and inv["cycles_checked"] > 0 and inv["position_checked"],
          "%d violations over %d enabled cycles (max |dq|/(v_max T) %.3f, max |ddq|/(a_max T^2) %.3f, "
          "max |dddq|/(j_max T^3) %.3f)%s" % (
              inv["violations"], inv["cycles_checked"], inv["max_speed_ratio"], inv["max_accel_ratio"],
              inv["max_jerk_ratio"],
              "; " + "; ".join(inv["first_violations"]) if inv["first_violations"] else ""))


def common(run_dir, name, label, config=None):
    r = load(os.path.join(run_dir, name + ".json"))
    check("%s: no motion invariant violated on the bus" % label, r["invariant_violations"] == 0,
          "%d violations" % r["invariant_violations"])
    independent(run_dir, label, config)
    check("%s: no command refused by a drive" % label, r["commands_refused"] == 0, "%d refused" % r["commands_refused"])
    check("%s: the follower tracked" % label, r["cycles_tracking"] > 100, "%d tracking cycles" % r["cycles_tracking"])
    return r


def cmd_tracking(a):
    paper = common(a.noff, "tracking", "tracking without feedforward", a.config)
    ff = common(a.ff, "tracking", "tracking with feedforward", a.config)
    fp = report_follower(a.noff, "no-feedforward")
    ff_f = report_follower(a.ff, "feedforward")
    check("tracking without feedforward within 1 deg", paper["max_error_deg"] < 1.0,
          "max %.4f deg" % paper["max_error_deg"])
    check("feedforward at least 5 times smaller", ff["max_error_deg"] * 5 <= paper["max_error_deg"],
          "max %.4f vs %.4f deg (ratio %.1f)" % (ff["max_error_deg"], paper["max_error_deg"],
                                                 paper["max_error_deg"] / max(ff["max_error_deg"], 1e-12)))
    for run, label in ((a.noff, "no-feedforward"), (a.ff, "feedforward")):
        decoder_clean(run, label)
        s = bus_log(run)
        if s is None:
            continue
        msgs = s["messages"] if "messages" in s else s
        def rate(m):
            return msgs.get(m, {}).get("rate_hz", 0.0)
        def count(m, k):
            return msgs.get(m, {}).get(k, 0)
        cfg = board_config.load(a.config)
        cyc = 1.0 / cfg[("control", "cycle_s")]
        lead = 1.0 / cfg[("simulator", "leader_period_s")]
        status = cyc / cfg[("can", "status_period_cycles")]
        for m, hz in (("SYNC", cyc), ("CMD_A", cyc), ("CMD_B", cyc), ("DRIVE_FB_1", cyc), ("DRIVE_FB_6", cyc),
                      ("LEADER_A", lead), ("LEADER_B", lead), ("CTRL_STATUS", status), ("CTRL_DIAG", status)):
            check("%s: candump sees %s at %g Hz" % (label, m, hz), abs(rate(m) - hz) < 0.1 * hz,
                  "%.1f Hz, %d frames" % (rate(m), count(m, "count")))
        bad = sum(count(m, "crc_failures") + count(m, "wrong_length") + count(m, "out_of_range") for m in msgs)
        check("%s: every recorded frame passes the DBC decoder's checks" % label, bad == 0, "%d bad" % bad)


def cmd_approach(a):
    r = common(a.dir, "approach", "approach")
    report_follower(a.dir, "approach")
    decoder_clean(a.dir, "approach")
    check("approach starts at least 170 deg off", r["max_error_deg"] >= 170.0, "max %.2f deg" % r["max_error_deg"])
    check("approach ends below 0.5 deg", r["final_error_deg"] < 0.5, "final %.4f deg" % r["final_error_deg"])


CRC_POLY = 0x1D


def crc8(data):
    """CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF), written here from the catalogue definition."""
    c = 0xFF
    for b in data:
        c ^= b
        for _ in range(8):
            c = ((c << 1) ^ CRC_POLY) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c ^ 0xFF


def frame_hex(can_id, payload):
    """A frame whose byte 0 is the protocol's CRC over the data id and payload."""
    crc = crc8([can_id & 0xFF, can_id >> 8] + list(payload))
    return "%03X#%s" % (can_id, "".join("%02X" % b for b in [crc] + list(payload)))


def cmd_inject_commands(a):
    assert crc8(b"123456789") == 0x4B
    cmds = []
    # DRIVE_FB_1 (DLC 5) with the CRC of its payload plus one: a CRC mismatch
    good = frame_hex(0x181, [0x15, 0x00, 0x00, 0x00])
    bad_crc = int(good[4:6], 16) ^ 0x01
    bad = "181#%02X%s" % (bad_crc, good[6:])
    cmds += ["cansend vcan0 %s" % bad] * 5
    cmds += ["cansend vcan0 %s" % frame_hex(0x187, [0x10, 0, 0, 0])] * 3   # unknown id in the 0x180 window
    cmds += ["cansend vcan0 %s" % frame_hex(0x182, [0x10, 0, 0])] * 2      # DRIVE_FB_2 with 4 bytes
    print("; ".join(c + "; sleep 0.05" for c in cmds))


def cmd_inject(a):
    f = load(os.path.join(a.dir, "follower.json"))
    check("every bad-CRC frame counted", f["rejected_crc"] == a.crc, "%d counted, %d injected" % (f["rejected_crc"], a.crc))
    check("every unknown-id frame counted", f["rejected_unknown_id"] == a.unknown,
          "%d counted, %d injected" % (f["rejected_unknown_id"], a.unknown))
    check("every wrong-length frame counted", f["rejected_wrong_length"] == a.length,
          "%d counted, %d injected" % (f["rejected_wrong_length"], a.length))
    s = bus_log(a.dir)
    if s is not None:
        msgs = s["messages"]
        crc = msgs.get("DRIVE_FB_1", {}).get("crc_failures", 0)
        wl = msgs.get("DRIVE_FB_2", {}).get("wrong_length", 0)
        unk = sum(v for k, v in s.get("unknown_ids", {}).items())
        check("the independent decoder sees the same bad frames on the bus",
              (crc, unk, wl) == (a.crc, a.unknown, a.length), "crc %d, unknown %d, length %d" % (crc, unk, wl))
    r = load(os.path.join(a.dir, "tracking.json"))
    check("injection: no motion invariant violated", r["invariant_violations"] == 0)


def cmd_jitter(a):
    txt = open(os.path.join(a.dir, "cyclictest.txt")).read()
    vals = {}
    for line in txt.splitlines():
        for k in ("Min", "Avg", "Max"):
            if line.startswith("# %s Latencies:" % k):
                vals[k] = int(line.split(":")[1].split()[0])
    check("cyclictest ran and reported latencies", len(vals) == 3, str(vals))
    f = report_follower(a.dir, "jitter")
    hist = f.get("wake_late_hist", [])
    edges = f.get("histogram_bin_lower_ns", [])
    n = sum(hist)
    med = None
    c = 0
    for i, k in enumerate(hist):
        c += k
        if c >= n / 2:
            med = edges[i + 1] / 1e3 if i + 1 < len(edges) else None
            break
    row = {"cyclictest_min_us": vals.get("Min"), "cyclictest_avg_us": vals.get("Avg"), "cyclictest_max_us": vals.get("Max"),
           "follower_wake_late_p50_us_upper": med, "follower_wake_late_max_us": f["wake_late_ns_max"] / 1e3,
           "follower_cycle_max_us": f["cycle_ns_max"] / 1e3, "follower_step_max_us": f["step_ns_max"] / 1e3,
           "follower_overruns": f["deadline_overruns"], "follower_cycles": f["cycles"]}
    with open(os.path.join(a.dir, "jitter.json"), "w") as fo:
        json.dump(row, fo, indent=1)
    print("INFO " + json.dumps(row))
    check("the follower measured its own cycle jitter", f["cycles"] > 100 and n == f["cycles"])


def cmd_runs(a):
    """The follower ran from the given configuration: its cycle, start-up into
    tracking, motion within the limits on the bus, and no fault."""
    cfg = board_config.load(a.config)
    cyc = cfg[("control", "cycle_s")]
    r = load(os.path.join(a.dir, a.name + ".json"))
    check("%s: no motion invariant violated on the bus" % a.name, r["invariant_violations"] == 0,
          "%d violations" % r["invariant_violations"])
    check("%s: no command refused by a drive" % a.name, r["commands_refused"] == 0, "%d refused" % r["commands_refused"])
    independent(a.dir, a.name, a.config)
    f = report_follower(a.dir, a.name)
    check("%s: the follower used the configured cycle" % a.name,
          abs(f["duration_s"] / max(f["cycles"] + f["missed_periods"], 1) - cyc) < 0.05 * cyc,
          "%d cycles (+%d missed periods) in %.2f s" % (f["cycles"], f["missed_periods"], f["duration_s"]))
    rows = []
    with open(os.path.join(a.dir, "follower-cycles.csv")) as fc:
        import csv as _csv
        for x in _csv.DictReader(fc):
            if not x["cycle"].startswith("#"):
                rows.append((int(x["state"]), int(x["fault"])))
    check("%s: the follower went from start-up to tracking" % a.name, any(st == 1 for st, _ in rows),
          "%d tracking cycles" % sum(1 for st, _ in rows if st == 1))
    faults = {}
    for i, (st, code) in enumerate(rows):
        if st == 4 and (i == 0 or rows[i - 1][0] != 4):
            faults[code] = faults.get(code, 0) + 1
    check("%s: no fault" % a.name, not faults, "faults by code: %s" % (faults or "none"))
    # from the first tracking cycle to the operator stop at the end (stopping
    # with code 8), every cycle tracking
    t0 = next((i for i, (st, _) in enumerate(rows) if st == 1), len(rows))
    t1 = next((i for i in range(t0, len(rows)) if rows[i] == (3, 8)), len(rows))
    other = sum(1 for st, _ in rows[t0:t1] if st != 1)
    check("%s: tracking from start-up to the stop at the end" % a.name, t0 < t1 and other == 0,
          "cycles %d to %d: %d not tracking" % (t0, t1, other))


def cmd_urdf(a):
    """An arm other than the KR16-2 from a URDF, on the board: both programs loaded it (their notes
    name its continuous joints), the loop tracked with the URDF's ranges held (checked a second time
    by the independent decoder with that URDF), and the arm moved inside its own ranges, which
    differ from the KR16-2's."""
    a.name = "tracking"
    cmd_runs(a)
    for prog, log in (("camtrack-follower", "follower.log"), ("camtrack-bus-sim", "bus-sim.log")):
        text = open(os.path.join(a.dir, log)).read()
        notes = [l for l in text.splitlines() if l.startswith(prog + ": note: ") and "(continuous)" in l]
        check("%s on the board loaded the URDF (a note for each of its 4 continuous joints)" % prog,
              len(notes) == 4 and all(".urdf: joint " in l for l in notes),
              "%d notes%s" % (len(notes), (": " + notes[0]) if notes else ""))
    r = load(os.path.join(a.dir, "tracking.json"))
    check("tracking within 1 deg on the URDF arm", r["max_error_deg"] < 1.0,
          "max %.4f deg, final %.4f deg, %d tracking cycles" % (r["max_error_deg"], r["final_error_deg"],
                                                               r["cycles_tracking"]))
    import csv as _csv
    q = []
    with open(os.path.join(a.dir, "follower-cycles.csv")) as fc:
        for x in _csv.DictReader(fc):
            if not x["cycle"].startswith("#") and int(x["state"]) == 1:
                q.append([float(x["q_fb%d" % (i + 1)]) for i in range(6)])
    first = q[0] if q else [0.0] * 6
    travel = max((max(abs(v - f) for v, f in zip(row, first)) for row in q), default=0.0)
    j2 = [row[1] for row in q]
    check("the arm moved while tracking", travel > 0.05, "largest joint travel %.3f rad" % travel)
    # the Kinova's joint 2 range is [0.820, 5.463] rad, the KR16-2's A2 [-2.705, 0.611]: positions
    # there are only possible on the URDF's model
    check("joint 2 stayed inside the URDF's range, which lies outside the KR16-2's",
          bool(j2) and min(j2) > 0.8203 and max(j2) < 5.4629 and min(j2) > 0.611,
          "joint 2 in [%.3f, %.3f] rad" % (min(j2, default=0), max(j2, default=0)))
    f = load(os.path.join(a.dir, "follower.json"))
    inv = board_config.independent_invariants(a.dir, a.config)
    URDF_FIGURES.update({
        "robot": "Kinova j2s6s200 (tests/data/kinova_j2s6s200.urdf, 4 continuous joints)",
        "scenario": "tracking, 20 s, --start 0,2.6,1.9,pi,2.4,0",
        "max_error_deg": r["max_error_deg"], "rms_error_deg": r["rms_error_deg"],
        "final_error_deg": r["final_error_deg"], "cycles_tracking": r["cycles_tracking"],
        "invariant_violations_bus": r["invariant_violations"],
        "invariant_violations_independent": inv["violations"], "cycles_checked_independent": inv["cycles_checked"],
        "max_speed_ratio_independent": inv["max_speed_ratio"], "largest_joint_travel_rad": round(travel, 4),
        "joint2_min_rad": round(min(j2, default=0), 4), "joint2_max_rad": round(max(j2, default=0), 4),
        "deadline_overruns": f["deadline_overruns"], "cycles": f["cycles"]})


URDF_FIGURES = {}  # the urdf class's figures, written to the work folder's summary.json


def sync_to_feedback(run_dir, sync_id=0x080, fb_ids=tuple(range(0x181, 0x187))):
    """Per SYNC of the candump log: seconds from the SYNC to the last of the six
    DRIVE_FB frames carrying its alive counter.  Returns (latencies as
    (sync time, latency) pairs, SYNCs not answered by all six drives)."""
    out, unanswered = [], 0
    pending = None  # (t_sync, counter, {id: t})
    fb = set(fb_ids)
    with open(os.path.join(run_dir, "candump.log")) as f:
        for line in f:
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            t = float(parts[0].strip("()"))
            ident, data = parts[2].split("#", 1)
            can_id = int(ident, 16)
            if can_id != sync_id and can_id not in fb:
                continue
            if len(data) < 4:
                continue
            counter = int(data[2:4], 16) & 0x0F
            if can_id == sync_id:
                if pending is not None:
                    if len(pending[2]) == len(fb):
                        out.append((pending[0], max(pending[2].values()) - pending[0]))
                    else:
                        unanswered += 1
                pending = (t, counter, {})
            elif pending is not None and counter == pending[1] and can_id not in pending[2]:
                pending[2][can_id] = t
    if pending is not None and len(pending[2]) == len(fb):
        out.append((pending[0], max(pending[2].values()) - pending[0]))
    return out, unanswered


def _quantile(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def cmd_endurance(a):
    """A long tracking run: the drives answered every SYNC in time from the first
    minute to the last (no growth of their reply latency), the follower tracked
    throughout with no drive timeout and no fault."""
    cfg = board_config.load(a.config)
    T = cfg[("control", "cycle_s")]
    r = common(a.dir, "endurance", "endurance", a.config)
    f = report_follower(a.dir, "endurance")
    # the budget the follower ran with (watchdog.deadline_budget_s, or its profile's default where that is 0)
    budget = f["deadline_budget_ns"] * 1e-9
    check("endurance: the follower ran the whole %d s" % a.seconds, f["duration_s"] >= 0.99 * a.seconds,
          "%.1f s, %d cycles" % (f["duration_s"], f["cycles"]))
    check("endurance: no fault, no drive timeout", f["fault_count"] == 0 and f["drive_timeout_cycles"] == 0
          and f["last_fault"] == "none", "faults %d (last %s), drive timeout cycles %d" % (
              f["fault_count"], f["last_fault"], f["drive_timeout_cycles"]))
    check("endurance: the drives' SYNC watchdog never tripped", r["drive_watchdog_stops"] == 0,
          "%d stops" % r["drive_watchdog_stops"])
    check("endurance: the follower tracked for the whole run after start-up",
          r["cycles_tracking"] >= 0.98 * a.seconds / T and r["cycles_holding"] == 0 and r["cycles_fault"] == 0,
          "%d tracking, %d holding, %d fault cycles" % (r["cycles_tracking"], r["cycles_holding"], r["cycles_fault"]))
    lat, unanswered = sync_to_feedback(a.dir)
    check("endurance: every SYNC answered by all six drives", unanswered == 0 and len(lat) >= 0.99 * a.seconds / T,
          "%d SYNCs answered, %d not" % (len(lat), unanswered))
    if lat:
        t0 = lat[0][0]
        minutes = {}
        for t, l in lat:
            minutes.setdefault(int((t - t0) // 60), []).append(l)
        for m in sorted(minutes):
            v = minutes[m]
            print("INFO endurance minute %d: %d SYNCs, SYNC-to-feedback median %.0f us, p99.9 %.0f us, max %.0f us" % (
                m, len(v), _quantile(v, 0.5) * 1e6, _quantile(v, 0.999) * 1e6, max(v) * 1e6))
        all_l = [l for _, l in lat]
        worst = max(all_l)
        check("endurance: SYNC-to-feedback latency within the deadline budget all run", worst < budget,
              "max %.0f us, median %.0f us (budget %.0f us)" % (worst * 1e6, _quantile(all_l, 0.5) * 1e6, budget * 1e6))
        summary = {
            "seconds": a.seconds, "cycles": f["cycles"], "syncs_answered": len(lat), "syncs_unanswered": unanswered,
            "fault_count": f["fault_count"], "drive_timeout_cycles": f["drive_timeout_cycles"],
            "drive_watchdog_stops": r["drive_watchdog_stops"], "deadline_overruns": f["deadline_overruns"],
            "max_error_deg": r["max_error_deg"], "invariant_violations": r["invariant_violations"],
            "sync_to_feedback_us": {"median": round(_quantile(all_l, 0.5) * 1e6, 1), "max": round(worst * 1e6, 1)},
            "per_minute_us": [{"minute": m, "syncs": len(minutes[m]), "median": round(_quantile(minutes[m], 0.5) * 1e6, 1),
                               "p999": round(_quantile(minutes[m], 0.999) * 1e6, 1),
                               "max": round(max(minutes[m]) * 1e6, 1)} for m in sorted(minutes)],
        }
        with open(os.path.join(a.dir, "endurance-summary.json"), "w") as out:
            json.dump(summary, out, indent=1)
        # the first and the last whole minute (a run's last minute may hold a few SYNCs only)
        full = [m for m in sorted(minutes) if len(minutes[m]) >= 0.9 * 60.0 / T] or sorted(minutes)
        first, last = minutes[full[0]], minutes[full[-1]]
        # growth (the old recorder doubled the latency at each doubling of its
        # storage) shows in the typical answer: the medians of the first and the
        # last whole minute (a minute's p99.9 varies by 2x between minutes here,
        # 153 to 382 us in the 600 s run, without a trend)
        check("endurance: the latency does not grow (last whole minute's median <= first's x 1.5 + 20 us)",
              _quantile(last, 0.5) <= 1.5 * _quantile(first, 0.5) + 20e-6,
              "first %.0f us, last %.0f us (p99.9 %.0f and %.0f us)" % (
                  _quantile(first, 0.5) * 1e6, _quantile(last, 0.5) * 1e6, _quantile(first, 0.999) * 1e6,
                  _quantile(last, 0.999) * 1e6))
    decoder_clean(a.dir, "endurance")


def _leader_defs():
    sys.path.insert(0, os.path.dirname(DECODER))
    import candump_decode  # noqa: E402
    msgs = candump_decode.parse_dbc(candump_decode.DEFAULT_DBC)
    return {m.name: m for m in msgs.values() if m.name in ("LEADER_A", "LEADER_B")}


def _candump_lines(path):
    """(timestamp, iface, id, data bytes, line) of every data frame line of a candump -L log."""
    out = []
    for line in open(path):
        w = line.split()
        if len(w) != 3 or "#" not in w[2]:
            continue
        ident, data = w[2].split("#", 1)
        if data.startswith("R") or len(ident) != 3:
            continue
        out.append((float(w[0].strip("()")), w[1], int(ident, 16), bytes.fromhex(data), line))
    return out


def cmd_replay_extract(a):
    """Keep the leader's frames of a recorded bus log (candump -L), for canplayer."""
    defs = _leader_defs()
    ids = {m.id for m in defs.values()}
    lines = [x for x in _candump_lines(a.log) if x[2] in ids]
    with open(a.out, "w") as f:
        f.writelines(x[4] for x in lines)
    check("the recorded log holds leader frames", len(lines) > 500, "%d LEADER_A/B frames" % len(lines))


def cmd_replay(a):
    """The follower, its leader replayed by canplayer, followed that leader."""
    defs = _leader_defs()
    da, db = defs["LEADER_A"], defs["LEADER_B"]
    rec = _candump_lines(a.log)
    # the replayed positions, from the log alone (LEADER_A x, y + LEADER_B z of one alive counter)
    pts, pend = [], {}
    for _, _, ident, data, _ in rec:
        if ident == da.id:
            pend[da.signal("AliveCounter").raw(data)] = (da.signal("LeaderX").physical(da.signal("LeaderX").raw(data)),
                                                        da.signal("LeaderY").physical(da.signal("LeaderY").raw(data)))
        elif ident == db.id:
            c = db.signal("AliveCounter").raw(data)
            if c in pend:
                x, y = pend.pop(c)
                pts.append((x, y, db.signal("LeaderZ").physical(db.signal("LeaderZ").raw(data))))
    f = report_follower(a.dir, "replay")
    seen = bus_log(a.dir)
    if seen is not None:
        m = seen["messages"]
        on_bus = m.get("LEADER_A", {}).get("count", 0) + m.get("LEADER_B", {}).get("count", 0)
        check("canplayer put the recorded leader frames on the bus", on_bus >= 0.8 * len(rec),
              "%d of %d frames seen by candump during the run" % (on_bus, len(rec)))
    bad = f["rejected_crc"] + f["rejected_counter_repeated"] + f["rejected_leader_jump"] + f["rejected_wrong_length"]
    check("the follower accepted the replayed frames (no CRC, counter, length or jump rejection)", bad == 0,
          "%d rejected" % bad)
    r = load(os.path.join(a.dir, "tracking.json"))
    check("replay: no motion invariant violated on the bus", r["invariant_violations"] == 0,
          "%d violations" % r["invariant_violations"])
    check("replay: no command refused by a drive", r["commands_refused"] == 0)
    rows = []
    with open(os.path.join(a.dir, "follower-cycles.csv")) as fc:
        import csv as _csv
        for x in _csv.DictReader(fc):
            if not x["cycle"].startswith("#") and int(x["state"]) == 1:
                rows.append((float(x["p_x"]), float(x["p_y"]), float(x["p_z"])))
    check("replay: the follower tracked the replayed leader", len(rows) > 0.8 * f["cycles"],
          "%d of %d cycles tracking" % (len(rows), f["cycles"]))
    # every leader position the follower tracked lies on the replayed path
    # (within what it moves in 3 samples: the follower predicts ahead)
    worst = 0.0
    for p in rows:
        d = min(((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2) ** 0.5 for q in pts)
        worst = max(worst, d)
    check("replay: the follower's leader positions lie on the replayed path", rows and worst < 0.01,
          "worst distance %.4f m over %d cycles, %d replayed samples" % (worst, len(rows), len(pts)))


def main():
    p = argparse.ArgumentParser(description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("inject-commands")
    jt = sub.add_parser("jitter")
    jt.add_argument("--dir", required=True)
    ij = sub.add_parser("inject")
    ij.add_argument("--dir", required=True)
    ij.add_argument("--crc", type=int, required=True)
    ij.add_argument("--unknown", type=int, required=True)
    ij.add_argument("--length", type=int, required=True)
    t = sub.add_parser("tracking")
    t.add_argument("--noff", required=True)
    t.add_argument("--ff", required=True)
    t.add_argument("--config", help="the camtrack YAML file the runs used (expected frame rates)")
    rn = sub.add_parser("runs")
    rn.add_argument("--dir", required=True)
    rn.add_argument("--name", required=True)
    rn.add_argument("--config")
    rx = sub.add_parser("replay-extract")
    rx.add_argument("--log", required=True)
    rx.add_argument("--out", required=True)
    rp = sub.add_parser("replay")
    rp.add_argument("--dir", required=True)
    rp.add_argument("--log", required=True)
    en = sub.add_parser("endurance")
    en.add_argument("--dir", required=True)
    en.add_argument("--seconds", type=int, required=True)
    en.add_argument("--config")
    ur = sub.add_parser("urdf")
    ur.add_argument("--dir", required=True)
    ur.add_argument("--config", required=True)
    ap = sub.add_parser("approach")
    ap.add_argument("--dir", required=True)
    a = p.parse_args()
    if a.cmd == "inject-commands":
        cmd_inject_commands(a)
        return 0
    try:
        {"tracking": cmd_tracking, "approach": cmd_approach, "inject": cmd_inject, "jitter": cmd_jitter,
         "replay-extract": cmd_replay_extract, "replay": cmd_replay, "runs": cmd_runs,
         "endurance": cmd_endurance, "urdf": cmd_urdf}[a.cmd](a)
    except (OSError, KeyError, ValueError) as e:
        check("results readable", False, repr(e))
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    if a.cmd == "urdf":
        # docs/results/board/urdf.json archives one
        with open(os.path.join(os.path.dirname(os.path.abspath(a.dir)), "summary.json"), "w") as out:
            json.dump({"checks": "%d passed, %d failed" % (len(results) - failed, failed),
                       "figures": URDF_FIGURES}, out, indent=1)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
