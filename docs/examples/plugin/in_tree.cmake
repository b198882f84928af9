# In-tree build of the example plugin, included from tests/CMakeLists.txt after
# spillway_test(test_plugin_example ...), so the documented example is compiled and
# tested with the rest of the project.
#
# It lands in <build>/examples, not <build>/plugins, so that pointing
# SPILLWAY_PLUGIN_PATH at <build>/plugins does not pick it up.
add_library(spillway_example_plugin MODULE ${CMAKE_CURRENT_LIST_DIR}/hello_plugin.cpp
                                           ${CMAKE_CURRENT_LIST_DIR}/mesh_summary.cpp)
target_link_libraries(spillway_example_plugin PRIVATE spillway_core spillway_warnings)
set_target_properties(spillway_example_plugin PROPERTIES PREFIX "lib" OUTPUT_NAME hello_plugin
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/examples)

if(TARGET test_plugin_example)
  add_dependencies(test_plugin_example spillway_example_plugin)
  # The test reads SPILLWAY_EXAMPLE_PLUGIN from the environment first, then this definition.
  target_compile_definitions(test_plugin_example PRIVATE
    "SPILLWAY_EXAMPLE_PLUGIN=\"$<TARGET_FILE:spillway_example_plugin>\"")
endif()
