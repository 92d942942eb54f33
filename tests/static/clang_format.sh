#!/usr/bin/env bash
# Every C and C++ file of the project is formatted as the root .clang-format
# says (Debian clang-format-14).
#
#   tests/static/clang_format.sh
#
# Checked: firmware/, hal/, platform_linux/, tests/ (*.c, *.cpp, *.h, *.hpp).
# First a self-test: a badly indented snippet must be refused.  To fix:
#   clang-format-14 -i FILE...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cd "$root"
fmt=${CLANG_FORMAT:-clang-format-14}
command -v "$fmt" >/dev/null || { echo "clang_format.sh: $fmt not found (Debian clang-format-14)" >&2; exit 2; }

rc=0
printf 'int f(int a){\nif(a) return 1;\n      return 0;}\n' |
    "$fmt" --dry-run --Werror --assume-filename=firmware/src/x.cpp >/dev/null 2>&1 || rc=$?
if ((rc == 0)); then
    echo "clang_format.sh: SELF-TEST FAILED: a badly formatted snippet passed" >&2
    exit 1
fi
echo "self-test: a badly formatted snippet is refused"

mapfile -t files < <(find firmware hal platform_linux tests -type f \( -name '*.c' -o -name '*.cpp' -o -name '*.h' -o -name '*.hpp' \) | sort)
bad=()
for f in "${files[@]}"; do
    "$fmt" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if ((${#bad[@]})); then
    printf 'not formatted: %s\n' "${bad[@]}"
    echo "clang-format: ${#bad[@]} of ${#files[@]} files are not formatted (fix: $fmt -i FILE...)"
    exit 1
fi
echo "clang-format: all ${#files[@]} files formatted"
