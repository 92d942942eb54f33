#!/usr/bin/python3
"""The cia402 bus profile on the board (or a host with vcan0): camtrack-follower
as CANopen master against camtrack-bus-sim's emulated CiA 402 drives.

  check_cia402.py tracking --v1 DIR --cia402 DIR
      bring-up time (the drives' SDO answers, mode switch and power
      transitions as slow as real drives' may be), tracking against the camtrack protocol from the same build, deadline
      overruns, the motion invariants on the target positions decoded from the
      bus (here, independently of the firmware), Wireshark's dissection.
      Deadline overruns: at most 1 per 1000 cycles per profile and never the
      overrun stop (3 in a row), not 0, because on the emulated board qemu's
      -icount counts the simulator's work into the follower's cycle, so the
      worst sends (up to 0.524 ms in 14 runs) sit one slow cycle below cia402's
      0.545 ms budget.
  check_cia402.py faults --run run_closed_loop.sh --board-bin DIR --host-bin DIR --work DIR
      one run per fault class (EMCY, a drive's heartbeat lost, the master's
      heartbeat lost, an SDO abort at configuration, a drive stuck in switch on
      disabled, a drive rebooting mid-run), each checked from the bus, the
      follower's summary and Wireshark's dissection.

Every candump -L log is converted to pcap (LINKTYPE_CAN_SOCKETCAN) and
dissected with tshark -d can.subdissector,canopen: every CANopen frame must be
the service its identifier says (NMT, SYNC, EMCY, PDO rx/tx, SDO request /
response, NMT error control), without a malformed-frame or expert warning, and
the SDO requests must name every object the master configures.  camtrack's own
frames (leader, status, operator command: 0x1E0..0x1E4) are not CANopen and
are left out.  Prints 'N passed, M failed'.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tests", "tools"))
sys.path.insert(0, os.path.join(ROOT, "tests", "canopen"))
import candump_decode  # noqa: E402
import check_tshark  # noqa: E402

results = []
figures = {}  # written to the work folder's summary.json (docs/results/board/cia402.json archives one)
CAMTRACK_IDS = set(range(0x1E0, 0x1E5))
NODES = [1, 2, 3, 4, 5, 6]
MASTER = 0x7F
COUNTS_PER_RAD = 1048576 * 100 / (2 * math.pi)  # the default scaling (docs/cia402.md)
T = 0.004
# the objects the master writes at bring-up (docs/cia402.md)
CONFIGURED = {(0x6060, 0), (0x60C2, 1), (0x60C2, 2), (0x1017, 0), (0x1016, 1), (0x1400, 1), (0x1400, 2),
              (0x1600, 0), (0x1600, 1), (0x1600, 2), (0x1800, 1), (0x1800, 2), (0x1A00, 0), (0x1A00, 1),
              (0x1A00, 2), (0x6065, 0), (0x605A, 0)}


def check(name, ok, detail=""):
    results.append(bool(ok))
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""), flush=True)
    return ok


def load(path):
    with open(path) as f:
        return json.load(f)


def frames(d):
    """(t, id, data bytes) of every data frame in DIR/candump.log (error frames left out)."""
    out = []
    with open(os.path.join(d, "candump.log")) as f:
        for line in f:
            m = re.match(r"^\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#([0-9A-Fa-f]*)\s*$", line)
            if m:
                out.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))))
    return out


def service_of(can_id, data):
    """What a frame of this CANopen network is, by its identifier; None for camtrack's own."""
    if can_id in CAMTRACK_IDS:
        return None
    node = can_id & 0x7F
    base = can_id & 0x780
    if can_id == 0x000:
        return ("NMT", data[1] if len(data) > 1 else 0)
    if can_id == 0x080:
        return ("SYNC", 0)
    table = {0x080: "EMCY", 0x180: "PDO tx", 0x200: "PDO rx", 0x580: "SDO response", 0x600: "SDO request",
             0x700: "NMT Error Control"}
    if base in table and (node in NODES or (base == 0x700 and node == MASTER)):
        return (table[base], node)
    return ("?", node)


