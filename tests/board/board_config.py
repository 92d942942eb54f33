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
