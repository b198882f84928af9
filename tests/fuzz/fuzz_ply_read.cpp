// libFuzzer target for the ParticleReader's PLY parser (nodes/io/ply_read.hpp): any bytes as a
// .ply file, read by read_ply_vertices as the node reads it.
//
// Allowed outcomes: the vertices, or std::runtime_error saying what is wrong with the file.
// Anything else is a finding: another exception escaping, a sanitizer report, an allocation
// past libFuzzer's -malloc_limit_mb (the header's counts are promised to be checked against the
// file's size first), or vertices that break the shape the reader promises.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fuzz_file.hpp"
#include "spillway/io/ply_read.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = spillway::fuzz::input_file("input.ply");
  spillway::fuzz::write_bytes(path, data, size);
  try {
    const spillway::io::PlyVertices v = spillway::io::read_ply_vertices(path);
    if (v.columns.size() != v.properties.size()) spillway::fuzz::fail("fuzz_ply_read", "a column per property broken");
    for (const auto& c : v.columns)
      if (c.size() != v.count) spillway::fuzz::fail("fuzz_ply_read", "a column is not 'count' long");
    // Every vertex takes at least one byte of the file (when it has properties at all).
    if (!v.properties.empty() && v.count > size) spillway::fuzz::fail("fuzz_ply_read", "more vertices than bytes");
    for (const auto& p : v.properties)
      if (v.column(p.name) == nullptr) spillway::fuzz::fail("fuzz_ply_read", "a property without its column");
    (void)v.describe_properties();
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).empty()) spillway::fuzz::fail("fuzz_ply_read", "an error without a message");
  }
  return 0;
}
