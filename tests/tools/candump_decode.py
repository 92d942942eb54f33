#!/usr/bin/python3
"""Decode a `candump -L` log of the camtrack drive bus against docs/camtrack.dbc.

Independent of the firmware: the frame layout comes from the DBC alone (a small
parser of its BO_ and SG_ lines).  For every frame of a known id the tool checks
the length (the DBC's DLC), the CRC, the value ranges and the alive counter, the
way protocol v2 (docs/protocol.md) prescribes:

  * CRC: the signal named CRC holds CRC-8/SAE-J1850 (poly 0x1D, init 0xFF,
    xorout 0xFF, not reflected) over the id as two bytes (id & 0xFF, id >> 8)
    followed by every payload byte except the CRC's own byte.
  * Range: every active signal within its DBC [min|max] (unless min = max = 0),
    signals named Reserved* equal to 0, a multiplexor value with signals defined.
  * Alive counter (signal AliveCounter), per id, over frames that passed the
    checks above: equal to the last one = repeated (rejected); any other jump
    than +1 mod 16 = a gap (the frame is accepted; the missing frames are
    counted); the first frame is accepted.

With --invariants (and --urdf, --cycle-s, --limit-margin) the motion invariants
are computed a second time, from the decoded Increment_J1..J6 signals alone (the
board tests' first computation is camtrack-bus-sim's, with the firmware's own
codec): for every SYNC whose CMD_A and CMD_B (same alive counter, sent before
it) both enable the drives, every joint's increment d satisfies
  |d| <= v_max T,   |d - d_prev| <= a_max T^2   (d_prev: the previous cycle's
                    increment; 0 after a disabled cycle or a SYNC gap above
                    1.5 T + 0.5 ms, when the drives stopped on their watchdog;
                    not checked after a gap within 0.5 ms of 1.5 T, where the
                    log's timestamps cannot tell, or a cycle without command),
  |d - d_prev - (d_prev - d_prev2)| <= j_max T^3   (reset with d_prev: from
                    rest, d_prev - d_prev2 = 0, where d_prev is 0; not checked
                    for the next two cycles where d_prev is not checked; j_max =
                    jerk-factor x a_max, default 50 as camtrack's default, at
                    least 5 x 2e-6 rad / T^3 per joint),
  q + d within [q_min + margin, q_max - margin] where d != 0, with q the
                    commanded position: the drives' reported positions while the
                    SYNC says start-up or fault, then the sum of the increments.
Limits from the URDF's revolute and continuous joints on the chain --base-link
to --tip-link, base first (acceleration = accel-factor x velocity, the
documented default); a continuous joint without lower/upper gets the drive
protocol's position range, DRIVE_FB ActualPosition's [min|max] in the DBC (as
camtrack's loader does; robot.position_limits of a configuration is not read).

Prints a JSON summary to stdout; with --csv FILE also writes the decoded signals
of every accepted frame, one row per signal.  Needs python-can (Debian
python3-can) for reading the log: run it with /usr/bin/python3.
"""

import argparse
import csv
import json
import os
import re
import sys

import can

DEFAULT_DBC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "camtrack.dbc")

_BO = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)")
_SG = re.compile(
    r"^SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*"
    r"\(\s*([^,\s]+)\s*,\s*([^)\s]+)\s*\)\s*\[\s*([^|\s]+)\s*\|\s*([^\]\s]+)\s*\]\s*\"([^\"]*)\""
)


class Signal:
    def __init__(self, name, mux, start, length, order, sign, factor, offset, minimum, maximum, unit):
        if order != "1":
            raise ValueError("signal %s: only Intel byte order (@1) is supported" % name)
        self.name = name
        self.is_multiplexor = mux == "M"
        self.mux_value = int(mux[1:]) if mux and mux != "M" else None
        self.start = int(start)
        self.length = int(length)
        self.signed = sign == "-"
        self.factor = float(factor)
        self.offset = float(offset)
        self.minimum = float(minimum)
        self.maximum = float(maximum)
        self.unit = unit

    def raw(self, data):
        value = (int.from_bytes(data, "little") >> self.start) & ((1 << self.length) - 1)
        if self.signed and value >> (self.length - 1):
            value -= 1 << self.length
        return value

    def physical(self, raw):
        if self.factor == int(self.factor) and self.offset == int(self.offset):
            return int(raw * self.factor + self.offset)
        return raw * self.factor + self.offset

    def in_range(self, raw):
        if self.name.startswith("Reserved"):
            return raw == 0
        if self.minimum == 0 and self.maximum == 0:
            return True
        value = raw * self.factor + self.offset
        slack = abs(self.factor) * 1e-6  # the bounds are decimal, the product binary
        return self.minimum - slack <= value <= self.maximum + slack


