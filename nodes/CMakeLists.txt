# Built-in node plugins, one folder per family. An OBJECT library so that every
# node's static registration is linked into the programs that use it.
add_library(spillway_nodes OBJECT
  io/writer.cpp
  io/ply.cpp
  sph/neighbor_grid.cpp
  sph/boundary.cpp sph/solver.cpp
  sph/scene.cpp sph/emitter_node.cpp sph/boundary_node.cpp sph/solver_node.cpp
  sph/shapes.cpp sph/mesh_boundary.cpp
  database/group_db.cpp database/capture.cpp database/capture_node.cpp database/group_db_node.cpp
  database/similarity.cpp database/similarity_node.cpp database/similarity_methods.cpp
  database/sequence.cpp database/sequencer_node.cpp database/assembly_node.cpp database/assembly.cpp
  database/quality_node.cpp database/seam_measures.cpp
  sph/validation_node.cpp
  database/assignment.cpp
  database/blend.cpp database/blend_node.cpp
  surface/mesh.cpp surface/mesh_io.cpp surface/density_grid.cpp surface/marching_cubes_node.cpp
  io/png.cpp preview/image.cpp preview/render.cpp preview/preview_node.cpp
)
# Eigen is PUBLIC: sph/kernels.hpp (header-only) uses it, and the tests include it.
target_link_libraries(spillway_nodes PUBLIC spillway_core Eigen3::Eigen
                      PRIVATE spillway_warnings nlohmann_json::nlohmann_json TBB::tbb CGAL::CGAL
                              OpenVDB::openvdb)
# libpng: only io/png.cpp includes png.h (the Writer's .png and the Preview node's images).
target_link_libraries(spillway_nodes PRIVATE PNG::PNG)
# OpenVDB is PRIVATE and only surface/density_grid.cpp and preview/render.cpp include it (its headers are heavy);
# the surface headers forward-declare the grid.
