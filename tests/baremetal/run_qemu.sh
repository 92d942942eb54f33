#!/usr/bin/env bash
# Run the bare-metal image's QEMU twin on an emulated Cortex-M7 (QEMU
# mps2-an500: Cortex-M7 with a double-precision FPU) and check its verdict.
#
#   tests/baremetal/run_qemu.sh BUILD_DIR
#
# BUILD_DIR is a build of firmware/baremetal (tests/baremetal/build_and_check.sh
# makes one).  camtrack-cortex-m7-qemu.elf is the image's main.cpp, start-up
# code and firmware linked at 0x00000000 instead of 0x08000000 and built with
# CAMTRACK_IMAGE_SEMIHOSTING: it runs through Reset_Handler (FPU on, .data,
# .bss, static constructors), one Follower::cycle that must end in Tracking,
# then 2500 control steps checked against the speed, acceleration and soft
# position limits and a view error below 0.5 deg over the last 5 s, and
# measures its main stack's high-water mark (stack painting); it prints
# its verdict and exits QEMU through semihosting (0 = pass).
# Exit 0 on PASS; 1 on failure or timeout (60 s); 2 if QEMU is missing.
set -euo pipefail
if [[ $# -ne 1 ]]; then
    echo "usage: $0 BUILD_DIR" >&2
    exit 2
fi
elf=$1/camtrack-cortex-m7-qemu.elf
QEMU=${QEMU:-qemu-system-arm}
command -v "$QEMU" >/dev/null || { echo "run_qemu: $QEMU not found (Debian: qemu-system-arm)" >&2; exit 2; }
[[ -f $elf ]] || { echo "run_qemu: no $elf (build firmware/baremetal first)" >&2; exit 2; }

echo "== bare-metal image on QEMU mps2-an500 (Cortex-M7): $elf"
rc=0
out=$(timeout 60 "$QEMU" -M mps2-an500 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -kernel "$elf" 2>&1) || rc=$?
echo "$out"
if [[ $rc -eq 124 ]]; then
    echo "run_qemu: FAIL: timed out (the image hung: fault handler or lost in start-up)"
    exit 1
fi
if [[ $rc -ne 0 ]] || ! grep -q ": PASS$" <<<"$out"; then
    echo "run_qemu: FAIL (QEMU exit $rc)"
    exit 1
fi
# the stack high-water mark the image measured (stack painting) must be a
# plausible figure: more than the few words main() itself needs
hw=$(sed -n 's/.*main stack high-water \([0-9]*\) of \([0-9]*\) bytes.*/\1/p' <<<"$out")
if [[ -z $hw || $hw -lt 256 ]]; then
    echo "run_qemu: FAIL: no stack high-water mark in the output (or implausibly small: '$hw')"
    exit 1
fi
echo "run_qemu: PASS (main stack high-water $hw bytes)"
