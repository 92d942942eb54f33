#!/usr/bin/python3
"""Worst-case response times of every frame of a drive-bus profile at the
default configuration, against its deadline; and the check that a board
log's frames are the ones analysed.

  can_rta.py analyse [--profile camtrack|cia402] [--send-jitter-s S [S ...]]
                     [--drive-reaction-s S] [--cycle-s 0.004] [--bitrate 1e6]
                     [--min-margin 0.25] [--format markdown|json]
  can_rta.py check-log LOG --profile camtrack|cia402 [--skip-s 1.0]

analyse exits 1 if any frame's margin (D - R) / D is below --min-margin for
any of the send jitters given (the first is the default configuration's:
watchdog.deadline_budget_s, read from firmware/include/camtrack/
follower_config.hpp: the profile's own where the field is 0), check-log exits 1 if the log's frames
differ from the profile's frame set (tests/tools/can_frames.py).

The analysis is that of Davis, Burns, Bril, Lukkien, "Controller Area Network
(CAN) schedulability analysis: refuted, revisited and revised", Real-Time
Systems 35 (2007) 239-272: its revised analysis, in bit times
(tau_bit = 1):

  C_m    = (55 + 10 s_m) tau_bit: an 11-bit-identifier data frame of s_m bytes
           with the worst-case stuffing and the 3-bit interframe space
           (47 + 8 s bits, floor((34 + 8 s - 1) / 4) stuff bits)
  B_m    = max over lp(m) of C_k (a lower-priority frame already on the bus)
  t_m    = B_m + sum over hep(m) of ceil((t_m + J_k) / T_k) C_k   (level-m busy period)
  Q_m    = ceil((t_m + J_m) / T_m)   instances of m in it; every one is checked
           (the fix of the refuted analysis, which checked the first only)
  w_m(q) = B_m + q C_m + sum over hp(m) of ceil((w_m(q) + J_k + tau_bit) / T_k) C_k
  R_m    = max over q < Q_m of J_m + w_m(q) - q T_m + C_m

Two facts of camtrack's schedule go beyond that model (docs/cia402.md,
docs/protocol.md, "Response times"):

* The follower writes one cycle's frames in one order (commands, SYNC, then
  at most one of its status frames / the master's heartbeat) into one FIFO
  (SocketCAN's queue and the controller's transmit buffer), not into a
  priority-ordered set of buffers: SYNC (0x080) outranks every command, and
  only the FIFO keeps it behind them ("commands before the next SYNC" holds
  by that order). A follower frame m therefore waits for the frames ahead of
  it in its cycle (C_prefix) and, at the lowest priority among them and m,
  for the other nodes' frames: hp(m) and lp(m) are taken at that priority,
  and q earlier cycles add q whole bursts instead of q C_m. As an interferer
  a follower frame k enters arbitration at most R_k - C_k after its cycle's
  start: its jitter is that.
* The drives' feedback is released by the SYNC (jitter: the SYNC's response
  time plus the drive's reaction time), so it cannot delay the frames the
  follower queued up to and including that SYNC, provided every feedback
  meets its deadline (the next cycle start: then nothing of it is left when
  the next burst is queued). The tool excludes it there and reports the
  analysis invalid if a feedback misses that deadline.

All times are measured from the start of each frame's period; for the
cycle-bound frames that is the follower's nominal cycle start, where it also
drains the received frames (its receive point, docs/architecture.md).
"""
import argparse
import json
import math
import os
import re
import statistics
import sys

import can_bus_load
import can_frames

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FOLLOWER_CONFIG_HPP = os.path.join(ROOT, "firmware", "include", "camtrack", "follower_config.hpp")


def firmware_default(name, header=FOLLOWER_CONFIG_HPP, text=None):
    """The default of a double of the firmware's configuration ("double
    deadline_budget_s = 0.0;", "inline constexpr double kDeadlineBudgetCia402S =
    0.000545;" in follower_config.hpp): the default configuration is the
    firmware's, not a figure copied here."""
    if text is None:
        with open(header) as fh:
            text = fh.read()
    m = re.findall(r"^\s*(?:inline\s+)?(?:constexpr\s+)?double\s+%s\s*=\s*([0-9.eE+-]+)\s*;" % re.escape(name),
                   text, re.M)
    if len(m) != 1:
        raise ValueError("%s: %d definitions of double %s with a default" % (header, len(m), name))
    return float(m[0])


