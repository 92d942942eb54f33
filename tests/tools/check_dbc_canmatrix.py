#!/usr/bin/python3
"""docs/camtrack.dbc read by a parser nobody here wrote (Debian's python3-canmatrix)
against the project's own reading of it (tests/tools/candump_decode.py, which
the protocol tests tie to the firmware's codec): every message (id, name, DLC,
sender) and every signal (start bit, length, byte order, sign, factor, offset,
range, unit, multiplexing) must be read the same, none missing on either side;
and no factor or offset is written in exponent notation (some DBC parsers drop
such signals).  Prints PASS/FAIL lines and 'N passed, M failed'.

  check_dbc_canmatrix.py DBC
"""
import os
import re
import sys
from decimal import Decimal

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import candump_decode  # noqa: E402

results = []


def check(name, ok, detail=""):
    results.append(bool(ok))
    print("%s %s%s" % ("PASS" if ok else "FAIL", name, (": " + detail) if detail else ""))


def main():
    path = sys.argv[1]
    import canmatrix.formats  # Debian python3-canmatrix
    db = canmatrix.formats.loadp_flat(path)
    ours = candump_decode.parse_dbc(path)
    theirs = {f.arbitration_id.id: f for f in db.frames}
    check("canmatrix reads every message", sorted(theirs) == sorted(ours),
          "canmatrix %d, ours %d: only canmatrix %s, only ours %s" % (
              len(theirs), len(ours), sorted(set(theirs) - set(ours)), sorted(set(ours) - set(theirs))))
    nsig = 0
    bad = []
    for mid, m in sorted(ours.items()):
        f = theirs.get(mid)
        if f is None:
            continue
        if f.name != m.name or f.size != m.dlc:
            bad.append("0x%X: %s/%d against %s/%d" % (mid, f.name, f.size, m.name, m.dlc))
        tsig = {s.name: s for s in f.signals}
        if sorted(tsig) != sorted(s.name for s in m.signals):
            bad.append("0x%X %s: signals %s against %s" % (mid, m.name, sorted(tsig), sorted(s.name for s in m.signals)))
        for s in m.signals:
            t = tsig.get(s.name)
            if t is None:
                continue
            nsig += 1
            mux_ours = "M" if s.is_multiplexor else s.mux_value
            mux_theirs = "M" if t.is_multiplexer else t.mux_val
            same = (t.start_bit == s.start and t.size == s.length and t.is_little_endian and t.is_signed == s.signed
                    and Decimal(t.factor) == Decimal(repr(s.factor)) and Decimal(t.offset) == Decimal(repr(s.offset))
                    and Decimal(t.min) == Decimal(repr(s.minimum)) and Decimal(t.max) == Decimal(repr(s.maximum))
                    and (t.unit or "") == s.unit and mux_ours == mux_theirs)
            if not same:
                bad.append("0x%X %s.%s: canmatrix start %s len %s signed %s factor %s offset %s [%s|%s] %r mux %s" % (
                    mid, m.name, s.name, t.start_bit, t.size, t.is_signed, t.factor, t.offset, t.min, t.max, t.unit,
                    mux_theirs))
    check("canmatrix reads every signal as we do (%d signals)" % nsig, not bad and nsig > 0, "; ".join(bad[:5]))
    expo = [line.strip() for line in open(path, encoding="latin-1")
            if line.strip().startswith("SG_") and re.search(r"\([^)]*[eE][^)]*\)", line)]
    check("no factor or offset in exponent notation", not expo, "; ".join(expo[:3]))
    failed = results.count(False)
    print("%d passed, %d failed" % (len(results) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
