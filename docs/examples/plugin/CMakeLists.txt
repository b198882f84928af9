# Builds the example plugin out of tree, against an installed Spillway (find_package(Spillway)):
#
#   cmake --install build --prefix $HOME/spillway          # once: the engine, the families, their headers
#   cmake -S docs/examples/plugin -B build-hello -DCMAKE_PREFIX_PATH=$HOME/spillway
#   cmake --build build-hello
#   $HOME/spillway/bin/spillway --plugin build-hello/libhello_plugin.so nodes example.Wave example.MeshSummary
#
# (tests/plugin_package.sh does exactly this in the test suite.)
cmake_minimum_required(VERSION 3.25)
project(hello_plugin LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Spillway 0.1 REQUIRED)

# MODULE: a library for dlopen, never linked into a program. Linking spillway::core gives the very
# libspillway_core.so the program uses, so the plugin's nodes, types and formats land in its registries.
# Mesh and Particles are core's; a plugin that consumes a family's type (a GroupDB, a Volume, an Image)
# links that family too, e.g. spillway::database.
add_library(hello_plugin MODULE hello_plugin.cpp mesh_summary.cpp)
target_link_libraries(hello_plugin PRIVATE spillway::core)
set_target_properties(hello_plugin PROPERTIES PREFIX "lib")
