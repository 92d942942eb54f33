#!/usr/bin/env bash
# camtrack-bench runs and writes JSON that reads back (Python's json), with a CPU
# model name that needs escaping: a fake lscpu first in PATH reports
#   Evil "CPU" \ with a tab, a control character (0x01) and a backslash
# and the file must give back exactly that string.  The hand-written JSON of
# the bench before nlohmann-json wrote it raw (invalid JSON).
#
#   tests/programs/test_bench.sh CAMTRACK_BENCH WORK_DIR
# PYTHON: the interpreter (default /usr/bin/python3, Debian's).
set -euo pipefail
[[ $# -eq 2 ]] || { echo "usage: $0 CAMTRACK_BENCH WORK_DIR" >&2; exit 2; }
bench=$1 work=$2
rm -rf "$work" && mkdir -p "$work/bin"
cat >"$work/bin/lscpu" <<'LSCPU'
#!/bin/sh
echo 'Architecture:        x86_64'
printf 'Model name:          Evil "CPU" \\ tab\there \001 end \\\n'
LSCPU
chmod +x "$work/bin/lscpu"
PATH="$work/bin:$PATH" "$bench" --steps 300 --inputs 32 --reps 2 --seed 5 --json "$work/bench.json" >"$work/stdout"
PATH="$work/bin:$PATH" "$bench" --steps 300 --inputs 32 --reps 2 --class singular --class random --no-peer \
  --json "$work/bench-no-peer.json" >"$work/stdout-no-peer"
"${PYTHON:-/usr/bin/python3}" - "$work/bench.json" "$work/bench-no-peer.json" <<'PY'
import json, sys
fails = 0
def check(what, ok, detail=""):
    global fails
    print("%s: %s%s" % ("PASS" if ok else "FAIL", what, (" (%s)" % detail) if detail and not ok else ""))
    fails += 0 if ok else 1
with open(sys.argv[1], encoding="utf-8") as f:
    d = json.load(f)   # raises (test fails) on invalid JSON
want = 'Evil "CPU" \\ tab\there \x01 end \\'
check("machine.cpu reads back exactly as lscpu printed it", d["machine"]["cpu"] == want,
      "%r != %r" % (d["machine"]["cpu"], want))
check("top-level keys in order", list(d) == ["benchmark", "machine", "config", "classes"], list(d))
check("benchmark name", d["benchmark"] == "camtrack-bench")
c = d["config"]
check("config: steps, reps, inputs, seed, model as given",
      (c["steps"], c["reps"], c["inputs"], c["seed"], c["model"], c["params"]) == (300, 2, 32, 5, "kr16", "default"), c)
check("config: timer overhead is a non-negative number", isinstance(c["timer_overhead_ns"], (int, float))
      and c["timer_overhead_ns"] >= 0, c)
check("every class, in the bench's order", list(d["classes"]) == ["random", "projection", "singular", "limits",
                                                                 "saturated", "saturating"], list(d["classes"]))
keys = ["median_ns", "p99_ns", "p999_ns", "max_ns", "min_ns", "worst_min_of_k_ns", "batch_median_ns"]
for name, v in d["classes"].items():
    for mode in ("step", "cycle"):
        s = v[mode]
        check("%s %s: every statistic, positive where a call takes time" % (name, mode),
              list(s) == keys and s["max_ns"] >= s["median_ns"] > 0 and s["batch_median_ns"] > 0, s)
    check("%s: no check figures any more (the bench only measures)" % name,
          not any(k.startswith("qdot_") for k in v) and "equivalence_ok" not in d)
    check("%s: ir_per_call -1 without --ir" % name, v["ir_per_call"] == {"step": -1, "cycle": -1, "peer": -1},
          v["ir_per_call"])
    check("%s: seven flag fractions in [0, 1]" % name, len(v["flags"]) == 7 and
          all(0 <= x <= 1 for x in v["flags"].values()), v["flags"])
    if v["peer"] is not None:
        check("%s: the peer's statistics and ratio" % name, list(v["peer"]) == keys and v["peer_ratio"] > 0, v)
with open(sys.argv[2], encoding="utf-8") as f:
    n = json.load(f)
check("--class singular --class random: those two, in the order given", list(n["classes"]) == ["singular", "random"],
      list(n["classes"]))
check("--no-peer: peer null, ratio 0", all(v["peer"] is None and v["peer_ratio"] == 0 for v in n["classes"].values()))
print("%s" % ("all passed" if fails == 0 else "%d failed" % fails))
sys.exit(1 if fails else 0)
PY
