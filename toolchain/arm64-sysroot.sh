#!/usr/bin/env bash
# Fetch the arm64 libraries the cross-compiled programs link statically (for
# now: yaml-cpp for the configuration file) from Debian, with a private apt
# state (the host's dpkg configuration is not touched), and unpack them into
#   ${CAMTRACK_BOARD_CACHE:-/var/cache/camtrack-board}/sysroot-arm64
# Prints that directory.  Cached: a second run downloads nothing.
set -euo pipefail
CACHE=${CAMTRACK_BOARD_CACHE:-/var/cache/camtrack-board}
SYSROOT=$CACHE/sysroot-arm64
PACKAGES=(libyaml-cpp-dev)
STAMP=$SYSROOT/.stamp
if [[ -f $STAMP && "$(cat "$STAMP")" == "${PACKAGES[*]}" ]]; then
  echo "$SYSROOT"
  exit 0
fi
mkdir -p "$CACHE"
APT=$CACHE/apt-sysroot
O=(-oAPT::Architecture=arm64 -oAPT::Architectures=arm64 "-oDir::State::Lists=$APT/lists" "-oDir::Cache=$APT/cache"
   "-oDir::State::status=$APT/status" -oAPT::Sandbox::User=root -oAcquire::Retries=3)
mkdir -p "$APT/lists/partial" "$APT/cache/archives/partial"
: >"$APT/status"
if ! apt-get "${O[@]}" -qq update >"$APT/update.log" 2>&1 || ! compgen -G "$APT/lists/*_binary-arm64_Packages*" >/dev/null; then
  cat "$APT/update.log" >&2
  echo "arm64-sysroot: apt-get update for arm64 failed (is the Debian mirror reachable?)" >&2
  exit 1
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && apt-get "${O[@]}" -q download "${PACKAGES[@]}") >"$tmp/dl.log" 2>&1 || {
  cat "$tmp/dl.log" >&2; echo "arm64-sysroot: download of ${PACKAGES[*]} failed" >&2; exit 1; }
rm -rf "$SYSROOT.tmp" && mkdir -p "$SYSROOT.tmp"
for d in "$tmp"/*.deb; do dpkg -x "$d" "$SYSROOT.tmp"; done
echo "${PACKAGES[*]}" >"$SYSROOT.tmp/.stamp"
rm -rf "$SYSROOT" && mv "$SYSROOT.tmp" "$SYSROOT"
echo "$SYSROOT"