def deadline_budget_s(profile, text=None):
    """watchdog.deadline_budget_s as the firmware's default configuration has
    it for a profile: the field's default, or where that is 0 the profile's
    (kDeadlineBudgetCamtrackS, kDeadlineBudgetCia402S; camtrack::deadline_budget_s())."""
    v = firmware_default("deadline_budget_s", text=text)
    if v != 0.0:
        return v
    return firmware_default("kDeadlineBudgetCia402S" if profile == "cia402" else "kDeadlineBudgetCamtrackS", text=text)


# watchdog.deadline_budget_s per profile: frames later than this after the cycle start overran
DEADLINE_BUDGET_S = {p: deadline_budget_s(p) for p in can_frames.PROFILES}
# the emulated drives' reaction, SYNC to feedback: at most 337 us (cia402) and
# 270 us (camtrack) in the candump logs of the cia402 board test (no bus time
# on vcan: that is the drives' processing and scheduling alone)
DRIVE_REACTION_S = 0.0004
MIN_MARGIN = 0.25


def frame_bits(dlc):
    """Davis et al. 2007: (55 + 10 s) bit times, the same as can_bus_load's worst case."""
    c = 55 + 10 * dlc
    assert c == can_bus_load.worst_case_bits(dlc)
    return c


def davis(msgs, tau=1, all_instances=True):
    """The revised analysis for priority-queued nodes: msgs are dicts with
    prio (lower = higher priority, distinct), C, T, J (same time unit, integer
    or float). Returns {name: {"R", "B", "t", "Q", "w"}}; all_instances=False
    is the refuted analysis (the first instance only), kept to show the
    difference."""
    out = {}
    for m in msgs:
        hp = [k for k in msgs if k["prio"] < m["prio"]]
        lp = [k for k in msgs if k["prio"] > m["prio"]]
        out[m["name"]] = _instances(m, hp, lp, m["C"], 0, tau, all_instances, [m])
    return out


def _fixed_point(f, x0, limit):
    x = x0
    while True:
        y = f(x)
        if y == x:
            return x
        if y > limit:
            return math.inf
        x = y


def _instances(m, hp, blockers, per_instance, prefix, tau, all_instances, own, blockings=1):
    """Busy period and every instance of m. own: the frames of m's own queue
    that occupy the busy period with it (m itself; for a FIFO, its whole burst
    as one frame); per_instance: what one earlier instance of m adds to its
    queueing (C_m; a FIFO: the whole bursts in between); prefix: what is
    ahead of m in its own cycle (FIFO); blockings: how many times a
    lower-priority frame can take the bus before m (1; a FIFO refilled
    between its frames: once per frame)."""
    limit = 1000 * max(k["T"] for k in hp + own + [m])
    if any(k["J"] == math.inf for k in hp + own + [m]):  # (released after a frame without a bound)
        return {"R": math.inf, "B": None, "t": math.inf, "Q": None, "w": None}
    B = blockings * max((k["C"] for k in blockers), default=0)
    t = _fixed_point(lambda t: B + sum(math.ceil((t + k["J"]) / k["T"]) * k["C"] for k in hp + own),
                     max(m["C"], 1), limit)
    if t == math.inf:
        return {"R": math.inf, "B": B, "t": t, "Q": None, "w": None}
    Q = math.ceil((t + m["J"]) / m["T"]) if all_instances else 1
    best = (-math.inf, None)
    for q in range(Q):
        w = _fixed_point(lambda w: B + prefix + q * per_instance +
                         sum(math.ceil((w + k["J"] + tau) / k["T"]) * k["C"] for k in hp),
                         B + prefix + q * per_instance, limit)
        r = m["J"] + w - q * m["T"] + m["C"]
        if r > best[0]:
            best = (r, w)
    return {"R": best[0], "B": B, "t": t, "Q": Q, "w": best[1]}


