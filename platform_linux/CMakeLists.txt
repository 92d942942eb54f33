# Everything that touches the OS: programs, simulation, SocketCAN, RT runtime.
find_package(CLI11 REQUIRED)
# JSON output (run summaries, simulation results, bench results, camtrack-kin).
# Header-only: the aarch64 cross build uses the host's, as it does CLI11's: the
# package file in /usr/share/cmake is found (toolchain/aarch64-linux-gnu.cmake:
# CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH), and Debian's aarch64-linux-gnu-g++
# searches /usr/include (for nlohmann/json.hpp) after its own include tree.
find_package(nlohmann_json 3.11 REQUIRED)

add_library(camtrack_sim STATIC sim/scenario.cpp sim/plant.cpp sim/recorder.cpp sim/simulation.cpp sim/speed_sweep.cpp sim/bus_peers.cpp sim/cia402_drives.cpp sim/cia402_sdo.cpp)
target_include_directories(camtrack_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(camtrack_sim PUBLIC camtrack_firmware nlohmann_json::nlohmann_json)

add_executable(camtrack-simulate simulate_main.cpp)
target_link_libraries(camtrack-simulate PRIVATE camtrack_sim camtrack_config CLI11::CLI11)
target_compile_definitions(camtrack-simulate PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

add_executable(camtrack-kin kin_main.cpp)
target_link_libraries(camtrack-kin PRIVATE camtrack_firmware CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(camtrack-kin PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

# The Linux HAL backend (SocketCAN, RT runtime) and its tools.
include(${CMAKE_CURRENT_SOURCE_DIR}/linux.cmake)
# The YAML configuration and the URDF loader.
include(${CMAKE_CURRENT_SOURCE_DIR}/config/config.cmake)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/bench/bench.cmake)
endif()

add_library(camtrack_runtime STATIC cycle_log.cpp run_summary.cpp)
target_include_directories(camtrack_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(camtrack_runtime PUBLIC camtrack_firmware Threads::Threads PRIVATE nlohmann_json::nlohmann_json)

add_executable(camtrack-follower follower_main.cpp)
target_link_libraries(camtrack-follower PRIVATE camtrack_runtime camtrack_linux camtrack_config CLI11::CLI11)
target_compile_definitions(camtrack-follower PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

add_executable(camtrack-ack tools/ack_main.cpp)
target_link_libraries(camtrack-ack PRIVATE camtrack_linux camtrack_firmware CLI11::CLI11)
target_compile_definitions(camtrack-ack PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

add_executable(camtrack-bus-sim bus_sim_main.cpp sim/fault_plan_cli.cpp)
target_link_libraries(camtrack-bus-sim PRIVATE camtrack_sim camtrack_linux camtrack_config CLI11::CLI11)
target_compile_definitions(camtrack-bus-sim PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")
