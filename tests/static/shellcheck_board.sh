#!/usr/bin/env bash
# The emulated board's scripts are ShellCheck-clean at every severity (style and
# info included), with the files they source followed (-x): toolchain/board/*.sh
# (board.sh, and guest-init.sh and guest-selftest.sh, POSIX sh for the guest's
# busybox sh) and toolchain/board/lib/*.sh (sourced by board.sh).  Debian shellcheck.
#
#   tests/static/shellcheck_board.sh
#
# First a self-test: a snippet with an unquoted expansion must be refused.
# (tests/static/shellcheck.sh checks every script of the tree, warnings and up.)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
sc=${SHELLCHECK:-shellcheck}
command -v "$sc" >/dev/null || { echo "shellcheck_board.sh: $sc not found (Debian shellcheck)" >&2; exit 2; }

rc=0
printf '#!/bin/sh\nrm -rf $1/tmp\n' | "$sc" -s sh - >/dev/null 2>&1 || rc=$?
if ((rc == 0)); then
    echo "shellcheck_board.sh: SELF-TEST FAILED: a snippet with an unquoted \$1 passed" >&2
    exit 1
fi
echo "self-test: a snippet with an unquoted \$1 is refused"

files=(toolchain/board/*.sh toolchain/board/lib/*.sh)
"$sc" -x "${files[@]}"
echo "shellcheck: all ${#files[@]} board scripts clean (every severity): ${files[*]}"
