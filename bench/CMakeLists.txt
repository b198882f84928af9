# Benchmarks (Google Benchmark). See bench_engine.cpp and docs/performance.md.
#
# bench_engine measures the engine itself on test nodes: load, plan and run of
# generated 1,000-node graphs, and the disk cache's load/store throughput on a
# 100 MB value. Run it with bench/run_engine_bench.sh.

# The test nodes (test.Constant, test.Add, test.Scale, test.Noise...) are loaded
# from the real test plugin, as the runner would load any plugin. When the test
# suite is not configured (SPILLWAY_BUILD_TESTS=OFF) the same source is built
# here as a plugin of the benchmark's own, in a folder of its own: the tests load
# every plugin in <build>/plugins, and must not find a second copy there.
if(TARGET spillway_testnodes)
  set(SPILLWAY_BENCH_PLUGIN_TARGET spillway_testnodes)
else()
  add_library(spillway_bench_testnodes MODULE ${PROJECT_SOURCE_DIR}/tests/plugin/test_nodes.cpp)
  target_link_libraries(spillway_bench_testnodes PRIVATE spillway_core spillway_warnings)
  set_target_properties(spillway_bench_testnodes PROPERTIES PREFIX "lib"
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench-plugins)
  set(SPILLWAY_BENCH_PLUGIN_TARGET spillway_bench_testnodes)
endif()

add_executable(bench_engine bench_engine.cpp)
target_link_libraries(bench_engine PRIVATE spillway_core spillway_warnings benchmark::benchmark)
target_compile_definitions(bench_engine PRIVATE
  "SPILLWAY_BENCH_PLUGIN=\"$<TARGET_FILE:${SPILLWAY_BENCH_PLUGIN_TARGET}>\""
  "SPILLWAY_BENCH_WORK_DIR=\"${CMAKE_BINARY_DIR}/bench-work\"")
add_dependencies(bench_engine ${SPILLWAY_BENCH_PLUGIN_TARGET})
set_target_properties(bench_engine PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# bench_sph: the SPH neighbour search and solver steps per particle (docs/performance.md;
# bench/run_sph_bench.sh runs it and the river scene).
add_executable(bench_sph bench_sph.cpp)
target_link_libraries(bench_sph PRIVATE spillway_families spillway_core spillway_warnings benchmark::benchmark)
set_target_properties(bench_sph PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# bench_assignment: our exact linear-assignment solver on squared-distance costs
# (nodes/database/assignment.cpp, in the database library); bench/run_assignment_bench.sh
# runs it and SciPy's linear_sum_assignment on the same matrix files.
add_executable(bench_assignment bench_assignment.cpp)
target_link_libraries(bench_assignment PRIVATE spillway_database spillway_warnings benchmark::benchmark)
set_target_properties(bench_assignment PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# bench_database: endless-frame assembly (1,000 frames; frame 1,000,000 alone) and
# a 20-group similarity matrix, on a synthetic river-like database.
add_executable(bench_database bench_database.cpp)
target_link_libraries(bench_database PRIVATE spillway_families spillway_core spillway_warnings benchmark::benchmark)
set_target_properties(bench_database PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# bench_blend: blending two databases of one group of 566 particles each (the paper's
# Fig. 7 case; the paper took 664.6 s), 100-frame trajectories.
add_executable(bench_blend bench_blend.cpp)
target_link_libraries(bench_blend PRIVATE spillway_families spillway_core spillway_warnings benchmark::benchmark)
set_target_properties(bench_blend PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# bench_surface: MarchingCubes' splat + mesher against the frozen plain baseline
# (plain_surface.cpp: a TBB poly6 splat + volumeToMesh) or OpenVDB's ParticlesToLevelSet +
# volumeToMesh, on 20k/200k/1M-particle slabs, voxel = r (docs/performance.md, issue 16).
# Run: bench/run_surface_bench.sh
add_executable(bench_surface bench_surface.cpp plain_surface.cpp)
target_link_libraries(bench_surface PRIVATE spillway_families spillway_core spillway_warnings OpenVDB::openvdb TBB::tbb)
set_target_properties(bench_surface PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# surface_accuracy: the surface accuracy study (docs/validation.md, "Surface accuracy"): a
# sphere and a box of particles at rest meshed at 3 voxel sizes x 4 kernel radii against
# their analytic surface, with run times, as CSV. Run: tools/surface_study.sh
add_executable(surface_accuracy surface_accuracy.cpp)
target_link_libraries(surface_accuracy PRIVATE spillway_families spillway_core spillway_warnings TBB::tbb)
set_target_properties(surface_accuracy PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# make_synthetic_db: writes a synthetic GroupDB (G groups of N particles, seeded) to HDF5 for
# the distributed and large-database benchmarks (bench/run_mpi_bench.sh,
# bench/run_large_db_bench.sh; docs/distributed.md). Run: make_synthetic_db G N SEED OUT.h5 [FRAMES]
# It links only the database family (the GroupDB value type), not every family.
add_executable(make_synthetic_db make_synthetic_db.cpp)
target_link_libraries(make_synthetic_db PRIVATE spillway_database spillway_core spillway_warnings)
set_target_properties(make_synthetic_db PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
