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


def decode_log(log_path, messages, csv_writer=None):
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
    return {
        "frames": total,
        "duration_s": round(last_t - first_t, 6) if total else 0.0,
        "error_frames": error_frames,
        "other_frames": other_frames,
        "unknown_ids": dict(sorted(unknown.items())),
        "messages": {st.mdef.name: st.summary() for _, st in sorted(stats.items())},
    }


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
    args = parser.parse_args(argv)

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
        summary = decode_log(args.log, messages, writer)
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
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
