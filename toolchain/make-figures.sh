#!/usr/bin/env bash
# Reproduce the host-simulation figures and results table in docs/:
#   bash toolchain/make-figures.sh            (after a host build in build/host)
# Runs every scenario of camtrack-simulate (tracking and approach also with
# --no-feedforward; each section III scenario also with the default task),
# plots each run and writes docs/results/simulation.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${CAMTRACK_BUILD_DIR:-build}/host
SIM=$BUILD/platform_linux/camtrack-simulate
[ -x "$SIM" ] || { echo "make-figures: build first (cmake -S . -B $BUILD && cmake --build $BUILD)" >&2; exit 1; }
OUT=docs/results
FIG=docs/figures
mkdir -p "$OUT" "$FIG"
run() {  # dir extra-args...
  local dir=$1; shift
  "$SIM" --out "$OUT/$dir" "$@" >/dev/null
}
run ff --scenario tracking
run paper --scenario tracking --no-feedforward
run ff --scenario approach
run paper --scenario approach --no-feedforward
for s in orthographic-behind perspective-plane euler-up inertial-down; do
  run compared --scenario "$s"
  run stereographic --scenario "$s" --task stereographic
done
P=platform_linux/tools/camtrack-plot
$P --out "$FIG" --title "tracking (Fig. 5)" --label "with feedforward" "$OUT/ff/tracking.csv" "$OUT/paper/tracking.csv" --label2 "without (paper)" >/dev/null
$P --out "$FIG" --title "approach (Fig. 4)" --label "stereographic" "$OUT/ff/approach.csv" >/dev/null
for s in orthographic-behind perspective-plane euler-up inertial-down; do
  $P --out "$FIG" --title "$s" --label "$(sed -n 's/.*"task": "\(.*\)".*/\1/p' "$OUT/compared/$s.json")" \
     "$OUT/compared/$s.csv" "$OUT/stereographic/$s.csv" --label2 "stereographic" >/dev/null
done
num() { sed -n "/.*\"$2\": /{s/.*\"$2\": \([^,]*\),*/\1/p;q}" "$1"; }
{
  echo "# Host simulation results"
  echo
  echo "Reproduce: \`bash toolchain/make-figures.sh\` (after \`cmake -S . -B build/host && cmake --build build/host\`)."
  echo "KUKA KR16-2, cycle 4 ms, K_p = 20 1/s, drive servo lag tau = 6 ms, leader positions 8 ms old."
  echo
  echo "| run | task | feedforward | max error (deg) | rms error (deg) | settle < 0.5 deg (s) | final error (deg) | max speed / limit | task undefined (cycles) |"
  echo "|---|---|---|---|---|---|---|---|---|"
  for f in ff/tracking paper/tracking ff/approach paper/approach compared/orthographic-behind stereographic/orthographic-behind \
           compared/perspective-plane stereographic/perspective-plane compared/euler-up stereographic/euler-up \
           compared/inertial-down stereographic/inertial-down; do
    j=$OUT/$f.json
    echo "| $(num "$j" scenario | tr -d '"') | $(num "$j" task | tr -d '"') | $(num "$j" feedforward) | $(num "$j" max_error_deg) | $(num "$j" rms_error_deg) | $(num "$j" settle_time_s) | $(num "$j" final_error_deg) | $(num "$j" max_joint_speed_ratio) | $(num "$j" task_undefined_cycles) |"
  done
  echo
  j=$OUT/ff/tracking.json
  echo "Tracking leader: peak speed $(num "$j" leader_peak_speed_mps) m/s, peak acceleration $(num "$j" leader_peak_accel_mps2) m/s^2, $(num "$j" leader_min_distance_m) to $(num "$j" leader_max_distance_m) m from the lens."
  a=$(num "$OUT/paper/tracking.json" max_error_deg); b=$(num "$OUT/ff/tracking.json" max_error_deg)
  echo "Feedforward reduces the maximum tracking error by a factor of $(awk -v a="$a" -v b="$b" 'BEGIN{printf "%.1f", a/b}')."
} > "$OUT/simulation.md"
# keep the JSON summaries and the markdown; the CSVs are large and reproducible
find "$OUT" -name '*.csv' -delete
echo "make-figures: wrote $OUT/simulation.md and $FIG/*.png"

# The leader-speed sweep (issue #20, item 6; docs/lead.md): a leader at constant
# speed on a circle, 0.1 to 2 m/s, with and without feedforward; its JSON in
# docs/results/speed-sweep/ and its table in docs/results/speed-sweep.md.
"$SIM" --scenario speed-sweep --out "$OUT/speed-sweep" >/dev/null
python3 - "$OUT/speed-sweep/speed-sweep.json" >"$OUT/speed-sweep.md" <<'PY'
import json
import sys

j = json.load(open(sys.argv[1]))
rows = j["rows"]
ff = [r for r in rows if r["feedforward"]]
paper = {r["speed_mps"]: r for r in rows if not r["feedforward"]}
dist = (min(r["leader_min_distance_m"] for r in rows), max(r["leader_max_distance_m"] for r in rows))
print("# Leader-speed sweep")
print()
print("Reproduce: `bash toolchain/make-figures.sh` (after `cmake -S . -B build/host && cmake --build build/host`),")
print("or `camtrack-simulate --scenario speed-sweep` ([lead.md](../lead.md)).")
print("KUKA KR16-2, cycle %g ms, K_p = %g 1/s, drive servo lag %g ms, feedforward lead `lead_s` = %g ms,"
      % (j["cycle_s"] * 1e3, j["kp"], j["servo_tau_s"] * 1e3, j["lead_s"] * 1e3))
print("leader positions %g ms old, one every %g ms, %s task."
      % (j["leader_delay_s"] * 1e3, j["leader_period_s"] * 1e3, j["task"]))
print()
print("The leader moves on a horizontal circle of radius %g m through the point 2 m along the camera's" % j["circle_radius_m"])
print("view axis at the start (the tracking scenario's centre), %.2f to %.2f m from the lens. It starts" % dist)
laps = "once" if j["laps"] == 1 else "%g times" % j["laps"]
print("at rest where the camera looks, reaches its speed smoothly in %g s and then goes round %s at" % (j["ramp_s"], laps))
print("constant speed. The errors are over the laps at constant speed; with the ramp included, the largest error")
print("with feedforward is %.4f deg. The KR16-2 followed every lap within its limits (no speed scaling, the"
      % max(r["max_error_with_ramp_deg"] for r in ff))
print("invariants held).")
print()
print("| leader speed (m/s) | centripetal acceleration (m/s²) | with feedforward: max error (deg) | rms (deg) "
      "| without (paper): max error (deg) | rms (deg) | max error without / with |")
print("|---|---|---|---|---|---|---|")
for r in ff:
    p = paper[r["speed_mps"]]
    v = r["speed_mps"]
    print("| %g | %.3g | %.4f | %.4f | %.4f | %.4f | %.0f |"
          % (v, v * v / j["circle_radius_m"], r["max_error_deg"], r["rms_error_deg"], p["max_error_deg"],
             p["rms_error_deg"], p["max_error_deg"] / r["max_error_deg"]))
ok = all(r["invariants_ok"] and r["speed_scaled_cycles"] == 0 for r in rows)
if not ok:
    print()
    print("**Limits bound or invariants violated in some run: see the JSON.**")
PY
echo "make-figures: wrote $OUT/speed-sweep.md"
