#!/usr/bin/env bash
# Runs ShellCheck (warnings and errors) on every shell script of the repository:
# the same file list as pipe_readers.py (*.sh and files with a sh/bash shebang).
#   tests/static/shellcheck.sh SOURCE_DIR
set -euo pipefail
root=${1:?usage: shellcheck.sh SOURCE_DIR}
here=$(cd "$(dirname "$0")" && pwd)
command -v shellcheck >/dev/null || { echo "shellcheck.sh: shellcheck not installed (apt-get install shellcheck)" >&2; exit 1; }
mapfile -t files < <(python3 "$here/pipe_readers.py" --list "$root")
((${#files[@]} > 0)) || { echo "shellcheck.sh: no shell scripts found under $root" >&2; exit 1; }
cd "$root"
shellcheck -S warning "${files[@]}"
echo "shellcheck.sh: ${#files[@]} scripts clean (severity warning and above)"