class MessageDef:
    def __init__(self, frame_id, name, dlc, sender):
        self.id = frame_id & 0x1FFFFFFF
        self.extended = bool(frame_id & 0x80000000)
        self.name = name
        self.dlc = int(dlc)
        self.sender = sender
        self.signals = []

    def signal(self, name):
        for s in self.signals:
            if s.name == name:
                return s
        return None

    def multiplexor(self):
        for s in self.signals:
            if s.is_multiplexor:
                return s
        return None


def parse_dbc(path):
    """{id: MessageDef} from the BO_/SG_ lines of a DBC file."""
    messages = {}
    current = None
    with open(path, encoding="latin-1") as f:
        for lineno, line in enumerate(f, 1):
            text = line.strip()
            m = _BO.match(text)
            if m:
                current = MessageDef(int(m.group(1)), m.group(2), m.group(3), m.group(4))
                if current.id in messages:
                    raise ValueError("%s:%d: duplicate id 0x%X" % (path, lineno, current.id))
                messages[current.id] = current
                continue
            if re.match(r"SG_\s", text):
                m = _SG.match(text)
                if not m or current is None:
                    raise ValueError("%s:%d: cannot parse signal: %s" % (path, lineno, text))
                current.signals.append(Signal(*m.groups()))
                continue
            if text:
                current = None  # signals follow their BO_ line directly
    return messages


def crc8_sae_j1850(data):
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def crc_ok(mdef, data):
    sig = mdef.signal("CRC")
    if sig is None:
        return True
    byte = sig.start // 8
    covered = bytes([mdef.id & 0xFF, (mdef.id >> 8) & 0xFF]) + data[:byte] + data[byte + 1 :]
    return crc8_sae_j1850(covered) == sig.raw(data)


def active_signals(mdef, data):
    """The signals present in this frame, or None if the multiplexor value has none."""
    mux = mdef.multiplexor()
    if mux is None:
        return list(mdef.signals)
    page = mux.raw(data)
    if not any(s.mux_value == page for s in mdef.signals):
        return None
    return [s for s in mdef.signals if s.mux_value is None or s.mux_value == page]


class Stats:
    def __init__(self, mdef):
        self.mdef = mdef
        self.count = 0
        self.first = None
        self.last = None
        self.wrong_length = 0
        self.crc_failures = 0
        self.out_of_range = 0
        self.counter_repeated = 0
        self.counter_gaps = 0
        self.frames_missing = 0
        self.accepted = 0
        self.last_counter = None

    def summary(self):
        span = (self.last - self.first) if self.count >= 2 else 0.0
        return {
            "id": "0x%03X" % self.mdef.id,
            "count": self.count,
            "rate_hz": round((self.count - 1) / span, 3) if span > 0 else None,
            "accepted": self.accepted,
            "wrong_length": self.wrong_length,
            "crc_failures": self.crc_failures,
            "out_of_range": self.out_of_range,
            "counter_repeated": self.counter_repeated,
            "counter_gaps": self.counter_gaps,
            "frames_missing": self.frames_missing,
        }


JERK_FACTOR = 50.0        # 1/s: camtrack's default j_max = 50 a_max (kDefaultJerkPerAccel)
JERK_FLOOR_QUANTA = 5.0   # ... and at least 5 increment quanta per cycle^3 (kMinJerkQuanta)
INCREMENT_QUANTUM = 2e-6  # rad: the protocol's increment resolution


def default_jerk(a_max, cycle_s, jerk_factor=JERK_FACTOR):
    """j_max per joint, rad/s^3: jerk_factor x a_max, at least 5 quanta / T^3."""
    floor = JERK_FLOOR_QUANTA * INCREMENT_QUANTUM / cycle_s ** 3
    return [max(jerk_factor * a, floor) for a in a_max]


