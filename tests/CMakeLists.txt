include(GoogleTest)

# The engine's test nodes live in a real plugin, so plugin loading is tested for real.
add_library(spillway_testnodes MODULE plugin/test_nodes.cpp)
target_link_libraries(spillway_testnodes PRIVATE spillway_core spillway_warnings)
set_target_properties(spillway_testnodes PROPERTIES PREFIX "lib"
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/plugins)

set(SPILLWAY_TEST_ENV
  "SPILLWAY_BIN=$<TARGET_FILE:spillway>"
  "SPILLWAY_TEST_PLUGIN=$<TARGET_FILE:spillway_testnodes>"
  "SPILLWAY_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
  "SPILLWAY_SHARED_DIR=${PROJECT_SOURCE_DIR}/../shared")

function(spillway_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE spillway_core spillway_nodes spillway_warnings
                        GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_dependencies(${name} spillway spillway_testnodes)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "${SPILLWAY_TEST_ENV}")
endfunction()

spillway_test(test_values test_values.cpp)
spillway_test(test_writer test_writer.cpp)
