#!/usr/bin/python3
"""Tests of tests/tools/candump_decode.py on a log of frames packed by hand here.

Run: /usr/bin/python3 -m unittest discover -s tests/tools -p 'test_*.py'
(needs Debian's python3-can, which the tool imports).
"""

import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
TOOL = os.path.join(HERE, "candump_decode.py")
DBC = os.path.join(HERE, "..", "..", "docs", "camtrack.dbc")

sys.path.insert(0, HERE)
import candump_decode  # noqa: E402  (for the DBC checks only)


def crc8(data):
    """CRC-8/SAE-J1850, written out again for the test: poly 0x1D, init/xorout 0xFF."""
    crc = 0xFF
    for b in data:
        for i in range(7, -1, -1):
            top = (crc >> 7) ^ ((b >> i) & 1)
            crc = (crc << 1) & 0xFF
            if top:
                crc ^= 0x1D
    return crc ^ 0xFF


def seal(can_id, payload):
    """Frame bytes: CRC over (id low, id high, payload bytes 1..), then the payload."""
    body = bytes(payload[1:])
    return bytes([crc8(bytes([can_id & 0xFF, can_id >> 8]) + body)]) + body


def sync(k, state=1):
    c = k % 16
    return 0x080, seal(0x080, [0, c | (state << 4), k & 0xFF, (k >> 8) & 0xFF, 0])


def feedback(drive, c, raw_pos, state=1):
    """DRIVE_FB_<drive>, DLC 5: state nibble 0 disabled, 1 enabled, 2..15 fault (code = state - 1)."""
    p = raw_pos & 0xFFFFFF
    return 0x180 + drive, seal(0x180 + drive, [0, c | (state << 4), p & 0xFF, (p >> 8) & 0xFF, p >> 16])


def old_feedback(drive, c, raw_pos, status=1, fault=0):
    """DRIVE_FB in the superseded 6-byte layout (status 0..2, fault code in byte 5)."""
    p = raw_pos & 0xFFFFFF
    return 0x180 + drive, seal(0x180 + drive, [0, c | (status << 4), p & 0xFF, (p >> 8) & 0xFF, p >> 16, fault])


def command(group, c, increments_raw, enable=True):
    """CMD_A (group 0, joints 1-3) or CMD_B (group 1, joints 4-6), DLC 8: counter
    bits 8-11, Enable bit 12, three signed 17-bit increments (2e-6 rad) at bits
    13, 30, 47, packed here bit by bit."""
    can_id = 0x100 + group
    v = c << 8 | (1 if enable else 0) << 12
    for k, raw in enumerate(increments_raw):
        v |= (raw & 0x1FFFF) << (13 + 17 * k)
    payload = list(v.to_bytes(8, "little"))
    return can_id, seal(can_id, payload)


URDF = os.path.join(HERE, "..", "data", "kuka_kr16_2.urdf")
# KR16-2 (URDF): v_max T of joint 1 = 2.72271363311 x 0.004 = 0.010890854 rad = 5445.4 quanta;
# a_max T^2 = 2 x 2.72271363311 x 0.004^2 = 8.7127e-5 rad = 43.56 quanta


# Hand-packed frames; the same bytes are checked against the C++ encoder in
# tests/test_protocol.cpp ("encoder output matches hand-packed golden frames").
GOLDEN = [
    (0x080, "BF15341201"),        # SYNC tracking, cycle 0x1234, drive fault reset, counter 5
    (0x100, "AF17BD1F86C00000"),  # CMD_A enable, +0.13, -0.13, +2e-6 rad, counter 7
    (0x183, "95AFA01CE9"),        # DRIVE_FB_3 fault code 9 (state 10), -1.5 rad, counter 15
    (0x200, "6B13D01213E05EF8"),  # LEADER_A valid, x 1.25 m, y -0.5 m, counter 3
    (0x201, "630380841EB00400"),  # LEADER_B z 2.0 m, age 12 ms, counter 3
    (0x300, "FA291107FF02D204"),  # CTRL_STATUS holding, fault 0x11, last 7, 255 faults, awaiting ack, 1234 us, counter 9
    (0x301, "A51001000200FFFF"),  # CTRL_DIAG page 1: 1, 2, 65535, counter 0
    (0x302, "EA130000"),          # OPERATOR_CMD acknowledge, counter 3
]