def tshark_check(label, d):
    """Dissect the run's log with Wireshark's CANopen dissector."""
    fr = frames(d)
    log = os.path.join(d, "candump.log")
    clean = os.path.join(d, "candump-data.log")
    with open(log) as src, open(clean, "w") as dst:  # data frames only (the pcap writer wants 3-digit ids)
        for line in src:
            if re.match(r"^\(\d+\.\d+\)\s+\S+\s+[0-9A-Fa-f]{3}#", line):
                dst.write(line)
    pcap = os.path.join(d, "candump.pcap")
    n = check_tshark.write_pcap(clean, pcap)
    out = subprocess.run(["tshark", "-r", pcap, "-d", "can.subdissector,canopen", "-T", "pdml"],
                         capture_output=True, text=True)
    if not check("%s: tshark dissects the run's %d frames" % (label, n), out.returncode == 0 and n == len(fr),
                 out.stderr.strip()[-300:]):
        return
    packets = ET.fromstring(out.stdout).findall("packet")
    wrong, warnings, unknown, objects, kinds = [], [], [], set(), {}
    for i, (packet, (t, can_id, data)) in enumerate(zip(packets, fr)):
        want = service_of(can_id, data)
        if want is None:
            continue
        if want[0] == "?":
            unknown.append("0x%03X" % can_id)
            continue
        kinds[want[0]] = kinds.get(want[0], 0) + 1
        fl = check_tshark.fields(packet)
        fc = fl.get("canopen.function_code")
        if fc is None or int(fc.get("show"), 0) != check_tshark.SERVICES[want[0]]:
            wrong.append("frame %d 0x%03X (%s): function code %s" % (i + 1, can_id, want[0],
                                                                      fc.get("show") if fc is not None else None))
        nd = fl.get("canopen.nmt_ctrl.node_id") if want[0] == "NMT" else fl.get("canopen.node_id")
        if nd is None or int(nd.get("show"), 0) != want[1]:
            wrong.append("frame %d 0x%03X: node %s, want %d" % (i + 1, can_id, nd.get("show") if nd is not None else None,
                                                                 want[1]))
        if want[0] == "SDO request" and data and (data[0] >> 5) == 1:
            mi, si = fl.get("canopen.sdo.main_idx"), fl.get("canopen.sdo.sub_idx")
            if mi is not None and si is not None:
                objects.add((int(mi.get("show"), 0), int(si.get("show"), 0)))
        for f in packet.iter("field"):
            if (f.get("name") or "").startswith("_ws.expert") or f.get("name") == "_ws.malformed":
                warnings.append("frame %d: %s" % (i + 1, f.get("showname")))
                break
        for p in packet.iter("proto"):
            if p.get("name") == "_ws.malformed":
                warnings.append("frame %d: malformed" % (i + 1))
    check("%s: every CANopen frame is the service its id says (%s)" % (
        label, ", ".join("%s %d" % kv for kv in sorted(kinds.items()))), not wrong and not unknown,
        "; ".join(wrong[:4] + unknown[:4]))
    check("%s: no malformed-frame or expert warning" % label, not warnings, "; ".join(warnings[:4]))
    return objects


def sdo_objects_named(label, objects, expect_all=True):
    missing = sorted(CONFIGURED - objects)
    if expect_all:
        check("%s: Wireshark names every object the master writes (%d)" % (label, len(CONFIGURED)), not missing,
              "missing " + ", ".join("%04X:%d" % m for m in missing))


