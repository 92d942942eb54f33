# Drive-bus protocol sources (encoder/decoder, see docs/protocol.md).
# Include from the firmware build: include(${CMAKE_CURRENT_LIST_DIR}/protocol.cmake)
# Paths are absolute, so the list works from any directory.  Header:
# firmware/include/camtrack/protocol.hpp (needs hal/include on the include path).
set(CAMTRACK_PROTOCOL_SOURCES
    ${CMAKE_CURRENT_LIST_DIR}/src/protocol.cpp
)
