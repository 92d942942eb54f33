# camtrack bare-metal image for a generic Cortex-M7: a standalone project that
# builds every firmware source freestanding and links a small ELF.
#
#   cmake -S firmware/baremetal -B build/cortex-m7 \
#         -DCMAKE_TOOLCHAIN_FILE=toolchain/arm-none-eabi-cortex-m7.cmake
#   cmake --build build/cortex-m7 -j2
#   tests/baremetal/check_image.sh build/cortex-m7/camtrack-cortex-m7.elf
#
# The firmware library is the firmware's own target (firmware/CMakeLists.txt,
# added as a subdirectory): the same sources, compile options and definitions
# as on the host.  Here they are compiled for the target with
# -ffunction-sections -fdata-sections (for --gc-sections) and
# -fno-threadsafe-statics (no __cxa_guard_* for static locals: single core,
# no threads).  The image links with -nostartfiles (startup.c is the start-up
# code), newlib-nano and --gc-sections; no heap exists (see cortex-m7.ld).
cmake_minimum_required(VERSION 3.16)
project(camtrack_baremetal C CXX)

if(NOT CMAKE_CROSSCOMPILING OR NOT CMAKE_SYSTEM_NAME STREQUAL "Generic")
  message(FATAL_ERROR "firmware/baremetal is a bare-metal image: configure it with "
                      "-DCMAKE_TOOLCHAIN_FILE=toolchain/arm-none-eabi-cortex-m7.cmake")
endif()
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

get_filename_component(CAMTRACK_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
include(${CAMTRACK_ROOT}/cmake/camtrack-warnings.cmake)

# Eigen is header-only: its headers from the host (fixed-size use only).
find_path(CAMTRACK_EIGEN_INCLUDE_DIR Eigen/Core PATHS /usr/include/eigen3 PATH_SUFFIXES eigen3
          NO_CMAKE_FIND_ROOT_PATH)
if(NOT CAMTRACK_EIGEN_INCLUDE_DIR)
  message(FATAL_ERROR "Eigen 3.4 headers not found (Debian: libeigen3-dev); set CAMTRACK_EIGEN_INCLUDE_DIR")
endif()
add_library(Eigen3::Eigen INTERFACE IMPORTED)
set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CAMTRACK_EIGEN_INCLUDE_DIR}")

# Section per function/object so that --gc-sections drops what is unused.
string(APPEND CMAKE_C_FLAGS " -ffunction-sections -fdata-sections")
string(APPEND CMAKE_CXX_FLAGS " -ffunction-sections -fdata-sections -fno-threadsafe-statics")

add_subdirectory(${CAMTRACK_ROOT}/hal ${CMAKE_CURRENT_BINARY_DIR}/hal)
add_subdirectory(${CAMTRACK_ROOT}/firmware ${CMAKE_CURRENT_BINARY_DIR}/firmware)

# Every firmware/src/*.cpp must be in the image, also one the firmware's list forgot.
file(GLOB _all_fw_sources CONFIGURE_DEPENDS ${CAMTRACK_ROOT}/firmware/src/*.cpp)
get_target_property(_fw_listed camtrack_firmware SOURCES)
set(_fw_listed_abs)
foreach(_s IN LISTS _fw_listed)
  get_filename_component(_abs ${_s} ABSOLUTE BASE_DIR ${CAMTRACK_ROOT}/firmware)
  list(APPEND _fw_listed_abs ${_abs})
endforeach()
foreach(_s IN LISTS _all_fw_sources)
  if(NOT _s IN_LIST _fw_listed_abs)
    message(STATUS "camtrack bare-metal: ${_s} is not in the firmware library; compiled into the image")
    target_sources(camtrack_firmware PRIVATE ${_s})
  endif()
endforeach()

# startup.c runs before the FPU and .data/.bss exist: keep its loops as loops.
set_source_files_properties(startup.c PROPERTIES COMPILE_OPTIONS "-fno-tree-loop-distribute-patterns")

# camtrack_image(NAME LINKER_SCRIPT [DEFINITIONS...]): one ELF from main.cpp,
# the start-up code and the firmware library; prints its size after linking.
function(camtrack_image name script)
  add_executable(${name} main.cpp startup.c stubs.c)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf" LINK_DEPENDS
                        "${CMAKE_CURRENT_SOURCE_DIR}/${script};${CMAKE_CURRENT_SOURCE_DIR}/sections.ld")
  target_link_libraries(${name} PRIVATE camtrack_firmware)
  target_compile_definitions(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE
    -nostartfiles --specs=nano.specs
    -L${CMAKE_CURRENT_SOURCE_DIR} -T${CMAKE_CURRENT_SOURCE_DIR}/${script}
    -Wl,--gc-sections -Wl,--no-warn-rwx-segments
    -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${name}.map -Wl,--cref)
  if(CAMTRACK_ARM_SIZE)
    add_custom_command(TARGET ${name} POST_BUILD COMMAND ${CAMTRACK_ARM_SIZE} $<TARGET_FILE:${name}> VERBATIM)
  endif()
endfunction()

# The image: generic Cortex-M7, 1 MiB flash at 0x08000000, 512 KiB RAM at 0x20000000.
camtrack_image(camtrack-cortex-m7 cortex-m7.ld)
# Its twin for QEMU's mps2-an500 board (code at 0x00000000): runs a bounded
# number of steps and reports through semihosting (tests/baremetal/run_qemu.sh).
camtrack_image(camtrack-cortex-m7-qemu mps2-an500.ld CAMTRACK_IMAGE_SEMIHOSTING)

# The project's one warning set on every target above (the firmware library included).
camtrack_apply_warnings(${CMAKE_CURRENT_SOURCE_DIR})
