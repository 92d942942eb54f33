#!/usr/bin/env bash
# The install test: does `cmake --install` give a package that another project
# can use, and programs that run?
#
#   tests/install/test_install.sh SOURCE_DIR BUILD_DIR
#
#   1. configure a fresh build of the whole project in BUILD_DIR/build
#      (Release, CAMTRACK_BUILD_TESTS=OFF) and build it (-j ${CAMTRACK_JOBS:-2});
#   2. cmake --install it into BUILD_DIR/prefix; check the installed files, and
#      that the exported targets carry the usage requirements and none of the
#      firmware's private flags (-Werror, -fno-exceptions, ...);
#   3. configure and build tests/install/consumer against the prefix
#      (CMAKE_PREFIX_PATH only) and run it; then again against a copy of the
#      prefix moved elsewhere (the package must be relocatable);
#   4. run every installed program with --version (exit 0, the project version).
# Prints what it does; exits 0 if everything passed, 1 on the first failure,
# 2 on bad usage.  Build logs go to BUILD_DIR/*.log (their tail is shown on failure).
set -uo pipefail

if [ $# -ne 2 ]; then
  echo "usage: $0 SOURCE_DIR BUILD_DIR" >&2
  exit 2
fi
SRC=$(cd "$1" && pwd) || { echo "test_install: no source directory $1" >&2; exit 2; }
mkdir -p "$2" || exit 2
OUT=$(cd "$2" && pwd)
JOBS=${CAMTRACK_JOBS:-2}
BUILD=$OUT/build PREFIX=$OUT/prefix CONSUMER=$OUT/consumer MOVED=$OUT/moved
VERSION=$(sed -n 's/^project(camtrack VERSION \([0-9][0-9.]*\).*/\1/p' "$SRC/CMakeLists.txt")

step() { echo "== test_install: $*"; }
fail() {
  echo "test_install: FAIL: $*" >&2
  exit 1
}
# run LOG CMD...: the command's output into LOG; on failure show its tail and fail
run() {
  local log=$1
  shift
  echo "   \$ $*"
  if ! "$@" >"$log" 2>&1; then
    tail -n 40 "$log" | sed 's/^/   | /' >&2
    fail "'$*' failed (full output: $log)"
  fi
}

[ -n "$VERSION" ] || fail "cannot read the project version from $SRC/CMakeLists.txt"
step "source $SRC, version $VERSION, output $OUT"
rm -rf "$BUILD" "$PREFIX" "$CONSUMER" "$MOVED" "$OUT/consumer-moved"

step "configure the whole project (Release, tests off)"
run "$OUT/configure.log" cmake -S "$SRC" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DCAMTRACK_BUILD_TESTS=OFF \
  -DCMAKE_INSTALL_PREFIX="$PREFIX"
step "build (-j $JOBS)"
run "$OUT/build.log" cmake --build "$BUILD" -j "$JOBS"

step "install into $PREFIX"
run "$OUT/install.log" cmake --install "$BUILD" --prefix "$PREFIX"

step "check the installed files"
libdir=$(cd "$PREFIX" && dirname "$(find . -name libcamtrack_firmware.a -print -quit)")
libdir=${libdir#./}
[ -n "$libdir" ] && [ "$libdir" != . ] || fail "libcamtrack_firmware.a not installed"
cmakedir=$libdir/cmake/camtrack
for f in include/camtrack/controller.hpp include/camtrack/follower.hpp include/camtrack/protocol.hpp \
         include/camtrack/types.hpp include/camtrack/hal/can.hpp include/camtrack/hal/clock.hpp \
         include/camtrack/hal/loopback.hpp "$libdir/libcamtrack_firmware.a" \
         "$cmakedir/camtrackConfig.cmake" "$cmakedir/camtrackConfigVersion.cmake" "$cmakedir/camtrackTargets.cmake" \
         share/camtrack/camtrack.dbc share/camtrack/camtrack.example.yaml; do
  [ -f "$PREFIX/$f" ] || fail "not installed: $f"
  echo "   ok $f"
done
# every header of the source tree is installed
for h in "$SRC"/firmware/include/camtrack/*.hpp "$SRC"/hal/include/camtrack/hal/*.hpp; do
  rel=${h#"$SRC"/firmware/include/}
  rel=${rel#"$SRC"/hal/include/}
  cmp -s "$h" "$PREFIX/include/$rel" || fail "header not installed (or differs): include/$rel"
done
echo "   ok every firmware and HAL header"
# the programs that were built are installed
expected=()
for p in camtrack-follower camtrack-bus-sim camtrack-simulate camtrack-kin camtrack-can-inject camtrack-ack; do
  if [ -n "$(find "$BUILD" -name "$p" -type f -perm -u+x -print -quit)" ]; then
    expected+=("$p")
    [ -x "$PREFIX/bin/$p" ] || fail "$p was built but is not installed in bin/"
    echo "   ok bin/$p"
  fi
done
if [ ${#expected[@]} -gt 0 ]; then
  [ -x "$PREFIX/bin/camtrack-plot" ] || fail "camtrack-plot is not installed in bin/"
  echo "   ok bin/camtrack-plot"
  expected+=(camtrack-plot)
fi

step "check the exported targets (camtrackTargets.cmake)"
targets="$PREFIX/$cmakedir/camtrackTargets.cmake"
grep -q 'add_library(camtrack::firmware STATIC IMPORTED)' "$targets" || fail "camtrack::firmware is not exported"
grep -q 'add_library(camtrack::hal INTERFACE IMPORTED)' "$targets" || fail "camtrack::hal is not exported"
# the properties of camtrack::firmware and camtrack::hal, as exported
props() { sed -n "/^set_target_properties($1 PROPERTIES/,/^)/p" "$targets"; }
fw=$(props camtrack::firmware) hal=$(props camtrack::hal)
grep -q 'INTERFACE_COMPILE_DEFINITIONS.*"EIGEN_NO_IO' <<<"$fw" || fail "EIGEN_NO_IO is not a usage requirement of camtrack::firmware"
grep -q 'INTERFACE_LINK_LIBRARIES.*camtrack::hal' <<<"$fw" || fail "camtrack::firmware does not bring camtrack::hal"
grep -q 'INTERFACE_LINK_LIBRARIES.*Eigen3::Eigen' <<<"$fw" || fail "camtrack::firmware does not bring Eigen3::Eigen"
grep -q 'INTERFACE_INCLUDE_DIRECTORIES "${_IMPORT_PREFIX}/include"' <<<"$hal" ||
  fail "camtrack::hal does not bring <prefix>/include"
grep -q 'INTERFACE_COMPILE_FEATURES.*cxx_std_17' <<<"$hal$fw" || fail "C++17 is not a usage requirement"
grep -q 'find_dependency(Eigen3' "$PREFIX/$cmakedir/camtrackConfig.cmake" || fail "camtrackConfig.cmake does not find Eigen3"
for flag in -Werror -Wall -Wextra -Wconversion -fno-exceptions -fno-rtti -fno-math-errno -fsanitize; do
  ! grep -q -- "$flag" "$PREFIX/$cmakedir"/*.cmake || fail "the private flag $flag is exported"
done
! grep -rqF -e "$BUILD" -e "$SRC/" "$PREFIX/$cmakedir" || fail "the package files name the build or source tree"
echo "   ok usage requirements, no private flags, no build/source paths"

# consumer DIR PREFIX: configure, build and run the consumer against PREFIX
consumer() {
  local dir=$1 prefix=$2
  run "$dir.configure.log" cmake -S "$SRC/tests/install/consumer" -B "$dir" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
  local found
  found=$(sed -n 's/^camtrack_DIR:PATH=//p' "$dir/CMakeCache.txt")
  [ "$found" = "$prefix/$cmakedir" ] || fail "the consumer found camtrack in '$found', not in $prefix/$cmakedir"
  echo "   camtrack_DIR = $found"
  run "$dir.build.log" cmake --build "$dir" -j "$JOBS"
  echo "   \$ $dir/camtrack_consumer"
  "$dir/camtrack_consumer" | sed 's/^/   | /'
  [ "${PIPESTATUS[0]}" -eq 0 ] || fail "the consumer's checks failed"
}
step "build and run the consumer against $PREFIX"
consumer "$CONSUMER" "$PREFIX"
step "relocated: the consumer against a copy of the prefix in $MOVED"
cp -a "$PREFIX" "$MOVED" || fail "cannot copy the prefix"
consumer "$OUT/consumer-moved" "$MOVED"

step "the installed programs answer --version"
for p in "${expected[@]}"; do
  out=$(cd "$OUT" && timeout 20 "$PREFIX/bin/$p" --version 2>&1 </dev/null)
  rc=$?
  echo "   \$ bin/$p --version -> exit $rc: $(head -n 1 <<<"$out")"
  [ $rc -eq 0 ] || fail "bin/$p --version exits $rc"
  grep -qF "$VERSION" <<<"$out" || fail "bin/$p --version does not print $VERSION"
done

step "PASS"
