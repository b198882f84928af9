# tools/fuzz.sh configures with SPILLWAY_FUZZ_ONLY: the fuzz targets, none of the GoogleTest suite.
option(SPILLWAY_FUZZ_ONLY "Configure only the fuzz targets under tests/ (tools/fuzz.sh)" OFF)
if(SPILLWAY_FUZZ_ONLY)
  add_subdirectory(fuzz)
  return()
endif()

include(GoogleTest)

# The engine's test nodes live in a real plugin, so plugin loading is tested for real.
add_library(spillway_testnodes MODULE plugin/test_nodes.cpp plugin/test_gather_node.cpp)
target_link_libraries(spillway_testnodes PRIVATE spillway_core spillway_warnings)
set_target_properties(spillway_testnodes PROPERTIES PREFIX "lib"
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/plugins)

function(spillway_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE spillway_core spillway_families spillway_warnings TBB::tbb
                        GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_dependencies(${name} spillway spillway_testnodes)
  # Where the real program and plugin are; the environment variables of the same
  # names override these (tests/test_util.hpp).
  target_compile_definitions(${name} PRIVATE
    SPILLWAY_BIN_DEFAULT="$<TARGET_FILE:spillway>"
    SPILLWAY_TEST_PLUGIN_DEFAULT="$<TARGET_FILE:spillway_testnodes>"
    SPILLWAY_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

spillway_test(test_values test_values.cpp)
spillway_test(test_writer test_writer.cpp)
spillway_test(test_engine test_engine.cpp)
# Verification stamps: a cache entry read whole once per file (issue 16).
spillway_test(test_cache_stamp test_cache_stamp.cpp)
# Plans and runs of long frame ranges, per-frame values let go with their frame (issues 15, 16).
spillway_test(test_frame_plans test_frame_plans.cpp)
spillway_test(test_graph_errors test_graph_errors.cpp)
spillway_test(test_plugin_example test_plugin_example.cpp)
spillway_test(test_particles test_particles.cpp)
spillway_test(test_sph_kernels test_sph_kernels.cpp)
# The solver's per-pair loops: the AVX2 forms give the scalar forms' bits (issue 16).
spillway_test(test_sph_pair_loops test_sph_pair_loops.cpp)
spillway_test(test_neighbor_grid test_neighbor_grid.cpp)
spillway_test(test_ply test_ply.cpp)
spillway_test(test_sph_solver test_sph_solver.cpp)
spillway_test(test_sph_shapes test_sph_shapes.cpp)
spillway_test(test_sph_nodes test_sph_nodes.cpp)
# Water against a small ball (graphs/validation/ball_in_pipe.yaml): no particle inside it.
spillway_test(test_sph_obstacle test_sph_obstacle.cpp)
# Checkpoints: a run killed with SIGKILL resumes and writes byte-identical frames.
spillway_test(test_sph_resume test_sph_resume.cpp)
spillway_test(test_database test_database.cpp)
spillway_test(test_sequencing test_sequencing.cpp)
# A database read lazily (issue 16): the eager frames, hash and size; threads; a damaged group.
spillway_test(test_lazy_group_db test_lazy_group_db.cpp)
# Its rows read straight from the file (pread) against HDF5's own reads; chunked, compressed, truncated files.
spillway_test(test_direct_read test_direct_read.cpp)
target_include_directories(test_direct_read PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_direct_read PRIVATE ${HDF5_C_LIBRARIES})
spillway_test(test_surface test_surface.cpp)
target_link_libraries(test_surface PRIVATE OpenVDB::openvdb TBB::tbb)  # reads the .vdb files back
spillway_test(test_blend test_blend.cpp)
spillway_test(test_sph_validation test_sph_validation.cpp)
spillway_test(test_sph_physics test_sph_physics.cpp)
spillway_test(test_assignment test_assignment.cpp)
spillway_test(test_preview test_preview.cpp)
# What farms and generic readers get: the report's files, version, host, memory; self-describing HDF5
# (read by h5py, tests/read_h5_generic.py); the checksums are recomputed with libxxhash itself.
spillway_test(test_report_farm test_report_farm.cpp)
target_link_libraries(test_report_farm PRIVATE xxhash::xxhash)
if(SPILLWAY_HAVE_MPI)
  add_dependencies(test_report_farm spillway_mpi)  # a distributed run's merged file list
endif()
spillway_test(test_h5_described test_h5_described.cpp)
# Opens the Writer's files in ParaView (pvpython, tests/paraview_read.py); skipped where it is not installed.
spillway_test(test_paraview test_paraview.cpp)
spillway_test(test_replay test_replay.cpp)
spillway_test(test_axes test_axes.cpp)
spillway_test(test_viewers_axes test_viewers_axes.cpp)  # runs Blender where installed
spillway_test(test_particle_reader test_particle_reader.cpp)  # runs tests/write_foreign_frames.py
spillway_test(test_lost_output test_lost_output.cpp)  # non-UTF-8 paths, temporaries, cache modes, RUNPATH
# Gather nodes (tests/plugin/test_gather_node.cpp); the MPI refusal where the program was built with MPI.
spillway_test(test_gather test_gather.cpp)
if(SPILLWAY_HAVE_MPI)
  add_dependencies(test_gather spillway_mpi)
endif()
# The Movie node's films, read back by ffprobe (Debian package ffmpeg); skipped without it or without the node.
spillway_test(test_movie test_movie.cpp)
spillway_test(test_lazy_families test_lazy_families.cpp)
# Library indexes: a copy of the program and its lazy families, and two plugins that take built-in names.
foreach(shadow shadow_formats shadow_node)
  add_library(spillway_${shadow} MODULE plugin/${shadow}.cpp)
  target_link_libraries(spillway_${shadow} PRIVATE spillway_core spillway_warnings)
  set_target_properties(spillway_${shadow} PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/plugins-shadow)
endforeach()
spillway_test(test_library_index test_library_index.cpp)
add_dependencies(test_library_index spillway_shadow_formats spillway_shadow_node)
target_compile_definitions(test_library_index PRIVATE SHADOW_FORMATS_PLUGIN="$<TARGET_FILE:spillway_shadow_formats>"
                           SHADOW_NODE_PLUGIN="$<TARGET_FILE:spillway_shadow_node>")
# FileSeries' .series and .pvd indexes, opened by ParaView's pvpython where it is installed.
spillway_test(test_file_series test_file_series.cpp)
# A full disk (a real tmpfs where run as root, RLIMIT_FSIZE otherwise), headers that declare more than
# their files hold, interrupts mid-node. Writes its hostile HDF5 files with the C API.
# A second SIGINT/SIGTERM mid-write: exits at once (128 + the signal), no temporaries left.
spillway_test(test_interrupt test_interrupt.cpp)
spillway_test(test_hostile_inputs test_hostile_inputs.cpp)
target_include_directories(test_hostile_inputs PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_hostile_inputs PRIVATE ${HDF5_C_LIBRARIES})
# The hostile corpus (tests/graphs/bad, run) and generated hostile graphs: NUL bytes, invalid UTF-8,
# 200,000 levels of nesting, folders and FIFOs where files belong; exit, location, message, peak RSS.
spillway_test(test_hostile_messages test_hostile_messages.cpp)
if(SPILLWAY_HAVE_MPI)
  # Real MPI processes (mpirun -n 2|3 --oversubscribe); the program loads build/lib/libspillway_mpi.so.
  spillway_test(test_mpi test_mpi.cpp)
  add_dependencies(test_mpi spillway_mpi)
endif()
include(${PROJECT_SOURCE_DIR}/docs/examples/plugin/in_tree.cmake)

# The file-based seam measurement (tools/measure_seams.py) on synthetic frames with known seams:
# Debian's python3 with numpy, scipy, matplotlib and h5py (tools/setup.sh installs them).
add_test(NAME Tools.MeasureSeamsFindsKnownSeams COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/test_measure_seams.py)

# The example plugin built out of tree against the installed package (find_package(Spillway)).
add_test(NAME PluginPackage.BuildsOutOfTreeAgainstTheInstalledPackage
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plugin_package.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(PluginPackage.BuildsOutOfTreeAgainstTheInstalledPackage PROPERTIES TIMEOUT 600)

# The include rules of docs/architecture.md: no relative includes, no family reaching into another.
add_test(NAME Layout.IncludesKeepFamiliesApart COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/test_check_includes.py)

if(SPILLWAY_FUZZ)
  add_subdirectory(fuzz)
endif()
