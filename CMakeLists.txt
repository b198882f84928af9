cmake_minimum_required(VERSION 3.25)
# C is needed by FindHDF5 (its C API is probed with a C compiler).
project(Spillway VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Installed, the program and the libraries find each other in <prefix>/lib.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../lib;$ORIGIN")
# The build tree uses the same search path (build/bin, build/lib, build/plugins, build/tests and
# build/examples all sit one level below the build folder). Otherwise CMake pads the build tree's
# absolute path with empty entries ("build/lib::", room for the install path) and the loader reads
# an empty entry as the current directory: a library of the same name there would be loaded.
# Outside dependencies in non-default folders (Debian's serial HDF5, Open MPI) keep their absolute entry.
set(CMAKE_BUILD_WITH_INSTALL_RPATH ON)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(SPILLWAY_WERROR "Treat warnings as errors" ON)
option(SPILLWAY_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SPILLWAY_BUILD_BENCH "Build the benchmarks" ON)
option(SPILLWAY_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

# ccache pays for itself from the second build of the same sources on; a build that happens once (the
# main job's, on a fresh machine) only pays its preprocessing, about a tenth of a CGAL or OpenVDB file's
# compile, so tools/setup.sh --program configures a new build folder without it.
option(SPILLWAY_CCACHE "Compile through ccache where it is installed" ON)
if(SPILLWAY_CCACHE)
  find_program(CCACHE_PROGRAM ccache)
endif()
if(SPILLWAY_CCACHE AND CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# ---- Dependencies: all found here, once, so later work does not churn the build.
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
# OpenVDB's FindOpenVDB.cmake ships in libopenvdb-dev under the library directory.
list(APPEND CMAKE_MODULE_PATH "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
find_package(OpenVDB REQUIRED)
find_package(PNG REQUIRED)          # the preview family's .png (nodes/preview/png.cpp)
find_package(MPI COMPONENTS C)      # optional: the MPI module (runner/mpi_comm.cpp)
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
find_library(XXHASH_LIBRARY NAMES xxhash REQUIRED)
add_library(xxhash::xxhash UNKNOWN IMPORTED)
set_target_properties(xxhash::xxhash PROPERTIES IMPORTED_LOCATION ${XXHASH_LIBRARY}
                      INTERFACE_INCLUDE_DIRECTORIES ${XXHASH_INCLUDE_DIR})
# Only for what is built: the test suite needs GoogleTest, the benchmarks Google Benchmark.
if(SPILLWAY_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(SPILLWAY_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

add_library(spillway_warnings INTERFACE)
target_compile_options(spillway_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local
                       $<$<BOOL:${SPILLWAY_WERROR}>:-Werror>)
# GCC 12 reports -Wrestrict and -Wdangling-pointer inside libstdc++ and yaml-cpp
# headers at -O2/-O3 (GCC bugs 105329, 106199); they are not in our code.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(spillway_warnings INTERFACE -Wno-restrict -Wno-dangling-pointer)
endif()

# Our shared libraries bind calls to their own functions at link time (no PLT): nothing interposes
# their symbols, and the node families were built into the program, with direct calls, before they were
# libraries of their own (docs/performance.md, "The libraries, side by side").
add_library(spillway_linking INTERFACE)
target_link_options(spillway_linking INTERFACE "LINKER:-Bsymbolic-functions")

add_subdirectory(core)
add_subdirectory(nodes)
add_subdirectory(runner)

# The installed package: find_package(Spillway) gives plugins the engine and the families
# (docs/writing-plugins.md; tests/plugin_package builds the example plugin against it).
include(CMakePackageConfigHelpers)
install(EXPORT SpillwayTargets NAMESPACE spillway:: DESTINATION lib/cmake/Spillway)
configure_package_config_file(cmake/SpillwayConfig.cmake.in ${CMAKE_BINARY_DIR}/SpillwayConfig.cmake
                              INSTALL_DESTINATION lib/cmake/Spillway)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/SpillwayConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/SpillwayConfig.cmake ${CMAKE_BINARY_DIR}/SpillwayConfigVersion.cmake
        DESTINATION lib/cmake/Spillway)
if(SPILLWAY_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SPILLWAY_BUILD_BENCH)
  add_subdirectory(bench)
endif()