def csp_invariants(d, urdf, margin=0.02, accel_factor=2.0, jerk_factor=candump_decode.JERK_FACTOR):
    """The invariants on the target positions of RPDO1 (decoded here from the
    log): for every drive whose controlword was enable operation (0x000F) at
    two SYNCs in a row, the step between its targets <= v_max T, the change of
    step <= a_max T^2 (a first step from rest), the change of the change <=
    j_max T^3 (j_max = jerk_factor x a_max, at least 5 x 2e-6 rad / T^3, the
    firmware's default; from rest where the change of step is, not checked for
    two steps after an ambiguous SYNC gap), the target inside the soft limits;
    with the counts' rounding as tolerance (x 1.6 for the jerk's).  Returns
    (steps checked, violations, notes, max speed, acceleration and jerk ratio)."""
    q_min, q_max, v_max, a_max = candump_decode.urdf_limits(urdf, accel_factor)
    j_max = candump_decode.default_jerk(a_max, T, jerk_factor)
    last_sync = None
    latest = {}  # node -> (controlword, target) of the last RPDO1 before the SYNC
    actual = {}  # node -> position actual of its last TPDO1
    prev_t, prev_d = [None] * 6, [0.0] * 6
    prev_a = [0.0] * 6  # the last change of step (None: not known)
    checked, bad, notes, max_speed, max_accel, max_jerk = 0, 0, [], 0.0, 0.0, 0.0
    tol = 2.5 / COUNTS_PER_RAD
    tol_j = 1.6 * tol
    for t, can_id, data in frames(d):
        if 0x181 <= can_id <= 0x186 and len(data) == 6:
            actual[can_id - 0x180] = int.from_bytes(data[2:6], "little", signed=True) / COUNTS_PER_RAD
        elif 0x201 <= can_id <= 0x206 and len(data) == 6:
            latest[can_id - 0x200] = (data[0] | data[1] << 8, int.from_bytes(data[2:6], "little", signed=True))
        elif can_id == 0x080 and not data:
            # a SYNC gap beyond the drives' watchdog (1.5 cycles): they stopped, the
            # next step is from rest; within 0.5 ms of it (the log's clock is not the
            # drives'), the change of step is not checked
            gap = t - last_sync if last_sync is not None else 0.0
            last_sync = t
            ambiguous = abs(gap - 1.5 * T) <= 0.0005
            if gap > 1.5 * T:
                prev_d, prev_a = [0.0] * 6, [0.0] * 6
            for i in range(6):
                cw_tgt = latest.get(i + 1)
                if cw_tgt is None or cw_tgt[0] != 0x000F:
                    prev_t[i], prev_d[i], prev_a[i] = None, 0.0, 0.0
                    continue
                q = cw_tgt[1] / COUNTS_PER_RAD
                if prev_t[i] is None and (i + 1) in actual:
                    # the first target of an enable operation, against where the drive reported itself
                    checked += 1
                    if abs(q - actual[i + 1]) > v_max[i] * T + tol:
                        bad += 1
                        if len(notes) < 4:
                            notes.append("t=%.4f joint %d: enabled with target %.7g, %.7g from its actual" % (
                                t, i + 1, q, q - actual[i + 1]))
                if prev_t[i] is not None:
                    step = q - prev_t[i]
                    checked += 1
                    max_speed = max(max_speed, abs(step) / (v_max[i] * T))
                    why = []
                    if abs(step) > v_max[i] * T + tol:
                        why.append("step %.7g > v_max T %.7g" % (step, v_max[i] * T))
                    if not ambiguous:
                        max_accel = max(max_accel, abs(step - prev_d[i]) / (a_max[i] * T * T))
                    if not ambiguous and abs(step - prev_d[i]) > a_max[i] * T * T + tol:
                        why.append("step change %.7g > a_max T^2 %.7g" % (step - prev_d[i], a_max[i] * T * T))
                    if not ambiguous and prev_a[i] is not None:
                        jerk = step - prev_d[i] - prev_a[i]
                        max_jerk = max(max_jerk, abs(jerk) / (j_max[i] * T ** 3))
                        if abs(jerk) > j_max[i] * T ** 3 + tol_j:
                            why.append("change of step change %.7g > j_max T^3 %.7g" % (jerk, j_max[i] * T ** 3))
                    if step != 0 and not (q_min[i] + margin - tol <= q <= q_max[i] - margin + tol):
                        why.append("target %.7g outside the soft limits" % q)
                    if why:
                        bad += 1
                        if len(notes) < 4:
                            notes.append("t=%.4f joint %d: %s" % (t, i + 1, ", ".join(why)))
                    prev_a[i] = None if ambiguous else step - prev_d[i]
                    prev_d[i] = step
                prev_t[i] = q
    return checked, bad, notes, max_speed, max_accel, max_jerk


