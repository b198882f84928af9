// VTK XML PolyData writing for particle frames (layout in vtp.hpp).
#include "vtp.hpp"

#include <charconv>
#include <cstdint>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "binary_out.hpp"

namespace spillway::io {

namespace {

/// One DataArray of the appended block: its XML attributes and how to encode tuple i.
struct AppendedArray {
  std::string name;
  std::string type;  ///< VTK's name: Float32, Float64, UInt64, Int64
  int components = 1;
  std::size_t tuples = 0;
  std::size_t tuple_bytes = 0;
  std::function<void(std::vector<char>&, std::size_t)> encode;

  std::uint64_t bytes() const { return static_cast<std::uint64_t>(tuples) * tuple_bytes; }
};

std::string shortest(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, result.ptr);
}

/// The DataArray element of `a`, whose block starts `offset` bytes after the appended data's "_".
/// `field`: a FieldData array, which must say its length (no piece gives it).
std::string data_array(const AppendedArray& a, std::uint64_t offset, bool field) {
  std::string xml = std::string(field ? 6 : 8, ' ') + "<DataArray type=\"" + a.type + "\" Name=\"" + a.name + "\"";
  if (a.components != 1) xml += " NumberOfComponents=\"" + std::to_string(a.components) + "\"";
  if (field) xml += " NumberOfTuples=\"" + std::to_string(a.tuples) + "\"";
  return xml + " format=\"appended\" offset=\"" + std::to_string(offset) + "\"/>\n";
}

/// The arrays of a particle frame, in the order they are written: field data (TimeValue), point data,
/// points, verts. `double_xyz`: points as Float64.
std::vector<AppendedArray> particle_arrays(const Particles& p, bool double_xyz) {
  const std::size_t n = p.size();
  std::vector<AppendedArray> arrays;
  const double time = p.time();
  arrays.push_back({"TimeValue", "Float64", 1, 1, 8, [time](std::vector<char>& b, std::size_t) { put_le(b, time); }});
  arrays.push_back({"velocity", "Float32", 3, n, 12, [v = p.velocities()](std::vector<char>& b, std::size_t i) {
                      for (std::size_t k = 0; k < 3; ++k) put_le(b, v[3 * i + k]);
                    }});
  arrays.push_back(
      {"id", "UInt64", 1, n, 8, [ids = p.ids()](std::vector<char>& b, std::size_t i) { put_le(b, ids[i]); }});
  if (p.has_density())
    arrays.push_back(
        {"density", "Float32", 1, n, 4, [d = p.density()](std::vector<char>& b, std::size_t i) { put_le(b, d[i]); }});
  if (p.has_weight())
    arrays.push_back(
        {"weight", "Float32", 1, n, 4, [w = p.weight()](std::vector<char>& b, std::size_t i) { put_le(b, w[i]); }});
  arrays.push_back({"Points", double_xyz ? "Float64" : "Float32", 3, n, double_xyz ? 24u : 12u,
                    [&p, double_xyz](std::vector<char>& b, std::size_t i) {
                      for (double c : p.absolute_position(i)) {
                        if (double_xyz) {
                          put_le(b, c);
                        } else {
                          put_le(b, static_cast<float>(c));
                        }
                      }
                    }});
  arrays.push_back({"connectivity", "Int64", 1, n, 8,
                    [](std::vector<char>& b, std::size_t i) { put_le(b, static_cast<std::int64_t>(i)); }});
  arrays.push_back({"offsets", "Int64", 1, n, 8,
                    [](std::vector<char>& b, std::size_t i) { put_le(b, static_cast<std::int64_t>(i + 1)); }});
  return arrays;
}

/// Everything before the appended bytes: each array's element sits in its section, at its block's offset.
std::string particle_xml(const Particles& p, bool double_xyz, const std::vector<AppendedArray>& arrays) {
  const std::string n = std::to_string(p.size());
  const auto& o = p.origin();
  std::string xml =
      "<?xml version=\"1.0\"?>\n<!-- Spillway particles, time " + shortest(p.time()) + " s; origin " + shortest(o[0]) +
      " " + shortest(o[1]) + " " + shortest(o[2]) + " (points below are absolute: origin already added); points as " +
      (double_xyz ? "Float64: some |coordinate| exceeds 1e4 m" : "Float32: every |coordinate| is within 1e4 m") +
      " -->\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n"
      "  <PolyData>\n";
  std::uint64_t offset = 0;
  auto section = [&](const std::string& open, const std::string& close, std::size_t first, std::size_t last) {
    xml += open;
    for (std::size_t k = first; k < last; ++k) {
      xml += data_array(arrays[k], offset, k == 0);
      offset += 8 + arrays[k].bytes();  // the UInt64 byte count, then the values
    }
    xml += close;
  };
  const std::size_t points = arrays.size() - 3;  // Points, then connectivity and offsets
  section("    <FieldData>\n", "    </FieldData>\n", 0, 1);
  xml += "    <Piece NumberOfPoints=\"" + n + "\" NumberOfVerts=\"" + n +
         "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
  section("      <PointData Vectors=\"velocity\">\n", "      </PointData>\n", 1, points);
  section("      <Points>\n", "      </Points>\n", points, points + 1);
  section("      <Verts>\n", "      </Verts>\n", points + 1, arrays.size());
  return xml + "    </Piece>\n  </PolyData>\n  <AppendedData encoding=\"raw\">\n   _";
}

}  // namespace

void write_particles_vtp(const Particles& particles, const std::filesystem::path& file) {
  const bool double_xyz = any_coordinate_beyond(
      particles.size(), [&](std::size_t i) { return particles.absolute_position(i); }, kVtpFloatCoordinateLimit);
  const std::vector<AppendedArray> arrays = particle_arrays(particles, double_xyz);
  std::ofstream out = open_binary(file, particle_xml(particles, double_xyz, arrays));
  for (const AppendedArray& a : arrays) {
    std::vector<char> count;
    put_le(count, a.bytes());
    out.write(count.data(), static_cast<std::streamsize>(count.size()));
    write_chunked(out, a.tuples, a.tuple_bytes, a.encode);
  }
  const std::string end = "\n  </AppendedData>\n</VTKFile>\n";
  out.write(end.data(), static_cast<std::streamsize>(end.size()));
  finish_binary(out, file);
}

}  // namespace spillway::io
