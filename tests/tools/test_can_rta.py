"""tests/tools/can_rta.py: the revised CAN response-time analysis (Davis et al.
2007) on hand-computed cases, against a simulation of the bus, its mutant (the
refuted first-instance analysis) caught; the follower's FIFO and the
feedback's release by SYNC on the two profiles; the log check and its
mutants."""
import contextlib
import io
import os
import random
import re
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import can_frames  # noqa: E402
import can_rta  # noqa: E402


def msg(name, prio, C, T, J=0):
    return {"name": name, "prio": prio, "C": C, "T": T, "J": J}


# Three frames of 100 bit times (tau_bit = 1), periods 250, 350, 350: the kind
# of set Davis et al. 2007 (section 3) refute the original analysis with.
ABC = [msg("A", 1, 100, 250), msg("B", 2, 100, 350), msg("C", 3, 100, 350)]


def simulate(msgs, m, blocker=None, horizon=None):
    """A non-preemptive fixed-priority bus in whole bit times: every frame but
    the blocker released at 0 and every T after (J = 0), the blocker (a
    lower-priority frame) released at -1 on an idle bus so that it holds the bus
    when the others arrive. Returns the largest response time of m."""
    horizon = horizon or 30 * max(k["T"] for k in msgs)
    nxt = {k["name"]: (-1 if blocker and k["name"] == blocker else 0) for k in msgs}
    pending, worst, t = [], 0, -1
    while t < horizon:
        for k in msgs:
            while nxt[k["name"]] <= t:
                if not (blocker and k["name"] == blocker and nxt[k["name"]] > 0):  # the blocker: once
                    pending.append((k["prio"], nxt[k["name"]], k))
                nxt[k["name"]] += k["T"]
        if not pending:  # idle: on to the next release
            t = min(v for k, v in nxt.items() if not (blocker and k == blocker))
            continue
        pending.sort(key=lambda x: (x[0], x[1]))
        prio, rel, k = pending.pop(0)
        t += k["C"]
        if k["name"] == m:
            worst = max(worst, t - rel)
    return worst


class Davis2007(unittest.TestCase):
    def test_frame_length(self):
        # (55 + 10 s) bit times: SYNC without data 55, the 5-byte SYNC / DRIVE_FB 105,
        # the 6-byte PDOs 115, 8 bytes 135
        self.assertEqual([can_rta.frame_bits(s) for s in (0, 1, 4, 5, 6, 8)], [55, 65, 95, 105, 115, 135])

    def test_hand_computed_revised(self):
        r = can_rta.davis(ABC)
        # A: B_A = 100 (B or C on the bus), w = 100, R = 100 + 100 = 200
        self.assertEqual((r["A"]["B"], r["A"]["R"]), (100, 200))
        # B: B_B = 100, busy period t = 100 + 2*100 (A) + 2*100 (B) = 500, Q = 2;
        # q = 0: w = 100 + 100 = 200, R = 300; q = 1: w = 100 + 100 + 2*100 = 400, R = 400 - 350 + 100 = 150
        self.assertEqual((r["B"]["t"], r["B"]["Q"], r["B"]["R"]), (500, 2, 300))
        # C: no blocking, busy period t = 3*100 + 2*100 + 2*100 = 700, Q = ceil(700/350) = 2;
        # q = 0: w = 200, R = 300; q = 1: w = 100 + 3*100 (A at 0, 250, 500) + 2*100 (B at 0, 350) = 600,
        # R = 600 - 350 + 100 = 350: the second instance is the worst
        self.assertEqual((r["C"]["B"], r["C"]["t"], r["C"]["Q"], r["C"]["R"]), (0, 700, 2, 350))

    def test_refuted_analysis_is_caught(self):
        # the mutant: the first instance only (the original analysis) says 300 for C,
        # and a deadline of 325 would pass; the bus itself takes 350
        refuted = can_rta.davis(ABC, all_instances=False)
        self.assertEqual(refuted["C"]["R"], 300)
        self.assertEqual(simulate(ABC, "C"), 350)
        self.assertLess(refuted["C"]["R"], simulate(ABC, "C"))
        self.assertEqual(can_rta.davis(ABC)["C"]["R"], simulate(ABC, "C"))

    def test_blocking_term(self):
        # A behind a frame of C already on the bus: 99 of C's 100 bit times left
        # (released 1 before A), then A: 199; the analysis bounds it by B + C = 200
        self.assertEqual(simulate(ABC, "A", blocker="C"), 199)
        self.assertEqual(can_rta.davis(ABC)["A"]["R"], 200)
        no_blocking = [dict(k) for k in ABC]
        no_blocking.sort(key=lambda k: k["prio"])
        self.assertEqual(can_rta.davis(no_blocking[:1])["A"]["R"], 100)  # alone: no blocking

    def test_never_below_the_simulated_bus(self):
        seed = 2007
        print("test_never_below_the_simulated_bus: seed %d" % seed)
        rng = random.Random(seed)
        refuted_low = 0
        for _ in range(150):
            n = rng.randint(2, 5)
            ms = [msg("m%d" % i, i, rng.choice((55, 65, 105, 115, 135)), rng.randint(150, 900)) for i in range(n)]
            if sum(k["C"] / k["T"] for k in ms) > 0.95:
                continue
            r = can_rta.davis(ms)
            ref = can_rta.davis(ms, all_instances=False)
            for i, k in enumerate(ms):
                sims = [simulate(ms, k["name"])] + [simulate(ms, k["name"], blocker=b["name"]) for b in ms[i + 1:]]
                self.assertGreaterEqual(r[k["name"]]["R"], max(sims), (ms, k["name"]))
                refuted_low += ref[k["name"]]["R"] < max(sims)
        # the set contains cases where the refuted analysis is optimistic: the test can tell them apart
        self.assertGreater(refuted_low, 0)


