// PLY vertex reading (what is accepted is in ply_read.hpp).
#include "ply_read.hpp"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string_view>
#include <system_error>

namespace spillway::io {

namespace {

/// A header longer than this without end_header is not a PLY header (and would be a slow scan).
constexpr std::size_t kMaxHeaderBytes = 1 << 20;

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
  bool has_list = false;
};

struct Header {
  std::string format;
  std::vector<Element> elements;
  std::size_t data_start = 0;  ///< offset of the first byte after end_header's newline
};

[[noreturn]] void fail(const std::string& why) { throw std::runtime_error(why); }

/// Bytes of each scalar type, by both of the names the PLY standard allows.
std::size_t type_size(const std::string& type) {
  static const std::map<std::string, std::size_t> sizes = {
      {"char", 1},   {"int8", 1},    {"uchar", 1},  {"uint8", 1},   {"short", 2},   {"int16", 2},
      {"ushort", 2}, {"uint16", 2},  {"int", 4},    {"int32", 4},   {"uint", 4},    {"uint32", 4},
      {"float", 4},  {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  return it == sizes.end() ? 0 : it->second;
}

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

std::size_t parse_count(std::string_view text, std::size_t line) {
  std::uint64_t v = 0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), v);
  if (r.ec != std::errc() || r.ptr != text.data() + text.size())
    fail("header line " + std::to_string(line) + ": element count '" + std::string(text) + "' is not a number");
  return static_cast<std::size_t>(v);
}

/// One header line into `h`; returns true at end_header.
bool header_line(std::string_view text, std::size_t line, Header& h) {
  const auto w = words(text);
  const std::string at = "header line " + std::to_string(line) + ": ";
  if (w.empty() || w[0] == "comment" || w[0] == "obj_info") return false;
  if (w[0] == "end_header") return true;
  if (w[0] == "format") {
    if (w.size() < 2 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
      fail(at + "unknown format '" + std::string(text) + "' (ascii, binary_little_endian or binary_big_endian)");
    h.format = std::string(w[1]);
  } else if (w[0] == "element") {
    if (w.size() != 3) fail(at + "'element' needs a name and a count, got '" + std::string(text) + "'");
    h.elements.push_back(Element{std::string(w[1]), parse_count(w[2], line), {}, false});
  } else if (w[0] == "property") {
    if (h.elements.empty()) fail(at + "a property before any element");
    Element& e = h.elements.back();
    if (w.size() == 5 && w[1] == "list") {
      e.has_list = true;
      e.properties.push_back(PlyProperty{std::string(w[4]), "list", 0});
    } else if (w.size() == 3 && type_size(std::string(w[1])) != 0) {
      e.properties.push_back(PlyProperty{std::string(w[2]), std::string(w[1]), type_size(std::string(w[1]))});
    } else {
      fail(at + "cannot read property '" + std::string(text) + "' (a scalar type such as float, double, int or uchar)");
    }
  } else {
    fail(at + "unknown keyword '" + std::string(w[0]) + "'");
  }
  return false;
}

Header parse_header(const std::string& bytes) {
  if (bytes.compare(0, 4, "ply\n") != 0 && bytes.compare(0, 5, "ply\r\n") != 0)
    fail("not a PLY file: it does not start with the line 'ply'");
  Header h;
  std::size_t pos = bytes.find('\n') + 1, line = 1;
  while (true) {
    const std::size_t end = bytes.find('\n', pos);
    if (end == std::string::npos || end > kMaxHeaderBytes) fail("the header has no end_header line");
    std::string_view text(bytes.data() + pos, end - pos);
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    pos = end + 1;
    if (header_line(text, ++line, h)) break;
  }
  if (h.format.empty()) fail("the header has no format line");
  h.data_start = pos;
  return h;
}

template <class T>
double decode(const char* p, bool big_endian) {
  using Bits = std::conditional_t<sizeof(T) == 1, std::uint8_t,
                                  std::conditional_t<sizeof(T) == 2, std::uint16_t,
                                                     std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>>;
  unsigned char raw[sizeof(T)];
  std::memcpy(raw, p, sizeof(T));
  if ((std::endian::native == std::endian::big) != big_endian) std::reverse(raw, raw + sizeof(T));
  Bits bits = 0;
  std::memcpy(&bits, raw, sizeof(T));
  return static_cast<double>(std::bit_cast<T>(bits));
}

double decode(const PlyProperty& prop, const char* p, bool big_endian) {
  const std::string& t = prop.type;
  if (t == "float" || t == "float32") return decode<float>(p, big_endian);
  if (t == "double" || t == "float64") return decode<double>(p, big_endian);
  if (t == "char" || t == "int8") return decode<std::int8_t>(p, big_endian);
  if (t == "uchar" || t == "uint8") return decode<std::uint8_t>(p, big_endian);
  if (t == "short" || t == "int16") return decode<std::int16_t>(p, big_endian);
  if (t == "ushort" || t == "uint16") return decode<std::uint16_t>(p, big_endian);
  if (t == "int" || t == "int32") return decode<std::int32_t>(p, big_endian);
  return decode<std::uint32_t>(p, big_endian);
}

std::size_t record_size(const Element& e) {
  std::size_t total = 0;
  for (const auto& p : e.properties) total += p.size;
  return total;
}

/// Binary data: the elements before the vertices are skipped, then each vertex decoded in place.
void read_binary(const std::string& bytes, const Header& h, std::size_t vertex, PlyVertices& out) {
  const bool big = h.format == "binary_big_endian";
  std::size_t pos = h.data_start;
  for (std::size_t e = 0; e < vertex; ++e) {
    const std::size_t record = record_size(h.elements[e]);
    if (record != 0 && h.elements[e].count > (bytes.size() - pos) / record)
      fail("element '" + h.elements[e].name + "' declares more data than the file holds");
    pos += h.elements[e].count * record;
  }
  const std::size_t record = record_size(h.elements[vertex]);
  const std::size_t available = bytes.size() - pos;
  const bool last = vertex + 1 == h.elements.size();
  // Checked before allocating: a corrupt count must not become a huge allocation.
  if (record != 0 && (out.count > available / record || (last && out.count * record != available)))
    fail("the header declares " + std::to_string(out.count) + " vertices of " + std::to_string(record) +
         " bytes each, but " + std::to_string(available) + " bytes of vertex data follow the header" +
         (out.count > available / record ? " (truncated?)" : ""));
  for (auto& c : out.columns) c.resize(out.count);
  for (std::size_t i = 0; i < out.count; ++i) {
    const char* p = bytes.data() + pos + i * record;
    for (std::size_t k = 0; k < out.properties.size(); ++k) {
      out.columns[k][i] = decode(out.properties[k], p, big);
      p += out.properties[k].size;
    }
  }
}

/// A cursor over ASCII data: numbers separated by blanks, one element per line.
struct AsciiCursor {
  const std::string& bytes;
  std::size_t pos;
  std::size_t line;

  void skip_line() {
    const std::size_t end = bytes.find('\n', pos);
    pos = end == std::string::npos ? bytes.size() : end + 1;
    ++line;
  }
  bool next(double& v) {
    while (pos < bytes.size() && (bytes[pos] == ' ' || bytes[pos] == '\t' || bytes[pos] == '\r')) ++pos;
    if (pos >= bytes.size() || bytes[pos] == '\n') return false;
    const auto r = std::from_chars(bytes.data() + pos, bytes.data() + bytes.size(), v);
    if (r.ec == std::errc::result_out_of_range) fail("line " + std::to_string(line) + ": a number out of range");
    if (r.ec != std::errc()) {
      std::size_t end = pos;
      while (end < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[end]))) ++end;
      fail("line " + std::to_string(line) + ": '" + bytes.substr(pos, std::min<std::size_t>(end - pos, 40)) +
           "' is not a number");
    }
    pos = static_cast<std::size_t>(r.ptr - bytes.data());
    return true;
  }
};