URDF = os.path.join(ROOT, "tests", "data", "kuka_kr16_2.urdf")


def common(label, d, run_json="tracking.json"):
    r = load(os.path.join(d, run_json))
    f = load(os.path.join(d, "follower.json"))
    check("%s: both programs ran the cia402 profile" % label, r.get("profile") == "cia402" and f.get("profile") == "cia402")
    check("%s: no invariant violation on the bus (camtrack-bus-sim)" % label, r["invariant_violations"] == 0,
          "%d" % r["invariant_violations"])
    n, bad, notes, ms, ma, mj = csp_invariants(d, URDF)
    check("%s: the invariants hold on the target positions decoded here from the log" % label, bad == 0 and n > 0,
          "%d steps checked, %d violations, max speed ratio %.3f, acceleration %.3f, jerk %.3f%s" % (
              n, bad, ms, ma, mj, "; " + "; ".join(notes) if notes else ""))
    objects = tshark_check(label, d)
    return r, f, objects


def sdo_timing(d):
    """From the bus: each SDO response's delay after its node's request, whether a later
    request (another node's) was answered first, and how many uploads came without size."""
    pending, delays, crossed, no_size, seq, last = {}, [], 0, 0, 0, 0
    for t, can_id, data in frames(d):
        if 0x601 <= can_id <= 0x67F:
            seq += 1
            pending[can_id & 0x7F] = (t, seq)
        elif 0x581 <= can_id <= 0x5FF and (can_id & 0x7F) in pending:
            t0, n = pending.pop(can_id & 0x7F)
            delays.append(t - t0)
            crossed += n < last
            last = max(last, n)
            no_size += len(data) == 8 and data[0] == 0x42
    return sorted(delays), crossed, no_size


