#!/usr/bin/env bash
# board.sh - the camtrack emulated arm64 PREEMPT_RT board (qemu-system-aarch64, TCG).
#
# The host kernel has no CAN support and no KVM, so SocketCAN tests run inside a small emulated
# arm64 board: Debian 12's PREEMPT_RT arm64 kernel, a busybox initramfs with the CAN and 9p
# modules, can-utils, cyclictest and the arm64 libc, and a shared host directory over 9p.
# See toolchain/board/README.md.
set -euo pipefail

readonly PROG=${0##*/}
readonly CACHE=${CAMTRACK_BOARD_CACHE:-/var/cache/camtrack-board}
readonly KERNEL_META=linux-image-rt-arm64
# Userland taken from Debian arm64. libc6 brings the loader; libgcc-s1 is needed by libc's
# pthread_cancel and by C++; libnuma1 by cyclictest; libstdc++6 lets dynamically linked
# cross-compiled C++ programs run too (the toolchain file links statically anyway).
readonly USER_PACKAGES=(busybox-static can-utils rt-tests libc6 libgcc-s1 libnuma1 libstdc++6)
# Modules loaded at boot, in this order after their dependencies (resolved from the modules'
# own "depends=" field). The 9p order is the one from the note.
readonly BOOT_MODULES=(netfs fscache 9pnet virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci
  9pnet_virtio 9p can can-raw can-bcm can-gw can-dev vcan)
# Shipped in the initramfs as well, for `modprobe NAME` inside the guest (not loaded at boot:
# busybox's ip/tc can neither create a vxcan pair nor configure netem).
readonly EXTRA_MODULES=(vxcan sch_netem can-isotp can-j1939 slcan)
readonly KERNEL_APPEND_BASE="console=ttyAMA0 quiet loglevel=1 printk.time=0 panic=-1 rdinit=/init"

VERBOSE=0
APT_UPDATED=0

die() { printf '%s: error: %s\n' "$PROG" "$*" >&2; exit 1; }
warn() { printf '%s: %s\n' "$PROG" "$*" >&2; }
info() { if ((VERBOSE)); then printf '%s: %s\n' "$PROG" "$*" >&2; fi; }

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

usage_error() { printf '%s: %s\n(see %s --help)\n' "$PROG" "$*" "$PROG" >&2; exit 2; }

# ---------------------------------------------------------------------------------------------
# Host packages: install what is missing with apt-get (no-op when everything is there).
need_cmds() {
  # args: command=package ...
  local pair cmd pkg missing=()
  for pair in "$@"; do
    cmd=${pair%%=*}; pkg=${pair#*=}
    if ! command -v "$cmd" >/dev/null 2>&1; then missing+=("$pkg"); fi
  done
  ((${#missing[@]})) || return 0
  # de-duplicate
  mapfile -t missing < <(printf '%s\n' "${missing[@]}" | sort -u)
  if [[ $(id -u) != 0 ]]; then
    die "missing host packages: ${missing[*]} (run as root so that $PROG can apt-get install them, or install them yourself)"
  fi
  command -v apt-get >/dev/null 2>&1 || die "missing host packages ${missing[*]} and no apt-get to install them"
  warn "installing host packages: ${missing[*]}"
  if ((!APT_UPDATED)); then
    apt-get update -qq >&2 || die "apt-get update failed (network? sources?)"
    APT_UPDATED=1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2 \
    || die "apt-get install ${missing[*]} failed"
  for pair in "$@"; do
    command -v "${pair%%=*}" >/dev/null 2>&1 || die "'${pair%%=*}' still missing after installing ${pair#*=}"
  done
}

need_base_tools() {
  need_cmds qemu-system-aarch64=qemu-system-arm cpio=cpio gzip=gzip dpkg-deb=dpkg \
    flock=util-linux timeout=coreutils sha256sum=coreutils apt-get=apt
}

# ---------------------------------------------------------------------------------------------
# Cache layout:
#   $CACHE/apt/{lists,cache,status}  private apt state (arm64 only)
#   $CACHE/debs/*.deb                the downloaded packages
#   $CACHE/debs/STAMP                what was downloaded (kernel package + file list)
#   $CACHE/build-<hash>/             vmlinuz, initrd.gz, modules.txt, programs.txt, STAMP; <hash>
#                                    covers the initramfs recipe below and debs/STAMP, so a changed
#                                    recipe rebuilds without downloading (see build_id)
readonly APT_DIR=$CACHE/apt
readonly DEB_DIR=$CACHE/debs
readonly DEB_STAMP=$DEB_DIR/STAMP

apt_opts() {
  printf '%s\n' -oAPT::Architecture=arm64 -oAPT::Architectures=arm64 \
    "-oDir::State::Lists=$APT_DIR/lists" "-oDir::Cache=$APT_DIR/cache" \
    "-oDir::State::status=$APT_DIR/status" -oAPT::Sandbox::User=root \
    -oAcquire::Retries=3
}

debs_ready() {
  [[ -f $DEB_STAMP ]] || return 1
  local f
  while read -r f; do
    [[ $f == file=* ]] || continue
    [[ -s $DEB_DIR/${f#file=} ]] || return 1
  done <"$DEB_STAMP"
  return 0
}

download_debs() {
  local -a O
  mapfile -t O < <(apt_opts)
  mkdir -p "$APT_DIR/lists/partial" "$APT_DIR/cache/archives/partial"
  : >"$APT_DIR/status.tmp" && mv "$APT_DIR/status.tmp" "$APT_DIR/status"
  warn "downloading arm64 package lists from Debian (private apt state in $APT_DIR)"
  if ! apt-get "${O[@]}" -qq update >"$APT_DIR/update.log" 2>&1; then
    cat "$APT_DIR/update.log" >&2
    die "apt-get update for arm64 failed (see above): is the Debian mirror reachable?"
  fi
  # apt-get update exits 0 when a mirror cannot be reached: check that lists arrived.
  if ! compgen -G "$APT_DIR/lists/*_binary-arm64_Packages*" >/dev/null; then
    cat "$APT_DIR/update.log" >&2
    die "apt-get update fetched no arm64 package list (see above): is the Debian mirror reachable, and do the host's apt sources (/etc/apt/sources.list*) name a Debian 12 mirror?"
  fi
  local kpkg
  kpkg=$(apt-cache "${O[@]}" depends "$KERNEL_META" 2>/dev/null |
    sed -n 's/^ *Depends: \(linux-image-[0-9][^ ]*-rt-arm64\)$/\1/p' | sed -n 1p)
  [[ -n $kpkg ]] || die "could not resolve the versioned kernel package from 'apt-cache depends $KERNEL_META' (arm64)"
  info "kernel package: $kpkg"
  local tmp=$CACHE/debs.tmp
  rm -rf "$tmp" && mkdir -p "$tmp"
  warn "downloading $kpkg ${USER_PACKAGES[*]} (arm64, about 65 MB)"
  if ! (cd "$tmp" && apt-get "${O[@]}" -q download "$kpkg" "${USER_PACKAGES[@]}") >"$tmp.log" 2>&1; then
    cat "$tmp.log" >&2
    die "apt-get download of the arm64 packages failed (see above); nothing was changed in $DEB_DIR"
  fi
  local pkg f
  {
    echo "kernel=$kpkg"
    for pkg in "$kpkg" "${USER_PACKAGES[@]}"; do
      f=$(cd "$tmp" && compgen -G "${pkg}_*_arm64.deb" | sed -n 1p) || true
      [[ -n $f ]] || die "apt-get download did not produce ${pkg}_*_arm64.deb"
      echo "file=$f"
    done
  } >"$tmp/STAMP"
  rm -rf "$DEB_DIR" && mv "$tmp" "$DEB_DIR"
  rm -f "$tmp.log"
}

stamp_get() { sed -n "/^$2=/{s/^$2=//p;q}" "$1"; }

# Identifies a build: the recipe (the functions and lists that make the initramfs) and the
# downloaded packages. Editing anything else in this script does not rebuild.
build_id() {
  { declare -f write_init resolve_modules build_board; declare -p USER_PACKAGES BOOT_MODULES EXTRA_MODULES
    cat "$DEB_STAMP"; } | sha256sum | cut -c1-16
}

# Writes the guest's /init. Runs as PID 1 under busybox sh.
write_init() {
  cat >"$1" <<'INIT'
#!/bin/sh
# /init of the camtrack emulated board (generated by toolchain/board/board.sh)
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
INIT
  chmod 755 "$1"
}

# Resolve module names (dash/underscore insensitive) to an ordered list of paths relative to
# lib/modules/, dependencies first, from the "depends=" field of each module's .modinfo.
resolve_modules() {
  local moddir=$1; shift
  local -A path=() done_=()
  local f n
  while IFS= read -r f; do
    n=${f##*/}; n=${n%.ko}; n=${n//-/_}
    path[$n]=$f
  done < <(cd "$moddir" && find kernel -name '*.ko')
  ((${#path[@]})) || die "no kernel modules (*.ko) found under $moddir (compressed modules are not handled)"
  local -a order=()
  visit() {
    local m=${1//-/_} dep deps
    [[ -z ${done_[$m]:-} ]] || return 0
    if [[ -z ${path[$m]:-} ]]; then
      if grep -q "/${1}.ko\$\|/${m}.ko\$" "$moddir/modules.builtin" 2>/dev/null; then done_[$m]=1; return 0; fi
      die "kernel module '$1' not found in the kernel package"
    fi
    done_[$m]=1
    deps=$(tr '\0' '\n' <"$moddir/${path[$m]}" | sed -n 's/^depends=//p' | sed -n 1p)
    for dep in ${deps//,/ }; do visit "$dep"; done
    order+=("${path[$m]}")
  }
  for n in "$@"; do visit "$n"; done
  printf '%s\n' "${order[@]}"
}

build_board() {
  local out=$1
  local tmp
  tmp=$(mktemp -d "$CACHE/build.tmp.XXXXXX")
  local x=$tmp/x root=$tmp/root
  mkdir -p "$x" "$root"
  local f pkg
  while read -r f; do
    [[ $f == file=* ]] || continue
    f=${f#file=}; pkg=${f%%_*}
    mkdir -p "$x/$pkg"
    dpkg-deb -x "$DEB_DIR/$f" "$x/$pkg" || die "cannot unpack $f"
  done <"$DEB_STAMP"
  local kpkg kver kx moddir
  kpkg=$(stamp_get "$DEB_STAMP" kernel)
  kx=$x/$kpkg
  kver=$(find "$kx/lib/modules" -mindepth 1 -maxdepth 1 -type d -printf '%f\n' | sed -n 1p)
  [[ -n $kver && -d $kx/lib/modules/$kver/kernel ]] || die "no modules in $kpkg"
  moddir=$kx/lib/modules/$kver
  [[ -f $kx/boot/vmlinuz-$kver ]] || die "no boot/vmlinuz-$kver in $kpkg"

  # Merged-/usr layout, like Debian 12.
  mkdir -p "$root"/{usr/bin,usr/sbin,usr/lib/aarch64-linux-gnu,usr/local/bin,etc/board,proc,sys,dev,tmp,run,root,board}
  ln -s usr/bin "$root/bin"; ln -s usr/sbin "$root/sbin"; ln -s usr/lib "$root/lib"
  cp -a "$x/busybox-static/bin/busybox" "$root/usr/bin/busybox"
  ln -s busybox "$root/usr/bin/sh"
  cp -a "$x/can-utils/usr/bin/." "$root/usr/bin/"
  for f in "$x/rt-tests/usr/bin/"*; do   # the ELF programs only (the rest needs python3)
    [[ $(head -c4 "$f" | od -An -c | tr -d ' ') == 177ELF ]] && cp -a "$f" "$root/usr/bin/"
  done
  cp -a "$x/libc6/lib/aarch64-linux-gnu/." "$root/usr/lib/aarch64-linux-gnu/"
  cp -a "$x/libc6/lib/ld-linux-aarch64.so.1" "$root/usr/lib/"
  cp -a "$x/libgcc-s1/lib/aarch64-linux-gnu/." "$root/usr/lib/aarch64-linux-gnu/"
  cp -a "$x/libnuma1/usr/lib/aarch64-linux-gnu/." "$root/usr/lib/aarch64-linux-gnu/"
  cp -a "$x/libstdc++6/usr/lib/aarch64-linux-gnu/." "$root/usr/lib/aarch64-linux-gnu/"
  rm -rf "$root/usr/lib/aarch64-linux-gnu/gconv" "$root/usr/lib/aarch64-linux-gnu/audit"

  # Kernel modules: boot set (ordered) plus extras, and a busybox-style modules.dep.
  local -a boot all
  resolve_modules "$moddir" "${BOOT_MODULES[@]}" >"$tmp/boot.list"
  resolve_modules "$moddir" "${BOOT_MODULES[@]}" "${EXTRA_MODULES[@]}" >"$tmp/all.list"
  mapfile -t boot <"$tmp/boot.list"
  mapfile -t all <"$tmp/all.list"
  local gmod=$root/usr/lib/modules/$kver
  for f in "${all[@]}"; do
    mkdir -p "$gmod/${f%/*}"
    cp "$moddir/$f" "$gmod/$f"
  done
  cp "$moddir/modules.builtin" "$gmod/" 2>/dev/null || true
  for f in "${all[@]}"; do
    local deps d line="$f:"
    deps=$(tr '\0' '\n' <"$moddir/$f" | sed -n 's/^depends=//p' | sed -n 1p)
    for d in ${deps//,/ }; do
      line+=" $(printf '%s\n' "${all[@]}" | grep -E "/(${d}|${d//-/_}|${d//_/-})\.ko\$" | sed -n 1p)"
    done
    echo "$line"
  done >"$gmod/modules.dep"
  printf "$kver/%s\n" "${boot[@]}" >"$root/etc/board/modules.boot"

  write_init "$root/init"
  printf 'root:x:0:0:root:/root:/bin/sh\n' >"$root/etc/passwd"
  printf 'root:x:0:\n' >"$root/etc/group"
  echo board >"$root/etc/hostname"
  printf '127.0.0.1 localhost board\n::1 localhost\n' >"$root/etc/hosts"
  printf 'passwd: files\ngroup: files\nhosts: files\n' >"$root/etc/nsswitch.conf"
  mknod -m 600 "$root/dev/console" c 5 1 2>/dev/null || true
  mknod -m 666 "$root/dev/null" c 1 3 2>/dev/null || true

  # Every ELF's NEEDED libraries must be present (checked when the host has readelf).
  if command -v readelf >/dev/null 2>&1; then
    local lib absent=""
    while IFS= read -r lib; do
      [[ -e $root/usr/lib/aarch64-linux-gnu/$lib || -e $root/usr/lib/$lib ]] || absent+=" $lib"
    done < <(for f in "$root"/usr/bin/*; do [[ -L $f ]] || readelf -d "$f" 2>/dev/null; done |
      sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | sort -u)
    [[ -z $absent ]] || die "guest programs need libraries that are not in the initramfs:$absent"
  fi

  mkdir -p "$tmp/out"
  (cd "$root" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc -R 0:0 --quiet) | gzip -6 >"$tmp/out/initrd.gz"
  cp "$kx/boot/vmlinuz-$kver" "$tmp/out/vmlinuz"
  printf '%s\n' "${boot[@]}" >"$tmp/out/modules.txt"
  (cd "$root/usr/bin" && ls) >"$tmp/out/programs.txt"
  { echo "kernel=$kver"; echo "package=$kpkg"; echo "built=$(date -u +%FT%TZ)"; } >"$tmp/out/STAMP"
  rm -rf "$out" && mv "$tmp/out" "$out"
  rm -rf "$tmp"
}

# Sets BOARD_DIR to the directory holding vmlinuz and initrd.gz, preparing them when needed.
BOARD_DIR=
prepare() {
  local refresh=${1:-0}
  need_base_tools
  if ! mkdir -p "$CACHE" 2>/dev/null || [[ ! -w $CACHE ]]; then
    die "cache directory $CACHE is not writable (set CAMTRACK_BOARD_CACHE to a writable directory)"
  fi
  exec 9>"$CACHE/.lock"
  flock 9
  if ((refresh)) || ! debs_ready; then
    download_debs
  else
    info "packages cached in $DEB_DIR ($(stamp_get "$DEB_STAMP" kernel))"
  fi
  local id
  id=$(build_id)
  BOARD_DIR=$CACHE/build-$id
  if [[ ! -f $BOARD_DIR/STAMP || ! -s $BOARD_DIR/initrd.gz || ! -s $BOARD_DIR/vmlinuz ]]; then
    warn "building the board initramfs in $BOARD_DIR"
    rm -rf "$CACHE"/build.tmp.*   # left by an interrupted build (we hold the lock)
    build_board "$BOARD_DIR"
    # keep the three newest builds (other checkouts may use other versions of this script)
    find "$CACHE" -mindepth 1 -maxdepth 1 -type d -name 'build-*' -printf '%T@ %p\n' |
      sort -rn | tail -n +4 | cut -d' ' -f2- | xargs -r rm -rf
  else
    info "board ready in $BOARD_DIR"
  fi
  flock -u 9
  exec 9>&-
}

# ---------------------------------------------------------------------------------------------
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

# ---------------------------------------------------------------------------------------------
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
  cat >"$dir/hello.cpp" <<'EOF'
#include <iostream>
#include <thread>
#include <sys/utsname.h>
int main() {
  utsname u{};
  uname(&u);
  int v = 0;
  std::thread t([&v] { v = 42; });
  t.join();
  std::cout << "hello from " << u.machine << " thread=" << v << std::endl;
  return v == 42 ? 0 : 1;
}
EOF
  aarch64-linux-gnu-g++ -std=c++17 -O2 -static -pthread -o "$dir/hello" "$dir/hello.cpp" \
    || die "selftest: cannot compile the aarch64 hello-world"
  cat >"$dir/selftest.sh" <<'EOF'
pass=0 fail=0
t_start=$(cut -d' ' -f1 /proc/uptime)
ok() { echo "PASS: $1"; pass=$((pass + 1)); }
ko() { echo "FAIL: $1"; fail=$((fail + 1)); }
check() { n=$1; shift; if "$@" >check.out 2>&1; then ok "$n"; else ko "$n"; sed 's/^/    /' check.out; fi; }

echo "kernel: $(uname -r) $(uname -m) $(uname -v)"
check "PREEMPT_RT kernel" sh -c 'case "$(uname -v)" in *PREEMPT_RT*) [ "$(cat /sys/kernel/realtime)" = 1 ] ;; *) false ;; esac'
check "vcan0 exists and is up" sh -c 'case "$(ip link show vcan0)" in *UP*) [ "$(cat /sys/class/net/vcan0/tx_queue_len)" = 1000 ] ;; *) false ;; esac'
check "cwd is the share" sh -c '[ "$(pwd -P)" = "$BOARD_SHARE" ] && [ -f hello.cpp ]'

rm -f dump.txt
candump -L -n 1 vcan0 >dump.txt 2>&1 &
cd_pid=$!
i=0
while kill -0 "$cd_pid" 2>/dev/null && [ "$i" -lt 50 ]; do
  cansend vcan0 123#DEADBEEF
  sleep 0.1
  i=$((i + 1))
done
kill "$cd_pid" 2>/dev/null
wait "$cd_pid" 2>/dev/null
echo "candump: $(cat dump.txt)"
check "cansend 123#DEADBEEF received by candump -L -n 1" grep -Eq '^\([0-9.]+\) vcan0 123#DEADBEEF$' dump.txt

check "cyclictest --help" sh -c 'case "$(cyclictest --help 2>&1)" in *[Uu][Ss][Aa][Gg][Ee]*) true ;; *) false ;; esac'
check "cyclictest 1 s run" sh -c 'cyclictest -q -m -p 80 -t 1 -i 1000 -D 1 >ct.txt 2>&1; rc=$?; cat ct.txt; [ $rc = 0 ] && grep -q "Max:" ct.txt'
sed -n 's/^T:/cyclictest: T:/p' ct.txt
check "static aarch64 C++ hello-world" sh -c './hello | tee hello.txt && grep -q "hello from aarch64 thread=42" hello.txt'
echo "guest: command started at uptime ${t_start}s, checks took $(awk -v a="$t_start" '{printf "%.1f", $1 - a}' /proc/uptime)s"
echo "selftest: $pass passed, $fail failed"
[ "$fail" = 0 ]
EOF
  local rc=0 t0 t1
  t0=$(date +%s.%N)
  local -a vflag=()
  ((VERBOSE)) && vflag=(--verbose)
  set +e
  ( "${BASH_SOURCE[0]}" "${vflag[@]}" run --share "$dir" --timeout "$timeout" -- sh ./selftest.sh )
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

# ---------------------------------------------------------------------------------------------
main() {
  while (($#)); do
    case $1 in
      --verbose|-v) VERBOSE=1; shift ;;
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
          --verbose) VERBOSE=1; shift ;;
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
