# A project outside camtrack that uses the installed package, as a user would:
#   cmake -S tests/install/consumer -B B -DCMAKE_PREFIX_PATH=<prefix> && cmake --build B && B/camtrack_consumer
# (tests/install/test_install.sh does exactly this).  It sets no C++ standard,
# include directory or definition of its own: everything must come from
# camtrack::firmware.
cmake_minimum_required(VERSION 3.22)
project(camtrack_consumer LANGUAGES CXX)

find_package(camtrack 0.1 REQUIRED)

add_executable(camtrack_consumer main.cpp)
target_link_libraries(camtrack_consumer PRIVATE camtrack::firmware)
target_compile_options(camtrack_consumer PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(camtrack_consumer PRIVATE
  CONSUMER_FOUND_VERSION="${camtrack_VERSION}"
  CONSUMER_DATA_DIR="${camtrack_DATA_DIR}")