def tracking(a):
    v1 = load(os.path.join(a.v1, "tracking.json"))
    fv1 = load(os.path.join(a.v1, "follower.json"))
    r, f, objects = common("cia402 tracking", a.cia402)
    sdo_objects_named("cia402 tracking", objects or set())
    bring = r["cia402_all_enabled_s"]
    check("bring-up: all six drives in operation enabled within 1 s of their power-on", 0 < bring < 1.0,
          "%.3f s (the master: %.3f s from reset communication)" % (bring, f["cia402_bringup_s"]))
    check("bring-up: every object written and read back, no retry",
          f["cia402_sdo_transfers"] == 6 * 40 and f["cia402_sdo_retries"] == 0,
          "%d transfers, %d retries" % (f["cia402_sdo_transfers"], f["cia402_sdo_retries"]))
    check("bring-up: the drives did what real drives legally do (every SDO answer late, switch on and enable delayed)",
          r["cia402_sdo_delayed"] == r["cia402_sdo_requests"] > 0 and r["cia402_power_delayed"] > 0 and
          r["cia402_sdo_dropped"] == 0,
          "%d of %d SDO answers late, %d SYNCs a transition waited" % (
              r["cia402_sdo_delayed"], r["cia402_sdo_requests"], r["cia402_power_delayed"]))
    delays, crossed, no_size = sdo_timing(a.cia402)
    med = delays[len(delays) // 2] if delays else 0
    check("bring-up, on the bus: SDO answers late (median over 1 ms, none beyond the 50 ms timeout), crossing between "
          "the drives, uploads without the size bit",
          len(delays) == 6 * 40 and med > 0.001 and delays[-1] < 0.050 and crossed > 0 and no_size == 6 * 19,
          "%d answers, delay min %.2f median %.2f max %.2f ms, %d crossed, %d uploads without size" % (
              len(delays), delays[0] * 1e3 if delays else 0, med * 1e3, delays[-1] * 1e3 if delays else 0, crossed,
              no_size))
    figures.update({"sdo_delay_ms_min": round(delays[0] * 1e3, 3) if delays else None,
                    "sdo_delay_ms_median": round(med * 1e3, 3),
                    "sdo_delay_ms_max": round(delays[-1] * 1e3, 3) if delays else None, "sdo_answers_crossed": crossed})
    check("tracking: max view error within 10 % of the camtrack protocol's from the same build",
          r["max_error_deg"] <= 1.10 * v1["max_error_deg"],
          "cia402 %.4f deg, v1 %.4f deg (rms %.4f and %.4f)" % (r["max_error_deg"], v1["max_error_deg"],
                                                                r["rms_error_deg"], v1["rms_error_deg"]))
    def overrun_stop(fj):
        return "deadline overruns" in (fj.get("active_fault"), fj.get("last_fault"))
    check("tracking: at most 1 deadline overrun per 1000 cycles, never the overrun stop (both profiles)",
          all(fj["deadline_overruns"] * 1000 <= fj["cycles"] and not overrun_stop(fj) for fj in (f, fv1)),
          "cia402 %d in %d cycles (worst send %.3f ms, budget %.3f ms), v1 %d in %d cycles (worst send %.3f ms, "
          "budget %.3f ms); last fault: cia402 %s, v1 %s" % (
              f["deadline_overruns"], f["cycles"], f.get("send_late_ns_max", 0) / 1e6,
              f.get("deadline_budget_ns", 0) / 1e6, fv1["deadline_overruns"], fv1["cycles"],
              fv1.get("send_late_ns_max", 0) / 1e6, fv1.get("deadline_budget_ns", 0) / 1e6,
              f.get("last_fault"), fv1.get("last_fault")))
    check("tracking: no fault, no drive stopped on its own", f["fault_count"] == 0 and
          r["cia402_sync_watchdog_stops"] == 0 and r["cia402_master_lost_stops"] == 0 and r["cia402_refused_targets"] == 0,
          "faults %d, SYNC watchdog stops %d" % (f["fault_count"], r["cia402_sync_watchdog_stops"]))
    print("INFO figures: bring-up %.3f s (drives' power-on to all enabled), master %.3f s; max error cia402 %.4f deg, "
          "v1 %.4f deg; SYNC-to-TPDO frames %d" % (bring, f["cia402_bringup_s"], r["max_error_deg"], v1["max_error_deg"],
                                                   r["cia402_tpdos"]))
    load_m = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "tools", "can_bus_load.py"), "measure",
                             os.path.join(a.cia402, "candump.log")], capture_output=True, text=True)
    n, bad, notes, ms, ma, mj = csp_invariants(a.cia402, URDF)
    figures.update({"bringup_s": bring, "master_bringup_s": f["cia402_bringup_s"],
                    "sdo_answers_delayed": r["cia402_sdo_delayed"], "power_delayed_syncs": r["cia402_power_delayed"],
                    "sdo_transfers": f["cia402_sdo_transfers"], "max_error_deg_cia402": r["max_error_deg"],
                    "max_error_deg_v1": v1["max_error_deg"], "rms_error_deg_cia402": r["rms_error_deg"],
                    "rms_error_deg_v1": v1["rms_error_deg"], "deadline_overruns_cia402": f["deadline_overruns"],
                    "deadline_overruns_v1": fv1["deadline_overruns"], "target_steps_checked": n,
                    "target_invariant_violations": bad, "target_max_speed_ratio": round(ms, 4),
                    "target_max_accel_ratio": round(ma, 4), "target_max_jerk_ratio": round(mj, 4), "cycles": f["cycles"],
                    "cycle_ns_max_v1": fv1["cycle_ns_max"], "cycle_ns_p50_v1": fv1["cycle_ns_p50"],
                    "cycle_ns_max_cia402": f["cycle_ns_max"], "cycle_ns_p50_cia402": f["cycle_ns_p50"],
                    "bus_load_measured": json.loads(load_m.stdout) if load_m.returncode == 0 else None})


