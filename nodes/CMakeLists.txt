# The node families, one shared library each, linking the engine (spillway_core) and only their own
# dependencies. A family's public headers are <spillway/FAMILY/x.hpp> (nodes/FAMILY/x.hpp): each family
# has an include root of its own in the build tree holding one link, spillway/FAMILY -> nodes/FAMILY, and
# declares it PUBLIC, so a target sees a family's headers exactly when it links the family. The build,
# not a convention, keeps the families apart (docs/architecture.md draws who may use whom):
#
#   core  <-  common (header-only: parameter builders, text helpers, output temporaries, files tables)
#   core  <-  io        the Writer, ParticleReader, Replay, FileSeries; csv, json, h5, ply, obj, vtp
#   core  <-  sph       Emitter, Boundary, MeshBoundary, SPHSolver, SurgeFront    (Eigen, TBB, CGAL)
#   core  <-  database  CaptureBox, GroupDB, Similarity, MarkovSequencer, FrameAssembly, Blend, SequenceQuality (TBB)
#   core  <-  surface   MarchingCubes; the volume type and .vdb                   (OpenVDB, TBB)
#   core  <-  preview   Preview, Movie; the image type and .png       (TBB, libpng; FFmpeg for Movie)
#
# Shared mesh and particle types are core's (spillway/mesh.hpp, spillway/particles.hpp), so surface and
# preview never include each other. Every family registers its value types, formats and nodes from static
# initialisers when its library is loaded.
set_property(GLOBAL PROPERTY SPILLWAY_FAMILIES "")

function(spillway_family_root name out)
  set(root ${CMAKE_BINARY_DIR}/include/${name})
  file(MAKE_DIRECTORY ${root}/spillway)
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/${name} ${root}/spillway/${name} SYMBOLIC)
  set(${out} ${root} PARENT_SCOPE)
endfunction()

