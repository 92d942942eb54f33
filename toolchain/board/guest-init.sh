#!/bin/sh
# /init of the camtrack emulated board: toolchain/board/guest-init.sh, copied into the initramfs
# by board.sh (lib/prepare.sh, build_board; the initramfs' build id covers this file).
# Runs as PID 1 under the arm64 busybox sh (POSIX sh, busybox applets).  Nothing is substituted
# into it: what changes from run to run comes from the read-only 9p control share "board"
# (/board/env: BOARD_SHARE; /board/user-env: the --env variables; /board/cmd: the command) and
# the kernel command line (board.verbose=1); the module list from /etc/board/modules.boot.
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
V=
say() { [ -z "$V" ] || echo "board: $*"; }
halt_board() {
  cd /; sync
  [ -n "$V" ] || echo 0 >/proc/sys/kernel/printk   # no "reboot: Power down" after the output
  poweroff -f; sleep 5
}
fail() { echo "board: init: $*" >&2; halt_board; }

/bin/busybox mount -t proc proc /proc
/bin/busybox --install -s 2>/dev/null   # applet links; existing programs are kept
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null
mkdir -p /dev/pts /dev/shm
mount -t devpts devpts /dev/pts
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /tmp
mount -t tmpfs -o mode=755 tmpfs /run
case " $(cat /proc/cmdline) " in *" board.verbose=1 "*) V=1 ;; esac
[ -n "$V" ] || echo 1 >/proc/sys/kernel/printk

while read -r m; do
  insmod "/lib/modules/$m" || fail "insmod $m failed"
done </etc/board/modules.boot
say "modules loaded"

hostname board
ip link set lo up || fail "cannot bring up lo"
ip link add dev vcan0 type vcan || fail "cannot create vcan0"
echo 1000 >/sys/class/net/vcan0/tx_queue_len || fail "cannot set txqueuelen of vcan0"
ip link set vcan0 up || fail "cannot bring up vcan0"
say "vcan0 up"

mkdir -p /board
mount -t 9p -o trans=virtio,version=9p2000.L,ro board /board || fail "cannot mount the control share"
# shellcheck source=/dev/null  # written by board.sh run for each run
. /board/env || fail "cannot read /board/env"
[ -n "${BOARD_SHARE:-}" ] || fail "BOARD_SHARE not set"
mkdir -p "$BOARD_SHARE"
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 host0 "$BOARD_SHARE" \
  || fail "cannot mount the shared directory at $BOARD_SHARE"
[ "$BOARD_SHARE" = /share ] || ln -s "$BOARD_SHARE" /share
say "share mounted at $BOARD_SHARE"

export HOME=/root TMPDIR=/tmp TERM=dumb LANG=C BOARD=camtrack-arm64 BOARD_SHARE
BOARD_KERNEL=$(uname -r); export BOARD_KERNEL
export PATH="$BOARD_SHARE:/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin"
# shellcheck source=/dev/null
[ ! -f /board/user-env ] || . /board/user-env
cd "$BOARD_SHARE" || fail "cannot cd to $BOARD_SHARE"
say "running command"
sh /board/cmd </dev/null
rc=$?
say "command exited with status $rc"
echo "$rc" >"$BOARD_SHARE/.board-status" || echo "board: init: cannot write $BOARD_SHARE/.board-status" >&2
cd /
sync
umount "$BOARD_SHARE" 2>/dev/null
halt_board
