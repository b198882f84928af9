// Boundary particles from triangle meshes (see mesh_boundary.hpp). The only file
// that includes CGAL: its headers are heavy, and this keeps them in one place.
#include "mesh_boundary.hpp"

#include "spillway/node.hpp"
#include "spillway/progress.hpp"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/OBJ.h>
#include <CGAL/IO/OFF.h>
#include <CGAL/IO/PLY.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/triangulate_faces.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include <algorithm>
#include <charconv>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace spillway::sph {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Side = CGAL::Side_of_triangle_mesh<Mesh, K>;
using Tree = Side::AABB_tree;
using Polygon = std::vector<std::size_t>;
namespace PMP = CGAL::Polygon_mesh_processing;

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string vec(const std::array<double, 3>& v) {
  return "(" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + ")";
}

std::string box_text(const Aabb& b) { return vec(b.lower) + " - " + vec(b.upper); }

/// Sampling a large mesh's shell takes minutes of distance queries in one call: checked
/// per block and point, so that an interrupt stops it there.
void stop_if_interrupted() {
  if (cancellation::requested()) throw Cancelled();
}

/// Errors about the mesh file: "mesh '<path>': <msg>".
[[noreturn]] void fail(const MeshBoundaryOptions& o, const std::string& msg) {
  throw std::invalid_argument("mesh '" + o.path + "': " + msg);
}

/// The polygon soup of a file, placed, with the checks that do not need connectivity.
struct Soup {
  std::vector<Point> points;
  std::vector<Polygon> polygons;
  Aabb bounds;
};

/// Edge statistics of a soup: border edges (one face) and non-manifold edges (> 2 faces).
struct EdgeReport {
  std::size_t border = 0, non_manifold = 0;
  std::pair<std::size_t, std::size_t> border_example{0, 0}, non_manifold_example{0, 0};
  std::size_t pinched_vertices = 0;  ///< vertices orient_polygon_soup had to duplicate
  bool closed() const { return border == 0 && non_manifold == 0 && pinched_vertices == 0; }
};

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void check_placement(const MeshBoundaryOptions& o) {
  if (!(o.scale > 0.0) || !std::isfinite(o.scale)) fail(o, "scale must be positive and finite (got " + num(o.scale) + ")");
  for (double t : o.translate) {
    if (!std::isfinite(t)) fail(o, "translate must be finite (got " + vec(o.translate) + ")");
  }
  if (o.domain) {
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(o.domain->lower[a]) || !std::isfinite(o.domain->upper[a]) ||
          !(o.domain->upper[a] > o.domain->lower[a])) {
        fail(o, "the domain must be finite with upper > lower on every axis (got " + box_text(*o.domain) + ")");
      }
    }
  }
}

/// Checks that the mesh file exists, has a known extension and is not empty; returns its extension (lower case).
std::string check_mesh_file(const MeshBoundaryOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (o.path.empty()) fail(o, "no mesh file given; set the path to an .obj, .ply or .off file");
  if (!fs::exists(o.path, ec)) fail(o, "file not found; check the path (relative paths are from the working directory)");
  if (!fs::is_regular_file(o.path, ec)) fail(o, "is not a regular file; give the path of an .obj, .ply or .off file");
  const std::string ext = lower_extension(o.path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    fail(o, "unknown extension '" + ext + "'; supported mesh formats are .obj, .ply (ASCII or binary) and .off");
  }
  std::ifstream in(o.path, std::ios::binary);
  if (!in) fail(o, "cannot be opened for reading; check its permissions");
  // Empty: nothing but blank lines and '#' comments.
  std::string line;
  bool any = false;
  while (!any && std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t\r\f\v");
    any = first != std::string::npos && line[first] != '#';
  }
  if (!any) fail(o, "has no faces: the file is empty (no vertices, no faces); export the mesh again");
  return ext;
}

// ---- Header counts checked against the file's size
//
// CGAL sizes its vectors by the counts a file declares before reading what follows:
// a 270-byte PLY whose one face lists 5e8 indices, or a 190-byte OFF declaring 1e8
// vertices, reserves gigabytes before the read fails. Every count is checked first
// against the bytes left to hold it. OBJ declares no counts.

/// The whole file: mesh files are small beside what CGAL builds from them.
std::string file_bytes(const MeshBoundaryOptions& o) {
  std::ifstream in(o.path, std::ios::binary);
  std::ostringstream all;
  all << in.rdbuf();
  return all.str();
}

