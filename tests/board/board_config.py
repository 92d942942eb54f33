"""The timing figures the board checks need, read from a camtrack YAML file.

The built-in defaults are taken from docs/camtrack.example.yaml (which the
config tests keep equal to the firmware's defaults); a test's --config file
overrides them.  Only 'section: key: scalar' entries are read: that is all the
checks need (cycle, watchdog bounds, status period).
"""
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(HERE)), "docs", "camtrack.example.yaml")


def _read(path, into):
    section = None
    for raw in open(path):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        m = re.match(r"^([a-z_]+):\s*(.*)$", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"^  ([a-z_]+):\s*(\S.*)?$", line)
        if m and section and m.group(2):
            v = m.group(2).strip()
            try:
                into[(section, m.group(1))] = float(v)
            except ValueError:
                into[(section, m.group(1))] = v


def load(config=None):
    """{(section, key): value} of the defaults, overridden by CONFIG if given."""
    values = {}
    _read(EXAMPLE, values)
    if config:
        _read(config, values)
    return values


ROOT = os.path.dirname(os.path.dirname(HERE))
DECODER = os.path.join(ROOT, "tests", "tools", "candump_decode.py")
BUILTIN_URDF = os.path.join(ROOT, "tests", "data", "kuka_kr16_2.urdf")  # the built-in KR16-2's source


def independent_invariants(run_dir, config=None):
    """The motion invariants of a run computed a second time, by the independent
    decoder from the decoded increment signals of candump.log (the first
    computation is camtrack-bus-sim's, with the firmware's codec), with the
    decoder's default acceleration and jerk bounds (the firmware's).  Returns the
    decoder's "invariants" summary; raises ValueError if it cannot run."""
    import json
    import subprocess
    import sys
    cfg = load(config)
    def unquote(v):
        return v[1:-1] if isinstance(v, str) and len(v) >= 2 and v[0] == v[-1] and v[0] in "'\"" else v
    urdf = unquote(cfg.get(("robot", "urdf"), "~"))
    if urdf in ("~", "null", ""):
        urdf = BUILTIN_URDF
    elif not os.path.isabs(urdf):
        urdf = os.path.join(os.path.dirname(os.path.abspath(config)), urdf)
    if cfg.get(("robot", "acceleration"), "~") not in ("~", "null"):
        raise ValueError("robot.acceleration is set: the independent check knows only the default (2 x velocity)")
    if cfg.get(("robot", "jerk"), "~") not in ("~", "null", 0.0):
        raise ValueError("robot.jerk is set: the independent check knows only the default "
                         "(50 x acceleration, at least 5 x 2e-6 rad / T^3)")
    cmd = [sys.executable, DECODER, "--invariants", "--urdf", urdf,
           "--base-link", unquote(cfg.get(("robot", "base_link"), "base_link")),
           "--tip-link", unquote(cfg.get(("robot", "tip_link"), "tool0")), "--cycle-s", str(cfg[("control", "cycle_s")]),
           "--limit-margin", str(cfg[("control", "limit_margin")]), os.path.join(run_dir, "candump.log")]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode not in (0, 1):
        raise ValueError("candump_decode.py --invariants: exit %d: %s" % (out.returncode, out.stderr.strip()))
    return json.loads(out.stdout)["invariants"]
