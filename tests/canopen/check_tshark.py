#!/usr/bin/python3
"""Wireshark's CANopen dissector (Debian tshark), a decoder nobody here wrote,
against the frames firmware/src/canopen.cpp encodes.

  check_tshark.py CANOPEN_FRAMES_BINARY WORK_DIR

Runs the binary (tests/canopen/canopen_frames.cpp) for a candump -L log and the
list of what each frame is meant to be, converts the log to a pcap file
(LINKTYPE_CAN_SOCKETCAN, 227: the SocketCAN can_frame with the identifier in
network byte order), and dissects it with
  tshark -r FILE -d can.subdissector,canopen -T pdml
Every frame must be the CANopen service it is meant to be (function code and
the node), from the node it is meant to be, without a
malformed-packet or expert warning; every SDO must name the object and
sub-index written; every abort code's name must equal the firmware's
abort_name() (compared without case, punctuation and CiA 301's "(download
only)" note).  Prints 'N passed, M
failed'.
"""
import os
import re
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET

results = []


def check(name, ok, detail=""):
    results.append(bool(ok))
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""), flush=True)


def write_pcap(log_path, pcap_path):
    """candump -L lines -> pcap with link type 227 (LINKTYPE_CAN_SOCKETCAN)."""
    n = 0
    with open(log_path) as src, open(pcap_path, "wb") as out:
        out.write(struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, 227))
        for line in src:
            m = re.match(r"^\((\d+)\.(\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#([0-9A-Fa-f]*)\s*$", line)
            if not m:
                raise ValueError("not a candump -L line: %r" % line)
            data = bytes.fromhex(m.group(4))
            rec = struct.pack(">IBBH", int(m.group(3), 16), len(data), 0, 0) + data
            out.write(struct.pack("<IIII", int(m.group(1)), int(m.group(2)), len(rec), len(rec)) + rec)
            n += 1
    return n


# our service -> Wireshark's function code (SYNC and EMCY share 0x1: the node
# tells them apart, 0 for SYNC)
SERVICES = {
    "NMT": 0x0,
    "SYNC": 0x1,
    "EMCY": 0x1,
    "PDO tx": 0x3,
    "PDO rx": 0x4,
    "SDO response": 0xB,
    "SDO request": 0xC,
    "NMT Error Control": 0xE,
}


def norm(s):
    """Without case and punctuation; CiA 301's "(download only)" note, which
    Wireshark leaves out, is not part of the name."""
    return re.sub(r"[^a-z0-9]", "", s.lower().replace("(download only)", ""))


def fields(packet):
    out = {}
    for f in packet.iter("field"):
        out.setdefault(f.get("name"), f)
    return out


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    binary, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    log, exp, pcap = (os.path.join(work, n) for n in ("canopen.log", "expected.tsv", "canopen.pcap"))
    subprocess.run([binary, log, exp], check=True)
    expected = [line.rstrip("\n").split("\t") for line in open(exp)]
    n = write_pcap(log, pcap)
    check("the log converts to pcap", n == len(expected), "%d frames, %d expectations" % (n, len(expected)))
    out = subprocess.run(["tshark", "-r", pcap, "-d", "can.subdissector,canopen", "-T", "pdml"],
                         capture_output=True, text=True)
    check("tshark dissects the file", out.returncode == 0, out.stderr.strip()[-300:])
    packets = ET.fromstring(out.stdout).findall("packet")
    check("tshark shows every frame", len(packets) == len(expected), "%d of %d" % (len(packets), len(expected)))
    wrong_service, wrong_node, wrong_object, warnings, aborts_checked, abort_mismatch = [], [], [], [], 0, []
    for i, (packet, e) in enumerate(zip(packets, expected)):
        service, node, index, sub, abort, name = e
        fc_want = SERVICES[service]
        fl = fields(packet)
        fc = fl.get("canopen.function_code")
        if fc is None or int(fc.get("show"), 0) != fc_want:
            wrong_service.append("frame %d (%s): function code %s" % (i + 1, service, fc.get("show") if fc else None))
        # the node addressed: an NMT command's node field (0 = all), else the COB-ID's node (0 for SYNC)
        nd = fl.get("canopen.nmt_ctrl.node_id") if service == "NMT" else fl.get("canopen.node_id")
        if nd is None or int(nd.get("show"), 0) != int(node):
            wrong_node.append("frame %d: node %s, want %s" % (i + 1, nd.get("show") if nd is not None else None, node))
        if service.startswith("SDO"):
            mi, si = fl.get("canopen.sdo.main_idx"), fl.get("canopen.sdo.sub_idx")
            if mi is None or si is None or int(mi.get("show"), 0) != int(index, 16) or int(si.get("show"), 0) != int(sub, 16):
                wrong_object.append("frame %d: %s/%s, want %s/%s" % (
                    i + 1, mi.get("show") if mi is not None else None, si.get("show") if si is not None else None,
                    index, sub))
        if int(abort, 16):
            aborts_checked += 1
            ac = fl.get("canopen.sdo.abort_code")
            ws = (ac.get("showname") if ac is not None else "") or ""
            m = re.match(r"^Abort code: (.*) \(0x[0-9a-fA-F]+\)$", ws)
            if not m or norm(m.group(1)) != norm(name):
                abort_mismatch.append("%s: wireshark %r, firmware %r" % (abort, m.group(1) if m else ws, name))
        for f in packet.iter("field"):
            if f.get("name") in ("_ws.malformed", "_ws.expert") or (f.get("name") or "").startswith("_ws.expert"):
                warnings.append("frame %d: %s" % (i + 1, f.get("showname")))
                break
        for p in packet.iter("proto"):
            if p.get("name") == "_ws.malformed":
                warnings.append("frame %d: malformed" % (i + 1))
    kinds = sorted(set(e[0] for e in expected))
    check("every frame is the CANopen service it is meant to be (%s)" % ", ".join(kinds), not wrong_service,
          "; ".join(wrong_service[:5]))
    check("every frame is from or to the node it is meant to be", not wrong_node, "; ".join(wrong_node[:5]))
    check("every SDO names the object and sub-index written", not wrong_object, "; ".join(wrong_object[:5]))
    check("no malformed-frame or expert warning", not warnings, "; ".join(warnings[:5]))
    check("every abort code's name equals Wireshark's (%d codes, both directions)" % (aborts_checked // 2),
          aborts_checked > 0 and not abort_mismatch, "; ".join(abort_mismatch[:8]))
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
