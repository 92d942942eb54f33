#!/usr/bin/env bash
# clang-tidy (Debian clang-tidy-14) on the portable controller: every
# firmware/src/*.cpp, and through them the headers of firmware/include and
# hal/include, with the checks of the root .clang-tidy (every finding an error).
#
#   tests/static/clang_tidy.sh BUILD_DIR
#
# BUILD_DIR holds compile_commands.json (the top-level CMakeLists exports it).
# First a self-test: a scratch file with an uninitialised variable and a
# declaration whose parameter name differs from its definition must be
# refused, so that a check set that finds nothing cannot pass silently.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=${1:?usage: clang_tidy.sh BUILD_DIR}
tidy=${CLANG_TIDY:-clang-tidy-14}
command -v "$tidy" >/dev/null || { echo "clang_tidy.sh: $tidy not found (Debian clang-tidy-14)" >&2; exit 2; }
[ -f "$build/compile_commands.json" ] || { echo "clang_tidy.sh: no $build/compile_commands.json" >&2; exit 2; }

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$scratch/firmware/include/camtrack"
cp "$root/.clang-tidy" "$scratch/.clang-tidy"
cat >"$scratch/firmware/include/camtrack/bad.hpp" <<'CPP'
namespace camtrack {
int twice(int count);
}
CPP
cat >"$scratch/bad.cpp" <<'CPP'
#include "camtrack/bad.hpp"
int camtrack::twice(int index) {
    int r;
    r = 2 * index;
    return r;
}
CPP
rc=0
"$tidy" --quiet "$scratch/bad.cpp" -- -std=c++17 -I"$scratch/firmware/include" >"$scratch/self.txt" 2>&1 || rc=$?
if ((rc == 0)) || ! grep -F -e "cppcoreguidelines-init-variables" "$scratch/self.txt" >/dev/null ||
   ! grep -F -e "readability-inconsistent-declaration-parameter-name" "$scratch/self.txt" >/dev/null; then
    echo "clang_tidy.sh: SELF-TEST FAILED: the check set did not refuse a known-bad file (exit $rc):" >&2
    cat "$scratch/self.txt" >&2
    exit 1
fi
echo "self-test: a file with an uninitialised variable and a mismatched declaration is refused"

mapfile -t sources < <(find "$root/firmware/src" -name '*.cpp' | sort)
echo "clang-tidy on ${#sources[@]} firmware sources (and firmware/include, hal/include)"
failed=0
# the inner script expands its own positional parameters
# shellcheck disable=SC2016
printf '%s\n' "${sources[@]}" |
    xargs -P "${CAMTRACK_JOBS:-2}" -I{} sh -c '"$0" --quiet -p "$1" "$2" >"$3/$(basename "$2").txt" 2>&1 || echo "$2" >>"$3/failed"' \
        "$tidy" "$build" {} "$scratch"
if [ -s "$scratch/failed" ]; then
    while read -r f; do
        echo "== $f"
        grep -v -e '^[0-9]* warnings* generated' -e '^Suppressed' -e '^Use -header-filter' "$scratch/$(basename "$f").txt" || true
        failed=$((failed + 1))
    done <"$scratch/failed"
    echo "clang-tidy: findings in $failed file(s)"
    exit 1
fi
echo "clang-tidy: clean"