class Runner:
    def __init__(self, a):
        self.a = a

    def run(self, name, seconds, bus_args=(), fol_args=(), inject=None, inject_after=3, expect_ok=True):
        d = os.path.join(self.a.work, name)
        env = dict(os.environ)
        env.pop("CAMTRACK_INJECT", None)
        if inject:
            env["CAMTRACK_INJECT"] = inject
            env["CAMTRACK_INJECT_AFTER"] = str(inject_after)
        cmd = ["bash", self.a.run, "--out", d, "--board-bin", self.a.board_bin, "--host-bin", self.a.host_bin,
               "tracking", str(seconds), "--profile", "cia402"] + list(bus_args) + ["--", "--profile", "cia402"] + \
            list(fol_args)
        with open(d + ".log", "w") as log:
            rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        if expect_ok:
            check("%s: closed loop ran" % name, rc == 0, "exit %d (log %s.log)" % (rc, d))
        return d, rc


ACK = "camtrack-ack --can vcan0 --id 480"  # OPERATOR_CMD 0x1E0 of the cia402 profile


def fault_row(f):
    return f.get("last_fault"), f.get("cia402_fault_kind"), f.get("cia402_fault_node")


def faults(a):
    r = Runner(a)
    # 1. EMCY from drive 4 at 3 s; the acknowledge at about 5.5 s
    d, _ = r.run("emcy", 8, ["--emcy-drive", "4:3:2310"], inject="sleep 2.5; " + ACK, inject_after=3)
    bus, f, _ = common("emcy", d)
    check("emcy: the fault is the drive's emergency, with its code and register",
          f["last_fault"] == "drive emergency message" and f["cia402_last_emcy_node"] == 4 and
          f["cia402_last_emcy_code"] == 0x2310 and f["cia402_last_emcy_register"] == 0x03, str(fault_row(f)))
    fr = frames(d)
    emcy_t = [t for t, i, data in fr if i == 0x084 and len(data) == 8 and data[0] == 0x10 and data[1] == 0x23]
    ack_t = [t for t, i, data in fr if i == 0x1E0]
    reset_t = [t for t, i, data in fr if i == 0x204 and len(data) == 6 and data[0] & 0x80]
    check("emcy: on the bus: the EMCY 0x2310 from node 4, the acknowledge, then the fault reset (controlword bit 7)",
          len(emcy_t) == 1 and len(ack_t) >= 1 and reset_t and emcy_t[0] < ack_t[0] < reset_t[0],
          "EMCY %s, acknowledge %s, first reset %s" % (emcy_t[:1], ack_t[:1], reset_t[:1]))
    check("emcy: one fault reset only, and tracking again after it",
          bus["cia402_fault_resets"] == 1 and f["acknowledges"] == 1 and tracked_after_fault(d),
          "resets %d, acknowledges %d, final %s" % (bus["cia402_fault_resets"], f["acknowledges"], f["final_state"]))
    # 2. drive 1's heartbeat stops at 3 s (its PDOs go on)
    d, _ = r.run("heartbeat-lost", 6, ["--heartbeat-stop", "1:3"], expect_ok=False)
    bus, f, _ = common("heartbeat-lost", d)
    fr = frames(d)
    last_hb = max((t for t, i, data in fr if i == 0x701 and data == b"\x05"), default=None)
    # the follower's reaction on the bus: from the next cycle on its RPDOs stop commanding motion
    # (controlled stop); the bound is taken from its log: the first cycle with the fault
    check("heartbeat-lost: the fault is the lost heartbeat of node 1",
          f["last_fault"] == "drive lost (heartbeat)" and f["cia402_fault_kind"] == "heartbeat lost" and
          f["cia402_fault_node"] == 1, str(fault_row(f)))
    t_fault = first_fault_time(d, 12)
    t_first_sync = next(t for t, i, data in fr if i == 0x080)
    t_first_frame = fr[0][0]
    if last_hb is not None and t_fault is not None:
        # follower log time 0 = its first cycle = the first frame on the bus (NMT reset communication)
        delay = t_first_frame + t_fault - last_hb
        check("heartbeat-lost: fault within 60 ms + 1 cycle of the drive's last heartbeat", 0.058 <= delay <= 0.060 + T + 0.002,
              "%.1f ms" % (delay * 1e3))
        figures["heartbeat_lost_fault_ms"] = round(delay * 1e3, 1)
    else:
        check("heartbeat-lost: the fault and the last heartbeat are in the logs", False, "%s %s" % (last_hb, t_fault))
    del t_first_sync
    # 3. the master dies (SIGKILL) at about 4 s: the drives stop by themselves
    d, _ = r.run("master-lost", 8, inject="sleep 1; killall -9 camtrack-follower", inject_after=3, expect_ok=False)
    bus = load(os.path.join(d, "tracking.json"))
    fr = frames(d)
    last_sync = max(t for t, i, data in fr if i == 0x080)
    last_mhb = max(t for t, i, data in fr if i == 0x700 + MASTER)
    hb_emcy = {i - 0x80: t for t, i, data in fr if 0x081 <= i <= 0x086 and data[:2] == b"\x30\x81"}
    check("master-lost: every drive stopped on its SYNC watchdog and went to switch on disabled (0x605A = 2)",
          bus["cia402_sync_watchdog_stops"] == 6 and all(bus["cia402_power_%d" % k] == "switch on disabled"
                                                         for k in range(1, 7)),
          "%d stops, states %s" % (bus["cia402_sync_watchdog_stops"], [bus["cia402_power_%d" % k] for k in range(1, 7)]))
    late = [k for k, t in hb_emcy.items() if not (last_mhb + 0.060 - 0.005 <= t <= last_mhb + 0.060 + 0.025)]
    check("master-lost: on the bus, every drive's EMCY 0x8130 (heartbeat error) 60 ms after the master's last heartbeat",
          sorted(hb_emcy) == NODES and not late,
          "EMCY from nodes %s at +%s ms" % (sorted(hb_emcy), [round((hb_emcy[k] - last_mhb) * 1e3, 1) for k in sorted(hb_emcy)]))
    figures["master_lost_emcy_ms"] = [round((hb_emcy[k] - last_mhb) * 1e3, 1) for k in sorted(hb_emcy)]
    rpdo_after = [1 for t, i, data in fr if t > last_sync and 0x201 <= i <= 0x206]
    tpdo_after = [1 for t, i, data in fr if t > last_sync and 0x181 <= i <= 0x186]
    check("master-lost: after the master's last SYNC no RPDO, and only the six TPDOs answering it",
          not rpdo_after and len(tpdo_after) <= 6, "%d RPDOs, %d TPDOs after it" % (len(rpdo_after), len(tpdo_after)))
    tshark_check("master-lost", d)
    # 4. an SDO abort at configuration: node 3 refuses 0x60C2
    d, rc = r.run("sdo-abort", 4, ["--sdo-abort", "3:60C2"], expect_ok=False)
    log = open(os.path.join(d, "follower.log")).read()
    want = "node 3 (joint 3): SDO transfer refused, object 0x60C2:1, abort code 0x06090030 (invalid value for parameter"
    check("sdo-abort: the follower refuses to start, naming node, object and abort code", want in log,
          (re.findall(r"bring-up failed.*", log) or ["no message"])[0])
    fr = frames(d)
    check("sdo-abort: nothing moved: no SYNC, no PDO", not [1 for t, i, data in fr if i == 0x080 or 0x201 <= i <= 0x206])
    objects = tshark_check("sdo-abort", d)
    check("sdo-abort: Wireshark shows the refused write of 0x60C2", (0x60C2, 1) in (objects or set()))
    # 5. a drive stuck in switch on disabled
    d, rc = r.run("stuck", 4, ["--stuck-drive", "2"], expect_ok=False)
    log = open(os.path.join(d, "follower.log")).read()
    check("stuck: the follower refuses to start, naming the state",
          "node 2 (joint 2): did not reach operation enabled, stuck in switch on disabled (remote bit not set)" in log,
          (re.findall(r"bring-up failed.*", log) or ["no message"])[0])
    f = load(os.path.join(d, "follower.json"))
    t_fault = first_fault_time(d, 11)
    check("stuck: within the enable bound (bring-up + 0.5 s)", t_fault is not None and t_fault <= 1.5,
          "%s s" % t_fault)
    figures["stuck_fault_s"] = round(t_fault, 3) if t_fault is not None else None
    tshark_check("stuck", d)
    # 6. drive 6 power-cycles at 3 s; the acknowledge at about 5 s brings the bus up again
    d, _ = r.run("reboot", 9, ["--reboot-drive", "6:3"], inject="sleep 2; " + ACK, inject_after=3)
    bus, f, _ = common("reboot", d)
    fr = frames(d)
    boots = [t for t, i, data in fr if i == 0x706 and data == b"\x00"]
    resets = [t for t, i, data in fr if i == 0x000 and data[:1] == b"\x82"]
    check("reboot: on the bus: node 6's boot-up mid-run, then (after the acknowledge) reset communication again",
          len(boots) >= 3 and len(resets) == 2 and boots[1] < resets[1],
          "boot-ups of node 6 at %s, resets at %s" % (boots, resets))
    check("reboot: the follower stopped, then brought the bus up again and tracked",
          f["fault_count"] == 1 and f["acknowledges"] == 1 and f["cia402_bringups"] == 2 and tracked_after_fault(d),
          "faults %d (%s), acknowledges %d, bring-ups %d, final %s" % (
              f["fault_count"], f["last_fault"], f["acknowledges"], f["cia402_bringups"], f["final_state"]))


