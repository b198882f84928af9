# Builds hello_plugin.cpp out of tree, against a Spillway source tree and build tree:
#
#   cmake -S docs/examples/plugin -B build-hello \
#         -DSPILLWAY_SOURCE_DIR=$PWD -DSPILLWAY_BUILD_DIR=$PWD/build
#   cmake --build build-hello
#   build/bin/spillway --plugin build-hello/libhello_plugin.so nodes example.Wave
cmake_minimum_required(VERSION 3.25)
project(hello_plugin LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

set(SPILLWAY_SOURCE_DIR "" CACHE PATH "Spillway source tree (its core/include holds the headers)")
set(SPILLWAY_BUILD_DIR "" CACHE PATH "Spillway build tree (its lib/ holds libspillway_core.so)")
find_path(SPILLWAY_INCLUDE_DIR spillway/registry.hpp HINTS "${SPILLWAY_SOURCE_DIR}/core/include" REQUIRED)
find_library(SPILLWAY_CORE_LIBRARY spillway_core HINTS "${SPILLWAY_BUILD_DIR}/lib" REQUIRED)

# The engine library: link the very libspillway_core.so that the spillway program uses,
# so that the plugin's nodes land in the program's one registry.
add_library(spillway_core SHARED IMPORTED)
set_target_properties(spillway_core PROPERTIES
  IMPORTED_LOCATION "${SPILLWAY_CORE_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${SPILLWAY_INCLUDE_DIR}")

# MODULE: a library for dlopen, never linked into a program.
add_library(hello_plugin MODULE hello_plugin.cpp)
target_link_libraries(hello_plugin PRIVATE spillway_core)
set_target_properties(hello_plugin PROPERTIES PREFIX "lib")
