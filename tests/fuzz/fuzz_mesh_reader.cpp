// libFuzzer target for MeshBoundary's mesh reading: any bytes as an .obj, .ply or .off file,
// loaded by inspect_mesh (nodes/sph/mesh_boundary.hpp), the path MeshBoundary takes: the file
// checks, the header counts checked against the file's size, CGAL's reader, the face and vertex
// checks, and the soup repair and orientation.
//
// The extension follows the bytes, so that seeds are plain mesh files: "ply" first is a .ply,
// an "OFF" keyword in the first line an .off, anything else an .obj.
//
// Allowed outcomes: a MeshInfo, or std::invalid_argument "mesh '<path>': ..." (what the node
// reports). Anything else is a finding, an allocation past -malloc_limit_mb included.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fuzz_file.hpp"
#include "spillway/sph/mesh_boundary.hpp"

namespace {

std::string extension_of(std::string_view bytes) {
  if (bytes.substr(0, 3) == "ply") return ".ply";
  const std::string_view first_line = bytes.substr(0, bytes.find('\n'));
  if (first_line.find("OFF") != std::string_view::npos) return ".off";
  return ".obj";
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  spillway::sph::MeshBoundaryOptions options;
  options.path = spillway::fuzz::input_file("input" + extension_of(bytes)).string();
  spillway::fuzz::write_bytes(options.path, data, size);
  try {
    const spillway::sph::MeshInfo info = spillway::sph::inspect_mesh(options);
    if (info.faces == 0 || info.vertices < 3) spillway::fuzz::fail("fuzz_mesh_reader", "a mesh without faces was accepted");
    for (int a = 0; a < 3; ++a)
      if (!(info.bounds.lower[a] <= info.bounds.upper[a])) spillway::fuzz::fail("fuzz_mesh_reader", "empty bounds");
  } catch (const std::invalid_argument& e) {
    const std::string prefix = "mesh '" + options.path + "': ";
    if (std::string(e.what()).rfind(prefix, 0) != 0)
      spillway::fuzz::fail("fuzz_mesh_reader", std::string("an error that does not name the file: ") + e.what());
  }
  return 0;
}