def tracked_after_fault(d):
    """True if the follower tracked again after its last cycle in fault (follower-cycles.csv)."""
    import csv
    with open(os.path.join(d, "follower-cycles.csv")) as f:
        states = [int(r["state"]) for r in csv.DictReader(f) if not r["cycle"].startswith("#")]
    last_fault = max((i for i, st in enumerate(states) if st == 4), default=None)
    return last_fault is not None and 1 in states[last_fault:]


def first_fault_time(d, code):
    """Seconds from the follower's first cycle to its first cycle with fault `code` (follower-cycles.csv)."""
    import csv
    with open(os.path.join(d, "follower-cycles.csv")) as f:
        rows = [r for r in csv.DictReader(f) if not r["cycle"].startswith("#")]
    t0 = float(rows[0]["t"]) if rows else 0.0
    for r in rows:
        if int(r["fault"]) == code:
            return float(r["t"]) - t0
    return None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="mode", required=True)
    t = sub.add_parser("tracking")
    t.add_argument("--v1", required=True)
    t.add_argument("--cia402", required=True)
    f = sub.add_parser("faults")
    for k in ("--run", "--board-bin", "--host-bin", "--work"):
        f.add_argument(k, required=True)
    a = p.parse_args()
    if a.mode == "tracking":
        tracking(a)
    else:
        faults(a)
    failed = results.count(False)
    checks = "%d passed, %d failed" % (len(results) - failed, failed)
    print(checks)
    work = a.work if a.mode == "faults" else os.path.dirname(os.path.abspath(a.cia402))
    with open(os.path.join(work, "summary.json"), "w") as out:
        json.dump({"mode": a.mode, "checks": checks, "figures": figures}, out, indent=1)
    return 1 if failed or not results else 0


if __name__ == "__main__":
    sys.exit(main())
