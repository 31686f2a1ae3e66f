# A project of someone else's that uses an installed topomatch:
#   cmake -S tests/consumer -B B -DCMAKE_PREFIX_PATH=PREFIX && cmake --build B && B/consumer
# (tools/test_package.sh does it against a fresh install).
cmake_minimum_required(VERSION 3.20)
project(topomatch_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(topomatch 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE topomatch::topomatch)