def analyse(profile, send_jitter_s=None, drive_reaction_s=DRIVE_REACTION_S, bitrate=1e6,
            cycle_s=can_frames.CYCLE_S, frames=None, refill_gaps=False):
    """Per frame: C, T, J, D, B, busy period, Q, R (bit times) and the margin.
    refill_gaps: the follower's controller has one transmit buffer, refilled
    from the interrupt after each frame, so that the bus can go idle between
    two of its frames and another node's lower-priority frame start there:
    one blocking per frame ahead (otherwise the FIFO sends back to back)."""
    fs = frames if frames is not None else can_frames.frames(profile, cycle_s=cycle_s)
    if send_jitter_s is None:
        send_jitter_s = DEADLINE_BUDGET_S[profile]

    def bt(s):
        return int(round(s * bitrate))

    T_cyc, J_send, react = bt(cycle_s), bt(send_jitter_s), bt(drive_reaction_s)
    ms = []
    for f in fs:
        m = dict(f)
        m.update(prio=f["id"], C=frame_bits(f["dlc"]), T=bt(f["period"]), D=bt(f["deadline"]))
        m["fifo_q"] = f["sender"] == "follower"
        m["J"] = J_send if m["fifo_q"] else (0 if f["after_sync"] else bt(f["jitter"]))
        ms.append(m)
    assert len({m["id"] for m in ms}) == len(ms), "identifiers must be distinct"
    fol = [m for m in ms if m["fifo_q"]]
    sync = [m for m in ms if m["name"] == "SYNC"]
    sync_pos = sync[0]["fifo"] if sync and sync[0]["fifo_q"] else -1
    for m in fol:
        assert m["T"] % T_cyc == 0, "%s: a follower frame repeats in whole cycles" % m["name"]
    tails = [m for m in fol if m["tail"]]
    burst = sum(m["C"] for m in fol if not m["tail"]) + max((m["C"] for m in tails), default=0)
    burst_frame = {"name": "follower burst", "C": burst, "T": T_cyc, "J": J_send}
    # the jitter with which each frame enters arbitration, as an interferer
    j_arb = {m["name"]: m["J"] for m in ms}
    res, converged = {}, False
    for _ in range(100):
        for m in ms:
            if m["after_sync"]:
                m["J"] = (res[sync[0]["name"]]["R"] if res else J_send + sync[0]["C"]) + react
                j_arb[m["name"]] = m["J"]
        res = {}
        for m in ms:
            if m["fifo_q"]:
                prefix = [k for k in fol if not k["tail"] and k["fifo"] < m["fifo"]]
                level = max([k["prio"] for k in prefix] + [m["prio"]])
                pre_sync = m["fifo"] <= sync_pos
                others = [dict(k, J=j_arb[k["name"]]) for k in ms
                          if not k["fifo_q"] and not (pre_sync and k["after_sync"])]
                hp = [k for k in others if k["prio"] < level]
                lp = [k for k in others if k["prio"] > level]
                per = m["T"] // T_cyc
                r = _instances(m, hp, lp, per * burst, sum(k["C"] for k in prefix), 1, True, [burst_frame],
                               1 + len(prefix) if refill_gaps else 1)
            else:
                others = [dict(k, J=j_arb[k["name"]]) for k in ms if k is not m]
                hp = [k for k in others if k["prio"] < m["prio"]]
                lp = [k for k in others if k["prio"] > m["prio"]]
                r = _instances(m, hp, lp, m["C"], 0, 1, True, [m])
            res[m["name"]] = r
        changed = False
        for m in fol:
            j = J_send if res[m["name"]]["R"] == math.inf else max(J_send, res[m["name"]]["R"] - m["C"])
            if j != j_arb[m["name"]] and j < 1000 * T_cyc:
                j_arb[m["name"]], changed = j, True
        if not changed and all(not m["after_sync"] or m["J"] == res[sync[0]["name"]]["R"] + react for m in ms):
            converged = True
            break
    rows = []
    for m in sorted(ms, key=lambda m: m["id"]):
        r = res[m["name"]]
        margin = (m["D"] - r["R"]) / m["D"] if r["R"] != math.inf else -math.inf
        rows.append({"frame": m["name"], "id": "0x%03X" % m["id"], "dlc": m["dlc"], "sender": m["sender"],
                     "C": m["C"], "T": m["T"], "J": m["J"], "D": m["D"], "B": r["B"], "busy_period": r["t"],
                     "instances": r["Q"], "R": r["R"], "margin": margin, "sporadic": m["sporadic"],
                     "after_sync": m["after_sync"], "fifo": m["fifo"]})
    # the feedback's exclusion from the pre-SYNC frames holds only if all of it is back by the next cycle
    valid = converged and all(r["R"] <= T_cyc for r in rows if r["after_sync"])
    return {"profile": profile, "bitrate": bitrate, "cycle_s": cycle_s, "send_jitter_s": send_jitter_s,
            "refill_gaps": refill_gaps,
            "drive_reaction_s": drive_reaction_s, "unit": "bit times (%g us)" % (1e6 / bitrate),
            "frames": rows, "valid": valid, "min_margin": min(r["margin"] for r in rows)}