def line(t, can_id, data):
    return "(%.6f) vcan0 %03X#%s\n" % (t, can_id, data.hex().upper())


class CrcTest(unittest.TestCase):
    def test_catalogue_check_value(self):
        self.assertEqual(crc8(b"123456789"), 0x4B)
        self.assertEqual(candump_decode.crc8_sae_j1850(b"123456789"), 0x4B)

    def test_golden_frames_are_sealed(self):
        for can_id, hexdata in GOLDEN:
            data = bytes.fromhex(hexdata)
            self.assertEqual(seal(can_id, data), data, hex(can_id))


class DbcTest(unittest.TestCase):
    """The DBC matches protocol v2's frame list and is self-consistent."""

    def setUp(self):
        self.db = candump_decode.parse_dbc(DBC)

    def test_frames(self):
        expected = {0x080: ("SYNC", 5), 0x100: ("CMD_A", 8), 0x101: ("CMD_B", 8),
                    0x200: ("LEADER_A", 8), 0x201: ("LEADER_B", 8),
                    0x300: ("CTRL_STATUS", 8), 0x301: ("CTRL_DIAG", 8), 0x302: ("OPERATOR_CMD", 4)}
        expected.update({0x180 + i: ("DRIVE_FB_%d" % i, 5) for i in range(1, 7)})
        self.assertEqual({i: (m.name, m.dlc) for i, m in self.db.items()}, expected)

    def test_drive_feedback_signals(self):
        with open(DBC, encoding="latin-1") as f:
            text = f.read()
        for i in range(1, 7):
            m = self.db[0x180 + i]
            self.assertEqual([s.name for s in m.signals], ["CRC", "AliveCounter", "DriveState", "ActualPosition"])
            state = m.signal("DriveState")
            self.assertEqual((state.start, state.length, state.signed), (12, 4, False))
            self.assertEqual((state.minimum, state.maximum), (0, 15))
            pos = m.signal("ActualPosition")
            self.assertEqual((pos.start, pos.length, pos.signed, pos.factor), (16, 24, True, 1e-6))
            self.assertEqual((pos.minimum, pos.maximum, pos.unit), (-7, 7, "rad"))
            vals = re.search(r"^VAL_ %d DriveState (.*);$" % m.id, text, re.M)
            self.assertIsNotNone(vals, m.name)
            table = {int(k): v for k, v in re.findall(r'(\d+) "([^"]*)"', vals.group(1))}
            self.assertEqual(sorted(table), list(range(16)), m.name)
            self.assertEqual(table[0], "disabled")
            self.assertEqual(table[1], "enabled")
            for n in range(2, 16):
                self.assertEqual(table[n], "fault %d" % (n - 1), m.name)

    def test_layout(self):
        for m in self.db.values():
            crc, counter = m.signal("CRC"), m.signal("AliveCounter")
            self.assertEqual((crc.start, crc.length, crc.signed), (0, 8, False), m.name)
            self.assertEqual((counter.start, counter.length, counter.signed), (8, 4, False), m.name)
            pages = {s.mux_value for s in m.signals if s.mux_value is not None} or {None}
            for page in pages:
                used = 0
                for s in m.signals:
                    if s.mux_value not in (None, page):
                        continue
                    bits = ((1 << s.length) - 1) << s.start
                    self.assertEqual(used & bits, 0, "%s.%s overlaps" % (m.name, s.name))
                    self.assertLessEqual(s.start + s.length, 8 * m.dlc, "%s.%s" % (m.name, s.name))
                    used |= bits
                self.assertEqual(used, (1 << (8 * m.dlc)) - 1, "%s page %s leaves bits undefined" % (m.name, page))
        diag = self.db[0x301]
        self.assertTrue(diag.multiplexor() is not None and diag.multiplexor().start == 12)
        self.assertEqual(sorted({s.mux_value for s in diag.signals if s.mux_value is not None}), [0, 1, 2, 3, 4, 5, 6])


