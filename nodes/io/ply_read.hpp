// Reading the vertex element of a PLY file written by another program (Houdini, Blender,
// SPlisHSPlasH, PySPH, this project's Writer): ASCII or binary of either byte order, the
// properties in any order and of any scalar type, every value as a double column.
//
// Nothing in the header is trusted: the declared vertex count is checked against the bytes the
// file holds before anything is allocated, so a corrupt or truncated file is an error naming
// the file, never a huge allocation or a read past the end. Elements other than `vertex` may
// come before it (scalar properties only, skipped) or after it (ignored).
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace spillway::io {

/// A scalar type of the PLY standard, as declared in the header.
struct PlyProperty {
  std::string name;
  std::string type;      ///< as written: "float", "float32", "uchar", ...
  std::size_t size = 0;  ///< bytes in a binary file: 1, 2, 4 or 8
};

/// The vertex element of a PLY file, one column per property (in header order).
struct PlyVertices {
  std::string format;  ///< "ascii", "binary_little_endian" or "binary_big_endian"
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
  std::vector<std::vector<double>> columns;  ///< columns[p][i]: property p of vertex i

  /// The column of property `name`; null when the file has none.
  const std::vector<double>* column(const std::string& name) const;
  /// "x float, y float, ..." for messages.
  std::string describe_properties() const;
};

/// Reads `file`'s vertex element. Throws std::runtime_error saying what is wrong with the file
/// (no PLY magic, a malformed header, list properties on vertices, a count the file's size cannot
/// hold, truncated or unparsable data); the caller adds which file and parameter.
PlyVertices read_ply_vertices(const std::filesystem::path& file);

}  // namespace spillway::io