def max_send_jitter(profile, min_margin=MIN_MARGIN, **kw):
    """The largest send jitter (whole bit times) at which every margin is still at least min_margin."""
    bitrate = kw.get("bitrate", 1e6)

    def ok(j):
        a = analyse(profile, send_jitter_s=j / bitrate, **kw)
        return a["valid"] and a["min_margin"] >= min_margin

    lo, hi = 0, int(round(kw.get("cycle_s", can_frames.CYCLE_S) * bitrate))
    if not ok(lo):
        return None
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid - 1)
    return lo / bitrate


def markdown(analyses, min_margin):
    """One table: a row per frame, R and the margin for every send jitter."""
    a0 = analyses[0]
    us = 1e6 / a0["bitrate"]
    head = "| frame | id | DLC | C | T | J | D |"
    sep = "|---|---|---|---|---|---|---|"
    for a in analyses:
        head += " R at J_send %g ms | margin |" % (a["send_jitter_s"] * 1e3)
        sep += "---|---|"
    lines = [head, sep]
    for i, r in enumerate(a0["frames"]):
        j = "J_send" if r["fifo"] is not None else ("R_SYNC + %g" % (a0["drive_reaction_s"] * 1e6) if r["after_sync"]
                                                   else "%g" % (r["J"] * us))
        line = "| %s%s | %s | %d | %g | %g | %s | %g |" % (r["frame"], " (sporadic)" if r["sporadic"] else "", r["id"],
                                                       r["dlc"], r["C"] * us, r["T"] * us, j, r["D"] * us)
        for a in analyses:
            x = a["frames"][i]
            bad = x["margin"] < min_margin
            line += " %s | %s |" % ("%g" % (x["R"] * us) if x["R"] != math.inf else "unbounded",
                                    ("**%.1f %%**" if bad else "%.1f %%") % (100 * x["margin"]))
        lines.append(line)
    return "\n".join(lines)


LOG_LINE = re.compile(r"^\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#([0-9A-Fa-f]*)\s*$")