class Profiles(unittest.TestCase):
    def rows(self, profile, j):
        a = can_rta.analyse(profile, send_jitter_s=j, drive_reaction_s=0.0004)
        return {r["frame"]: r for r in a["frames"]}, a

    def test_commands_ahead_of_sync(self):
        # SYNC outranks every command: only the follower's send order keeps it behind them
        for p in can_frames.PROFILES:
            fs = can_frames.frames(p)
            sync = [f for f in fs if f["name"] == "SYNC"][0]
            cmds = [f for f in fs if f["sender"] == "follower" and f["dlc"] > 0 and not f["tail"] and f is not sync]
            self.assertEqual(len(cmds), 2 if p == "camtrack" else 6)
            for c in cmds:
                self.assertLess(c["fifo"], sync["fifo"])
                self.assertLess(sync["id"], c["id"])

    def test_camtrack_by_hand(self):
        r, a = self.rows("camtrack", 0.0005)
        self.assertTrue(a["valid"])
        # SYNC: sent at 500 at the latest behind CMD_A, CMD_B (270); at 0x101's priority
        # nothing of another node outranks them, a leader frame (135) may be on the bus:
        # 500 + 135 + 270 + 105 = 1010
        self.assertEqual(r["SYNC"]["R"], 1010)
        # DRIVE_FB_6: released 1010 + 400 = 1410; blocked by one 8-byte frame (135), then
        # SYNC (105), CMD_A and CMD_B (135 each, of the next cycle: no offsets), DRIVE_FB_1..5
        # (525), itself 105: 1410 + 135 + 105 + 270 + 525 + 105 = 2550
        self.assertEqual(r["DRIVE_FB_6"]["J"], 1410)
        self.assertEqual(r["DRIVE_FB_6"]["R"], 2550)
        self.assertAlmostEqual(r["DRIVE_FB_6"]["margin"], (4000 - 2550) / 4000)

    def test_cia402_by_hand(self):
        r, a = self.rows("cia402", 0.0005)
        self.assertTrue(a["valid"])
        # SYNC behind the six RPDOs (690), at 0x206's priority: OPERATOR_CMD 0x1E0 (95) and
        # the leader's pair (270) outrank them, a drive heartbeat (65) may be on the bus:
        # 500 + 65 + 690 + 95 + 270 + 55 = 1675 (the TPDOs of the last cycle are all back)
        self.assertEqual(r["SYNC"]["R"], 1675)
        # TPDO1 of node 6: released 1675 + 400; blocked 135 (an 8-byte frame), SYNC 55, five
        # TPDOs 575, itself 115: 2075 + 135 + 55 + 575 + 115 = 2955
        self.assertEqual(r["TPDO1 node 6"]["R"], 2955)
        self.assertEqual(r["RPDO1 node 6"]["R"], 500 + 65 + 575 + 95 + 270 + 115)

    def test_refill_gaps(self):
        # one transmit buffer refilled after every frame: a lower-priority frame of another
        # node may take the bus before each frame ahead of SYNC as well
        r, _ = self.rows("cia402", 0.0005)
        g = {x["frame"]: x for x in can_rta.analyse("cia402", send_jitter_s=0.0005, refill_gaps=True)["frames"]}
        self.assertEqual(g["SYNC"]["R"], r["SYNC"]["R"] + 6 * 65)  # six RPDOs ahead, a drive heartbeat before each
        self.assertEqual(g["TPDO1 node 6"]["R"], r["TPDO1 node 6"]["R"] + 6 * 65)
        self.assertEqual(g["TPDO1 node 1"]["B"], r["TPDO1 node 1"]["B"])  # the drives' own queues: unchanged
        c, _ = self.rows("camtrack", 0.0005)
        g = {x["frame"]: x for x in can_rta.analyse("camtrack", send_jitter_s=0.0005, refill_gaps=True)["frames"]}
        self.assertEqual(g["SYNC"]["R"], c["SYNC"]["R"] + 2 * 135)  # CMD_A, CMD_B ahead, a leader frame before each

    def test_feedback_excluded_only_before_sync(self):
        # the master's heartbeat, after SYNC, waits for the TPDOs; SYNC does not
        r, _ = self.rows("cia402", 0.0005)
        self.assertGreater(r["master heartbeat"]["R"], r["SYNC"]["R"] + 6 * 115)
        # remove the exclusion (the feedback as an unrelated sender): SYNC then waits for six TPDOs more
        fs = [dict(f, after_sync=False, jitter=0.0) if f["after_sync"] else f for f in can_frames.cia402()]
        b = can_rta.analyse("cia402", send_jitter_s=0.0005, frames=fs)
        self.assertEqual({x["frame"]: x for x in b["frames"]}["SYNC"]["R"], 1675 + 6 * 115)

    def test_fifo_prefix(self):
        # a priority-ordered follower (no FIFO) would put SYNC first: its R drops by the commands
        fs = [dict(f, sender="follower-prio") if f["sender"] == "follower" else f for f in can_frames.camtrack()]
        fs = [dict(f, jitter=0.0005) if f["sender"] == "follower-prio" else f for f in fs]
        b = {x["frame"]: x for x in can_rta.analyse("camtrack", send_jitter_s=0.0005, frames=fs)["frames"]}
        self.assertEqual(b["SYNC"]["R"], 500 + 135 + 105)  # blocked, then first: the commands come after

    def test_main_exit_status(self):
        # analyse's default send jitter is the firmware's deadline budget: 0 at the default,
        # 1 at the old 2 ms, 1 for a margin nothing meets
        for p in can_frames.PROFILES:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                self.assertEqual(can_rta.main(["analyse", "--profile", p]), 0)
                self.assertEqual(can_rta.main(["analyse", "--profile", p, "--send-jitter-s", "0.002"]), 1)
                self.assertEqual(can_rta.main(["analyse", "--profile", p, "--min-margin", "0.9"]), 1)

    def test_docs_tables_are_the_tools_output(self):
        # docs/cia402.md and docs/protocol.md print the table of the command they give
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        for p, doc in (("cia402", "cia402.md"), ("camtrack", "protocol.md")):
            with open(os.path.join(root, "docs", doc)) as fh:
                text = fh.read()
            self.assertIn("python3 tests/tools/can_rta.py analyse --profile %s --send-jitter-s %g 0.002" %
                          (p, can_rta.DEADLINE_BUDGET_S[p]), text)
            table = can_rta.markdown(
                [can_rta.analyse(p, send_jitter_s=j) for j in (can_rta.DEADLINE_BUDGET_S[p], 0.002)], 0.25)
            self.assertIn(table, text, doc)
            flat = " ".join(text.split())
            self.assertIn("The largest send jitter that keeps 25 %% everywhere is %g ms" %
                          (1e3 * can_rta.max_send_jitter(p)), flat)
            self.assertIn("25 %% needs sends within %g ms" % (1e3 * can_rta.max_send_jitter(p, refill_gaps=True)), flat)

    def test_largest_send_jitter(self):
        for p in can_frames.PROFILES:
            j = can_rta.max_send_jitter(p)
            self.assertGreater(j, 0)
            self.assertGreaterEqual(can_rta.analyse(p, send_jitter_s=j)["min_margin"], 0.25)
            self.assertLess(can_rta.analyse(p, send_jitter_s=j + 1e-6)["min_margin"], 0.25)


ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FOLLOWER_CONFIG = os.path.join(ROOT, "firmware", "include", "camtrack", "follower_config.hpp")
CONTROLLER = os.path.join(ROOT, "firmware", "include", "camtrack", "controller.hpp")
EXAMPLE = os.path.join(ROOT, "docs", "camtrack.example.yaml")