[[noreturn]] void fail_count(const MeshBoundaryOptions& o, const std::string& what) {
  fail(o, what + "; the file is damaged or truncated (the 'file' of the MeshBoundary), export the mesh again");
}

struct PlyProperty {
  int size = 0;        ///< bytes of a scalar, or of a list's items
  int count_size = 0;  ///< bytes of a list's count; 0 for a scalar
};
struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

int ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

/// The elements of a PLY header; `body` is set to where the data starts. Refuses a header it cannot
/// follow as CGAL would read it: a line that is no PLY keyword, a format or property type no PLY has,
/// an element without a valid count, no end_header.
std::vector<PlyElement> ply_header(const MeshBoundaryOptions& o, const std::string& bytes, std::size_t& body,
                                   std::string& format) {
  std::vector<PlyElement> elements;
  std::size_t at = 0, line_number = 0;
  while (at < bytes.size()) {
    // A last line without a newline is still a line to CGAL's reader: checked too.
    const std::size_t end = std::min(bytes.find('\n', at), bytes.size());
    std::istringstream line(bytes.substr(at, end - at));
    at = end + 1;
    std::string word;
    line >> word;
    ++line_number;
    // Only the format's keywords: CGAL reads on past others (and past an unknown format, as ASCII) with
    // the layout unknown (a resize to 1.8e9 found by the mesh reader's fuzzer).
    if (!word.empty() && word != "ply" && word != "format" && word != "comment" && word != "obj_info" &&
        word != "element" && word != "property" && word != "end_header") {
      std::string shown = word.substr(0, 40);
      for (char& c : shown) c = std::isprint(static_cast<unsigned char>(c)) ? c : '?';
      fail_count(o, "line " + std::to_string(line_number) + " of the PLY header begins with '" + shown +
                        "', which is no PLY keyword");
    }
    if (word == "format") line >> format;
    if (word == "end_header") {
      if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian") {
        fail_count(o, "the PLY header's format is '" + format.substr(0, 40) +
                          "', not ascii, binary_little_endian or binary_big_endian");
      }
      body = std::min(at, bytes.size());  // past the end when end_header is the last line, without a newline
      return elements;
    }
    if (word == "element") {
      PlyElement e;
      std::string token;
      line >> e.name >> token;
      long long count = -1;
      const auto [last, error] = std::from_chars(token.data(), token.data() + token.size(), count);
      if (error != std::errc() || last != token.data() + token.size() || count < 0) {
        fail_count(o, "the PLY header gives element '" + e.name.substr(0, 40) + "' no valid count ('" +
                          token.substr(0, 40) + "')");
      }
      e.count = static_cast<std::uint64_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      // CGAL adds a property to its last element without looking: one before any element is
      // an out-of-bounds read there (found by tests/fuzz/fuzz_mesh_reader).
      if (elements.empty()) fail_count(o, "the PLY header has a property before any element");
      std::string type, count_type, item_type;
      line >> type;
      PlyProperty prop;
      if (type == "list") {
        line >> count_type >> item_type;
        prop.count_size = ply_type_size(count_type);
        prop.size = ply_type_size(item_type);
      } else {
        prop.size = ply_type_size(type);
      }
      // A type no PLY has: CGAL reads on past it with the item layout unknown, and read a list's count
      // unset (a resize to 1.8e9 found by the mesh reader's fuzzer), so it is refused.
      if (prop.size == 0 || (type == "list" && prop.count_size == 0)) {
        const std::string bad = prop.size == 0 && type != "list" ? type : prop.count_size == 0 ? count_type : item_type;
        fail_count(o, "a property of the PLY header's element '" + elements.back().name.substr(0, 40) + "' has type '" +
                          bad.substr(0, 40) + "', which is no PLY type (char, uchar, short, ushort, int, uint, float, "
                          "double or their sized names)");
      }
      elements.back().properties.push_back(prop);
    }
  }
  // No end_header: CGAL reads on to the end of the file and then item by item from nothing.
  fail_count(o, "the PLY header has no end_header line");
}

/// A binary list's count, of 1, 2 or 4 bytes in the file's byte order.
long long read_count(const std::string& bytes, std::size_t at, int size, bool big_endian) {
  std::uint32_t v = 0;
  for (int i = 0; i < size; ++i) {
    const auto byte = static_cast<unsigned char>(bytes[at + (big_endian ? i : size - 1 - i)]);
    v = (v << 8) | byte;
  }
  // Signed count types (char, short, int) with the top bit set are negative.
  const bool negative = size < 4 ? (v >> (8 * size - 1)) != 0 : (v >> 31) != 0;
  return negative ? -1 : static_cast<long long>(v);
}

