#!/usr/bin/python3
"""CMakePresets.json's cmakeMinimumRequired equals the top-level
cmake_minimum_required(VERSION ...) (a preset file that needs a newer CMake
than the project says it needs fails on exactly the machines that version
allows).  Prints PASS/FAIL; exit 1 on a mismatch.

  presets_version.py SOURCE_DIR
"""
import json
import os
import re
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "."
presets = json.load(open(os.path.join(root, "CMakePresets.json")))
m = presets["cmakeMinimumRequired"]
want = "%d.%d" % (m["major"], m["minor"]) + (".%d" % m["patch"] if m.get("patch") else "")
text = open(os.path.join(root, "CMakeLists.txt")).read()
got = re.search(r"cmake_minimum_required\s*\(\s*VERSION\s+([0-9.]+)", text)
ok = got is not None and got.group(1) == want
print("%s CMakePresets.json needs CMake %s, CMakeLists.txt says %s" % ("PASS" if ok else "FAIL", want,
                                                                      got.group(1) if got else None))
sys.exit(0 if ok else 1)