def read(path):
    with open(path) as fh:
        return fh.read()


def below_margin_at_default(follower_config_text, controller_text, min_margin=0.25):
    """The frames of both profiles with less than min_margin at the default
    configuration the firmware's headers give (each profile's deadline budget as
    the follower's latest send, control.cycle_s), and the profiles whose
    analysis does not hold: [] when every frame keeps its margin."""
    cycle = can_rta.firmware_default("cycle_s", text=controller_text)
    bad = []
    for p in sorted(can_frames.PROFILES):
        budget = can_rta.deadline_budget_s(p, text=follower_config_text)
        a = can_rta.analyse(p, send_jitter_s=budget, cycle_s=cycle)
        if not a["valid"]:
            bad.append((p, "the analysis does not hold"))
        bad += [(p, x["frame"], round(x["margin"], 4)) for x in a["frames"] if x["margin"] < min_margin]
    return bad


class DefaultConfiguration(unittest.TestCase):
    """Issue #21: at the default configuration, the firmware's own, every frame of
    both profiles has a margin of at least 25 %."""

    def test_every_frame_keeps_25_percent_at_the_firmware_default(self):
        self.assertEqual(below_margin_at_default(read(FOLLOWER_CONFIG), read(CONTROLLER)), [])

    def test_the_tool_analyses_the_firmware_default(self):
        text = read(FOLLOWER_CONFIG)
        field = can_rta.firmware_default("deadline_budget_s", text=text)
        for p in can_frames.PROFILES:
            self.assertEqual(can_rta.DEADLINE_BUDGET_S[p], can_rta.deadline_budget_s(p, text=text))
            self.assertGreater(can_rta.DEADLINE_BUDGET_S[p], 0.0)
            self.assertLess(can_rta.DEADLINE_BUDGET_S[p], can_frames.CYCLE_S)
        if field == 0.0:  # 0: the profile's own, one constant each
            self.assertEqual(can_rta.DEADLINE_BUDGET_S["cia402"], can_rta.firmware_default("kDeadlineBudgetCia402S"))
            self.assertEqual(can_rta.DEADLINE_BUDGET_S["camtrack"],
                             can_rta.firmware_default("kDeadlineBudgetCamtrackS"))
        # the example configuration (the documented defaults) says the same
        m = re.search(r"^\s+deadline_budget_s:\s*([0-9.eE+-]+)", read(EXAMPLE), re.M)
        self.assertIsNotNone(m)
        self.assertEqual(float(m.group(1)), field)
        self.assertEqual(can_rta.firmware_default("cycle_s", text=read(CONTROLLER)), can_frames.CYCLE_S)

    def test_the_old_default_fails(self):
        # the header as it was (a deadline budget of 2 ms for both profiles): TPDO1 and
        # DRIVE_FB miss 25 %, on both profiles
        text = read(FOLLOWER_CONFIG)
        old = re.sub(r"(\n\s*double\s+deadline_budget_s\s*=\s*)[0-9.eE+-]+;", r"\g<1>0.002;", text)
        self.assertNotEqual(old, text)
        bad = below_margin_at_default(old, read(CONTROLLER))
        self.assertEqual({b[0] for b in bad}, {"camtrack", "cia402"})
        self.assertIn(("cia402", "the analysis does not hold"), bad)
        # and so does either profile's budget above what its analysis allows
        for name, profile, value in (("kDeadlineBudgetCia402S", "cia402", 0.000546),
                                     ("kDeadlineBudgetCamtrackS", "camtrack", 0.000951)):
            raised = re.sub(r"(double\s+%s\s*=\s*)[0-9.eE+-]+;" % name, r"\g<1>%g;" % value, text)
            self.assertNotEqual(raised, text)
            self.assertEqual({b[0] for b in below_margin_at_default(raised, read(CONTROLLER))}, {profile})
        # and a header without the field, or with it twice, is an error, not a guess
        with self.assertRaises(ValueError):
            can_rta.firmware_default("deadline_budget_s", text="struct W { double x = 1.0; };")
        with self.assertRaises(ValueError):
            can_rta.firmware_default("deadline_budget_s", text=text + "\n    double deadline_budget_s = 0.001;\n")