/// Walks the items of a binary PLY: each count against the bytes left after it.
void check_ply_binary(const MeshBoundaryOptions& o, const std::string& bytes, std::size_t at,
                      const std::vector<PlyElement>& elements, bool big_endian) {
  for (const PlyElement& e : elements) {
    bool lists = false;
    std::uint64_t row = 0;
    for (const PlyProperty& p : e.properties) {
      lists = lists || p.count_size != 0;
      row += static_cast<std::uint64_t>(p.count_size != 0 ? p.count_size : p.size);
    }
    const std::uint64_t left = bytes.size() - at;
    if (row != 0 && e.count > left / row) {
      fail_count(o, "the PLY header declares " + std::to_string(e.count) + " " + e.name + " items of at least " +
                        std::to_string(row) + " bytes, but only " + std::to_string(left) + " bytes follow the header");
    }
    if (!lists) {  // (an element without properties: its count is checked with the others after)
      at += static_cast<std::size_t>(e.count * row);
      continue;
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const PlyProperty& p : e.properties) {
        const std::size_t step = static_cast<std::size_t>(p.count_size != 0 ? p.count_size : p.size);
        if (bytes.size() - at < step) fail_count(o, "the PLY data ends inside " + e.name + " " + std::to_string(i));
        if (p.count_size == 0) {
          at += step;
          continue;
        }
        const long long n = read_count(bytes, at, p.count_size, big_endian);
        at += step;
        if (n < 0 || static_cast<std::uint64_t>(n) > (bytes.size() - at) / static_cast<std::uint64_t>(p.size)) {
          fail_count(o, e.name + " " + std::to_string(i) + " of the PLY lists " + std::to_string(n) +
                            " items, more than the " + std::to_string(bytes.size() - at) + " bytes left can hold");
        }
        at += static_cast<std::size_t>(n) * static_cast<std::size_t>(p.size);
      }
    }
  }
}

/// Walks the items of an ASCII PLY, a number per scalar: each needs at least two bytes
/// (a digit and a separator), so no count may exceed half the bytes left.
void check_ply_ascii(const MeshBoundaryOptions& o, const std::string& bytes, std::size_t at,
                     const std::vector<PlyElement>& elements) {
  const auto next_token = [&](std::string_view& token) {
    at = bytes.find_first_not_of(" \t\r\n", at);
    if (at == std::string::npos) return false;
    const std::size_t end = std::min(bytes.find_first_of(" \t\r\n", at), bytes.size());
    token = std::string_view(bytes).substr(at, end - at);
    at = end;
    return true;
  };
  for (const PlyElement& e : elements) {
    const std::uint64_t left = bytes.size() - at;
    if (!e.properties.empty() && e.count > (left + 1) / (2 * e.properties.size())) {
      fail_count(o, "the PLY header declares " + std::to_string(e.count) + " " + e.name + " items, but only " +
                        std::to_string(left) + " bytes follow the header");
    }
    if (e.properties.empty()) continue;  // nothing to walk (its count is checked with the others after)
    std::string_view token;
    // Every token a number, as CGAL reads it: a word where it expects one left its list count unset
    // (a resize to 1.8e9 found by the mesh reader's fuzzer).
    const auto number = [&](std::uint64_t i) {
      double v = 0.0;
      const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), v);
      if (error != std::errc() || end != token.data() + token.size()) {
        fail_count(o, e.name + " " + std::to_string(i) + " of the PLY holds '" + std::string(token.substr(0, 40)) +
                          "' where a number belongs");
      }
    };
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const PlyProperty& p : e.properties) {
        if (!next_token(token)) fail_count(o, "the PLY data ends inside " + e.name + " " + std::to_string(i));
        if (p.count_size == 0) {
          number(i);
          continue;
        }
        long long n = -1;
        const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), n);
        if (error != std::errc() || end != token.data() + token.size()) n = -1;
        if (n < 0 || static_cast<std::uint64_t>(n) > (bytes.size() - at + 1) / 2) {
          fail_count(o, e.name + " " + std::to_string(i) + " of the PLY lists " + std::string(token) +
                            " items, more than the " + std::to_string(bytes.size() - at) + " bytes left can hold");
        }
        for (long long k = 0; k < n; ++k) {
          if (!next_token(token)) fail_count(o, "the PLY data ends inside " + e.name + " " + std::to_string(i));
          number(i);
        }
      }
    }
  }
}

