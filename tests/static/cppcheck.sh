#!/usr/bin/env bash
# Static analysis of the firmware with cppcheck (Debian cppcheck 2.10).
#
#   tests/static/cppcheck.sh [BUILD_DIR]
#
# Checks firmware/ (sources, headers, the bare-metal image) with
#   --enable=warning,performance,portability --std=c++17 --inline-suppr
#   -I firmware/include -I hal/include
# and the suppressions in tests/static/cppcheck.suppress (each one commented).
# Eigen's include directory is not passed: its internals are not analysed.
# Exit 1 on any finding.  With BUILD_DIR, cppcheck keeps its analysis cache
# there (--cppcheck-build-dir) and writes cppcheck.txt with the findings.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
command -v cppcheck >/dev/null || { echo "cppcheck.sh: cppcheck not found" >&2; exit 2; }

# --enable= takes a comma-separated list (one argument)
# shellcheck disable=SC2054
args=(--enable=warning,performance,portability --error-exitcode=1 --inline-suppr
      --std=c++17 -I firmware/include -I hal/include
      --suppressions-list="$here/cppcheck.suppress"
      -j "${CAMTRACK_JOBS:-2}" --quiet
      --template='{file}:{line}:{column}: {severity}: {message} [{id}]')
out=/dev/null
if [[ $# -ge 1 ]]; then
    mkdir -p "$1/cppcheck-cache"
    args+=(--cppcheck-build-dir="$1/cppcheck-cache")
    out="$1/cppcheck.txt"
fi
echo "== cppcheck $(cppcheck --version | sed 's/^Cppcheck //') on firmware/"
set +e
cppcheck "${args[@]}" firmware/ 2>&1 | tee "$out"
rc=${PIPESTATUS[0]}
set -e
if [[ $rc -ne 0 ]]; then
    echo "== cppcheck: FAILED (findings above; fix them, or suppress a proven false positive in tests/static/cppcheck.suppress with a comment)"
    exit 1
fi
echo "== cppcheck: clean"