# spillway_family(NAME SOURCES ... [PUBLIC libs...] [PRIVATE libs...])
function(spillway_family name)
  cmake_parse_arguments(F "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  spillway_family_root(${name} root)
  add_library(spillway_${name} SHARED ${F_SOURCES})
  add_library(spillway::${name} ALIAS spillway_${name})
  target_include_directories(spillway_${name} PUBLIC $<BUILD_INTERFACE:${root}> $<INSTALL_INTERFACE:include>)
  target_link_libraries(spillway_${name} PUBLIC spillway_core ${F_PUBLIC}
                        PRIVATE spillway_warnings spillway_linking spillway_common ${F_PRIVATE})
  set_target_properties(spillway_${name} PROPERTIES OUTPUT_NAME spillway_${name}
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib EXPORT_NAME ${name})
  install(TARGETS spillway_${name} EXPORT SpillwayTargets LIBRARY DESTINATION lib)
  install(DIRECTORY ${name}/ DESTINATION include/spillway/${name} FILES_MATCHING PATTERN "*.hpp")
  set_property(GLOBAL APPEND PROPERTY SPILLWAY_FAMILIES spillway_${name})
endfunction()

# Header-only helpers the families share (parameter builders, text formatting): <spillway/common/…>.
spillway_family_root(common common_root)
add_library(spillway_common INTERFACE)
add_library(spillway::common ALIAS spillway_common)
target_include_directories(spillway_common INTERFACE $<BUILD_INTERFACE:${common_root}> $<INSTALL_INTERFACE:include>)
target_link_libraries(spillway_common INTERFACE spillway_core)
set_target_properties(spillway_common PROPERTIES EXPORT_NAME common)
install(TARGETS spillway_common EXPORT SpillwayTargets)
install(DIRECTORY common/ DESTINATION include/spillway/common FILES_MATCHING PATTERN "*.hpp")

# OpenVDB is PRIVATE and only density_grid.cpp includes it (its headers are heavy); density_grid.hpp
# forward-declares the grid. Defined first: Ninja starts the steps that are ready in the order of its
# build file, and density_grid.cpp (OpenVDB's mesher) is the longest compile of the program, which
# otherwise started last and ran alone on one core at the end of a fresh build (the registration order
# is set below).
spillway_family(surface
  SOURCES surface/density_grid.cpp surface/marching_cubes_node.cpp surface/formats.cpp
  PRIVATE TBB::tbb OpenVDB::openvdb)
spillway_family(io
  SOURCES io/writer.cpp io/formats.cpp io/ply.cpp io/obj.cpp io/table_text.cpp io/replay_node.cpp io/axes.cpp
          io/vtp.cpp io/particle_reader_node.cpp io/ply_read.cpp io/file_series_node.cpp
  PRIVATE nlohmann_json::nlohmann_json)
# Eigen is PUBLIC: sph/kernels.hpp (header-only) uses it. CGAL only for MeshBoundary (mesh_boundary.cpp).
spillway_family(sph
  SOURCES sph/neighbor_grid.cpp sph/boundary.cpp sph/solver.cpp sph/pair_loops.cpp sph/scene.cpp sph/emitter_node.cpp
          sph/boundary_node.cpp sph/solver_node.cpp sph/solver_checkpoint.cpp sph/shapes.cpp sph/mesh_boundary.cpp sph/validation_node.cpp
          sph/scene_checks.cpp
  PUBLIC Eigen3::Eigen
  PRIVATE TBB::tbb CGAL::CGAL)
spillway_family(database
  SOURCES database/group_db.cpp database/capture.cpp database/capture_node.cpp database/group_db_node.cpp
          database/similarity.cpp database/similarity_node.cpp database/similarity_methods.cpp
          database/sequence.cpp database/sequencer_node.cpp database/assembly_node.cpp database/assembly.cpp
          database/quality_node.cpp database/seam_measures.cpp database/assignment.cpp
          database/blend.cpp database/blend_node.cpp
  PRIVATE TBB::tbb)
# The Movie node (an MP4 film of the preview) needs FFmpeg's libraries; without them the family is built
# without it and the program says so nowhere else, so say it here.
set(preview_sources preview/image.cpp preview/png.cpp preview/render.cpp preview/preview_node.cpp preview/formats.cpp)
set(preview_libs TBB::tbb PNG::PNG)
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(LIBAV QUIET IMPORTED_TARGET libavformat libavcodec libswscale libavutil)
endif()
if(LIBAV_FOUND)
  # The encoder is a module of its own that the family opens (dlopen) when a film is written: FFmpeg's
  # libraries bring ~110 shared libraries, which every start of the program would otherwise load.
  list(APPEND preview_sources preview/movie_loader.cpp preview/movie_node.cpp)
  list(APPEND preview_libs ${CMAKE_DL_LIBS})
  add_library(spillway_movie MODULE preview/movie.cpp)
  target_link_libraries(spillway_movie PRIVATE PkgConfig::LIBAV spillway_warnings)
  set_target_properties(spillway_movie PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
    CXX_VISIBILITY_PRESET hidden)
  install(TARGETS spillway_movie LIBRARY DESTINATION lib)
else()
  message(WARNING "FFmpeg's libraries (libavformat, libavcodec, libswscale, libavutil) were not found: the "
                  "Movie node (MP4 films) is left out. Install them (Debian: apt-get install libavcodec-dev "
                  "libavformat-dev libswscale-dev libavutil-dev) and configure again to have it.")
endif()
spillway_family(preview SOURCES ${preview_sources} PRIVATE ${preview_libs})
if(LIBAV_FOUND)
  add_dependencies(spillway_preview spillway_movie)  # built whenever the family is
endif()

# The order the families register in (io first), whatever the order they are defined in above.
set(registration_order spillway_io spillway_sph spillway_database spillway_surface spillway_preview)
get_property(defined GLOBAL PROPERTY SPILLWAY_FAMILIES)
list(SORT defined)
set(sorted_order ${registration_order})
list(SORT sorted_order)
if(NOT defined STREQUAL sorted_order)
  message(FATAL_ERROR "nodes/CMakeLists.txt: registration_order (${registration_order}) must name every family "
                      "defined (${defined})")
endif()
set_property(GLOBAL PROPERTY SPILLWAY_FAMILIES ${registration_order})

# Every family, for the program, the tests and the benchmarks. The program needs none of their symbols,
# only their static registrations, so it links them even where the linker drops unused libraries.
add_library(spillway_families INTERFACE)
add_library(spillway::families ALIAS spillway_families)
get_property(families GLOBAL PROPERTY SPILLWAY_FAMILIES)
# The loader runs the static initialisers of sibling libraries in the reverse of their order on the
# link line; reversed here, the families register in the order above (io first), which is the order
# `spillway formats` and the Writer's messages list the formats in.
set(link_order ${families})
list(REVERSE link_order)
target_link_libraries(spillway_families INTERFACE "-Wl,--push-state,--no-as-needed" ${link_order} "-Wl,--pop-state"
                      spillway_common)

# The program links only the light families; those that bring OpenVDB (whose relocations were most of a
# start's cost) it loads when a graph first needs one of their nodes, types or formats
# (spillway/lazy_libraries.hpp), from the lib/ folder beside its bin/. In the order above.
set(lazy_families surface preview)
set(eager_order)
set(lazy_files)
foreach(family ${families})
  if(family MATCHES "^spillway_(.*)$" AND CMAKE_MATCH_1 IN_LIST lazy_families)
    list(APPEND lazy_files "lib${family}.so")
  else()
    list(APPEND eager_order ${family})
  endif()
endforeach()
list(REVERSE eager_order)
add_library(spillway_program_families INTERFACE)
target_link_libraries(spillway_program_families INTERFACE "-Wl,--push-state,--no-as-needed" ${eager_order}
                      "-Wl,--pop-state" spillway_common)
list(JOIN lazy_files ":" lazy_files)
set_property(GLOBAL PROPERTY SPILLWAY_LAZY_FAMILY_FILES "${lazy_files}")
set_property(GLOBAL PROPERTY SPILLWAY_LAZY_FAMILY_TARGETS "${lazy_families}")