void check_ply_counts(const MeshBoundaryOptions& o, const std::string& bytes) {
  std::size_t body = 0;
  std::string format;
  const std::vector<PlyElement> elements = ply_header(o, bytes, body, format);
  if (format == "ascii") {
    check_ply_ascii(o, bytes, body, elements);
  } else {
    check_ply_binary(o, bytes, body, elements, format == "binary_big_endian");
  }
  // Then every count against the bytes after the header, also an element without properties, which the
  // walks have nothing to bound by: CGAL reads it item by item all the same (a count of 5e10 kept it, and
  // the walk, reading for minutes; found by the mesh reader's fuzzer). No item takes less than a byte.
  const std::uint64_t left = bytes.size() - body;
  for (const PlyElement& e : elements) {
    if (e.count > left) {
      fail_count(o, "the PLY header declares " + std::to_string(e.count) + " items of element '" + e.name.substr(0, 40) +
                        "', but only " + std::to_string(left) + " bytes follow the header");
    }
  }
}

/// A face's vertex indices, before CGAL reads them: CGAL's OFF scanner converts an index through a
/// floating-point number, which is undefined behaviour for one past the integers (the file reader's
/// fuzzer found a 50-digit index). Each must be decimal digits naming one of the file's vertices.
void check_off_face_indices(const MeshBoundaryOptions& o, std::istringstream& face, long long n, long long f,
                            long long vertices) {
  std::string token;
  for (long long k = 0; k < n && face >> token; ++k) {
    std::uint64_t index = 0;
    const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), index);
    if (error != std::errc() || end != token.data() + token.size() || index >= static_cast<std::uint64_t>(vertices)) {
      fail_count(o, "face " + std::to_string(f) + " of the OFF refers to vertex '" + token.substr(0, 40) +
                  (token.size() > 40 ? "...'" : "'") + ", which is no vertex of the file: it has " +
                  std::to_string(vertices) + " vertices (indices from 0)");
    }
  }
}

/// Where an OFF header's counts begin, read as CGAL's header reader reads it (File_header_OFF): after
/// whitespace and '#' comment lines, a keyword (one character, then letters and digits; the character
/// that ends it is consumed too), then, after whitespace and comments, either a digit (the ASCII counts)
/// or a word that must be BINARY (its ending character consumed, then the line's rest unless that was
/// the newline), after which the counts follow as big-endian int32s. Sets `binary` and `dimensional`
/// (a keyword with an 'n' before OFF: a dimension before the counts). npos where CGAL finds no OFF
/// header (it then refuses the file itself).
std::size_t off_counts_start(const std::string& bytes, std::string& keyword, bool& binary, bool& dimensional) {
  std::size_t at = 0;
  const auto skip_space_and_comments = [&] {
    while (at < bytes.size()) {
      if (std::isspace(static_cast<unsigned char>(bytes[at]))) {
        ++at;
      } else if (bytes[at] == '#') {
        const std::size_t eol = bytes.find('\n', at);
        at = eol == std::string::npos ? bytes.size() : eol + 1;
      } else {
        break;
      }
    }
  };
  constexpr std::size_t kMaxWord = 41;  // CGAL's keyword buffer
  const auto word = [&]() -> std::pair<std::string, char> {
    std::string w(1, bytes[at++]);
    while (w.size() < kMaxWord && at < bytes.size()) {
      const char c = bytes[at++];  // the character that ends the word is consumed, as in.get() does
      if (!std::isalnum(static_cast<unsigned char>(c))) return {w, c};
      w += c;
    }
    return {w, '\0'};
  };
  skip_space_and_comments();
  if (at >= bytes.size()) return std::string::npos;
  keyword = word().first;
  if (keyword.size() < 3 || keyword.compare(keyword.size() - 3, 3, "OFF") != 0) return std::string::npos;
  dimensional = keyword.find('n') != std::string::npos;
  skip_space_and_comments();
  if (at >= bytes.size()) return std::string::npos;
  binary = !std::isdigit(static_cast<unsigned char>(bytes[at]));
  if (!binary) return at;
  const auto [second, ended_by] = word();
  if (second != "BINARY") return std::string::npos;
  if (ended_by != '\n') {
    const std::size_t eol = bytes.find('\n', at);
    at = eol == std::string::npos ? bytes.size() : eol + 1;
  }
  return at;
}

