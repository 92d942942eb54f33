# platform_linux/linux.cmake — the Linux backend of the HAL and its tools.
#
#   camtrack_linux               static library: SocketCanBus (socketcan.cpp), MonotonicClock,
#                                apply_rt, StderrDiag (rt_runtime.cpp).  Headers: socketcan.hpp,
#                                rt_runtime.hpp (#include "socketcan.hpp"; no Linux header inside).
#   camtrack-can-inject          writes SocketCAN error frames (bus-off, passive, ...) for fault tests
#   camtrack-socketcan-selftest  the board test of all of the above on vcan0 (board_socketcan_test.sh;
#                                Catch2 test cases, needs Catch2 2.13, header-only)
#   CAMTRACK_LINUX_HOST_TESTS    (cache, INTERNAL) absolute paths of the host unit tests (Catch2,
#                                test cases only): build them with a Catch2 main and link camtrack_linux.
#
# Include after the hal (target camtrack_hal) exists, from any directory, e.g. in
# platform_linux/CMakeLists.txt:   include(${CMAKE_CURRENT_LIST_DIR}/linux.cmake)
# Paths below are absolute, so the file works from any including CMakeLists.txt.
include_guard(GLOBAL)

set(_camtrack_linux_dir ${CMAKE_CURRENT_LIST_DIR})
get_filename_component(_camtrack_linux_root ${CMAKE_CURRENT_LIST_DIR}/.. ABSOLUTE)

find_package(CLI11 REQUIRED)  # camtrack-can-inject
set(THREADS_PREFER_PTHREAD_FLAG ON)
find_package(Threads REQUIRED)

add_library(camtrack_linux STATIC
  ${_camtrack_linux_dir}/socketcan.cpp
  ${_camtrack_linux_dir}/rt_runtime.cpp)
add_library(camtrack::linux ALIAS camtrack_linux)
target_include_directories(camtrack_linux PUBLIC ${_camtrack_linux_dir})
target_link_libraries(camtrack_linux PUBLIC camtrack_hal Threads::Threads)
target_compile_features(camtrack_linux PUBLIC cxx_std_17)

add_executable(camtrack-can-inject ${_camtrack_linux_dir}/tools/can_inject_error.cpp)
target_include_directories(camtrack-can-inject PRIVATE ${_camtrack_linux_dir})
target_link_libraries(camtrack-can-inject PRIVATE CLI11::CLI11)
target_compile_features(camtrack-can-inject PRIVATE cxx_std_17)
target_compile_definitions(camtrack-can-inject PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

# The selftest's checks are Catch2 test cases (tools/socketcan_selftest_checks.cpp,
# their helpers in socketcan_selftest_support.cpp) with its own main(): Catch2 2.13
# (Debian's catch2) is header-only, so the aarch64 cross build uses the host's
# header as it does CLI11's, and socketcan_selftest.cpp compiles Catch2's
# implementation for the target (CATCH_CONFIG_RUNNER).
find_package(Catch2 2.13)
if(Catch2_FOUND)
  add_executable(camtrack-socketcan-selftest ${_camtrack_linux_dir}/tools/socketcan_selftest.cpp
    ${_camtrack_linux_dir}/tools/socketcan_selftest_checks.cpp ${_camtrack_linux_dir}/tools/socketcan_selftest_support.cpp
    ${_camtrack_linux_dir}/tools/socketcan_selftest_alloc.cpp)
  target_link_libraries(camtrack-socketcan-selftest PRIVATE camtrack_linux Catch2::Catch2)
  target_compile_definitions(camtrack-socketcan-selftest PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")
  # Catch2's implementation brings libstdc++'s <regex>: under the sanitizers GCC 12 reports a false
  # -Wmaybe-uninitialized in it (as for tests/catch_main.cpp), so not in this file
  set_source_files_properties(${_camtrack_linux_dir}/tools/socketcan_selftest.cpp PROPERTIES
    COMPILE_OPTIONS -Wno-maybe-uninitialized)
else()
  message(WARNING "Catch2 2.13 not found (Debian catch2): camtrack-socketcan-selftest is not built")
endif()

set(CAMTRACK_LINUX_HOST_TESTS
  ${_camtrack_linux_root}/tests/test_socketcan_host.cpp
  CACHE INTERNAL "Host unit tests of platform_linux (SocketCAN helpers, RT runtime)")
