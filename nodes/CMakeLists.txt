# Built-in node plugins, one folder per family. An OBJECT library so that every
# node's static registration is linked into the programs that use it.
add_library(spillway_nodes OBJECT
  io/writer.cpp
)
target_link_libraries(spillway_nodes PUBLIC spillway_core PRIVATE spillway_warnings nlohmann_json::nlohmann_json)