/// A binary OFF's counts (big-endian int32: vertices, faces, edges), before CGAL reads them: CGAL
/// doubles the edge count in an int, undefined behaviour past 2^30 (the file reader's fuzzer found
/// one). A vertex takes at least 12 bytes and a face 8; the edges are not stored, but no mesh has more
/// of them than its faces have corners, so neither may pass the bytes after the header.
void check_off_binary_counts(const MeshBoundaryOptions& o, const std::string& bytes, std::size_t at, bool dimensional) {
  const std::size_t words = dimensional ? 4 : 3;
  if (bytes.size() < at + 4 * words) fail_count(o, "the binary OFF header ends before its vertex, face and edge counts");
  std::int64_t c[4] = {0, 0, 0, 0};
  for (std::size_t k = 0; k < words; ++k) {
    const auto* b = reinterpret_cast<const unsigned char*>(bytes.data() + at + 4 * k);
    c[k] = static_cast<std::int32_t>((std::uint32_t{b[0]} << 24) | (std::uint32_t{b[1]} << 16) |
                                     (std::uint32_t{b[2]} << 8) | std::uint32_t{b[3]});
  }
  const std::int64_t* counts = dimensional ? c + 1 : c;
  const auto left = static_cast<std::int64_t>(bytes.size() - at - 4 * words);
  if (counts[0] < 0 || counts[1] < 0 || counts[2] < 0 || counts[0] > left / 12 || counts[1] > left / 8 ||
      counts[2] > left) {
    fail_count(o, "the binary OFF header declares " + std::to_string(counts[0]) + " vertices, " +
                      std::to_string(counts[1]) + " faces and " + std::to_string(counts[2]) + " edges, more than the " +
                      std::to_string(left) + " bytes after it can hold");
  }
}

/// OFF: "OFF" (or COFF, NOFF, ...), then "vertices faces edges", then a line per vertex
/// and per face ("n i1 ... in"). A vertex line holds at least 6 bytes ("0 0 0\n"), a
/// face line at least 2 per number. A binary OFF's counts are checked by check_off_binary_counts.
void check_off_counts(const MeshBoundaryOptions& o, const std::string& bytes) {
  bool binary = false, dimensional = false;
  std::string keyword;
  const std::size_t start = off_counts_start(bytes, keyword, binary, dimensional);
  if (start == std::string::npos) return;  // not an OFF header: CGAL says so
  // CGAL's readers of the variants' extra data (COFF colours, NOFF normals, STOFF textures, 4OFF, nOFF)
  // index past their arrays on damaged files (the mesh reader's fuzzer found one); a boundary needs none.
  if (keyword != "OFF") {
    fail(o, "is a '" + keyword.substr(0, 40) + "' file: only plain OFF meshes are read (vertex colours, normals, "
            "textures and other dimensions are not); export it as plain OFF, OBJ or PLY (the 'file' of the "
            "MeshBoundary)");
  }
  if (binary) return check_off_binary_counts(o, bytes, start, dimensional);
  // The counts from where CGAL reads them (whitespace-separated numbers right after the keyword: on
  // its line or the next, e.g. "OFF\xfa88888880 0 0", where a line-by-line reading saw other counts).
  std::istringstream in(bytes.substr(start));
  std::string line;
  std::vector<long long> counts;
  for (long long v = 0; counts.size() < 3 && in >> v;) counts.push_back(v);
  if (counts.size() < 2) return;
  const auto read = static_cast<std::size_t>(in.tellg());  // npos once the stream has failed: nothing left
  const std::uint64_t left = bytes.size() - std::min(bytes.size(), start + std::min(read, bytes.size()));
  if (counts[0] < 0 || counts[1] < 0 || static_cast<std::uint64_t>(counts[0]) > left / 6 ||
      static_cast<std::uint64_t>(counts[1]) > (left - static_cast<std::uint64_t>(counts[0]) * 6) / 8 ||
      (counts.size() > 2 && (counts[2] < 0 || static_cast<std::uint64_t>(counts[2]) > left))) {
    fail_count(o, "the OFF header declares " + std::to_string(counts[0]) + " vertices and " +
                      std::to_string(counts[1]) + " faces, more than the " + std::to_string(left) +
                      " bytes after it can hold");
  }
  // The records as CGAL's scanner takes them: each from the next character that is neither whitespace nor
  // in a '#' comment line to the end of its line (so the counts' line's rest is the first vertex), its
  // own '#' comment cut off; each face's count against its own line.
  const auto next_record = [&](std::string& record) {
    char c = 0;
    while (in >> c && c == '#') in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
    if (!in) return false;
    in.putback(c);
    std::getline(in, record);
    if (const std::size_t hash = record.find('#'); hash != std::string::npos) record.resize(hash);
    return true;
  };
  long long vertices = counts[0], faces = counts[1];
  for (long long f = -vertices; f < faces && next_record(line);) {
    if (f++ < 0) continue;
    // The count as CGAL will read it: through a double, so "1e30" must not pass as 1.
    std::istringstream face(line);
    std::string count;
    face >> count;
    long long n = 0;
    const auto [end, error] = std::from_chars(count.data(), count.data() + count.size(), n);
    if (error != std::errc() || end != count.data() + count.size()) {
      fail_count(o, "face " + std::to_string(f - 1) + " of the OFF begins with '" + count.substr(0, 40) +
                        "', not a whole number of vertices");
    }
    if (n < 0 || static_cast<std::uint64_t>(n) > (line.size() + 1) / 2) {
      fail_count(o, "face " + std::to_string(f - 1) + " of the OFF lists " + std::to_string(n) +
                        " vertices on a line of " + std::to_string(line.size()) + " bytes");
    }
    check_off_face_indices(o, face, n, f - 1, vertices);
  }
}

