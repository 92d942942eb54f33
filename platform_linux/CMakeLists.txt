# Everything that touches the OS: programs, simulation, SocketCAN, RT runtime.
find_package(CLI11 REQUIRED)

add_library(camtrack_sim STATIC sim/scenario.cpp sim/plant.cpp sim/recorder.cpp sim/simulation.cpp sim/bus_peers.cpp)
target_include_directories(camtrack_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(camtrack_sim PUBLIC camtrack_firmware)
target_compile_options(camtrack_sim PRIVATE -Wall -Wextra -Werror)

add_executable(camtrack-simulate simulate_main.cpp)
target_link_libraries(camtrack-simulate PRIVATE camtrack_sim CLI11::CLI11)
target_compile_definitions(camtrack-simulate PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")

add_executable(camtrack-kin kin_main.cpp)
target_link_libraries(camtrack-kin PRIVATE camtrack_firmware CLI11::CLI11)
target_compile_definitions(camtrack-kin PRIVATE CAMTRACK_VERSION="${PROJECT_VERSION}")
