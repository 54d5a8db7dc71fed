cmake_minimum_required(VERSION 3.20)
project(tprobe VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TPROBE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TPROBE_BUILD_TESTS "Build the test suite" ON)
option(TPROBE_BUILD_BENCH "Build the benchmarks (bench/)" ON)
option(TPROBE_FUZZ "Build the libFuzzer targets (fuzz/; clang only)" OFF)

# OpenVDB ships a find module (FindOpenVDB.cmake) under lib/<arch>/cmake/OpenVDB or
# lib/cmake/OpenVDB of its prefix rather than a config package: look in the platform's prefixes
# (or set TPROBE_OPENVDB_MODULE_DIR). The package's config file finds it in the same place.
set(_tprobe_openvdb_hints)
foreach(prefix ${CMAKE_PREFIX_PATH} ${CMAKE_SYSTEM_PREFIX_PATH})
  list(APPEND _tprobe_openvdb_hints ${prefix}/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB ${prefix}/lib/cmake/OpenVDB)
endforeach()
find_path(TPROBE_OPENVDB_MODULE_DIR FindOpenVDB.cmake HINTS ${_tprobe_openvdb_hints} DOC "folder of OpenVDB's FindOpenVDB.cmake")
if(TPROBE_OPENVDB_MODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH ${TPROBE_OPENVDB_MODULE_DIR})
endif()

