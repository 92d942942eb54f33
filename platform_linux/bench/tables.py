#!/usr/bin/python3
"""Markdown tables of camtrack-bench JSON results (docs/performance.md).

  platform_linux/bench/tables.py docs/results/bench.json [more.json ...]

For each file: the control step, the whole cycle and (when measured) the peer,
per input class: median, batch, p99.9, max, min-of-K max (ns) and the
callgrind instructions per call when the JSON has them.
"""
import json
import sys


def fmt(v, d=1):
    return "-" if v is None or v < 0 else "{:,.{}f}".format(v, d)


def table(d, mode, title):
    rows = []
    for cls, v in d["classes"].items():
        s = v.get(mode)
        if not s or not s.get("median_ns"):
            continue
        ir = (v.get("ir_per_call") or {}).get(mode)
        extra = ""
        if mode == "peer":
            extra = " %s |" % fmt(v.get("peer_ratio"))
        rows.append("| %s | %s | %s | %s | %s | %s | %s |%s" % (
            cls, fmt(s["median_ns"]), fmt(s["batch_median_ns"]), fmt(s["p999_ns"]), fmt(s["max_ns"], 0),
            fmt(s["worst_min_of_k_ns"]), fmt(ir), extra))
    if not rows:
        return
    head = "| class | median | batch | p99.9 | max | min-of-K max | instructions |"
    sep = "| --- | --- | --- | --- | --- | --- | --- |"
    if mode == "peer":
        head += " ratio (batch) |"
        sep += " --- |"
    print("%s\n\n%s\n%s\n%s\n" % (title, head, sep, "\n".join(rows)))


def main():
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(sys.argv) >= 2 else 2
    for path in sys.argv[1:]:
        with open(path) as f:
            d = json.load(f)
        m, c = d["machine"], d["config"]
        print("`%s`: %s, kernel %s, %d CPUs; %d calls per class, %d inputs, min of %d, bracket %.1f ns subtracted\n"
              % (path, m["cpu"], m["kernel"], m["online_cpus"], c["steps"], c["inputs"], c["reps"],
                 c["timer_overhead_ns"]))
        table(d, "step", "Control step (ns)")
        table(d, "cycle", "Whole cycle: decode 6 DRIVE_FB + LEADER_A + LEADER_B, step, encode CMD_A, CMD_B, SYNC (ns)")
        table(d, "peer", "Peer: KDL + dynamic Eigen + JacobiSVD (ns)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
