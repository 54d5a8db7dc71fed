# A project that uses an installed tprobe:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<tprobe's install prefix>
cmake_minimum_required(VERSION 3.20)
project(tprobe_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(tprobe 0.1 REQUIRED)

# Bakes a scene with the library, then samples the exported volume with the runtime header.
add_executable(bake_and_sample bake_and_sample.cpp)
target_link_libraries(bake_and_sample PRIVATE tprobe::tprobe)

# The runtime alone, as an engine links it (header-only): the project's own runtime example.
add_executable(sample_volume ../sample_volume.cpp)
target_link_libraries(sample_volume PRIVATE tprobe::runtime)
