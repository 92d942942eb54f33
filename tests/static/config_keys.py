#!/usr/bin/env python3
"""docs/camtrack.example.yaml lists every key of docs/configuration.md's key tables.

configuration.md says the example "lists every key with its default value", and
the config tests check that loading the example gives exactly the defaults; a
key left out of the example would keep its default and pass that test unseen.
This check reads the key column of configuration.md (`a.b.c`, with `{x, y}`
alternatives) and the example's key paths, and fails on any documented key the
example does not have, and on any example key the docs do not describe.

    tests/static/config_keys.py PROJECT_DIR [--self-test]
"""
import os
import re
import sys

import yaml  # Debian python3-yaml


def doc_keys(text):
    keys = set()
    for m in re.finditer(r"^\| `([^`]+)`", text, re.M):
        k = m.group(1)
        alt = re.match(r"^(.*)\{([^}]*)\}(.*)$", k)
        if alt:
            for a in alt.group(2).split(","):
                keys.add(alt.group(1) + a.strip() + alt.group(3))
        else:
            keys.add(k)
    return keys


def example_keys(node, prefix=""):
    keys = set()
    if isinstance(node, dict):
        for k, v in node.items():
            path = prefix + str(k)
            keys.add(path)
            # a list (bus.cia402.drives) or a value is a leaf; a mapping has sub-keys
            if isinstance(v, dict):
                keys |= example_keys(v, path + ".")
    return keys


def check(doc_text, example_text):
    documented = doc_keys(doc_text)
    present = example_keys(yaml.safe_load(example_text))
    # a mapping key is present once any of its sub-keys is
    missing = sorted(k for k in documented if k not in present)
    undocumented = sorted(k for k in present
                          if k not in documented and not any(d.startswith(k + ".") for d in documented))
    return documented, missing, undocumented


def main(argv):
    if "--self-test" in argv:
        doc = "| `a.b` | x |\n| `a.{c, d}` | y |\n"
        _, missing, extra = check(doc, "a:\n  b: 1\n  c: 2\n  e: 3\n")
        ok = missing == ["a.d"] and extra == ["a.e"]
        print("self-test: a key left out and a key not documented are found:", "yes" if ok else "NO")
        return 0 if ok else 1
    root = argv[1]
    with open(os.path.join(root, "docs", "configuration.md")) as f:
        doc = f.read()
    with open(os.path.join(root, "docs", "camtrack.example.yaml")) as f:
        ex = f.read()
    documented, missing, undocumented = check(doc, ex)
    for k in missing:
        print(f"FAIL: {k} is in docs/configuration.md but not in docs/camtrack.example.yaml")
    for k in undocumented:
        print(f"FAIL: {k} is in docs/camtrack.example.yaml but not in docs/configuration.md's tables")
    print(f"{len(documented)} documented keys, {len(missing)} missing from the example, "
          f"{len(undocumented)} undocumented")
    return 1 if missing or undocumented else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
