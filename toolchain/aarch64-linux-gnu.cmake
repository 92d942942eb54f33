# CMake toolchain file: cross-compile for the camtrack arm64 board with Debian's
# aarch64-linux-gnu cross compilers (packages g++-aarch64-linux-gnu, gcc-aarch64-linux-gnu).
#
# Executables are linked fully static (-static), so they run in the emulated board
# (toolchain/board/board.sh) and on a bare target without any of its shared libraries.
#
#   cmake -S . -B build-arm64 -DCMAKE_TOOLCHAIN_FILE=toolchain/aarch64-linux-gnu.cmake
#
# Options (cache variables):
#   CAMTRACK_CROSS_PREFIX   compiler prefix, default "aarch64-linux-gnu-"
#   CAMTRACK_CROSS_STATIC   ON (default): link executables with -static
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(CAMTRACK_CROSS_PREFIX "aarch64-linux-gnu-" CACHE STRING "Cross compiler prefix")
option(CAMTRACK_CROSS_STATIC "Link executables fully static" ON)

set(CMAKE_C_COMPILER "${CAMTRACK_CROSS_PREFIX}gcc")
set(CMAKE_CXX_COMPILER "${CAMTRACK_CROSS_PREFIX}g++")
# Debian's multiarch name: lets find_* look in lib/aarch64-linux-gnu sub-directories.
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# The cross compiler's own sysroot-like tree. Libraries come only from there; headers and
# CMake package files may also come from the host (arch-independent ones such as Eigen),
# programs (code generators, interpreters) only from the host.
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

if(CAMTRACK_CROSS_STATIC)
  set(CMAKE_EXE_LINKER_FLAGS_INIT "-static")
  # (find_library() may still return a .so: CMake's Linux platform file resets
  # CMAKE_FIND_LIBRARY_SUFFIXES after this file; link system libraries by name, e.g. "m".)
  # No shared libraries: a fully static executable cannot use them anyway.
  set(BUILD_SHARED_LIBS OFF CACHE BOOL "Build shared libraries")
endif()
