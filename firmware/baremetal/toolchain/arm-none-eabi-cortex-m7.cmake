# Forwarder to the repository's toolchain/arm-none-eabi-cortex-m7.cmake.
#
# CMake resolves a relative CMAKE_TOOLCHAIN_FILE against the build directory
# and then against the source directory (here firmware/baremetal), so this file
# makes the documented command work from the repository root:
#   cmake -S firmware/baremetal -B build/cortex-m7 \
#         -DCMAKE_TOOLCHAIN_FILE=toolchain/arm-none-eabi-cortex-m7.cmake
include(${CMAKE_CURRENT_LIST_DIR}/../../../toolchain/arm-none-eabi-cortex-m7.cmake)
