add_executable(spillway main.cpp commands.cpp sweep.cpp)
target_link_libraries(spillway PRIVATE spillway_core spillway_nodes spillway_warnings nlohmann_json::nlohmann_json)
set_target_properties(spillway PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin
  BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
install(TARGETS spillway spillway_core)