class DecodeLogTest(unittest.TestCase):
    def run_tool(self, log_text, *extra):
        with tempfile.TemporaryDirectory() as tmp:
            log = os.path.join(tmp, "bus.log")
            with open(log, "w") as f:
                f.write(log_text)
            csv_path = os.path.join(tmp, "out.csv")
            proc = subprocess.run(
                [sys.executable, TOOL, log, "--dbc", DBC, "--csv", csv_path, *extra],
                capture_output=True, text=True, check=False,
            )
            rows = []
            if os.path.exists(csv_path):
                with open(csv_path, newline="") as f:
                    rows = list(csv.DictReader(f))
            return proc, rows

    def test_help(self):
        proc = subprocess.run([sys.executable, TOOL, "--help"], capture_output=True, text=True, check=False)
        self.assertEqual(proc.returncode, 0)
        self.assertIn("--csv", proc.stdout)

    def test_golden_frames_decode(self):
        text = "".join(line(0.001 * i, cid, bytes.fromhex(h)) for i, (cid, h) in enumerate(GOLDEN))
        proc, rows = self.run_tool(text, "--fail-on-errors")
        self.assertEqual(proc.returncode, 0, proc.stderr)
        summary = json.loads(proc.stdout)
        for name in ("SYNC", "CMD_A", "DRIVE_FB_3", "LEADER_A", "LEADER_B", "CTRL_STATUS", "CTRL_DIAG", "OPERATOR_CMD"):
            self.assertEqual(summary["messages"][name]["accepted"], 1, name)
        values = {(r["message"], r["signal"]): r for r in rows}

        def val(msg, sig):
            return float(values[(msg, sig)]["value"])

        self.assertEqual(val("SYNC", "CycleIndex"), 0x1234)
        self.assertEqual(val("SYNC", "AliveCounter"), 5)
        self.assertEqual(val("SYNC", "DriveFaultReset"), 1)
        self.assertEqual(values[("SYNC", "ControllerState")]["value"], "1")
        self.assertAlmostEqual(val("CMD_A", "Increment_J1"), 0.13, places=12)
        self.assertAlmostEqual(val("CMD_A", "Increment_J2"), -0.13, places=12)
        self.assertAlmostEqual(val("CMD_A", "Increment_J3"), 2e-6, places=15)
        self.assertEqual(values[("CMD_A", "Increment_J3")]["raw"], "1")
        self.assertAlmostEqual(val("DRIVE_FB_3", "ActualPosition"), -1.5, places=9)
        self.assertEqual(values[("DRIVE_FB_3", "ActualPosition")]["raw"], "-1500000")
        self.assertEqual(values[("DRIVE_FB_3", "DriveState")]["value"], "10")  # fault code 9
        self.assertNotIn(("DRIVE_FB_3", "FaultCode"), values)
        self.assertEqual(values[("DRIVE_FB_3", "ActualPosition")]["unit"], "rad")
        self.assertAlmostEqual(val("LEADER_A", "LeaderX"), 1.25, places=9)
        self.assertAlmostEqual(val("LEADER_A", "LeaderY"), -0.5, places=9)
        self.assertAlmostEqual(val("LEADER_B", "LeaderZ"), 2.0, places=9)
        self.assertAlmostEqual(val("LEADER_B", "SampleAge"), 0.012, places=9)
        self.assertEqual(val("CTRL_STATUS", "FaultCode"), 0x11)
        self.assertEqual(val("CTRL_STATUS", "LastFault"), 7)
        self.assertEqual(val("CTRL_STATUS", "FaultCount"), 255)
        self.assertEqual(val("CTRL_STATUS", "AutoRecovery"), 0)
        self.assertEqual(val("CTRL_STATUS", "AwaitingAck"), 1)
        self.assertAlmostEqual(val("CTRL_STATUS", "CycleTimeHwm"), 0.001234, places=12)
        self.assertEqual(val("OPERATOR_CMD", "Action"), 1)
        self.assertEqual(val("OPERATOR_CMD", "AliveCounter"), 3)
        # Multiplexed: only page 1's signals appear.
        self.assertEqual(val("CTRL_DIAG", "CounterRepeated"), 1)
        self.assertEqual(val("CTRL_DIAG", "RejectedOutOfRange"), 65535)
        self.assertNotIn(("CTRL_DIAG", "RejectedUnknownId"), values)

    def test_checks_and_counters(self):
        frames = []  # (t, id, data)
        t = 100.0
        for k in range(20):  # SYNC every 4 ms, cycle 5 lost, cycle 9 sent twice
            if k != 5:
                frames.append((t, *sync(k)))
            if k == 9:
                frames.append((t + 0.0001, *sync(k)))
            frames.append((t + 0.0005, *feedback(1, k % 16, -1000 * k)))
            t += 0.004
        # Drive 2: counters 0, 1, 4 (2 missing), 14 (9 missing), 15, 0 (wrap), 0 (repeat)
        for i, c in enumerate([0, 1, 4, 14, 15, 0, 0]):
            frames.append((100.0 + 0.004 * i + 0.001, *feedback(2, c, 0)))
        bad_crc = bytearray(feedback(3, 0, 5)[1])
        bad_crc[3] ^= 0x10
        frames.append((101.0, 0x183, bytes(bad_crc)))
        # A valid DRIVE_FB_4 frame re-sent under DRIVE_FB_5's id: CRC mismatch.
        frames.append((101.001, 0x185, feedback(4, 0, 5)[1]))
        frames.append((101.002, 0x184, feedback(4, 0, 5)[1][:4]))            # wrong length
        frames.append((101.0025, *old_feedback(4, 1, 5, status=2, fault=3)))  # old DLC 6 layout
        frames.append((101.003, *feedback(6, 0, 7000001)))                     # position > 7 rad
        frames.append((101.004, *feedback(6, 1, -7000001, state=15)))          # position < -7 rad
        frames.append((101.005, 0x301, seal(0x301, [0, 7 << 4, 0, 0, 0, 0, 0, 0])))   # diag page 7
        frames.append((101.006, 0x201, seal(0x201, [0, 0, 0, 0, 0, 0, 0, 1])))        # reserved bit
        frames.append((101.007, 0x187, seal(0x187, [0, 0, 0, 0, 0, 0])))              # unknown id
        frames.sort(key=lambda f: f[0])
        text = "".join(line(*f) for f in frames)
        text += "(101.008000) vcan0 20000080#0000000000000000\n"  # bus error frame
        text += "(101.009000) vcan0 00000181#00\n"                 # extended id

        proc, rows = self.run_tool(text)
        self.assertEqual(proc.returncode, 0, proc.stderr)
        s = json.loads(proc.stdout)
        m = s["messages"]
        self.assertEqual(m["SYNC"]["count"], 20)
        self.assertEqual(m["SYNC"]["accepted"], 19)
        self.assertEqual(m["SYNC"]["counter_repeated"], 1)
        self.assertEqual(m["SYNC"]["counter_gaps"], 1)
        self.assertEqual(m["SYNC"]["frames_missing"], 1)
        self.assertAlmostEqual(m["SYNC"]["rate_hz"], 19 / 0.076, places=2)
        self.assertEqual(m["DRIVE_FB_1"]["count"], 20)
        self.assertEqual(m["DRIVE_FB_1"]["counter_gaps"], 0)
        self.assertAlmostEqual(m["DRIVE_FB_1"]["rate_hz"], 250.0, places=2)
        self.assertEqual(m["DRIVE_FB_2"]["counter_gaps"], 2)
        self.assertEqual(m["DRIVE_FB_2"]["frames_missing"], 2 + 9)
        self.assertEqual(m["DRIVE_FB_2"]["counter_repeated"], 1)
        self.assertEqual(m["DRIVE_FB_2"]["accepted"], 6)
        self.assertEqual(m["DRIVE_FB_3"]["crc_failures"], 1)
        self.assertEqual(m["DRIVE_FB_5"]["crc_failures"], 1)
        self.assertEqual(m["DRIVE_FB_4"]["wrong_length"], 2)
        self.assertEqual(m["DRIVE_FB_6"]["out_of_range"], 2)
        self.assertEqual(m["CTRL_DIAG"]["out_of_range"], 1)
        self.assertEqual(m["LEADER_B"]["out_of_range"], 1)
        self.assertEqual(m["CMD_A"]["count"], 0)
        self.assertIsNone(m["CMD_A"]["rate_hz"])
        self.assertEqual(s["unknown_ids"], {"0x187": 1})
        self.assertEqual(s["error_frames"], 1)
        self.assertEqual(s["other_frames"], 1)
        # CSV: accepted frames only; DRIVE_FB_1 positions as packed.
        pos = [float(r["value"]) for r in rows if r["message"] == "DRIVE_FB_1" and r["signal"] == "ActualPosition"]
        self.assertEqual(len(pos), 20)
        for k, p in enumerate(pos):
            self.assertAlmostEqual(p, -0.001 * k, places=9)
        # --fail-on-errors turns the findings into exit status 1.
        proc, _ = self.run_tool(text, "--fail-on-errors")
        self.assertEqual(proc.returncode, 1)

    def test_drive_state_and_position_limits(self):
        # Every drive-state value is valid: 0 disabled, 1 enabled, 2..15 fault codes 1..14.
        cases = [  # (drive, state, raw position)
            (1, 0, -7000000), (2, 1, 7000000), (3, 2, -7000000), (4, 15, 7000000), (5, 2, -1), (6, 15, 1),
        ]
        frames = [(200.0 + 0.001 * i, *feedback(d, 3, p, state=st)) for i, (d, st, p) in enumerate(cases)]
        frames += [(201.0 + 0.001 * n, *feedback(1, 4 + n, 0, state=n)) for n in range(12)]  # states 0..11
        text = "".join(line(*f) for f in frames)
        proc, rows = self.run_tool(text, "--fail-on-errors")
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        m = json.loads(proc.stdout)["messages"]
        self.assertEqual(m["DRIVE_FB_1"]["accepted"], 13)
        for d in range(2, 7):
            self.assertEqual(m["DRIVE_FB_%d" % d]["accepted"], 1)
        got = {}
        for r in rows:
            if r["message"].startswith("DRIVE_FB_"):
                got.setdefault((r["timestamp"], r["message"]), {})[r["signal"]] = r
        first = [got[k] for k in sorted(got)][: len(cases)]
        for (d, st, p), sig in zip(cases, first):
            self.assertEqual(sig["DriveState"]["value"], str(st))
            self.assertEqual(sig["ActualPosition"]["raw"], str(p))
            self.assertAlmostEqual(float(sig["ActualPosition"]["value"]), p * 1e-6, places=12)
            self.assertEqual(sorted(sig), ["ActualPosition", "AliveCounter", "CRC", "DriveState"])
        states = [int(got[k]["DriveState"]["value"]) for k in sorted(got) if k[1] == "DRIVE_FB_1"][1:]
        self.assertEqual(states, list(range(12)))

    def test_bad_dbc(self):
        with tempfile.TemporaryDirectory() as tmp:
            dbc = os.path.join(tmp, "bad.dbc")
            with open(dbc, "w") as f:
                f.write("BO_ 128 X: 4 CTRL\n SG_ A : 0|8@0+ (1,0) [0|0] \"\" CTRL\n")
            log = os.path.join(tmp, "x.log")
            open(log, "w").close()
            proc = subprocess.run([sys.executable, TOOL, log, "--dbc", dbc], capture_output=True, text=True,
                                  check=False)
            self.assertEqual(proc.returncode, 2)
            self.assertIn("Intel", proc.stderr)


