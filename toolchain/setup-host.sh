#!/usr/bin/env bash
# Install the Debian 12 packages camtrack's build, tests and main job need
# (run as root; a no-op when everything is present).
set -euo pipefail
PACKAGES=(
  build-essential cmake pkg-config git python3 python3-can python3-canmatrix python3-yaml
  libeigen3-dev catch2 libcli11-dev nlohmann-json3-dev liburdfdom-dev libyaml-cpp-dev liborocos-kdl-dev
  can-utils g++-aarch64-linux-gnu qemu-system-arm cpio
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib
  clang-14 clang-tidy-14 clang-format-14 libfuzzer-14-dev libclang-rt-14-dev cppcheck shellcheck valgrind gnuplot
  tshark
)
missing=()
for p in "${PACKAGES[@]}"; do
  [[ $(dpkg-query -W -f='${Status}' "$p" 2>/dev/null) == "install ok installed" ]] || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup-host: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup-host: need root to install packages (apt-get install ${missing[*]})" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
