add_executable(spillway main.cpp commands.cpp sweep.cpp distributed.cpp formats_cmd.cpp)
target_link_libraries(spillway PRIVATE spillway_core spillway_program_families spillway_warnings
                      nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
# The heavy families are loaded on demand (nodes/CMakeLists.txt), but built with the program.
get_property(lazy_files GLOBAL PROPERTY SPILLWAY_LAZY_FAMILY_FILES)
get_property(lazy_targets GLOBAL PROPERTY SPILLWAY_LAZY_FAMILY_TARGETS)
foreach(family ${lazy_targets})
  add_dependencies(spillway spillway_${family})
endforeach()
target_compile_definitions(spillway PRIVATE SPILLWAY_LAZY_FAMILIES="${lazy_files}")
# The version is written once, in the top-level project(), and compiled into core (spillway/version.hpp).
set_target_properties(spillway PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
install(TARGETS spillway RUNTIME DESTINATION bin)

# MPI is optional: the program never links it; under mpirun/srun it loads this module
# (runner/distributed.cpp), so a machine without MPI still runs graphs in one process.
# (find_package(MPI COMPONENTS C) is in the top-level CMakeLists.txt.)
if(MPI_C_FOUND)
  add_library(spillway_mpi MODULE mpi_comm.cpp)
  target_link_libraries(spillway_mpi PRIVATE MPI::MPI_C spillway_warnings)
  target_include_directories(spillway_mpi PRIVATE ${PROJECT_SOURCE_DIR}/core/include)
  set_target_properties(spillway_mpi PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
  target_compile_definitions(spillway PRIVATE SPILLWAY_MPI_MODULE_DEFAULT="$<TARGET_FILE:spillway_mpi>")
  add_dependencies(spillway spillway_mpi)
  install(TARGETS spillway_mpi LIBRARY DESTINATION lib)
  set(SPILLWAY_HAVE_MPI ON CACHE INTERNAL "")
else()
  message(STATUS "MPI not found: spillway builds without distributed runs (install libopenmpi-dev for them)")
  set(SPILLWAY_HAVE_MPI OFF CACHE INTERNAL "")
endif()
