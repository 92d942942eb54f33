#!/usr/bin/python3
"""Every figure of the results tables against the JSON it comes from
(docs/results/), so that a number in the README or in docs/results.md cannot go stale.

  readme_figures.py SOURCE_DIR

The detailed tables are in docs/results.md: checked there are the simulation
table (docs/results/{ff,paper,compared,stereographic}), the board fault table
and its number of checks (docs/results/board/faults.json), the endurance row
(docs/results/board/endurance.json), the URDF arm's row
(docs/results/board/urdf.json) and the two CiA 402 rows
(docs/results/board/cia402.json).  Each figure is formatted from the JSON as
the document prints it and must appear in its row.

README.md's results table summarises them (at most eight rows): its figures
that have a JSON file are checked against it the same way, and every number in
its rows must also appear in docs/results.md.
Prints 'N passed, M failed'.
"""
import json
import os
import re
import sys

results = []


def check(name, ok, detail=""):
    results.append(bool(ok))
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""))


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "."
    res = os.path.join(root, "docs", "results")
    readme = open(os.path.join(root, "README.md")).read().splitlines()
    details = open(os.path.join(root, "docs", "results.md")).read().splitlines()

    def load(rel):
        with open(os.path.join(res, rel)) as f:
            return json.load(f)

    def row(start, doc=None):
        """The table row of `doc` (docs/results.md by default) whose first cell starts with `start`."""
        hits = [line for line in (details if doc is None else doc) if line.startswith("| " + start)]
        return hits[0] if len(hits) == 1 else None

    def figure(label, row_start, text, doc=None):
        r = row(row_start, doc)
        name = "docs/results.md" if doc is None else "README"
        check("%s '%s': %s" % (name, row_start, label), r is not None and text in r,
              "expected %r in %r" % (text, r))

    ff_a, ff_t, pa_t = load("ff/approach.json"), load("ff/tracking.json"), load("paper/tracking.json")
    figure("settle time", "approach (paper Fig. 4)", "| %.2f s |" % ff_a["settle_time_s"])
    figure("final error", "approach (paper Fig. 4)", "final %.3f deg" % ff_a["final_error_deg"])
    figure("max error", "tracking (Fig. 5), paper's law", "| %.3f deg |" % pa_t["max_error_deg"])
    figure("max error", "tracking, with leader-velocity feedforward", "| %.3f deg |" % ff_t["max_error_deg"])
    figure("ratio", "tracking, with leader-velocity feedforward",
           "%.1f times smaller" % (pa_t["max_error_deg"] / ff_t["max_error_deg"]))
    for name, start, fmt in (("orthographic-behind", "start 170 deg off", "settles at %.1f deg"),
                             ("perspective-plane", "target steps behind the camera", "ends at %.1f deg"),
                             ("euler-up", "camera looking straight up", "| %.1f deg |"),
                             ("inertial-down", "camera looking straight down", "| %.1f deg |")):
        c = load("compared/%s.json" % name)
        figure("final error", start, fmt % c["final_error_deg"])
        check("results: %s never settles" % name, c["settle_time_s"] is None)
    st = [load("stereographic/%s.json" % n) for n in ("orthographic-behind", "perspective-plane", "euler-up",
                                                      "inertial-down")]
    mx = [s["max_error_deg"] for s in st]
    se = [s["settle_time_s"] for s in st]
    figure("max error range", "the last four, default task", "%.2f to %.0f deg" % (min(mx), max(mx)))
    figure("settle range", "the last four, default task", "%.0f to %.2f s" % (min(se), max(se)))

    faults = load("board/faults.json")
    passed = faults["checks"].split()[0]
    figure("number of checks", "fault injection (`faults`)", "%s checks" % passed)
    check("docs/results/board/faults.json: every check passed", faults["checks"].endswith(", 0 failed"),
          faults["checks"])
    table = [line for line in details if line.startswith("| ")]
    start = next((i for i, line in enumerate(table) if line.startswith("| fault injected |")), None)
    # (the separator row |---| is not in `table`)
    rows = table[start + 1:start + 1 + len(faults["rows"])] if start is not None else []
    for r, j in zip(rows, faults["rows"]):
        cells = [c.strip() for c in r.strip("|").split("|")]
        check("docs/results.md fault table '%s': injected and counted" % j["fault"],
              cells[1:3] == ["{:,}".format(j["injected"]), "{:,}".format(j["detected"])],
              "docs/results.md %s, JSON %d / %d" % (cells[1:3], j["injected"], j["detected"]))
    check("docs/results.md fault table has a row for every JSON row", len(rows) == len(faults["rows"]))

    end = load("board/endurance.json")
    e = end["summary"]
    r = row("endurance")
    for text in ("%d s" % e["seconds"], "{:,} cycles".format(e["cycles"]),
                 "%d drive-timeout cycles" % e["drive_timeout_cycles"],
                 "median %.0f us" % e["sync_to_feedback_us"]["median"], "max %.0f us" % e["sync_to_feedback_us"]["max"]):
        check("docs/results.md 'endurance': %s" % text, r is not None and text in r, "row %r" % r)
    co = load("board/cia402.json")
    tf, ff = co["tracking"]["figures"], co["faults"]["figures"]
    for what, text in (("bring-up", "bring-up %.3f s" % tf["bringup_s"]),
                       ("SDO transfers", "{:,} SDO transfers".format(tf["sdo_transfers"])),
                       ("max error", "max view error %.4f deg" % tf["max_error_deg_cia402"]),
                       ("v1 max error", "v1 from the same build: %.4f deg" % tf["max_error_deg_v1"]),
                       ("overruns", "%d deadline overruns" % tf["deadline_overruns_cia402"]),
                       ("steps checked", "{:,} target steps".format(tf["target_steps_checked"])),
                       ("violations", "%d violations" % tf["target_invariant_violations"]),
                       ("bus load max", "max %.1f %%" % (100 * tf["bus_load_measured"]["load_max"])),
                       ("bus load median", "median %.1f %%" % (
                           100 * tf["bus_load_measured"]["bits_per_cycle_median"] / 4000.0))):
        figure(what, "CiA 402 profile, bring-up", text)
    check("docs/results/board/cia402.json: every check passed",
          co["tracking"]["checks"].endswith(", 0 failed") and co["faults"]["checks"].endswith(", 0 failed"),
          "%s / %s" % (co["tracking"]["checks"], co["faults"]["checks"]))
    for what, text in (("checks", "%s checks" % co["faults"]["checks"].split()[0]),
                       ("heartbeat bound", "fault %.1f ms after" % ff["heartbeat_lost_fault_ms"]),
                       ("EMCY 0x8130", "0x8130 %.1f to %.1f ms after" % (min(ff["master_lost_emcy_ms"]),
                                                                        max(ff["master_lost_emcy_ms"]))),
                       ("stuck", "Stuck drive refused after %.2f s" % ff["stuck_fault_s"])):
        figure(what, "CiA 402 faults", text)
    ur = load("board/urdf.json")
    uf = ur["figures"]
    check("docs/results/board/urdf.json: every check passed", ur["checks"].endswith(", 0 failed"), ur["checks"])
    for what, text in (("max error", "max view error %.4f deg" % uf["max_error_deg"]),
                       ("final error", "final %.4f deg" % uf["final_error_deg"]),
                       ("violations", "%d violations" % uf["invariant_violations_independent"]),
                       ("cycles checked", "over {:,} cycles".format(uf["cycles_checked_independent"])),
                       ("joint 2", "joint 2 in [%.3f, %.3f] rad" % (uf["joint2_min_rad"], uf["joint2_max_rad"])),
                       ("overruns", "%d deadline overruns" % uf["deadline_overruns"])):
        figure(what, "an arm from a URDF", text)

    # README.md's summary table: its figures against the JSON, and every number in it
    # also in docs/results.md (where the figures without a JSON file are).
    def rd(label, row_start, text):
        figure(label, row_start, text, readme)

    rd("max error with feedforward", "tracking a moving leader", "%.3f deg with feedforward" % ff_t["max_error_deg"])
    rd("max error, paper's law", "tracking a moving leader", "%.3f deg with the paper's law" % pa_t["max_error_deg"])
    rd("ratio", "tracking a moving leader", "%.1f times smaller" % (pa_t["max_error_deg"] / ff_t["max_error_deg"]))
    rd("settle time", "approach from 175 deg off", "after %.2f s" % ff_a["settle_time_s"])
    rd("number of checks", "fault injection on the board", "%s checks" % passed)
    for what, text in (("seconds", "%d s" % e["seconds"]), ("cycles", "{:,} cycles".format(e["cycles"])),
                       ("median", "median %.0f us" % e["sync_to_feedback_us"]["median"]),
                       ("max", "max %.0f us" % e["sync_to_feedback_us"]["max"])):
        rd(what, "endurance on the board", text)
    for what, text in (("bring-up", "bring-up %.3f s" % tf["bringup_s"]),
                       ("max error", "max view error %.4f deg" % tf["max_error_deg_cia402"]),
                       ("v1 max error", "same build: %.4f deg" % tf["max_error_deg_v1"]),
                       ("fault checks", "%s fault checks" % co["faults"]["checks"].split()[0])):
        rd(what, "CiA 402 profile", text)

    number = re.compile(r"\d+(?:,\d{3})*(?:\.\d+)?")

    def numbers(line):
        return number.findall(re.sub(r"\]\([^)]*\)", "]", line))

    known = set(n for line in details for n in numbers(line))
    top = next((i for i, line in enumerate(readme) if line.startswith("| what | result |")), None)
    summary = []
    if top is not None:
        for line in readme[top + 2:]:
            if not line.startswith("| "):
                break
            summary.append(line)
    check("README results table found, 1 to 8 rows", 1 <= len(summary) <= 8, "%d rows" % len(summary))
    for r in summary:
        missing = [n for n in numbers(r) if n not in known]
        check("README results row '%s': every number also in docs/results.md" % r[2:40], not missing,
              ("not in docs/results.md: %s" % missing) if missing else "")
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
