# cmake/camtrack-install.cmake: `cmake --install` rules and the CMake package.
#
# Include once, at the end of the top-level CMakeLists.txt, after every
# add_subdirectory(), so that all targets exist:
#   include(cmake/camtrack-install.cmake)
#
# Installs, below CMAKE_INSTALL_PREFIX (GNUInstallDirs):
#   component Development
#     include/camtrack/*.hpp, include/camtrack/hal/*.hpp  firmware and HAL headers
#     lib/libcamtrack_firmware.a                         exported as camtrack::firmware
#     lib/cmake/camtrack/camtrackConfig.cmake, camtrackConfigVersion.cmake,
#                        camtrackTargets.cmake           the package for find_package(camtrack)
#   component Runtime
#     bin/camtrack-follower, camtrack-bus-sim, camtrack-simulate, camtrack-kin,
#         camtrack-can-inject, camtrack-ack              those of them that are built
#     bin/camtrack-plot                                  with the programs (a bash + gnuplot script)
#     share/camtrack/camtrack.dbc, camtrack.example.yaml
#
# Another project then uses
#   find_package(camtrack 0.1 REQUIRED)        # with CMAKE_PREFIX_PATH=<prefix>
#   target_link_libraries(app PRIVATE camtrack::firmware)
# which brings C++17, Eigen3::Eigen (found again with find_dependency), the
# HAL include directory (camtrack::hal) and EIGEN_NO_IO.  The firmware's
# warning and code-generation flags (-Werror, -fno-exceptions, ...) are
# PRIVATE to its target and are not exported.  Versions: 0.x releases are
# compatible within the same minor version (SameMinorVersion), 1.x and later
# within the same major version.
#
# The board gets only the programs and data:
#   cmake --install BUILD --prefix /opt/camtrack --component Runtime
include_guard(GLOBAL)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(CAMTRACK_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/camtrack"
    CACHE STRING "Where camtrackConfig.cmake is installed (relative to the prefix)")
set(_camtrack_datadir "${CMAKE_INSTALL_DATADIR}/camtrack")

# ---------------------------------------------------------------- headers
install(DIRECTORY "${PROJECT_SOURCE_DIR}/firmware/include/" "${PROJECT_SOURCE_DIR}/hal/include/"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
  COMPONENT Development
  FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h")

# ---------------------------------------------------------------- library
# The targets' INSTALL_INTERFACE include directory is "include"; follow a
# CMAKE_INSTALL_INCLUDEDIR that says otherwise (an include directory that does
# not exist under the prefix is an error for the consumer).
if(NOT CMAKE_INSTALL_INCLUDEDIR STREQUAL "include")
  foreach(_t IN ITEMS camtrack_firmware camtrack_hal)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    string(REPLACE "$<INSTALL_INTERFACE:include>" "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>" _inc "${_inc}")
    set_property(TARGET ${_t} PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${_inc}")
  endforeach()
endif()
# The headers are C++17 (nested namespace definitions, ...): say so to users
# (the build itself sets CMAKE_CXX_STANDARD 17 already, so nothing changes here).
target_compile_features(camtrack_hal INTERFACE cxx_std_17)
set_target_properties(camtrack_firmware PROPERTIES EXPORT_NAME firmware)
set_target_properties(camtrack_hal PROPERTIES EXPORT_NAME hal)

install(TARGETS camtrack_firmware camtrack_hal
  EXPORT camtrackTargets
  ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT Development
  LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT Development)

# ---------------------------------------------------------------- programs
set(_camtrack_programs)
foreach(_p IN ITEMS camtrack-follower camtrack-bus-sim camtrack-simulate camtrack-kin camtrack-can-inject camtrack-ack)
  if(TARGET ${_p})
    list(APPEND _camtrack_programs ${_p})
  endif()
endforeach()
if(_camtrack_programs)
  install(TARGETS ${_camtrack_programs} RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}" COMPONENT Runtime)
endif()
if(TARGET camtrack-simulate OR TARGET camtrack-bus-sim)
  install(PROGRAMS "${PROJECT_SOURCE_DIR}/platform_linux/tools/camtrack-plot"
    DESTINATION "${CMAKE_INSTALL_BINDIR}" COMPONENT Runtime)
endif()

# ---------------------------------------------------------------- data
install(FILES "${PROJECT_SOURCE_DIR}/docs/camtrack.dbc" "${PROJECT_SOURCE_DIR}/docs/camtrack.example.yaml"
  DESTINATION "${_camtrack_datadir}" COMPONENT Runtime)

# ---------------------------------------------------------------- package
install(EXPORT camtrackTargets
  NAMESPACE camtrack::
  FILE camtrackTargets.cmake
  DESTINATION "${CAMTRACK_INSTALL_CMAKEDIR}"
  COMPONENT Development)

set(CAMTRACK_EIGEN_MIN_VERSION 3.4)  # as the top-level find_package(Eigen3 3.4 ...)
configure_package_config_file(
  "${CMAKE_CURRENT_LIST_DIR}/camtrackConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/cmake/camtrackConfig.cmake"
  INSTALL_DESTINATION "${CAMTRACK_INSTALL_CMAKEDIR}"
  PATH_VARS _camtrack_datadir)
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(_camtrack_compat SameMinorVersion)
else()
  set(_camtrack_compat SameMajorVersion)
endif()
write_basic_package_version_file(
  "${PROJECT_BINARY_DIR}/cmake/camtrackConfigVersion.cmake"
  VERSION "${PROJECT_VERSION}"
  COMPATIBILITY ${_camtrack_compat})
install(FILES
  "${PROJECT_BINARY_DIR}/cmake/camtrackConfig.cmake"
  "${PROJECT_BINARY_DIR}/cmake/camtrackConfigVersion.cmake"
  DESTINATION "${CAMTRACK_INSTALL_CMAKEDIR}"
  COMPONENT Development)