class Invariants:
    """The motion invariants from decoded signals (see the module docstring)."""

    def __init__(self, q_min, q_max, v_max, a_max, cycle_s, margin, pos_tol=1e-9, gap_tol_s=0.5e-3,
                 jerk_factor=JERK_FACTOR):
        self.lo = [x + margin for x in q_min]
        self.hi = [x - margin for x in q_max]
        self.dq_max = [v * cycle_s for v in v_max]
        self.ddq_max = [a * cycle_s * cycle_s for a in a_max]
        self.dddq_max = [j * cycle_s ** 3 for j in default_jerk(a_max, cycle_s, jerk_factor)]
        self.T = cycle_s
        self.pos_tol = pos_tol  # rounding (q is rebased on the same reported positions the follower uses)
        # the log's timestamps are not the drives' clock: a SYNC gap within this of
        # 1.5 T may or may not have tripped their watchdog, so the next increment's
        # change is not checked against either
        self.gap_tol = gap_tol_s
        self.ambiguous_gaps = 0
        self.cmd = {}           # "CMD_A"/"CMD_B" -> (counter, signals)
        self.fb = [None] * 6
        self.q = None
        self.prev = None        # d_prev (None: unknown)
        self.prev_change = None  # d_prev - d_prev2 (None: unknown)
        self.last_sync_t = None
        self.cycles_checked = 0
        self.violations = 0
        self.notes = []
        self.max_speed_ratio = 0.0
        self.max_accel_ratio = 0.0
        self.max_jerk_ratio = 0.0

    def _violation(self, text):
        self.violations += 1
        if len(self.notes) < 5:
            self.notes.append(text)

    def feed(self, name, t, counter, sig):
        if name in ("CMD_A", "CMD_B"):
            self.cmd[name] = (counter, sig)
        elif name.startswith("DRIVE_FB_"):
            self.fb[int(name[-1]) - 1] = sig["ActualPosition"]
        elif name == "SYNC":
            self._sync(t, counter, int(sig["ControllerState"]))

    def _sync(self, t, counter, state):
        gap = t - self.last_sync_t if self.last_sync_t is not None else 0.0
        if gap > 1.5 * self.T + self.gap_tol:
            self._from_rest()  # the drives stopped on their SYNC watchdog
        elif gap > 1.5 * self.T - self.gap_tol:
            self._unknown()  # they may have stopped or not
            self.ambiguous_gaps += 1
        self.last_sync_t = t
        if state in (0, 4) and all(x is not None for x in self.fb):
            self.q = list(self.fb)  # start-up, fault: commanded = reported
        a, b = self.cmd.get("CMD_A"), self.cmd.get("CMD_B")
        if not (a and b and a[0] == counter and b[0] == counter):
            self._unknown()  # no command this cycle: the drives hold on their own
            return
        if not (a[1]["Enable"] and b[1]["Enable"]):
            self._from_rest()
            return
        d = [a[1]["Increment_J%d" % (i + 1)] for i in range(3)] + [b[1]["Increment_J%d" % (i + 1)] for i in range(3, 6)]
        self.cycles_checked += 1
        for i in range(6):
            self.max_speed_ratio = max(self.max_speed_ratio, abs(d[i]) / self.dq_max[i])
            if abs(d[i]) > self.dq_max[i] + 1e-12:
                self._violation("t=%.6f joint %d: |dq| %.7g > v_max T %.7g" % (t, i + 1, abs(d[i]), self.dq_max[i]))
            if self.prev is not None:
                self.max_accel_ratio = max(self.max_accel_ratio, abs(d[i] - self.prev[i]) / self.ddq_max[i])
                if abs(d[i] - self.prev[i]) > self.ddq_max[i] + 1e-9:
                    self._violation("t=%.6f joint %d: |dq - dq_prev| %.7g > a_max T^2 %.7g" % (
                        t, i + 1, abs(d[i] - self.prev[i]), self.ddq_max[i]))
                if self.prev_change is not None:
                    jerk = abs(d[i] - self.prev[i] - self.prev_change[i])
                    self.max_jerk_ratio = max(self.max_jerk_ratio, jerk / self.dddq_max[i])
                    if jerk > self.dddq_max[i] + 1e-9:
                        self._violation("t=%.6f joint %d: |dq - 2 dq_prev + dq_prev2| %.7g > j_max T^3 %.7g" % (
                            t, i + 1, jerk, self.dddq_max[i]))
            if self.q is not None:
                qn = self.q[i] + d[i]
                if d[i] != 0 and (qn > self.hi[i] + self.pos_tol or qn < self.lo[i] - self.pos_tol):
                    self._violation("t=%.6f joint %d: commanded %.7g outside [%.7g, %.7g]" % (
                        t, i + 1, qn, self.lo[i], self.hi[i]))
                self.q[i] = qn
        self.prev_change = [d[i] - self.prev[i] for i in range(6)] if self.prev is not None else None
        self.prev = d

    def _from_rest(self):
        self.prev = [0.0] * 6
        self.prev_change = [0.0] * 6

    def _unknown(self):
        # the next increment's change and the two next third differences are not checked
        self.prev = None
        self.prev_change = None

    def summary(self):
        return {
            "cycles_checked": self.cycles_checked,
            "violations": self.violations,
            "first_violations": self.notes,
            "max_speed_ratio": round(self.max_speed_ratio, 6),
            "max_accel_ratio": round(self.max_accel_ratio, 6),
            "max_jerk_ratio": round(self.max_jerk_ratio, 6),
            "position_checked": self.q is not None,
            "ambiguous_gaps": self.ambiguous_gaps,
        }