find_package(TBB REQUIRED CONFIG) # before embree, whose config defines TBB::tbb on its own
find_package(embree 3 REQUIRED CONFIG)
find_package(OpenVDB REQUIRED)
find_package(nlohmann_json 3 REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(tinyobjloader REQUIRED CONFIG)
find_package(OpenEXR 3 REQUIRED CONFIG)
find_package(Threads REQUIRED)
find_package(TinyGLTF REQUIRED CONFIG)
find_package(zstd REQUIRED CONFIG) # KTX2's Zstandard supercompression

# Warnings for everything we compile. No -ffast-math anywhere: NaN/Inf checks must hold.
add_library(tprobe_warnings INTERFACE)
target_compile_options(tprobe_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
if(TPROBE_SANITIZE)
  target_compile_options(tprobe_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  # Executables not position-independent: the instrumentation's metadata holds about a million
  # pointers, which a PIE relocates at every start (0.3 s for the tests, 0.2 s for the CLI, which
  # the tests start thousands of times).
  target_link_options(tprobe_warnings INTERFACE -fsanitize=address,undefined $<$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>:-no-pie>)
  # Compile time: the two OpenVDB-heavy sources at -O1 (instrumented -O2 takes minutes each),
  # OpenVDB's mesh-to-volume (its template code, as uninstrumented as libopenvdb itself) and
  # Catch2's test runner, which are not ours, without instrumentation.
  set_source_files_properties(src/bake/probe_grid.cpp src/io/volume_io.cpp PROPERTIES COMPILE_OPTIONS -O1)
  set_source_files_properties(src/bake/mesh_band.cpp PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
  set_source_files_properties(tests/test_main.cpp PROPERTIES COMPILE_OPTIONS "-O1;-fno-sanitize=all")
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang") # scripts/sanitize.sh: oneTBB's headers, as in the fuzz build below
    target_compile_options(tprobe_warnings INTERFACE -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/sanitizer-ignorelist.txt)
  endif()
endif()

# libFuzzer targets (clang only): the library is instrumented, the targets link the fuzzer driver.
if(TPROBE_FUZZ)
  target_compile_options(tprobe_warnings INTERFACE -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
    -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/sanitizer-ignorelist.txt)
  target_link_options(tprobe_warnings INTERFACE -fsanitize=address,undefined)
endif()

# The tree is the architecture; each layer may include only the ones before it (tests/test_layout.cpp
# checks this):
#   include/tprobe/core/     header-only math, standard C++ only
#   include/tprobe/runtime/  the runtime header and GLSL include: core + NanoVDB.h
#   include/tprobe/          the library's public API: core, runtime, and each other
#   include/tprobe/eval/     the measurement library's API (tprobe_eval): the library's API, and each other
#   src/<area>/              the library's sources and private headers (scene, trace, bake, io, eval)
#   cli/                     the tprobe tool: the public API only
# The math core: what the runtime includes, and what only the library's bake uses.
set(TPROBE_CORE_RUNTIME_HEADERS
  include/tprobe/core/color.hpp include/tprobe/core/ggx.hpp include/tprobe/core/half.hpp include/tprobe/core/sh.hpp
  include/tprobe/core/specular.hpp include/tprobe/core/tl2.hpp include/tprobe/core/tvector.hpp include/tprobe/core/vec3.hpp
  include/tprobe/core/visibility.hpp)
set(TPROBE_CORE_BAKE_HEADERS
  include/tprobe/core/accumulator.hpp include/tprobe/core/guiding.hpp include/tprobe/core/sampling.hpp
  include/tprobe/core/spherical_triangle.hpp include/tprobe/core/variance.hpp)
set(TPROBE_CORE_HEADERS ${TPROBE_CORE_RUNTIME_HEADERS} ${TPROBE_CORE_BAKE_HEADERS})
set(TPROBE_RUNTIME_HEADERS
  include/tprobe/runtime/runtime.hpp include/tprobe/runtime/runtime_file.hpp include/tprobe/runtime/runtime_sky.hpp include/tprobe/runtime/runtime.glsl
  include/tprobe/runtime/runtime_common.hpp include/tprobe/runtime/runtime_atlas.hpp include/tprobe/runtime/runtime_atlas_lanes.hpp
  include/tprobe/runtime/runtime_atlas_lanes_body.hpp
  include/tprobe/runtime/runtime_atlas_filtered.hpp
  include/tprobe/runtime/runtime_atlas.glsl include/tprobe/runtime/runtime_specular.glsl include/tprobe/runtime/runtime.hlsl include/tprobe/runtime/runtime_atlas.hlsl
  include/tprobe/runtime/runtime_glsl_names.hlsl include/tprobe/runtime/tprobe_rt.h)
set(TPROBE_PUBLIC_HEADERS
  include/tprobe/bake.hpp include/tprobe/denoise.hpp
  include/tprobe/error.hpp include/tprobe/export.hpp include/tprobe/image.hpp include/tprobe/layers.hpp include/tprobe/limits.hpp include/tprobe/output_paths.hpp include/tprobe/probe_volume.hpp
  include/tprobe/reference.hpp include/tprobe/scene.hpp include/tprobe/scene_gltf.hpp
  include/tprobe/threads.hpp include/tprobe/version.hpp include/tprobe/volume_io.hpp)
set(TPROBE_EVAL_HEADERS
  include/tprobe/eval/compare.hpp include/tprobe/eval/compare_env.hpp include/tprobe/eval/query.hpp include/tprobe/eval/render.hpp
  include/tprobe/eval/sweep.hpp include/tprobe/eval/viewer.hpp include/tprobe/eval/engine_grids.hpp)
set(TPROBE_SOURCES
  src/scene/scene_json.cpp src/scene/scene_build.cpp src/scene/mesh_io.cpp src/scene/export_gltf.cpp
  src/trace/tracer.cpp src/trace/integrator.cpp src/trace/wavefront.cpp src/trace/environment.cpp src/trace/reference.cpp
  src/bake/bake.cpp src/bake/probe_estimator.cpp src/bake/probe_grid.cpp src/bake/mesh_band.cpp src/bake/checkpoint.cpp src/bake/denoise.cpp
  src/bake/memory.cpp src/bake/threads.cpp src/bake/layers.cpp src/bake/sky.cpp
  src/io/volume_io.cpp src/io/export.cpp src/io/image.cpp src/io/output_file.cpp src/io/output_paths.cpp src/io/input_file.cpp
  src/io/version.cpp src/io/ktx2.cpp src/io/export_ktx2.cpp)
set(TPROBE_EVAL_SOURCES
  src/eval/query.cpp src/eval/compare.cpp src/eval/compare_env.cpp src/eval/sweep.cpp src/eval/render.cpp
  src/eval/chart.cpp src/eval/viewer.cpp src/eval/engine_grids.cpp)

# Header-only math core and runtime (standard library + NanoVDB only). Installed as tprobe::runtime.
add_library(tprobe_core INTERFACE)
target_include_directories(tprobe_core INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
set_target_properties(tprobe_core PROPERTIES EXPORT_NAME runtime)

# The integrators' structure-of-arrays loops run in SIMD lanes only where the compiler may use the
# vector square root (no errno: sqrt of a negative is NaN either way) and compute both sides of a
# select (floating-point exceptions are not trapped, as Clang assumes by default). Neither changes
# a value: the lanes do the scalar code's IEEE operations.
set_property(SOURCE src/trace/environment.cpp src/trace/integrator.cpp src/trace/wavefront.cpp APPEND PROPERTY COMPILE_OPTIONS -fno-math-errno -fno-trapping-math)
add_library(tprobe STATIC ${TPROBE_SOURCES} ${TPROBE_CORE_HEADERS} ${TPROBE_RUNTIME_HEADERS} ${TPROBE_PUBLIC_HEADERS})
target_include_directories(tprobe PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
                                  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(tprobe PUBLIC TPROBE_VERSION="${PROJECT_VERSION}")
# The warnings apply to our own compilation only ($<BUILD_INTERFACE>): consumers of the installed
# package get none of them.
target_link_libraries(tprobe
  PUBLIC tprobe_core OpenVDB::openvdb TBB::tbb
  PRIVATE $<BUILD_INTERFACE:tprobe_warnings> embree nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader
          OpenEXR::OpenEXR Threads::Threads TinyGLTF::TinyGLTF stb zstd::libzstd_shared)

# The runtime's C API (include/tprobe/runtime/tprobe_rt.h, capi/): a shared library over the
# header-only runtime for engines that bind C; it exports the tprobe_rt_* functions only.
add_library(tprobe_rt SHARED capi/tprobe_rt.cpp include/tprobe/runtime/tprobe_rt.h)
set_target_properties(tprobe_rt PROPERTIES EXPORT_NAME rt CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                                           VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_compile_definitions(tprobe_rt PRIVATE TPROBE_RT_BUILD)
target_link_libraries(tprobe_rt PUBLIC tprobe_core PRIVATE $<BUILD_INTERFACE:tprobe_warnings>)

# The measurement library (tprobe::eval): the runtime's lookup over a baked volume, comparisons
# with references and SH baselines, parameter sweeps, probe-lit renders and their charts. Built on
# the baking library and its tracer; the baking library never depends on it.
add_library(tprobe_eval STATIC ${TPROBE_EVAL_SOURCES} ${TPROBE_EVAL_HEADERS})
set_target_properties(tprobe_eval PROPERTIES EXPORT_NAME eval)
target_include_directories(tprobe_eval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(tprobe_eval PUBLIC tprobe PRIVATE $<BUILD_INTERFACE:tprobe_warnings> embree OpenEXR::OpenEXR nlohmann_json::nlohmann_json)

# The CLI: what tprobe and tprobe-mpi share (the bake command, option validators, printing) in one
# static library, compiled once; CLI11 and nlohmann-json precompiled, since parsing CLI11 alone
# costs seconds per source file.
add_library(tprobe_cli_common STATIC cli/cmd_bake.cpp cli/options.cpp cli/print.cpp)
target_link_libraries(tprobe_cli_common PUBLIC tprobe_eval CLI11::CLI11 nlohmann_json::nlohmann_json PRIVATE tprobe_warnings)
target_precompile_headers(tprobe_cli_common PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp>)
file(GLOB TPROBE_CLI_SOURCES CONFIGURE_DEPENDS cli/*.cpp) # main.cpp and one cmd_*.cpp per command
list(REMOVE_ITEM TPROBE_CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/cmd_bake.cpp ${CMAKE_CURRENT_SOURCE_DIR}/cli/options.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/cli/print.cpp)
add_executable(tprobe_cli ${TPROBE_CLI_SOURCES})
set_target_properties(tprobe_cli PROPERTIES OUTPUT_NAME tprobe)
target_link_libraries(tprobe_cli PRIVATE tprobe_cli_common tprobe_warnings)
# `tprobe view` finds the page in TPROBE_VIEWER_DIR, share/tprobe/viewer beside the installed
# binary, or this source tree (viewer/, with viewer/node_modules from scripts/setup.sh).
target_compile_definitions(tprobe_cli PRIVATE TPROBE_VIEWER_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
target_precompile_headers(tprobe_cli REUSE_FROM tprobe_cli_common)
# Each command file instantiates CLI11's option machinery again: compiled as one unit, once.
set_target_properties(tprobe_cli tprobe_cli_common PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)

# The cluster launcher tprobe-mpi (cli/mpi/, docs/cluster.md): built when MPI is found; the rest
# of the build never needs it.
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  add_executable(tprobe_mpi cli/mpi/tprobe_mpi.cpp)
  set_target_properties(tprobe_mpi PROPERTIES OUTPUT_NAME tprobe-mpi)
  target_link_libraries(tprobe_mpi PRIVATE tprobe_cli_common tprobe_warnings MPI::MPI_CXX)
endif()

if(TPROBE_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED CONFIG)
  include(CTest)
  include(Catch)
  file(GLOB TPROBE_TESTS CONFIGURE_DEPENDS tests/*.cpp)
  add_executable(tprobe_tests ${TPROBE_TESTS})
  target_link_libraries(tprobe_tests PRIVATE tprobe_eval tprobe_warnings Catch2::Catch2 zstd::libzstd_shared) # zstd: the tests' KTX2 reader
  # The C API's test calls it from C (tests/c/): C99, warnings as errors.
  add_library(tprobe_capi_check STATIC tests/c/capi_check.c)
  set_target_properties(tprobe_capi_check PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(tprobe_capi_check PRIVATE -Wall -Wextra -Wpedantic -Werror)
  target_link_libraries(tprobe_capi_check PUBLIC tprobe_rt PRIVATE $<BUILD_INTERFACE:tprobe_warnings>)
  target_link_libraries(tprobe_tests PRIVATE tprobe_capi_check)
  target_include_directories(tprobe_tests PRIVATE src) # tests reach the library's internals too
  # Catch2 precompiled once for the suite's sources; test_main.cpp defines CATCH_CONFIG_MAIN before it.
  target_precompile_headers(tprobe_tests PRIVATE <catch2/catch.hpp> <filesystem> <string> <vector>)
  set_source_files_properties(tests/test_main.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  target_compile_definitions(tprobe_tests PRIVATE
    TPROBE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    TPROBE_CLI="$<TARGET_FILE:tprobe_cli>" TPROBE_RT_LIBRARY="$<TARGET_FILE:tprobe_rt>"
    TPROBE_CXX_COMPILER="${CMAKE_CXX_COMPILER}" TPROBE_C_COMPILER="${CMAKE_C_COMPILER}")
  add_dependencies(tprobe_tests tprobe_cli)
  # -w NoTests: a discovered name that matches no test case (a ";" in it splits the name) fails.
  catch_discover_tests(tprobe_tests EXTRA_ARGS -w NoTests PROPERTIES TIMEOUT 600)
  # After the discovered tests (the property keeps its order): the longest tests start first.
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${CMAKE_CURRENT_SOURCE_DIR}/tests/test_costs.cmake")
endif()

# --- Cluster test (tests/test_cluster.cpp): runs tprobe-mpi under mpiexec when MPI is found,
# skips visibly otherwise (fails instead when TPROBE_REQUIRE_MPI=1 is set at run time).
if(TPROBE_BUILD_TESTS AND MPI_CXX_FOUND)
  target_compile_definitions(tprobe_tests PRIVATE TPROBE_MPI_CLI="$<TARGET_FILE:tprobe_mpi>" TPROBE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(tprobe_tests tprobe_mpi)
endif()

# --- Vulkan parity test (tests/test_vulkan.cpp, tests/vulkan/) --------------------------------
# Runs runtime.glsl on a Vulkan device (Mesa's lavapipe; scripts/setup.sh installs it) against the
# C++ runtime. Optional: without the Vulkan loader and headers TPROBE_HAVE_VULKAN stays undefined
# and the test skips visibly (it fails instead when TPROBE_REQUIRE_VULKAN=1 is set at run time).
if(TPROBE_BUILD_TESTS)
  find_package(Vulkan QUIET)
  if(Vulkan_FOUND)
    target_link_libraries(tprobe_tests PRIVATE Vulkan::Vulkan)
    target_compile_definitions(tprobe_tests PRIVATE TPROBE_HAVE_VULKAN)
  endif()
endif()
# --- end of the Vulkan parity block ------------------------------------------------------------

if(TPROBE_FUZZ)
  foreach(f fuzz_scene fuzz_volume fuzz_runtime_load fuzz_atlas_load)
    add_executable(${f} fuzz/${f}.cpp)
    target_link_libraries(${f} PRIVATE tprobe tprobe_warnings)
    target_include_directories(${f} PRIVATE src)
    target_link_options(${f} PRIVATE -fsanitize=fuzzer)
  endforeach()
  # The runtime target skips the checksum, so its mutations reach the structural checks.
  target_compile_definitions(fuzz_runtime_load PRIVATE TPROBE_RT_FUZZING)
  target_compile_definitions(fuzz_atlas_load PRIVATE TPROBE_RT_FUZZING)
endif()

# The runtime example: only the header-only runtime and NanoVDB.h, no library.
add_executable(sample_volume examples/sample_volume.cpp)
target_link_libraries(sample_volume PRIVATE tprobe_core tprobe_warnings)

# Install, in two components: `runtime` (the header-only runtime, the GLSL includes, the core
# headers they include, and a CMake package that needs nothing else: find_package(tprobe
# COMPONENTS runtime) gives tprobe::runtime) and `library` (the baking library, every other
# public header, the measurement library, the CLI: find_package(tprobe) gives tprobe::tprobe and
# tprobe::eval too, with their dependencies).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS tprobe_core EXPORT tprobeRuntimeTargets COMPONENT runtime INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS tprobe_rt EXPORT tprobeRuntimeTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS tprobe EXPORT tprobeTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT library
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS tprobe_eval EXPORT tprobeTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT library
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS tprobe_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT library)
if(TARGET tprobe_mpi)
  install(TARGETS tprobe_mpi RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT library)
endif()
install(FILES ${TPROBE_PUBLIC_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tprobe COMPONENT library)
install(FILES ${TPROBE_EVAL_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tprobe/eval COMPONENT library)
# The browser viewer `tprobe view` serves (share/tprobe/viewer: the page, the runtime's GLSL and
# the three.js modules it imports, as eval/viewer.hpp's kViewerThreeFiles lists them).
install(DIRECTORY viewer/page/ DESTINATION ${CMAKE_INSTALL_DATADIR}/tprobe/viewer/page COMPONENT library)
install(FILES include/tprobe/runtime/runtime_atlas.glsl DESTINATION ${CMAKE_INSTALL_DATADIR}/tprobe/viewer COMPONENT library)
foreach(f build/three.module.js build/three.core.js examples/jsm/controls/OrbitControls.js examples/jsm/loaders/GLTFLoader.js
          examples/jsm/utils/BufferGeometryUtils.js examples/jsm/utils/SkeletonUtils.js examples/jsm/lighting/LightProbeGridWebGL.js
          examples/jsm/lighting/LightProbeGridUtils.js examples/jsm/loaders/KTX2Loader.js examples/jsm/libs/ktx-parse.module.js
          examples/jsm/libs/zstddec.module.js examples/jsm/math/ColorSpaces.js examples/jsm/utils/WorkerPool.js)
  get_filename_component(d ${f} DIRECTORY)
  install(FILES viewer/node_modules/three/${f} DESTINATION ${CMAKE_INSTALL_DATADIR}/tprobe/viewer/three/${d} COMPONENT library OPTIONAL)
endforeach()
install(FILES ${TPROBE_CORE_BAKE_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tprobe/core COMPONENT library)
install(FILES ${TPROBE_CORE_RUNTIME_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tprobe/core COMPONENT runtime)
install(FILES ${TPROBE_RUNTIME_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tprobe/runtime COMPONENT runtime)
install(EXPORT tprobeRuntimeTargets NAMESPACE tprobe:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tprobe COMPONENT runtime)
install(EXPORT tprobeTargets NAMESPACE tprobe:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tprobe COMPONENT library)
configure_package_config_file(cmake/tprobeConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/tprobeConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tprobe)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/tprobeConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tprobeConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/tprobeConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tprobe COMPONENT runtime)

if(TPROBE_BUILD_BENCH)
  file(GLOB TPROBE_BENCHES CONFIGURE_DEPENDS bench/*.cpp)
  foreach(b ${TPROBE_BENCHES})
    get_filename_component(name ${b} NAME_WE)
    add_executable(${name} ${b})
    target_link_libraries(${name} PRIVATE tprobe_eval tprobe_warnings embree TBB::tbb)
    target_include_directories(${name} PRIVATE src) # benchmarks time internals (the tracer) too
  endforeach()
endif()
