# CMake toolchain file: bare-metal Arm Cortex-M7 (double-precision FPU) with
# Debian's GNU Arm Embedded toolchain (packages gcc-arm-none-eabi,
# libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib).
#
#   cmake -S firmware/baremetal -B build/cortex-m7 \
#         -DCMAKE_TOOLCHAIN_FILE=toolchain/arm-none-eabi-cortex-m7.cmake
#
# No operating system (CMAKE_SYSTEM_NAME Generic).  Code generation:
#   -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb
# and for C++ -fno-exceptions -fno-rtti.  CMake's compiler checks link no
# executable (there is no startup code or linker script at that point): they
# build a static library instead.  Startup file, linker script and the link
# options of an image belong to the project (firmware/baremetal/).
#
# Options (cache variables):
#   CAMTRACK_ARM_PREFIX   compiler prefix, default "arm-none-eabi-"
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CAMTRACK_ARM_PREFIX "arm-none-eabi-" CACHE STRING "Bare-metal Arm compiler prefix")

set(CMAKE_C_COMPILER "${CAMTRACK_ARM_PREFIX}gcc")
set(CMAKE_CXX_COMPILER "${CAMTRACK_ARM_PREFIX}g++")
set(CMAKE_ASM_COMPILER "${CAMTRACK_ARM_PREFIX}gcc")
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# Binutils next to the compiler (CMake finds objcopy/nm by the compiler's
# prefix as well; `size` it does not look for).
find_program(CAMTRACK_ARM_SIZE "${CAMTRACK_ARM_PREFIX}size")
find_program(CAMTRACK_ARM_NM "${CAMTRACK_ARM_PREFIX}nm")
find_program(CAMTRACK_ARM_OBJCOPY "${CAMTRACK_ARM_PREFIX}objcopy")

set(CAMTRACK_ARM_ARCH_FLAGS "-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb")
set(CMAKE_C_FLAGS_INIT "${CAMTRACK_ARM_ARCH_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "${CAMTRACK_ARM_ARCH_FLAGS} -fno-exceptions -fno-rtti")
set(CMAKE_ASM_FLAGS_INIT "${CAMTRACK_ARM_ARCH_FLAGS}")
# Debug: -Og, not -O0 (an -O0 image is several times larger and keeps the
# HAL interfaces' own vtables, whose deleting destructors name the global
# operator delete).
set(CMAKE_C_FLAGS_DEBUG_INIT "-Og -g")
set(CMAKE_CXX_FLAGS_DEBUG_INIT "-Og -g")
# The same flags reach the link (they select the multilib: thumb/v7e-m+dp/hard).
set(CMAKE_EXE_LINKER_FLAGS_INIT "${CAMTRACK_ARM_ARCH_FLAGS}")

# Libraries and headers of the target only from the cross toolchain's tree;
# programs from the host; header-only packages (Eigen) may come from the host.
set(CMAKE_FIND_ROOT_PATH /usr/lib/arm-none-eabi)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

set(BUILD_SHARED_LIBS OFF CACHE BOOL "Build shared libraries")
