# shellcheck shell=bash
# toolchain/board/lib/prepare.sh - sourced by board.sh: the board's cache, the arm64 downloads
# from Debian and the initramfs build (`board.sh prepare`; `run` and `selftest` call prepare).
# Uses BOARD_HOME, PROG (board.sh) and lib/common.sh (VERBOSE, die, ...).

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
# The guest's /init (POSIX sh for the arm64 busybox), copied into the initramfs as it is.
readonly GUEST_INIT=$BOARD_HOME/guest-init.sh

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


# Identifies a build: the recipe (the functions and lists that make the initramfs, and the guest's
# /init, guest-init.sh) and the downloaded packages. Editing anything else does not rebuild.
build_id() {
  [[ -r $GUEST_INIT ]] || die "the guest's init $GUEST_INIT is missing"
  { declare -f resolve_modules build_board; declare -p USER_PACKAGES BOOT_MODULES EXTRA_MODULES
    cat "$GUEST_INIT" "$DEB_STAMP"; } | sha256sum | cut -c1-16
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

  cp "$GUEST_INIT" "$root/init" && chmod 755 "$root/init"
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
