#!/usr/bin/env bash
# The arm64 libraries the cross-compiled programs link statically, all from Debian 12 with a
# private apt state (the host's dpkg configuration is not touched), unpacked into
#   ${CAMTRACK_BOARD_CACHE:-/var/cache/camtrack-board}/sysroot-arm64
# Prints that directory.  Cached: a second run downloads and builds nothing.
#
#   yaml-cpp    the configuration file   libyaml-cpp-dev (arm64) ships libyaml-cpp.a
#   tinyxml     urdfdom's XML parser     libtinyxml-dev (arm64) ships libtinyxml.a
#   urdfdom     URDF robot descriptions  liburdfdom-dev, liburdfdom-headers-dev and
#   console_bridge  urdfdom's logging    libconsole-bridge-dev (arm64) ship shared
#               libraries only, so their Debian *source* packages (urdfdom 3.0.1-1,
#               console-bridge 1.0.1+dfsg2-3, Debian's patches applied by apt-get source)
#               are compiled here with the cross compiler into liburdfdom_model.a and
#               libconsole_bridge.a, against the headers of the binary packages of the same
#               versions.  Only the sources of upstream's urdfdom_model library are taken
#               (pose, model, link, joint: urdf_parser/CMakeLists.txt), and console.cpp.
#
# Environment: CAMTRACK_BOARD_CACHE (cache directory), CAMTRACK_CROSS_PREFIX (compiler
# prefix, default aarch64-linux-gnu-).
set -euo pipefail
CACHE=${CAMTRACK_BOARD_CACHE:-/var/cache/camtrack-board}
SYSROOT=$CACHE/sysroot-arm64
CROSS=${CAMTRACK_CROSS_PREFIX:-aarch64-linux-gnu-}
# the binary packages whose headers the compiled sources use are pinned to the sources' versions
# (+b1: a binary-only rebuild of the same source)
PACKAGES=(libyaml-cpp-dev libtinyxml-dev liburdfdom-dev=3.0.1-1 liburdfdom-headers-dev libconsole-bridge-dev=1.0.1+dfsg2-3+b1)
SOURCES=(urdfdom=3.0.1-1 console-bridge=1.0.1+dfsg2-3)
RECIPE=2  # bump when the build below changes: the stamp then no longer matches
STAMP=$SYSROOT/.stamp
WANT="recipe $RECIPE; ${PACKAGES[*]}; ${SOURCES[*]}; $CROSS"
if [[ -f $STAMP && "$(cat "$STAMP")" == "$WANT" ]]; then
  echo "$SYSROOT"
  exit 0
fi
die() { echo "arm64-sysroot: $*" >&2; exit 1; }
command -v "${CROSS}g++" >/dev/null || die "no ${CROSS}g++ (Debian g++-aarch64-linux-gnu; toolchain/setup-host.sh installs it)"
command -v dpkg-source >/dev/null || die "no dpkg-source (Debian dpkg-dev) to unpack the source packages"
mkdir -p "$CACHE"
APT=$CACHE/apt-sysroot
O=(-oAPT::Architecture=arm64 -oAPT::Architectures=arm64 "-oDir::State::Lists=$APT/lists" "-oDir::Cache=$APT/cache"
   "-oDir::State::status=$APT/status" -oAPT::Sandbox::User=root -oAcquire::Retries=3)
mkdir -p "$APT/lists/partial" "$APT/cache/archives/partial"
: >"$APT/status"
if ! apt-get "${O[@]}" -qq update >"$APT/update.log" 2>&1 || ! compgen -G "$APT/lists/*_binary-arm64_Packages*" >/dev/null; then
  cat "$APT/update.log" >&2
  die "apt-get update for arm64 failed (is the Debian mirror reachable?)"