/// Reads the points and polygons of an .obj, .ply or .off file; a file without faces is an error.
void read_soup(const MeshBoundaryOptions& o, const std::string& ext, Soup& s) {
  bool ok = false;
  const std::string format = ext == ".obj" ? "OBJ" : ext == ".ply" ? "PLY" : "OFF";
  if (ext != ".obj") {
    const std::string bytes = file_bytes(o);
    if (ext == ".ply") check_ply_counts(o, bytes);
    if (ext == ".off") check_off_counts(o, bytes);
  }
  try {
    if (ext == ".obj") {
      ok = CGAL::IO::read_OBJ(o.path, s.points, s.polygons);
    } else if (ext == ".ply") {
      ok = CGAL::IO::read_PLY(o.path, s.points, s.polygons);
    } else {
      ok = CGAL::IO::read_OFF(o.path, s.points, s.polygons);
    }
  } catch (const std::exception& e) {
    fail(o, "could not be parsed as " + format + " (" + e.what() + "); check that the file is a valid " + format +
                " mesh");
  }
  if (!ok || s.polygons.empty()) {
    if (!s.points.empty() && s.polygons.empty()) {
      fail(o, "has no faces (" + std::to_string(s.points.size()) +
                  " vertices, 0 faces); boundary sampling needs a closed surface mesh, not a point cloud");
    }
    if (ok) fail(o, "has no faces (0 vertices, 0 faces); export the mesh again");
    fail(o, "could not be parsed as " + format + "; check that the file is a valid " + format + " mesh" +
                (format == "PLY" ? " (a 'vertex' element with x, y, z and a 'face' element with vertex_indices)" : ""));
  }
}

/// Every face has at least 3 vertices, all of them in the file.
void check_faces(const MeshBoundaryOptions& o, const Soup& s) {
  for (std::size_t f = 0; f < s.polygons.size(); ++f) {
    const Polygon& poly = s.polygons[f];
    if (poly.size() < 3) {
      fail(o, "face " + std::to_string(f) + " has " + std::to_string(poly.size()) +
                  " vertices; every face needs at least 3");
    }
    for (std::size_t v : poly) {
      if (v >= s.points.size()) {
        fail(o, "face " + std::to_string(f) + " refers to vertex " + std::to_string(v) + " but the file has only " +
                    std::to_string(s.points.size()) + " vertices (indices from 0)");
      }
    }
  }
}

/// Scales and translates the vertices, checks them, and sets the soup's bounds (checked against the domain).
void place_vertices(const MeshBoundaryOptions& o, Soup& s) {
  for (int a = 0; a < 3; ++a) {
    s.bounds.lower[a] = std::numeric_limits<double>::infinity();
    s.bounds.upper[a] = -std::numeric_limits<double>::infinity();
  }
  for (std::size_t i = 0; i < s.points.size(); ++i) {
    const Point& p = s.points[i];
    const std::array<double, 3> q{p.x() * o.scale + o.translate[0], p.y() * o.scale + o.translate[1],
                                  p.z() * o.scale + o.translate[2]};
    if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2])) {
      fail(o, "vertex " + std::to_string(i) + " is not finite after scale and translate (got " + vec(q) +
                  " from " + vec({p.x(), p.y(), p.z()}) + "); fix the file or use a smaller scale");
    }
    s.points[i] = Point(q[0], q[1], q[2]);
    for (int a = 0; a < 3; ++a) {
      s.bounds.lower[a] = std::min(s.bounds.lower[a], q[a]);
      s.bounds.upper[a] = std::max(s.bounds.upper[a], q[a]);
    }
  }
  if (o.domain) {
    const Aabb& d = *o.domain;
    for (int a = 0; a < 3; ++a) {
      if (s.bounds.upper[a] < d.lower[a] || s.bounds.lower[a] > d.upper[a]) {
        fail(o, "lies far outside the domain: the mesh's bounding box is " + box_text(s.bounds) + ", the domain is " +
                    box_text(d) + "; check scale (" + num(o.scale) + "; 0.001 for a mesh in millimetres) and translate " +
                    vec(o.translate));
      }
    }
  }
}

