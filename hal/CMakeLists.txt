# The HAL: interfaces only (plus the portable in-memory loopback backend).
add_library(camtrack_hal INTERFACE)
add_library(camtrack::hal ALIAS camtrack_hal)
target_include_directories(camtrack_hal INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
