# shellcheck shell=bash
# toolchain/board/lib/selftest.sh - sourced by board.sh: `board.sh selftest`.  Compiles
# selftest-hello.cpp for aarch64, and boots the board (board.sh run) on a fresh share with it and
# guest-selftest.sh, the checks that run in the guest.
# Uses BOARD_SH, BOARD_HOME (board.sh) and lib/common.sh (VERBOSE, die, ...).

readonly GUEST_SELFTEST=$BOARD_HOME/guest-selftest.sh
readonly SELFTEST_HELLO=$BOARD_HOME/selftest-hello.cpp

selftest() {
  local timeout=300
  while (($#)); do
    case $1 in
      --timeout) (($# >= 2)) || usage_error "--timeout needs seconds"; timeout=$2; shift 2 ;;
      --verbose) VERBOSE=1; shift ;;
      -h|--help) usage; exit 0 ;;
      *) usage_error "selftest: unexpected '$1'" ;;
    esac
  done
  need_cmds aarch64-linux-gnu-g++=g++-aarch64-linux-gnu
  local dir
  dir=$(mktemp -d "${TMPDIR:-/tmp}/camtrack-selftest.XXXXXX")
  cp "$SELFTEST_HELLO" "$dir/hello.cpp"
  aarch64-linux-gnu-g++ -std=c++17 -O2 -static -pthread -o "$dir/hello" "$dir/hello.cpp" \
    || die "selftest: cannot compile the aarch64 hello-world"
  cp "$GUEST_SELFTEST" "$dir/selftest.sh"
  local rc=0 t0 t1
  t0=$(date +%s.%N)
  local -a vflag=()
  ((VERBOSE)) && vflag=(--verbose)
  set +e
  ( "$BOARD_SH" "${vflag[@]}" run --share "$dir" --timeout "$timeout" -- sh ./selftest.sh )
  rc=$?
  set -e
  t1=$(date +%s.%N)
  ((VERBOSE)) || grep -E '^(kernel|PASS|FAIL|    |candump|cyclictest|hello|guest|selftest):?' "$dir/board-console.log" || true
  local took
  took=$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}')
  if ((rc == 0)); then
    echo "board selftest: OK (${took}s including preparation)"
    rm -rf "$dir"
  else
    echo "board selftest: FAILED (status $rc, ${took}s); files kept in $dir" >&2
  fi
  return "$rc"
}