Soup load_soup(const MeshBoundaryOptions& o) {
  check_placement(o);
  const std::string ext = check_mesh_file(o);
  Soup s;
  read_soup(o, ext, s);
  check_faces(o, s);
  place_vertices(o, s);
  // Merge duplicate vertices (files that repeat a vertex per face), drop degenerate
  // and duplicate faces.
  PMP::repair_polygon_soup(s.points, s.polygons);
  if (s.polygons.empty()) fail(o, "has no faces left after removing degenerate (zero-area) faces");
  return s;
}

/// Counts border and non-manifold edges, and pinched vertices (where separate sheets touch).
EdgeReport check_edges(Soup& s) {
  EdgeReport r;
  std::map<std::pair<std::size_t, std::size_t>, std::size_t> edges;
  for (const Polygon& poly : s.polygons) {
    for (std::size_t i = 0; i < poly.size(); ++i) {
      std::size_t a = poly[i], b = poly[(i + 1) % poly.size()];
      if (a > b) std::swap(a, b);
      ++edges[{a, b}];
    }
  }
  for (const auto& [e, n] : edges) {
    if (n == 1) {
      if (r.border++ == 0) r.border_example = e;
    } else if (n > 2) {
      if (r.non_manifold++ == 0) r.non_manifold_example = e;
    }
  }
  if (r.border == 0 && r.non_manifold == 0) {
    const std::size_t before = s.points.size();
    // Orients the faces consistently; returns false where it had to duplicate vertices.
    const bool oriented = PMP::orient_polygon_soup(s.points, s.polygons);
    r.pinched_vertices = s.points.size() - before;
    if (!oriented && r.pinched_vertices == 0) r.pinched_vertices = 1;
  }
  return r;
}

std::string edge_text(const std::pair<std::size_t, std::size_t>& e, const Soup& s) {
  const Point& a = s.points[e.first];
  const Point& b = s.points[e.second];
  return "vertices " + std::to_string(e.first) + " " + vec({a.x(), a.y(), a.z()}) + " and " +
         std::to_string(e.second) + " " + vec({b.x(), b.y(), b.z()});
}

void require_closed(const MeshBoundaryOptions& o, const EdgeReport& r, const Soup& s) {
  const char* why = "inside and outside must be defined to sample a boundary shell";
  if (r.border > 0) {
    fail(o, "is not closed: " + std::to_string(r.border) + " border edge" + (r.border == 1 ? "" : "s") +
                " (edges of only one face), e.g. between " + edge_text(r.border_example, s) + "; " + why +
                ", so close the holes (e.g. the missing face of a box) and export again");
  }
  if (r.non_manifold > 0) {
    fail(o, "is not 2-manifold: " + std::to_string(r.non_manifold) + " non-manifold edge" +
                (r.non_manifold == 1 ? "" : "s") + " (shared by more than two faces), e.g. between " +
                edge_text(r.non_manifold_example, s) + "; " + why + ", so separate the parts that share edges");
  }
  if (r.pinched_vertices > 0) {
    fail(o, "is not 2-manifold: " + std::to_string(r.pinched_vertices) +
                (r.pinched_vertices == 1 ? " vertex" : " vertices") +
                " where separate sheets of the surface touch, or the faces cannot be oriented consistently; " +
                why + ", so separate the parts that share vertices");
  }
}

/// The soup of a mesh file that must be closed and 2-manifold (else an error naming an edge or vertex).
Soup load_closed_soup(const MeshBoundaryOptions& o) {
  Soup s = load_soup(o);
  const EdgeReport edges = check_edges(s);
  require_closed(o, edges, s);
  return s;
}

/// The closed soup as a triangulated surface mesh.
Mesh closed_mesh(const MeshBoundaryOptions& o, Soup& s) {
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(s.points, s.polygons, mesh);
  PMP::triangulate_faces(mesh);
  if (!CGAL::is_closed(mesh)) fail(o, "is not closed after conversion to a surface mesh; repair it and export again");
  return mesh;
}