def position_range(messages):
    """The drive protocol's position range, rad: ActualPosition's [min|max] in the DBC."""
    for m in messages.values():
        for sig in m.signals:
            if sig.name == "ActualPosition":
                return sig.minimum, sig.maximum
    raise ValueError("the DBC has no ActualPosition signal")


def urdf_limits(path, accel_factor, base_link="base_link", tip_link="tool0", continuous_range=None):
    """q_min, q_max, v_max, a_max of the revolute and continuous joints on the
    chain from base_link to tip_link, base first (the order of the firmware's
    joints).  A continuous joint takes the lower/upper of its <limit> if it has
    both, else continuous_range (the protocol's, position_range())."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ValueError("%s: %s" % (path, e))
    parent_joint = {}  # child link -> joint element
    for j in root.iter("joint"):
        child = j.find("child")
        if child is not None:
            parent_joint[child.get("link")] = j
    chain, link = [], tip_link
    while link != base_link:
        j = parent_joint.get(link)
        if j is None:
            raise ValueError("%s: no chain from %s to %s (stuck at %s)" % (path, base_link, tip_link, link))
        chain.append(j)
        link = j.find("parent").get("link")
    chain.reverse()
    q_min, q_max, v_max = [], [], []
    for j in chain:
        kind = j.get("type")
        if kind not in ("revolute", "continuous"):
            continue
        lim = j.find("limit")
        if lim is None:
            raise ValueError("%s: joint %s has no <limit>" % (path, j.get("name")))
        lower, upper = lim.get("lower"), lim.get("upper")
        if kind == "continuous" and lower is None and upper is None:
            if continuous_range is None:
                raise ValueError("%s: continuous joint %s has no lower/upper and no range is given"
                                 % (path, j.get("name")))
            lower, upper = continuous_range
        elif lower is None or upper is None:
            raise ValueError("%s: joint %s: <limit> needs lower and upper" % (path, j.get("name")))
        q_min.append(float(lower))
        q_max.append(float(upper))
        v_max.append(float(lim.get("velocity")))
    if len(q_min) != 6:
        raise ValueError("%s: %d revolute or continuous joints from %s to %s, not 6"
                         % (path, len(q_min), base_link, tip_link))
    return q_min, q_max, v_max, [accel_factor * v for v in v_max]


def decode_log(log_path, messages, csv_writer=None, invariants=None):
    stats = {mid: Stats(m) for mid, m in messages.items()}
    unknown = {}
    total = error_frames = other_frames = 0
    first_t = last_t = None
    for msg in can.CanutilsLogReader(log_path):
        total += 1
        first_t = msg.timestamp if first_t is None else min(first_t, msg.timestamp)
        last_t = msg.timestamp if last_t is None else max(last_t, msg.timestamp)
        if msg.is_error_frame:
            error_frames += 1
            continue
        if msg.is_extended_id or msg.is_remote_frame or msg.is_fd:
            other_frames += 1
            continue
        st = stats.get(msg.arbitration_id)
        if st is None:
            key = "0x%03X" % msg.arbitration_id
            unknown[key] = unknown.get(key, 0) + 1
            continue
        st.count += 1
        st.first = msg.timestamp if st.first is None else min(st.first, msg.timestamp)
        st.last = msg.timestamp if st.last is None else max(st.last, msg.timestamp)
        data = bytes(msg.data)
        mdef = st.mdef
        if len(data) != mdef.dlc:
            st.wrong_length += 1
            continue
        if not crc_ok(mdef, data):
            st.crc_failures += 1
            continue
        signals = active_signals(mdef, data)
        if signals is None or not all(s.in_range(s.raw(data)) for s in signals):
            st.out_of_range += 1
            continue
        counter_sig = mdef.signal("AliveCounter")
        counter = counter_sig.raw(data) if counter_sig else None
        if counter is not None:
            modulo = 1 << counter_sig.length
            if st.last_counter is not None:
                if counter == st.last_counter:
                    st.counter_repeated += 1
                    continue
                missing = (counter - st.last_counter - 1) % modulo
                if missing:
                    st.counter_gaps += 1
                    st.frames_missing += missing
            st.last_counter = counter
        st.accepted += 1
        if invariants is not None:
            invariants.feed(mdef.name, msg.timestamp, counter, {sg.name: sg.physical(sg.raw(data)) for sg in signals})
        if csv_writer is not None:
            for s in signals:
                raw = s.raw(data)
                value = s.physical(raw)
                csv_writer.writerow(
                    [
                        "%.6f" % msg.timestamp,
                        mdef.name,
                        "0x%03X" % mdef.id,
                        "" if counter is None else counter,
                        s.name,
                        raw,
                        value if isinstance(value, int) else "%.12g" % value,
                        s.unit,
                    ]
                )
    out = {
        "frames": total,
        "duration_s": round(last_t - first_t, 6) if total else 0.0,
        "error_frames": error_frames,
        "other_frames": other_frames,
        "unknown_ids": dict(sorted(unknown.items())),
        "messages": {st.mdef.name: st.summary() for _, st in sorted(stats.items())},
    }
    if invariants is not None:
        out["invariants"] = invariants.summary()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Decode and check a candump -L log of the camtrack drive bus (protocol v2) "
        "against its DBC; print a JSON summary.",
        epilog="Summary per message: count, rate_hz ((count-1)/time span), accepted, wrong_length, "
        "crc_failures, out_of_range, counter_repeated, counter_gaps (jump events), frames_missing "
        "(frames lost in those jumps). Also: unknown_ids, error_frames, other_frames "
        "(extended, remote or FD frames).",
    )
    parser.add_argument("log", help="candump -L log file")
    parser.add_argument("--dbc", default=DEFAULT_DBC, help="DBC file (default: docs/camtrack.dbc of this checkout)")
    parser.add_argument(
        "--csv", metavar="FILE", help="write decoded signals of accepted frames: "
        "timestamp,message,id,counter,signal,raw,value,unit"
    )
    parser.add_argument(
        "--fail-on-errors", action="store_true",
        help="exit 1 if any frame failed a check or a counter gap or repeat was seen"
    )
    parser.add_argument("--invariants", action="store_true",
                        help="check the motion invariants from the decoded increments (needs --urdf, --cycle-s, "
                        "--limit-margin); --fail-on-errors then fails on a violation too")
    parser.add_argument("--urdf", help="the follower's URDF (joint limits)")
    parser.add_argument("--cycle-s", type=float, help="control cycle T, s")
    parser.add_argument("--limit-margin", type=float, help="soft limit = hard limit -/+ this, rad")
    parser.add_argument("--base-link", default="base_link", help="the chain's first link (default base_link)")
    parser.add_argument("--tip-link", default="tool0", help="the chain's last link (default tool0)")
    parser.add_argument("--accel-factor", type=float, default=2.0,
                        help="a_max = this x v_max (default 2, camtrack's default)")
    parser.add_argument("--jerk-factor", type=float, default=JERK_FACTOR,
                        help="j_max = this x a_max, 1/s, at least 5 x 2e-6 rad / T^3 per joint "
                        "(default 50, camtrack's default)")
    args = parser.parse_args(argv)
    if args.invariants and (args.urdf is None or args.cycle_s is None or args.limit_margin is None):
        parser.error("--invariants needs --urdf, --cycle-s and --limit-margin")

    try:
        messages = parse_dbc(args.dbc)
    except (OSError, ValueError) as e:
        print("candump_decode: %s" % e, file=sys.stderr)
        return 2
    csv_file = None
    try:
        writer = None
        if args.csv:
            csv_file = open(args.csv, "w", newline="")
            writer = csv.writer(csv_file)
            writer.writerow(["timestamp", "message", "id", "counter", "signal", "raw", "value", "unit"])
        inv = None
        if args.invariants:
            inv = Invariants(*urdf_limits(args.urdf, args.accel_factor, args.base_link, args.tip_link,
                                          position_range(messages)), args.cycle_s, args.limit_margin,
                             jerk_factor=args.jerk_factor)
        summary = decode_log(args.log, messages, writer, inv)
    except (OSError, ValueError) as e:
        print("candump_decode: %s" % e, file=sys.stderr)
        return 2
    finally:
        if csv_file is not None:
            csv_file.close()
    summary = {"log": args.log, "dbc": os.path.normpath(args.dbc), **summary}
    try:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into head
        sys.stdout = None
    if args.fail_on_errors:
        bad = summary["error_frames"] + sum(summary["unknown_ids"].values())
        for m in summary["messages"].values():
            bad += m["wrong_length"] + m["crc_failures"] + m["out_of_range"]
            bad += m["counter_repeated"] + m["counter_gaps"]
        if "invariants" in summary:
            bad += summary["invariants"]["violations"]
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