void read_ascii(const std::string& bytes, const Header& h, std::size_t vertex, std::size_t header_lines,
                PlyVertices& out) {
  AsciiCursor cursor{bytes, h.data_start, header_lines + 1};
  for (std::size_t e = 0; e < vertex; ++e)
    for (std::size_t i = 0; i < h.elements[e].count && cursor.pos < bytes.size(); ++i) cursor.skip_line();
  const std::size_t n_props = out.properties.size();
  // Each value takes at least two bytes (a digit and a separator): a bound on the count before allocating.
  const std::size_t available = bytes.size() - cursor.pos;
  if (n_props != 0 && out.count > (available / 2 + 1) / n_props)
    fail("the header declares " + std::to_string(out.count) + " vertices of " + std::to_string(n_props) +
         " values, more than the " + std::to_string(available) + " bytes after the header can hold (truncated?)");
  for (auto& c : out.columns) c.resize(out.count);
  for (std::size_t i = 0; i < out.count; ++i) {
    for (std::size_t k = 0; k < n_props; ++k) {
      if (!cursor.next(out.columns[k][i]))
        fail(cursor.pos >= bytes.size() ? "the data ends at vertex " + std::to_string(i) + " of " +
                                              std::to_string(out.count) + " (truncated?)"
                                        : "line " + std::to_string(cursor.line) + " (vertex " + std::to_string(i) +
                                              ") has " + std::to_string(k) + " values, the header declares " +
                                              std::to_string(n_props));
    }
    double extra = 0.0;
    if (cursor.next(extra))
      fail("line " + std::to_string(cursor.line) + " (vertex " + std::to_string(i) + ") has more than the " +
           std::to_string(n_props) + " values the header declares");
    cursor.skip_line();
  }
}

