# libFuzzer targets (clang only). tools/fuzz.sh configures a separate build with
#   -DSPILLWAY_FUZZ=ON -DSPILLWAY_FUZZ_ONLY=ON
#   CMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined ..."
# so that everything compiled here is instrumented for coverage and sanitizers.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SPILLWAY_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++, "
                      "or run tools/fuzz.sh")
endif()

# Only the engine sources that loading a graph needs (not the executor or the cache),
# so the fuzz build stays small and fast. A static library: the fuzzer holds the one
# registry, and the nodes below register into it.
set(core_dir ${PROJECT_SOURCE_DIR}/core)
add_library(spillway_fuzz_core STATIC
  ${core_dir}/src/graph.cpp ${core_dir}/src/graph_yaml.cpp ${core_dir}/src/graph_parse.cpp
  ${core_dir}/src/graph_wire.cpp ${core_dir}/src/graph_resolve.cpp
  ${core_dir}/src/param.cpp
  ${core_dir}/src/registry.cpp
  ${core_dir}/src/lazy_libraries.cpp
  ${core_dir}/src/library_index.cpp
  ${core_dir}/src/value.cpp
  ${core_dir}/src/particles.cpp
  ${core_dir}/src/mesh.cpp
  ${core_dir}/src/format.cpp
  ${core_dir}/src/hash.cpp
  ${core_dir}/src/h5.cpp
  ${core_dir}/src/progress.cpp   # cancellation::requested and exit_cleanup, which the nodes call
  ${core_dir}/src/version.cpp)   # spillway::version(), which the HDF5 writer stamps
# Source properties are per folder: the version as core/CMakeLists.txt gives it.
set_source_files_properties(${core_dir}/src/version.cpp PROPERTIES COMPILE_DEFINITIONS SPILLWAY_VERSION="${PROJECT_VERSION}")
target_include_directories(spillway_fuzz_core PUBLIC ${core_dir}/include
  PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(spillway_fuzz_core PRIVATE ${HDF5_C_DEFINITIONS} ${HDF5_DEFINITIONS})
target_link_libraries(spillway_fuzz_core PUBLIC Threads::Threads yaml-cpp ${HDF5_C_LIBRARIES} xxhash::xxhash
                      nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})

# The built-in nodes (the sources of every family library, whatever they are) and the
# engine's test nodes, compiled in so that their static registration runs in the fuzzer.
get_property(families GLOBAL PROPERTY SPILLWAY_FAMILIES)
set(node_files)
set(node_libs)
set(node_includes)
foreach(family IN LISTS families)
  get_target_property(sources ${family} SOURCES)
  get_target_property(dir ${family} SOURCE_DIR)
  foreach(src IN LISTS sources)
    if(IS_ABSOLUTE "${src}")
      list(APPEND node_files "${src}")
    else()
      list(APPEND node_files "${dir}/${src}")
    endif()
  endforeach()
  get_target_property(libs ${family} LINK_LIBRARIES)
  list(APPEND node_libs ${libs})
  list(APPEND node_includes $<TARGET_PROPERTY:${family},INTERFACE_INCLUDE_DIRECTORIES>)
endforeach()
list(REMOVE_DUPLICATES node_libs)
# Imported targets found in nodes/ (FFmpeg's, for Movie) are not visible here: found again.
if("PkgConfig::LIBAV" IN_LIST node_libs)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavutil)
endif()
list(REMOVE_ITEM node_libs spillway_core spillway::core spillway_warnings spillway_common)
list(APPEND node_includes $<TARGET_PROPERTY:spillway_common,INTERFACE_INCLUDE_DIRECTORIES>)

add_executable(fuzz_graph_loader
  fuzz_graph_loader.cpp
  ${node_files}
  ${PROJECT_SOURCE_DIR}/tests/plugin/test_nodes.cpp)
target_include_directories(fuzz_graph_loader PRIVATE ${node_includes})
target_link_libraries(fuzz_graph_loader PRIVATE spillway_fuzz_core ${node_libs})
target_compile_options(fuzz_graph_loader PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_graph_loader PRIVATE -fsanitize=fuzzer)
set_target_properties(fuzz_graph_loader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# ---- The file readers (tools/fuzz.sh runs each in turn). Each links only the sources its
# reader needs, so that a run's coverage is the reader's and the targets build quickly.
# A reader's bytes reach it through a temporary file, by the same call its node makes.
function(spillway_fuzz_reader name)
  cmake_parse_arguments(F "" "" "SOURCES;INCLUDES;LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp ${F_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${F_INCLUDES})
  target_link_libraries(${name} PRIVATE spillway_fuzz_core ${F_LIBS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endfunction()
set(nodes_dir ${PROJECT_SOURCE_DIR}/nodes)
# Each family's include root (spillway/FAMILY/x.hpp), as the families' own targets declare it.
set(family_roots $<TARGET_PROPERTY:spillway_io,INTERFACE_INCLUDE_DIRECTORIES>
                 $<TARGET_PROPERTY:spillway_sph,INTERFACE_INCLUDE_DIRECTORIES>
                 $<TARGET_PROPERTY:spillway_database,INTERFACE_INCLUDE_DIRECTORIES>)

spillway_fuzz_reader(fuzz_group_db SOURCES ${nodes_dir}/database/group_db.cpp INCLUDES ${family_roots}
                     ${HDF5_C_INCLUDE_DIRS} LIBS TBB::tbb)
spillway_fuzz_reader(fuzz_mesh_reader SOURCES ${nodes_dir}/sph/mesh_boundary.cpp ${nodes_dir}/sph/shapes.cpp
                     ${core_dir}/src/progress.cpp INCLUDES ${family_roots} LIBS TBB::tbb CGAL::CGAL Eigen3::Eigen)
spillway_fuzz_reader(fuzz_ply_read SOURCES ${nodes_dir}/io/ply_read.cpp INCLUDES ${family_roots})
spillway_fuzz_reader(fuzz_cache_manifest SOURCES ${core_dir}/src/cache.cpp ${core_dir}/src/cache_stamp.cpp
                     ${core_dir}/src/progress.cpp INCLUDES ${core_dir}/src)
spillway_fuzz_reader(fuzz_cache_stamp SOURCES ${core_dir}/src/cache_stamp.cpp INCLUDES ${core_dir}/src)
