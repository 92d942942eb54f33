#!/usr/bin/env bash
# board.sh - the camtrack emulated arm64 PREEMPT_RT board (qemu-system-aarch64, TCG).
#
# The host kernel has no CAN support and no KVM, so SocketCAN tests run inside a small emulated
# arm64 board: Debian 12's PREEMPT_RT arm64 kernel, a busybox initramfs with the CAN and 9p
# modules, can-utils, cyclictest and the arm64 libc, and a shared host directory over 9p.
# See toolchain/board/README.md.  This file is the command line; the work is done in
#   lib/common.sh    messages, usage errors, installing missing host packages
#   lib/prepare.sh   the cache, the arm64 downloads from Debian, the initramfs (prepare)
#   lib/run.sh       booting the board with qemu and running a command in it (run)
#   lib/selftest.sh  the board's self-test (selftest), with guest-selftest.sh and selftest-hello.cpp
#   guest-init.sh    the guest's /init (POSIX sh, busybox), copied into the initramfs
# shellcheck source-path=SCRIPTDIR
set -euo pipefail

readonly PROG=${0##*/}
BOARD_SH=$(readlink -f "${BASH_SOURCE[0]}")
BOARD_HOME=${BOARD_SH%/*}
readonly BOARD_SH BOARD_HOME
# shellcheck source=lib/common.sh
source "$BOARD_HOME/lib/common.sh"
# shellcheck source=lib/prepare.sh
source "$BOARD_HOME/lib/prepare.sh"
# shellcheck source=lib/run.sh
source "$BOARD_HOME/lib/run.sh"
# shellcheck source=lib/selftest.sh
source "$BOARD_HOME/lib/selftest.sh"

usage() {
  cat <<EOF
Usage:
  $PROG [--verbose] prepare [--refresh]
  $PROG [--verbose] run --share DIR [--timeout SECONDS] [--memory MB] [--smp N]
                        [--env NAME=VALUE]... -- COMMAND [ARGS...]
  $PROG [--verbose] selftest [--timeout SECONDS]
  $PROG --help

Emulated arm64 board (qemu-system-aarch64 -M virt -cpu cortex-a53, TCG) running Debian 12's
PREEMPT_RT kernel with vcan0, can-utils and cyclictest, for SocketCAN tests on a host whose
kernel has no CAN.

Subcommands:
  prepare   Install missing host packages (qemu-system-arm, cpio), download the arm64 kernel
            and userland from Debian with a private apt state (the host's dpkg configuration is
            not touched) and build the initramfs. Everything is cached in
            \$CAMTRACK_BOARD_CACHE (now: $CACHE); a second run downloads nothing.
            --refresh downloads again (e.g. to pick up a newer kernel).
  run       Boot the board with DIR shared over 9p, mounted in the guest at the SAME absolute
            path as on the host (also \$BOARD_SHARE and /share), cd into it and run COMMAND
            there with sh. One argument is taken as a shell command line ('make && ./t');
            several are taken as words of one command, each kept as it is.
            The serial console goes to DIR/board-console.log (and to stderr with --verbose);
            the guest writes the command's exit status to DIR/.board-status.
            --timeout SECONDS  whole boot+run limit, default 600; on expiry qemu is killed
                               and $PROG exits 124
            --memory MB        guest memory, default 512
            --smp N            guest CPUs, default 2
            --env NAME=VALUE   export NAME in the command's environment (repeatable)
            Runs 'prepare' first when the cache is not ready.
  selftest  Boot and check inside the guest: PREEMPT_RT kernel, vcan0 up, a frame sent with
            cansend is received by candump, cyclictest runs for 1 s, and a static aarch64 C++
            hello-world compiled here (aarch64-linux-gnu-g++ -static) runs. Exit 0 only if all
            of that works.

Options:
  --verbose   progress messages and the guest console on stderr
  --help      this text

Environment: CAMTRACK_BOARD_CACHE (see prepare), CAMTRACK_BOARD_KERNEL_ARGS (appended to the
kernel command line), CAMTRACK_BOARD_QEMU_ARGS (extra qemu options, split at spaces; e.g.
"-icount shift=0": one guest instruction = 1 ns of guest time, so guest clocks count instructions).

Exit status of run: the command's status in the guest; 124 on timeout; 125 when the board
itself failed (qemu did not start, the guest did not boot, no status file was written);
130/143 when interrupted; 1 on a preparation error; 2 for bad usage.

Inside the guest the command sees: cwd = the share, PATH=<share>:/usr/local/bin:/usr/bin:/bin:
/usr/sbin:/sbin, HOME=/root, TMPDIR=/tmp (tmpfs), BOARD=camtrack-arm64, BOARD_SHARE=<share>,
BOARD_KERNEL=<uname -r>, plus the --env variables; stdin is /dev/null.

Environment: CAMTRACK_BOARD_CACHE (cache directory), CAMTRACK_BOARD_KERNEL_ARGS (appended to
the guest kernel command line, e.g. "loglevel=7 printk.time=1" to see the boot messages).
EOF
}

# ---------------------------------------------------------------------------------------------
main() {
  while (($#)); do
    case $1 in
      --verbose|-v) set_verbose; shift ;;
      -h|--help|help) usage; exit 0 ;;
      *) break ;;
    esac
  done
  (($#)) || { usage >&2; exit 2; }
  local sub=$1; shift
  case $sub in
    prepare)
      local refresh=0
      while (($#)); do
        case $1 in
          --refresh) refresh=1; shift ;;
          --verbose) set_verbose; shift ;;
          -h|--help) usage; exit 0 ;;
          *) usage_error "prepare: unexpected '$1'" ;;
        esac
      done
      prepare "$refresh"
      echo "board ready: $BOARD_DIR (kernel $(stamp_get "$BOARD_DIR/STAMP" kernel))"
      ;;
    run) run_board "$@" ;;
    selftest) selftest "$@" ;;
    *) usage_error "unknown subcommand '$sub'" ;;
  esac
}

main "$@"