def synthetic_log(profile, seconds=2.5, change=None, extra=None, drop=None):
    """A candump -L log of the frame set: the follower's burst 100 us into each
    cycle, the feedback after it, the leader 1.3 ms into its period, the
    heartbeats on their own phase; SDO traffic before the first SYNC."""
    fs = can_frames.frames(profile)
    T = can_frames.CYCLE_S
    ev = [(0.001, 0x601, 8)] * 3
    for f in fs:
        if f["sporadic"] or f["name"] == drop:
            continue
        dlc = change[1] if change and change[0] == f["name"] else f["dlc"]
        period = change[2] if change and change[0] == f["name"] and len(change) > 2 else f["period"]
        if f["sender"] == "follower":
            off = 0.0001 + 1e-6 * (f["fifo"] + 1) + (f["phase"] * T if f["tail"] else 0)
        elif f["after_sync"]:
            off = 0.0008 + 1e-5 * f["id"]
        else:
            off = 0.0013 + 1e-4 * (f["id"] & 0xF)
        t = 0.01 + off
        while t < seconds:
            ev.append((t, f["id"], dlc))
            t += period
    if extra:
        ev.append((1.7, extra, 8))
    ev.sort()
    fd, path = tempfile.mkstemp(suffix=".log")
    with os.fdopen(fd, "w") as fh:
        for t, i, n in ev:
            fh.write("(%.6f) vcan0 %03X#%s\n" % (1000 + t, i, "00" * n))
    return path


