# The engine. Knows nothing of water, OpenVDB or CGAL.
# Shared, so that the executable and every plugin see one registry.
add_library(spillway_core SHARED
  src/hash.cpp
  src/h5.cpp
  src/value.cpp
  src/particles.cpp
  src/mesh.cpp
  src/format.cpp
  src/param.cpp
  src/registry.cpp
  src/lazy_libraries.cpp src/library_index.cpp
  src/graph.cpp src/graph_yaml.cpp src/graph_parse.cpp src/graph_wire.cpp src/graph_resolve.cpp
  src/cache.cpp src/cache_stamp.cpp
  src/executor.cpp src/plan.cpp src/cache_io.cpp src/compute.cpp src/schedule.cpp src/frame_classes.cpp src/gather.cpp src/checkpoints.cpp
  src/report.cpp src/report_builder.cpp src/report_merge.cpp
  src/progress.cpp
  src/version.cpp
)
# The version is written once, in the top-level project(); only version.cpp sees the macro.
set_source_files_properties(src/version.cpp PROPERTIES COMPILE_DEFINITIONS SPILLWAY_VERSION="${PROJECT_VERSION}")
add_library(spillway::core ALIAS spillway_core)
target_include_directories(spillway_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:include>)
target_include_directories(spillway_core PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(spillway_core PRIVATE ${HDF5_C_DEFINITIONS} ${HDF5_DEFINITIONS})
target_link_libraries(spillway_core
  PUBLIC Threads::Threads
  PRIVATE spillway_warnings spillway_linking yaml-cpp TBB::tbb ${HDF5_C_LIBRARIES} xxhash::xxhash
          nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
set_target_properties(spillway_core PROPERTIES OUTPUT_NAME spillway_core
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib EXPORT_NAME core)
install(TARGETS spillway_core EXPORT SpillwayTargets LIBRARY DESTINATION lib)
install(DIRECTORY include/spillway DESTINATION include)