std::string read_bytes(const std::filesystem::path& file) {
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(file, ec);
  if (ec) fail("cannot read it: " + ec.message());
  std::ifstream in(file, std::ios::binary);
  if (!in) fail(std::string("cannot open it: ") + std::strerror(errno));
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) fail("cannot read all of its " + std::to_string(size) + " bytes");
  return bytes;
}

}  // namespace

const std::vector<double>* PlyVertices::column(const std::string& name) const {
  for (std::size_t k = 0; k < properties.size(); ++k)
    if (properties[k].name == name) return &columns[k];
  return nullptr;
}

std::string PlyVertices::describe_properties() const {
  std::string out;
  for (const auto& p : properties) out += (out.empty() ? "" : ", ") + p.name + " " + p.type;
  return out.empty() ? "none" : out;
}

PlyVertices read_ply_vertices(const std::filesystem::path& file) {
  const std::string bytes = read_bytes(file);
  const Header h = parse_header(bytes);
  const auto vertex = std::find_if(h.elements.begin(), h.elements.end(), [](const Element& e) { return e.name == "vertex"; });
  if (vertex == h.elements.end()) fail("the header declares no 'vertex' element");
  if (vertex->has_list) fail("the vertex element has a list property; particles are scalar properties only");
  const auto index = static_cast<std::size_t>(vertex - h.elements.begin());
  for (std::size_t e = 0; e < index; ++e)
    if (h.elements[e].has_list && h.elements[e].count != 0)
      fail("element '" + h.elements[e].name + "' before the vertices has a list property; cannot skip it");
  PlyVertices out;
  out.format = h.format;
  out.count = vertex->count;
  out.properties = vertex->properties;
  out.columns.resize(out.properties.size());
  if (h.format == "ascii") {
    const auto header_lines = static_cast<std::size_t>(std::count(bytes.begin(), bytes.begin() + h.data_start, '\n'));
    read_ascii(bytes, h, index, header_lines, out);
  } else {
    read_binary(bytes, h, index, out);
  }
  return out;
}

}  // namespace spillway::io