class LogCheck(unittest.TestCase):
    def check(self, profile, **kw):
        path = synthetic_log(profile, **kw)
        try:
            return can_rta.check_log(path, profile, skip_s=0.5)
        finally:
            os.unlink(path)

    def test_the_frame_set_passes(self):
        for p in can_frames.PROFILES:
            r = self.check(p)
            self.assertTrue(r["ok"], r["problems"])
            self.assertEqual(len(r["frames"]), len([f for f in can_frames.frames(p) if not f["sporadic"]]))

    def test_mutants_fail(self):
        cases = [("camtrack", dict(change=("DRIVE_FB_3", 6)), "0x183 DLC 6: not in"),
                 ("cia402", dict(change=("RPDO1 node 2", 8)), "0x202 DLC 8: not in"),
                 ("cia402", dict(change=("CTRL_STATUS", 8, 0.2)), "CTRL_STATUS 0x1E3: median interval"),
                 ("camtrack", dict(change=("LEADER_B", 8, 0.002)), "LEADER_B 0x201: median interval"),
                 ("cia402", dict(drop="heartbeat node 4"), "heartbeat node 4 0x704 DLC 1: not in the log"),
                 ("cia402", dict(extra=0x083), "0x083 DLC 8: not in the cia402 frame set"),
                 ("camtrack", dict(extra=0x187), "0x187 DLC 8: not in the camtrack frame set")]
        for profile, kw, text in cases:
            r = self.check(profile, **kw)
            self.assertFalse(r["ok"], (profile, kw))
            self.assertTrue(any(text in x for x in r["problems"]), (text, r["problems"]))

    def test_the_other_profile_fails(self):
        path = synthetic_log("camtrack")
        try:
            self.assertFalse(can_rta.check_log(path, "cia402", skip_s=0.5)["ok"])
        finally:
            os.unlink(path)


if __name__ == "__main__":
    unittest.main()