class InvariantsTest(unittest.TestCase):
    """--invariants: the motion invariants from the decoded increments alone."""

    def run_inv(self, frames, *extra, jerk_factor="1e6"):
        """The decoder's invariants of a log; jerk_factor (--jerk-factor, 1e6 here: no
        jerk bound in effect for the tests of the other invariants; None: the default)."""
        if jerk_factor is not None:
            extra = extra + ("--jerk-factor", jerk_factor)
        with tempfile.TemporaryDirectory() as tmp:
            log = os.path.join(tmp, "bus.log")
            with open(log, "w") as f:
                f.write("".join(line(*fr) for fr in sorted(frames, key=lambda fr: fr[0])))
            proc = subprocess.run(
                [sys.executable, TOOL, log, "--dbc", DBC, "--invariants", "--urdf", URDF, "--cycle-s", "0.004",
                 "--limit-margin", "0.02", *extra], capture_output=True, text=True, check=False)
            self.assertIn(proc.returncode, (0, 1), proc.stderr)
            return proc, json.loads(proc.stdout)["invariants"]

    def loop(self, joint1_raw, gap_after=None, start_raw=0, gap_s=0.012):
        """Two start-up cycles (drives at start_raw x 1e-6 rad), then one tracking
        cycle per joint-1 increment (raw quanta); CMD before SYNC, feedback after,
        as the follower and the drives send them; a SYNC gap of 3 cycles after
        cycle gap_after."""
        frames, t = [], 10.0
        increments = [None, None] + list(joint1_raw)
        for k, inc in enumerate(increments):
            c = k % 16
            if inc is None:
                frames.append((t, *command(0, c, [0, 0, 0], enable=False)))
                frames.append((t + 1e-5, *command(1, c, [0, 0, 0], enable=False)))
                frames.append((t + 2e-5, *sync(k, state=0)))
            else:
                frames.append((t, *command(0, c, [inc, 0, 0])))
                frames.append((t + 1e-5, *command(1, c, [0, 0, 0])))
                frames.append((t + 2e-5, *sync(k, state=1)))
            for d in range(1, 7):
                frames.append((t + 1e-4 + 1e-5 * d, *feedback(d, c, start_raw if d == 1 else 0)))
            t += 0.004 if k != gap_after else gap_s
        return frames

    def test_within_bounds(self):
        ramp = [40 * i for i in range(1, 30)]  # 40 quanta per cycle more each cycle: below 43.56
        proc, inv = self.run_inv(self.loop(ramp), "--fail-on-errors")
        self.assertEqual(proc.returncode, 0, inv)
        self.assertEqual(inv["violations"], 0)
        self.assertEqual(inv["cycles_checked"], len(ramp))
        self.assertTrue(inv["position_checked"])
        self.assertGreater(inv["max_accel_ratio"], 0.9)

    def test_acceleration_violation(self):
        proc, inv = self.run_inv(self.loop([40, 80, 124]), "--fail-on-errors")  # +44 quanta > 43.56
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("joint 1: |dq - dq_prev|", inv["first_violations"][0])
        self.assertEqual(proc.returncode, 1)

    def test_speed_violation(self):
        # 5440 quanta (below v_max T) held, then 5446 (above): no acceleration issue, a speed one
        ramp = list(range(40, 5440, 40)) + [5440, 5446]
        _, inv = self.run_inv(self.loop(ramp))
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("v_max T", inv["first_violations"][0])

    def test_first_increment_after_a_sync_gap_is_checked_against_rest(self):
        # at 40 quanta per cycle more, then a gap: the drives stopped, so the next
        # increment (160, as if the drives had gone on) is a jump from 0
        _, inv = self.run_inv(self.loop([40, 80, 120, 160], gap_after=4))
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("|dq - dq_prev| 0.00032", inv["first_violations"][0])
        _, inv = self.run_inv(self.loop([40, 80, 120, 160]))
        self.assertEqual(inv["violations"], 0, inv)

    def test_a_gap_the_log_cannot_classify_is_not_checked(self):
        # 6.2 ms (1.5 T + 0.2 ms): the drives may or may not have stopped: neither 160 after 120
        # nor 160 after rest is a violation then
        frames = self.loop([40, 80, 120, 160], gap_after=4, gap_s=0.0062)
        _, inv = self.run_inv(frames)
        self.assertEqual(inv["violations"], 0, inv)
        self.assertEqual(inv["ambiguous_gaps"], 1, inv)

    # joint 1 of the KR16-2: a_max T^2 = 2 x 2.72271 x 0.004^2 rad = 43.56 quanta, and
    # the default j_max T^3 = 50 x that x 0.004 = 8.71 quanta (above the floor, 5)
    def test_jerk_default_bound(self):
        self.assertAlmostEqual(candump_decode.default_jerk([5.44542726622], 0.004)[0], 272.271363311)
        self.assertAlmostEqual(candump_decode.default_jerk([0.1], 0.004)[0], 5 * 2e-6 / 0.004 ** 3)  # the floor
        self.assertAlmostEqual(candump_decode.default_jerk([5.0], 0.004, 10.0)[0], 156.25)  # the floor too

    def test_jerk_violation(self):
        # 0, 0, then a_max T^2 in one cycle: within the speed and acceleration bounds, a jerk of 43 quanta
        proc, inv = self.run_inv(self.loop([0, 0, 43]), "--fail-on-errors", jerk_factor=None)
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("joint 1: |dq - 2 dq_prev + dq_prev2| 8.6e-05 > j_max T^3", inv["first_violations"][0])
        self.assertLess(inv["max_accel_ratio"], 1.0)
        self.assertGreater(inv["max_jerk_ratio"], 4.9)
        self.assertEqual(proc.returncode, 1)
        # a larger --jerk-factor accepts it
        proc, inv = self.run_inv(self.loop([0, 0, 43]), "--fail-on-errors", jerk_factor="250")
        self.assertEqual(inv["violations"], 0, inv)

    def test_jerk_limited_ramp(self):
        # the change of increment ramps by 8 quanta per cycle (below 8.71) to 40, holds, ramps back to 0
        changes = [8, 16, 24, 32, 40, 40, 40, 32, 24, 16, 8, 0, 0]
        incs, d = [], 0
        for a in changes:
            d += a
            incs.append(d)
        proc, inv = self.run_inv(self.loop(incs), "--fail-on-errors", jerk_factor=None)
        self.assertEqual(proc.returncode, 0, inv)
        self.assertEqual(inv["violations"], 0)
        self.assertEqual(inv["cycles_checked"], len(incs))
        self.assertGreater(inv["max_jerk_ratio"], 0.9)
        self.assertLessEqual(inv["max_jerk_ratio"], 1.0)
        # a ramp at 16 quanta per cycle^3 (changes 16, 32, then held): flagged twice
        _, inv = self.run_inv(self.loop([16, 48, 80]), jerk_factor=None)
        self.assertEqual(inv["violations"], 2, inv)
        self.assertLess(inv["max_accel_ratio"], 1.0)

    def test_jerk_after_sync_gaps(self):
        # 8, 24, 48 (jerk-limited), a gap, then 0, 40, 80
        incs = [8, 24, 48, 0, 40, 80]
        # no gap: 0 after 48 jumps (acceleration and jerk), 40 after it too (jerk 88 quanta)
        _, inv = self.run_inv(self.loop(incs), jerk_factor=None)
        self.assertEqual(inv["violations"], 3, inv)
        # a gap beyond 1.5 T + 0.5 ms: from rest, 0 is no jump, 40 after it a jerk of 40 quanta
        _, inv = self.run_inv(self.loop(incs, gap_after=4), jerk_factor=None)
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("|dq - 2 dq_prev + dq_prev2| 8e-05", inv["first_violations"][0])
        # a gap the log cannot classify: the next two third differences are not checked
        _, inv = self.run_inv(self.loop(incs, gap_after=4, gap_s=0.0062), jerk_factor=None)
        self.assertEqual(inv["violations"], 0, inv)
        self.assertEqual(inv["ambiguous_gaps"], 1, inv)

    def test_urdf_chain_order(self):
        # the joints listed in reverse order in the file: the limits follow the chain
        import xml.etree.ElementTree as ET
        tree = ET.parse(URDF)
        root = tree.getroot()
        joints = [j for j in root if j.tag == "joint"]
        for j in joints:
            root.remove(j)
        for j in reversed(joints):
            root.append(j)
        with tempfile.TemporaryDirectory() as tmp:
            rev = os.path.join(tmp, "reversed.urdf")
            tree.write(rev)
            a = candump_decode.urdf_limits(URDF, 2.0)
            b = candump_decode.urdf_limits(rev, 2.0)
        self.assertEqual(a, b)
        self.assertAlmostEqual(a[2][0], 2.72271363311)  # A1 first
        self.assertAlmostEqual(a[2][5], 10.7337748998)  # A6 last
        with self.assertRaises(ValueError):
            candump_decode.urdf_limits(URDF, 2.0, tip_link="no_such_link")

    def test_urdf_continuous_joints(self):
        # the Kinova j2s6s200: joints 1, 4, 5, 6 continuous without lower/upper take the
        # DBC's ActualPosition range, joints 2 and 3 their limits
        kinova = os.path.join(HERE, "..", "data", "kinova_j2s6s200.urdf")
        rng = candump_decode.position_range(candump_decode.parse_dbc(DBC))
        self.assertEqual(rng, (-7.0, 7.0))
        q_min, q_max, v_max, _ = candump_decode.urdf_limits(kinova, 2.0, "root", "j2s6s200_end_effector", rng)
        self.assertEqual(q_min, [-7.0, 0.8203047484373349, 0.3316125578789226, -7.0, -7.0, -7.0])
        self.assertEqual(q_max, [7.0, 5.462880558742252, 5.951572749300664, 7.0, 7.0, 7.0])
        self.assertAlmostEqual(v_max[5], 0.8377580409572781)
        with self.assertRaises(ValueError):  # no range to give them
            candump_decode.urdf_limits(kinova, 2.0, "root", "j2s6s200_end_effector")

    def test_soft_limit(self):
        # joint 1 starts 30 quanta (60 urad) inside its soft limit 3.22885911619 - 0.02
        start = int((3.22885911619 - 0.02) * 1e6) - 60  # 1e-6 rad feedback units
        _, inv = self.run_inv(self.loop([20, 30], start_raw=start))
        self.assertEqual(inv["violations"], 1, inv)
        self.assertIn("outside", inv["first_violations"][0])
        _, inv = self.run_inv(self.loop([20, 10], start_raw=start))
        self.assertEqual(inv["violations"], 0, inv)

    def test_needs_its_limits(self):
        with tempfile.TemporaryDirectory() as tmp:
            log = os.path.join(tmp, "x.log")
            open(log, "w").close()
            proc = subprocess.run([sys.executable, TOOL, log, "--invariants"], capture_output=True, text=True,
                                  check=False)
            self.assertEqual(proc.returncode, 2)
            self.assertIn("--urdf", proc.stderr)


if __name__ == "__main__":
    unittest.main()