/// The side of the surface that is solid: inside an obstacle, outside a container.
CGAL::Bounded_side solid_side(const MeshBoundaryOptions& o) {
  return o.role == MeshRole::obstacle ? CGAL::ON_BOUNDED_SIDE : CGAL::ON_UNBOUNDED_SIDE;
}

}  // namespace

MeshInfo inspect_mesh(const MeshBoundaryOptions& options) {
  Soup s = load_soup(options);
  MeshInfo info;
  info.vertices = s.points.size();
  info.faces = s.polygons.size();
  info.bounds = s.bounds;
  info.closed = check_edges(s).closed();
  return info;
}

std::vector<double> sample_mesh_boundary(const MeshBoundaryOptions& options) {
  const MeshBoundaryOptions& o = options;
  const char* what = o.role == MeshRole::obstacle ? "mesh obstacle" : "mesh container";
  try {
    detail::check_lattice(o.lattice, what);
  } catch (const std::invalid_argument& e) {
    fail(o, e.what());
  }
  Soup s = load_closed_soup(o);

  const LatticeSpec& lattice = o.lattice;
  const double d = lattice.spacing;
  const double band = lattice.layers * d;

  // Estimate before sampling: the band holds about area * band / d^3 points.
  double area = 0.0;
  for (const Polygon& poly : s.polygons) {
    const Point& p0 = s.points[poly[0]];
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      area += 0.5 * std::sqrt(CGAL::cross_product(s.points[poly[i]] - p0, s.points[poly[i + 1]] - p0).squared_length());
    }
  }
  const double estimate = area * lattice.layers / (d * d);
  if (estimate > 2.0 * static_cast<double>(lattice.max_particles)) {
    fail(o, "more than max_particles = " + std::to_string(lattice.max_particles) + ": about " + num(estimate) +
                " boundary particles (surface area " + num(area) + " m^2 x " + std::to_string(lattice.layers) +
                " layers / spacing^2); increase the spacing, use fewer layers or raise max_particles");
  }

  const Mesh mesh = closed_mesh(o, s);
  Tree tree(faces(mesh).first, faces(mesh).second, mesh);
  tree.build();
  tree.accelerate_distance_queries();
  const Side side(tree);
  const CGAL::Bounded_side solid = solid_side(o);
  const double tol = 1e-9 * d;

  const Aabb bounds{{s.bounds.lower[0] - band, s.bounds.lower[1] - band, s.bounds.lower[2] - band},
                    {s.bounds.upper[0] + band, s.bounds.upper[1] + band, s.bounds.upper[2] + band}};
  try {
    const detail::LatticeBox box = detail::lattice_box(bounds, lattice, what);
    return detail::sample_lattice_filtered(
        box, lattice,
        [&](const std::array<double, 3>& p) {
          stop_if_interrupted();
          const Point q(p[0], p[1], p[2]);
          const double d2 = CGAL::to_double(tree.squared_distance(q));
          if (!(d2 > 0.0) || std::sqrt(d2) > band) return false;
          return side(q) == solid;
        },
        [&](const std::array<double, 3>& c, double half_diagonal) {
          stop_if_interrupted();
          const Point q(c[0], c[1], c[2]);
          const double dist = std::sqrt(CGAL::to_double(tree.squared_distance(q)));
          if (dist - half_diagonal > band + tol) return false;  // the block is farther than the band from the surface
          if (dist > half_diagonal + tol) return side(q) == solid;  // the block is on one side: keep it if solid
          return true;
        },
        what);
  } catch (const std::invalid_argument& e) {
    fail(o, e.what());
  }
}

std::vector<std::uint8_t> mesh_solid_contains(const MeshBoundaryOptions& options, std::span<const double> points) {
  const MeshBoundaryOptions& o = options;
  if (points.size() % 3 != 0) fail(o, "points must be N*3 coordinates");
  Soup s = load_closed_soup(o);
  const Mesh mesh = closed_mesh(o, s);
  Tree tree(faces(mesh).first, faces(mesh).second, mesh);
  tree.build();
  const Side side(tree);
  const CGAL::Bounded_side solid = solid_side(o);
  std::vector<std::uint8_t> out(points.size() / 3, 0);
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (i % 4096 == 0) stop_if_interrupted();
    const Point q(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    out[i] = side(q) == solid ? 1 : 0;
  }
  return out;
}

}  // namespace spillway::sph
