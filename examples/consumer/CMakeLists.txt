# A project that uses an installed tprobe:
#   cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<tprobe's install prefix>
# With -DTPROBE_CONSUMER_RUNTIME_ONLY=ON it builds the runtime example alone, against
# find_package(tprobe COMPONENTS runtime): an install of the runtime component suffices.
cmake_minimum_required(VERSION 3.20)
project(tprobe_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
option(TPROBE_CONSUMER_RUNTIME_ONLY "only the runtime example, against the runtime component" OFF)

if(TPROBE_CONSUMER_RUNTIME_ONLY)
  find_package(tprobe 0.1 REQUIRED COMPONENTS runtime)
else()
  find_package(tprobe 0.1 REQUIRED)
  # Bakes a scene with the library, then samples the exported volume with the runtime header.
  add_executable(bake_and_sample bake_and_sample.cpp)
  target_link_libraries(bake_and_sample PRIVATE tprobe::tprobe)
endif()

# The runtime alone, as an engine links it (header-only): the project's own runtime example.
add_executable(sample_volume ../sample_volume.cpp)
target_link_libraries(sample_volume PRIVATE tprobe::runtime)

# The runtime through its C API (tprobe::rt, libtprobe_rt), as an engine that binds C links it.
add_executable(sample_volume_c ../sample_volume_c.c)
set_target_properties(sample_volume_c PROPERTIES C_STANDARD 99)
target_link_libraries(sample_volume_c PRIVATE tprobe::rt)
