# shellcheck shell=bash
# toolchain/board/lib/run.sh - sourced by board.sh: `board.sh run`, booting the board with qemu
# and a share, and turning the guest's status file into the exit status.
# Uses PROG (board.sh), lib/common.sh (VERBOSE, die, ...) and lib/prepare.sh (prepare, BOARD_DIR).

readonly KERNEL_APPEND_BASE="console=ttyAMA0 quiet loglevel=1 printk.time=0 panic=-1 rdinit=/init"

sq() { local s=${1//\'/\'\\\'\'}; printf "'%s'" "$s"; }

run_board() {
  local share="" timeout=600 memory=512 smp=2
  local -a envs=()
  while (($#)); do
    case $1 in
      --share) (($# >= 2)) || usage_error "--share needs a directory"; share=$2; shift 2 ;;
      --share=*) share=${1#*=}; shift ;;
      --timeout) (($# >= 2)) || usage_error "--timeout needs seconds"; timeout=$2; shift 2 ;;
      --timeout=*) timeout=${1#*=}; shift ;;
      --memory) (($# >= 2)) || usage_error "--memory needs MB"; memory=$2; shift 2 ;;
      --memory=*) memory=${1#*=}; shift ;;
      --smp) (($# >= 2)) || usage_error "--smp needs a number"; smp=$2; shift 2 ;;
      --smp=*) smp=${1#*=}; shift ;;
      --env) (($# >= 2)) || usage_error "--env needs NAME=VALUE"; envs+=("$2"); shift 2 ;;
      --env=*) envs+=("${1#*=}"); shift ;;
      --verbose) VERBOSE=1; shift ;;
      -h|--help) usage; exit 0 ;;
      --) shift; break ;;
      *) usage_error "run: unexpected '$1' (the command goes after --)" ;;
    esac
  done
  (($#)) || usage_error "run: no COMMAND given (board.sh run --share DIR -- COMMAND ...)"
  [[ -n $share ]] || usage_error "run: --share DIR is required"
  [[ $timeout =~ ^[1-9][0-9]*$ ]] || usage_error "--timeout must be a positive number of seconds"
  if [[ ! $memory =~ ^[0-9]+$ ]] || ((memory < 128)); then usage_error "--memory must be a number of MB >= 128"; fi
  [[ $smp =~ ^[1-8]$ ]] || usage_error "--smp must be 1..8"
  [[ -d $share ]] || die "--share: '$share' is not a directory"
  share=$(cd "$share" && pwd -P)
  [[ $share != *$'\n'* ]] || die "--share: the path must not contain newlines"
  case $share in
    /|/proc|/proc/*|/sys|/sys/*|/dev|/dev/*|/board|/board/*|/run|/run/*|/usr|/usr/bin|/usr/bin/*|/usr/sbin|/usr/sbin/*|/usr/lib|/usr/lib/*|/bin|/bin/*|/sbin|/sbin/*|/lib|/lib/*|/etc|/etc/*)
      die "--share: '$share' would hide part of the guest's own system; use another directory" ;;
  esac
  [[ -w $share ]] || die "--share: '$share' is not writable (the guest writes .board-status there)"
  local e
  for e in "${envs[@]}"; do
    [[ $e =~ ^[A-Za-z_][A-Za-z0-9_]*= ]] || usage_error "--env: '$e' is not NAME=VALUE"
  done

  prepare 0
  local kver
  kver=$(stamp_get "$BOARD_DIR/STAMP" kernel)

  # $work/ctl is shared read-only with the guest (tag "board"): env, user-env, cmd.
  local work ctl
  work=$(mktemp -d "${TMPDIR:-/tmp}/camtrack-board.XXXXXX")
  ctl=$work/ctl
  mkdir "$ctl"
  # shellcheck disable=SC2064
  trap "rm -rf '$work'" EXIT
  printf 'BOARD_SHARE=%s\n' "$(sq "$share")" >"$ctl/env"
  for e in "${envs[@]}"; do printf 'export %s=%s\n' "${e%%=*}" "$(sq "${e#*=}")"; done >"$ctl/user-env"
  if (($# == 1)); then
    printf '%s\n' "$1" >"$ctl/cmd"
  else
    local a line=""
    for a in "$@"; do line+="$(sq "$a") "; done
    printf '%s\n' "$line" >"$ctl/cmd"
  fi

  local log=$share/board-console.log status=$share/.board-status
  rm -f "$status"
  : >"$log" || die "cannot write $log"
  local append=$KERNEL_APPEND_BASE
  ((VERBOSE)) && append+=" board.verbose=1"
  [[ -z ${CAMTRACK_BOARD_KERNEL_ARGS:-} ]] || append+=" $CAMTRACK_BOARD_KERNEL_ARGS"
  local -a qemu=(qemu-system-aarch64 -M virt -cpu cortex-a53 -smp "$smp" -m "$memory"
    -nographic -no-reboot -nic none
    -kernel "$BOARD_DIR/vmlinuz" -initrd "$BOARD_DIR/initrd.gz" -append "$append"
    -virtfs "local,path=${share//,/,,},mount_tag=host0,security_model=none,id=host0"
    -virtfs "local,path=${ctl//,/,,},mount_tag=board,security_model=none,id=board,readonly=on")
  # extra qemu options, e.g. CAMTRACK_BOARD_QEMU_ARGS="-icount shift=0" (1 ns of guest time per
  # guest instruction: the guest's clock then counts instructions)
  local -a extra=()
  [[ -z ${CAMTRACK_BOARD_QEMU_ARGS:-} ]] || read -r -a extra <<<"$CAMTRACK_BOARD_QEMU_ARGS"
  qemu+=("${extra[@]}")
  info "booting $kver: ${qemu[*]}"
  local t0 t1 rc=0 qpid rpid
  t0=$(date +%s.%N)
  # qemu runs in the background so that INT/TERM sent to this script reach it (through
  # timeout, which also enforces --timeout); its output goes through a fifo to the log.
  mkfifo "$work/console"
  if ((VERBOSE)); then
    tr -d '\r' <"$work/console" | tee -a "$log" >&2 &
  else
    tr -d '\r' <"$work/console" >>"$log" &
  fi
  rpid=$!
  timeout -k 5 "$timeout" "${qemu[@]}" </dev/null >"$work/console" 2>&1 &
  qpid=$!
  BOARD_SIGNAL=
  trap 'BOARD_SIGNAL=INT; kill -TERM "$qpid" 2>/dev/null' INT
  trap 'BOARD_SIGNAL=TERM; kill -TERM "$qpid" 2>/dev/null' TERM
  set +e
  while :; do
    wait "$qpid"; rc=$?
    kill -0 "$qpid" 2>/dev/null || break   # wait was only interrupted by a signal
  done
  wait "$rpid"
  set -e
  trap - INT TERM
  t1=$(date +%s.%N)
  if [[ -n $BOARD_SIGNAL ]]; then
    warn "interrupted (SIG$BOARD_SIGNAL): board stopped"
    [[ $BOARD_SIGNAL == INT ]] && exit 130
    exit 143
  fi
  local took
  took=$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}')
  if ((rc == 124 || rc == 137)); then
    warn "timeout: the board did not finish within ${timeout}s, qemu killed (console: $log)"
    ((VERBOSE)) || tail -n 20 "$log" | sed 's/^/  | /' >&2
    exit 124
  fi
  if [[ ! -f $status ]]; then
    warn "board failure: the guest wrote no $status (qemu exit status $rc, ${took}s); the guest did not boot, its init failed, or the command stopped or crashed the board. Last console lines ($log):"
    tail -n 20 "$log" | sed 's/^/  | /' >&2
    exit 125
  fi
  local st
  st=$(tr -d ' \n\r' <"$status")
  if [[ ! $st =~ ^[0-9]+$ ]] || ((st > 255)); then
    warn "board failure: $status holds '$st', not an exit status"
    exit 125
  fi
  info "guest command exited with status $st (boot+run ${took}s)"
  if ((st != 0 && !VERBOSE)); then
    warn "guest command exited with status $st; last console lines ($log):"
    tail -n 20 "$log" | sed 's/^/  | /' >&2
  fi
  exit "$st"
}