def check_log(log, profile, skip_s=1.0, period_tolerance=0.1, frames=None):
    """The (id, DLC, period) of every frame in the log, from skip_s after the
    first SYNC to the last SYNC (the running phase: bring-up and the drives'
    reaction to the follower's exit are not), against the profile's frame set.
    A periodic frame must be there with its DLC and its median interval within
    period_tolerance of its period; a sporadic one may be absent; nothing else
    may be there."""
    fs = frames if frames is not None else can_frames.frames(profile)
    seen = {}
    sync_id = [f["id"] for f in fs if f["name"] == "SYNC"][0]
    rows = []
    with open(log) as fh:
        for line in fh:
            m = LOG_LINE.match(line)
            if m:
                rows.append((float(m.group(1)), int(m.group(2), 16), len(m.group(3)) // 2))
    syncs = [t for t, i, _ in rows if i == sync_id]
    if len(syncs) < 2:
        return {"log": log, "profile": profile, "ok": False, "problems": ["fewer than two SYNCs in the log"]}
    t0, t1 = syncs[0] + skip_s, syncs[-1]
    for t, i, n in rows:
        if t0 <= t <= t1:
            seen.setdefault((i, n), []).append(t)
    problems, report = [], []
    want = {(f["id"], f["dlc"]): f for f in fs}
    for key, ts in sorted(seen.items()):
        gaps = [b - a for a, b in zip(ts, ts[1:])]
        med = statistics.median(gaps) if gaps else None
        f = want.get(key)
        report.append({"id": "0x%03X" % key[0], "dlc": key[1], "frames": len(ts), "median_interval_s": med,
                       "min_interval_s": min(gaps) if gaps else None, "frame": f["name"] if f else None})
        if f is None:
            problems.append("0x%03X DLC %d: not in the %s frame set" % (key[0], key[1], profile))
        elif not f["sporadic"] and (med is None or abs(med - f["period"]) > period_tolerance * f["period"]):
            problems.append("%s 0x%03X: median interval %s s, the frame set says %g s" %
                            (f["name"], key[0], "-" if med is None else "%.6f" % med, f["period"]))
        elif f["sporadic"] and gaps and min(gaps) < (1 - period_tolerance) * f["period"]:
            problems.append("%s 0x%03X: %.6f s between two, the frame set assumes at least %g s" %
                            (f["name"], key[0], min(gaps), f["period"]))
    for key, f in sorted(want.items()):
        if key not in seen and not f["sporadic"]:
            problems.append("%s 0x%03X DLC %d: not in the log" % (f["name"], key[0], key[1]))
    return {"log": log, "profile": profile, "window_s": [round(t0 - rows[0][0], 6), round(t1 - rows[0][0], 6)],
            "frames": report, "problems": problems, "ok": not problems}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="mode", required=True)
    a = sub.add_parser("analyse")
    a.add_argument("--profile", choices=sorted(can_frames.PROFILES), default="cia402")
    a.add_argument("--send-jitter-s", type=float, nargs="+", default=None,
                   help="latest send of the follower's frames after the cycle start (default: the profile's "
                        "deadline budget at the firmware's default configuration)")
    a.add_argument("--drive-reaction-s", type=float, default=DRIVE_REACTION_S)
    a.add_argument("--cycle-s", type=float, default=can_frames.CYCLE_S)
    a.add_argument("--bitrate", type=float, default=1e6)
    a.add_argument("--min-margin", type=float, default=MIN_MARGIN)
    a.add_argument("--refill-gaps", action="store_true",
                   help="the follower's controller refills one transmit buffer per frame: one blocking per frame")
    a.add_argument("--format", choices=("markdown", "json"), default="markdown")
    c = sub.add_parser("check-log")
    c.add_argument("log")
    c.add_argument("--profile", choices=sorted(can_frames.PROFILES), required=True)
    c.add_argument("--skip-s", type=float, default=1.0, help="leave out this long after the first SYNC (bring-up)")
    o = p.parse_args(argv)
    if o.mode == "check-log":
        r = check_log(o.log, o.profile, o.skip_s)
        json.dump(r, sys.stdout, indent=1)
        print()
        for x in r["problems"]:
            print("can_rta check-log: %s" % x, file=sys.stderr)
        return 0 if r["ok"] else 1
    kw = dict(drive_reaction_s=o.drive_reaction_s, bitrate=o.bitrate, cycle_s=o.cycle_s, refill_gaps=o.refill_gaps)
    runs = [analyse(o.profile, send_jitter_s=j, **kw) for j in (o.send_jitter_s or [DEADLINE_BUDGET_S[o.profile]])]
    jmax = max_send_jitter(o.profile, o.min_margin, **kw)
    bad = [(r, x) for r in runs for x in r["frames"] if x["margin"] < o.min_margin] + [(r, None) for r in runs
                                                                                      if not r["valid"]]
    if o.format == "json":
        def finite(v):  # (no Infinity in JSON: unbounded is null)
            if isinstance(v, dict):
                return {k: finite(x) for k, x in v.items()}
            if isinstance(v, list):
                return [finite(x) for x in v]
            return None if isinstance(v, float) and math.isinf(v) else v

        json.dump(finite({"analyses": runs, "send_jitter_max_s": jmax}), sys.stdout, indent=1, allow_nan=False)
        print()
    else:
        print(markdown(runs, o.min_margin))
        print()
        print("Largest send jitter with every margin >= %g %%: %s" %
              (100 * o.min_margin, "none" if jmax is None else "%g ms" % (jmax * 1e3)))
    for r, x in bad:
        if x is None:
            print("can_rta: J_send %g s: a feedback frame misses the next cycle start, the analysis does not hold"
                  % r["send_jitter_s"], file=sys.stderr)
        else:
            print("can_rta: J_send %g s: %s %s margin %.1f %% < %g %%" %
                  (r["send_jitter_s"], x["frame"], x["id"], 100 * x["margin"], 100 * o.min_margin), file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