fi
# The source indexes: the host's own Debian mirrors with "deb" read as "deb-src", in a list
# directory of their own.
SRC=$APT/src
rm -rf "$SRC/sources.list.d" && mkdir -p "$SRC/sources.list.d" "$SRC/lists/partial" "$SRC/cache/archives/partial"
[[ -f /etc/apt/sources.list ]] && sed -n 's/^deb \(.*\)$/deb-src \1/p' /etc/apt/sources.list >"$SRC/sources.list.d/host.list"
for f in /etc/apt/sources.list.d/*.sources; do
  [[ -f $f ]] && sed 's/^Types:.*$/Types: deb-src/' "$f" >"$SRC/sources.list.d/${f##*/}"
done
for f in /etc/apt/sources.list.d/*.list; do
  [[ -f $f ]] && sed -n 's/^deb \(.*\)$/deb-src \1/p' "$f" >"$SRC/sources.list.d/${f##*/}"
done
OS=(-oDir::Etc::SourceList=/dev/null "-oDir::Etc::SourceParts=$SRC/sources.list.d" "-oDir::State::Lists=$SRC/lists"
    "-oDir::Cache=$SRC/cache" "-oDir::State::status=$APT/status" -oAPT::Sandbox::User=root -oAcquire::Retries=3)
if ! apt-get "${OS[@]}" -qq update >"$SRC/update.log" 2>&1 || ! compgen -G "$SRC/lists/*_source_Sources*" >/dev/null; then
  cat "$SRC/update.log" >&2
  die "apt-get update of the source indexes failed (is the Debian mirror reachable?)"
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && apt-get "${O[@]}" -q download "${PACKAGES[@]}") >"$tmp/dl.log" 2>&1 || {
  cat "$tmp/dl.log" >&2; die "download of ${PACKAGES[*]} failed"; }
mkdir -p "$tmp/src"
(cd "$tmp/src" && apt-get "${OS[@]}" -q source "${SOURCES[@]}") >"$tmp/src.log" 2>&1 || {
  cat "$tmp/src.log" >&2; die "download of the source packages ${SOURCES[*]} failed"; }
rm -rf "$SYSROOT.tmp" && mkdir -p "$SYSROOT.tmp"
for d in "$tmp"/*.deb; do dpkg -x "$d" "$SYSROOT.tmp"; done

# the two static libraries, with the cross compiler, against the sysroot's headers
LIB=$SYSROOT.tmp/usr/lib/aarch64-linux-gnu
CXXFLAGS=(-std=c++17 -O2 -DNDEBUG -w -isystem "$SYSROOT.tmp/usr/include")
build_static() {  # name source-dir defines... -- sources...
  local name=$1 dir=$2 objs=() s o
  shift 2
  local defs=()
  while [[ $1 != -- ]]; do defs+=("$1"); shift; done
  shift
  for s in "$@"; do
    o=$tmp/obj-$name-${s//\//_}.o
    "${CROSS}g++" "${CXXFLAGS[@]}" "${defs[@]}" -c "$dir/$s" -o "$o" 2>>"$tmp/build.log" || {
      cat "$tmp/build.log" >&2; die "compiling $dir/$s failed"; }
    objs+=("$o")
  done
  rm -f "$LIB/lib$name.a"
  "${CROSS}ar" rcs "$LIB/lib$name.a" "${objs[@]}"
}
CB=$(echo "$tmp"/src/console-bridge-*/)
UD=$(echo "$tmp"/src/urdfdom-*/)
[[ -f $CB/src/console.cpp && -f $UD/urdf_parser/src/model.cpp ]] || die "unexpected source tree in $tmp/src: $(ls "$tmp/src")"
build_static console_bridge "$CB" -DCONSOLE_BRIDGE_STATIC_DEFINE -- src/console.cpp
build_static urdfdom_model "$UD/urdf_parser" -DCONSOLE_BRIDGE_STATIC_DEFINE -- \
  src/pose.cpp src/model.cpp src/link.cpp src/joint.cpp
for l in yaml-cpp tinyxml console_bridge urdfdom_model; do
  [[ -f $LIB/lib$l.a ]] || die "no static lib$l.a in the sysroot"
done
echo "$WANT" >"$SYSROOT.tmp/.stamp"
rm -rf "$SYSROOT" && mv "$SYSROOT.tmp" "$SYSROOT"
echo "$SYSROOT"
