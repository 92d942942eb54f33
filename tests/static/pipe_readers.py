#!/usr/bin/env python3
"""Static check: no pipeline under `set -o pipefail` ends in a reader that can
stop early (grep -q, grep -m, head).

Such a reader exits at its first match or line; the writer upstream then gets
SIGPIPE, and under pipefail the whole pipeline reports failure although the
match was there (issue 10: the bare-metal self-test failed one run in four).
Read the whole output first (a variable and a here-string, or sed -n 1p,
which reads to the end).

    pipe_readers.py [--self-test] [ROOT]
    pipe_readers.py --list [ROOT]      (the shell scripts it scans, for shellcheck.sh)

Scans every shell script of ROOT (files named *.sh and files whose first line
is a sh/bash shebang; git's file list when ROOT is a git work tree), from the
line that turns pipefail on to the end of the file, joining continued lines
and skipping here-document bodies (they run elsewhere, without pipefail).
Exit 0: clean; exit 1: each finding printed as FILE:LINE: text.
"""
import os
import re
import subprocess
import sys

PIPEFAIL = re.compile(r"^\s*set\s+(-[a-zA-Z]*o\s+pipefail|.*-o\s+pipefail|-[a-zA-Z]*\s+-o\s+pipefail)")
PIPEFAIL_ANY = re.compile(r"^\s*set\b[^#]*\bpipefail\b")
PIPEFAIL_OFF = re.compile(r"^\s*set\s+\+o\s+pipefail\b")
# `| grep ... -q` (any bundle holding q or m, or --quiet/--silent/--max-count), `| head`
EARLY = re.compile(
    r"(?<![|>])\|(?!\|)\s*(?:"
    r"grep\b[^|;&]*?\s(?:-[a-zA-Z]*[qm][a-zA-Z]*\b|--quiet\b|--silent\b|--max-count\b)"
    r"|e?grep\b[^|;&]*?\s-[a-zA-Z]*[qm]"
    r"|head\b)"
)
HEREDOC = re.compile(r"(?<!<)<<-?\s*(['\"]?)([A-Za-z_][A-Za-z_0-9]*)\1")
SHEBANG = re.compile(rb"^#!.*\b(ba|da)?sh\b")


def strip_comment(line):
    """Drops a trailing comment (a # at the start or after a blank, outside quotes)."""
    out, quote = [], None
    for i, c in enumerate(line):
        if quote:
            if c == quote:
                quote = None
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1] in " \t"):
            break
        out.append(c)
    return "".join(out)


def logical_lines(text):
    """Yields (first line number, joined text) with here-document bodies left out."""
    lines = text.split("\n")
    i, n = 0, len(lines)
    while i < n:
        start = i
        parts = []
        while True:
            code = strip_comment(lines[i]).rstrip()
            parts.append(code)
            i += 1
            if i < n and (code.endswith("\\") or code.endswith("|") or code.endswith("&&") or code.endswith("||")):
                continue
            break
        joined = " ".join(p.rstrip("\\") for p in parts)
        yield start + 1, joined
        for m in HEREDOC.finditer(joined):
            delim = m.group(2)
            dash = joined[m.start():m.start() + 3] == "<<-"
            while i < n:
                body = lines[i]
                i += 1
                if (body.lstrip("\t") if dash else body) == delim:
                    break


def findings(path, text):
    out = []
    on = False
    for lineno, line in logical_lines(text):
        if PIPEFAIL_OFF.search(line):
            on = False
        elif PIPEFAIL.search(line) or PIPEFAIL_ANY.search(line):
            on = True
        if on and EARLY.search(line):
            out.append(f"{path}:{lineno}: {line.strip()}")
    return out


def shell_scripts(root):
    try:
        names = subprocess.run(["git", "-C", root, "ls-files", "-z"], check=True,
                               capture_output=True).stdout.decode().split("\0")
        names = [n for n in names if n]
    except (OSError, subprocess.CalledProcessError):
        names = []
        for d, dirs, files in os.walk(root):
            dirs[:] = [x for x in dirs if not x.startswith((".", "build"))]
            names += [os.path.relpath(os.path.join(d, f), root) for f in files]
    for n in sorted(names):
        p = os.path.join(root, n)
        if not os.path.isfile(p):
            continue
        if n.endswith(".sh"):
            yield n, p
            continue
        with open(p, "rb") as f:
            if SHEBANG.match(f.readline()):
                yield n, p


BAD = [
    # the bare-metal self-test as it was at 318b53b (issue 10)
    ("set -euo pipefail\n"
     "for pair in a:b; do\n"
     "    if ! arm-none-eabi-nm \"$work/$elf\" | awk '{print $NF}' | grep -qx -- \"$sym\"; then\n"
     "        fails=1\n    fi\ndone\n"),
    "set -o pipefail\nx=$(sed -n 's/a/b/p' f | head -1)\n",
    "set -eo pipefail\nfile x |\n  grep --quiet aarch64 || exit 1\n",
    "#!/bin/bash\nset -e -o pipefail\nfind . | grep -m1 foo\n",
]
GOOD = [
    "set -euo pipefail\nsyms=$(nm x)\ngrep -qx -- \"$s\" <<<\"$syms\"\n",
    "set -e\nnm x | grep -q foo\n",  # no pipefail: grep decides alone
    "set -euo pipefail\ncat >f <<'EOF'\nuname -v | grep -q RT\nEOF\necho ok\n",  # here-document body
    "set -euo pipefail\n# a comment: nm | grep -q x\nhead -c4 f | od -c\n",  # head as the writer
    "set -euo pipefail\nset +o pipefail\nnm x | grep -q foo\n",
    "set -euo pipefail\n[[ $rc -ne 0 ]] || grep -qE 'x|y' log\n",  # || is no pipe
]


def self_test():
    bad = 0
    for i, t in enumerate(BAD):
        if not findings(f"bad{i}", t):
            print(f"pipe_readers self-test: FAIL: bad case {i} not found:\n{t}")
            bad += 1
    for i, t in enumerate(GOOD):
        f = findings(f"good{i}", t)
        if f:
            print(f"pipe_readers self-test: FAIL: good case {i} flagged: {f}")
            bad += 1
    print(f"pipe_readers self-test: {len(BAD) + len(GOOD) - bad} passed, {bad} failed")
    return 1 if bad else 0


def main(argv):
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if argv and argv[0] == "--self-test":
        return self_test()
    if argv and argv[0] == "--list":
        for name, _ in shell_scripts(argv[1] if len(argv) > 1 else "."):
            print(name)
        return 0
    root = argv[0] if argv else "."
    found, count = [], 0
    for name, path in shell_scripts(root):
        count += 1
        with open(path, encoding="utf-8", errors="replace") as f:
            found += findings(name, f.read())
    for f in found:
        print(f"pipe_readers: early-exiting reader in a pipeline under pipefail: {f}")
    print(f"pipe_readers: {count} shell scripts, {len(found)} finding(s)")
    return 1 if found or count == 0 else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
