// Library indexes (library_index.hpp): what a lazy library registers, written to a file that the next
// start reads instead of opening the library, and trusted only while it matches the library.
#include "library_index.hpp"

#include <dlfcn.h>
#include <elf.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <span>
#include <sstream>
#include <string_view>
#include <system_error>

#include "spillway/hash.hpp"
#include "spillway/registry.hpp"
#include "spillway/version.hpp"

namespace spillway::detail {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

/// Bump when what an index holds, or how, changes: an index of another format is ignored.
constexpr int kIndexFormat = 1;

// Doubles as their bit patterns: exact, and an infinite bound survives (JSON has no infinity).
std::string bits(double d) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(std::bit_cast<std::uint64_t>(d)));
  return text;
}
double unbits(const json& j) { return std::bit_cast<double>(static_cast<std::uint64_t>(std::stoull(j.get<std::string>(), nullptr, 16))); }

/// The GNU build id of an ELF file (hex), read from its note segments; empty when it has none.
std::string elf_build_id(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  Elf64_Ehdr eh{};
  if (!in.read(reinterpret_cast<char*>(&eh), sizeof eh) || std::string_view(reinterpret_cast<char*>(eh.e_ident), 4) != ELFMAG ||
      eh.e_ident[EI_CLASS] != ELFCLASS64 || eh.e_phentsize != sizeof(Elf64_Phdr))
    return "";
  for (unsigned i = 0; i < eh.e_phnum; ++i) {
    Elf64_Phdr ph{};
    in.seekg(static_cast<std::streamoff>(eh.e_phoff + i * sizeof ph));
    if (!in.read(reinterpret_cast<char*>(&ph), sizeof ph)) return "";
    if (ph.p_type != PT_NOTE || ph.p_filesz > (1u << 16)) continue;
    std::string notes(ph.p_filesz, '\0');
    in.seekg(static_cast<std::streamoff>(ph.p_offset));
    if (!in.read(notes.data(), static_cast<std::streamsize>(notes.size()))) return "";
    for (std::size_t at = 0; at + sizeof(Elf64_Nhdr) <= notes.size();) {
      Elf64_Nhdr nh{};
      std::memcpy(&nh, notes.data() + at, sizeof nh);
      const std::size_t name = at + sizeof nh, desc = name + ((nh.n_namesz + 3) & ~3u);
      if (desc + nh.n_descsz > notes.size()) break;
      if (nh.n_type == NT_GNU_BUILD_ID && nh.n_namesz == 4 && notes.compare(name, 4, std::string("GNU\0", 4)) == 0) {
        std::string hex;
        for (std::size_t k = 0; k < nh.n_descsz; ++k) {
          char two[3];
          std::snprintf(two, sizeof two, "%02x", static_cast<unsigned char>(notes[desc + k]));
          hex += two;
        }
        return hex;
      }
      at = desc + ((nh.n_descsz + 3) & ~3u);
    }
  }
  return "";
}

/// What an index is checked against: the file's size and modification time (cheap, and a rebuild
/// changes them) and its build id (what it is; the content's hash where it has none).
json identity(const fs::path& file) {
  struct stat st {};
  if (::stat(file.c_str(), &st) != 0) return nullptr;
  std::string id = elf_build_id(file);
  if (id.empty()) id = "xxh3:" + file_checksum64(file);
  return {{"size", static_cast<std::uint64_t>(st.st_size)},
          {"mtime_ns", static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec},
          {"build_id", id}};
}

/// The core library's build id: an index describes specs made against this core.
const std::string& core_build_id() {
  static const std::string id = [] {
    Dl_info info{};
    if (dladdr(reinterpret_cast<void*>(&read_library_index), &info) == 0 || info.dli_fname == nullptr) return std::string();
    return elf_build_id(info.dli_fname);
  }();
  return id;
}

json value_json(const ParamValue& v) {
  json j = {{"kind", v.index()}};
  if (const auto* b = std::get_if<bool>(&v)) j["v"] = *b;
  if (const auto* i = std::get_if<std::int64_t>(&v)) j["v"] = *i;
  if (const auto* d = std::get_if<double>(&v)) j["v"] = bits(*d);
  if (const auto* s = std::get_if<std::string>(&v)) j["v"] = *s;
  if (const auto* ds = std::get_if<std::vector<double>>(&v)) {
    j["v"] = json::array();
    for (double d : *ds) j["v"].push_back(bits(d));
  }
  if (const auto* is = std::get_if<std::vector<std::int64_t>>(&v)) j["v"] = *is;
  return j;
}

ParamValue value_of(const json& j) {
  switch (j.at("kind").get<int>()) {
    case 0: return j.at("v").get<bool>();
    case 1: return j.at("v").get<std::int64_t>();
    case 2: return unbits(j.at("v"));
    case 3: return j.at("v").get<std::string>();
    case 4: {
      std::vector<double> ds;
      for (const json& d : j.at("v")) ds.push_back(unbits(d));
      return ds;
    }
    case 5: return j.at("v").get<std::vector<std::int64_t>>();
  }
  throw std::runtime_error("unknown parameter value kind");
}

json ports_json(const std::vector<PortSpec>& ports) {
  json a = json::array();
  for (const PortSpec& p : ports) a.push_back({{"name", p.name}, {"type", p.type}, {"doc", p.doc}, {"optional", p.optional}});
  return a;
}

std::vector<PortSpec> ports_of(const json& a) {
  std::vector<PortSpec> ports;
  for (const json& p : a)
    ports.push_back(PortSpec{p.at("name").get<std::string>(), p.at("type").get<std::string>(),
                             p.at("doc").get<std::string>(), p.at("optional").get<bool>()});
  return ports;
}

json param_json(const ParamSpec& p) {
  return {{"name", p.name},
          {"type", static_cast<int>(p.type)},
          {"default", p.default_value ? value_json(*p.default_value) : json(nullptr)},
          {"min", p.min ? json(bits(*p.min)) : json(nullptr)},
          {"max", p.max ? json(bits(*p.max)) : json(nullptr)},
          {"choices", p.choices},
          {"size", p.size},
          {"units", p.units},
          {"doc", p.doc},
          {"invalidates", p.invalidates},
          {"choices_from", static_cast<bool>(p.choices_from)},
          {"files_from", static_cast<bool>(p.files_from)}};
}

ParamSpec param_of(const json& j, IndexedNode& node) {
  ParamSpec p;
  p.name = j.at("name").get<std::string>();
  p.type = static_cast<ParamType>(j.at("type").get<int>());
  if (!j.at("default").is_null()) p.default_value = value_of(j.at("default"));
  if (!j.at("min").is_null()) p.min = unbits(j.at("min"));
  if (!j.at("max").is_null()) p.max = unbits(j.at("max"));
  p.choices = j.at("choices").get<std::vector<std::string>>();
  p.size = j.at("size").get<std::size_t>();
  p.units = j.at("units").get<std::string>();
  p.doc = j.at("doc").get<std::string>();
  p.invalidates = j.at("invalidates").get<bool>();
  if (j.at("choices_from").get<bool>()) node.choices_from.insert(p.name);
  if (j.at("files_from").get<bool>()) node.files_from.insert(p.name);
  return p;
}

json node_json(const IndexedNode& n) {
  const NodeSpec& s = n.spec;
  json params = json::array();
  for (const ParamSpec& p : s.params) params.push_back(param_json(p));
  return {{"type", s.type},          {"version", s.version},         {"doc", s.doc},
          {"category", s.category},  {"inputs", ports_json(s.inputs)}, {"outputs", ports_json(s.outputs)},
          {"params", params},        {"frames", static_cast<int>(s.frames)}, {"disk_cache", s.disk_cache},
          {"writes_files", s.writes_files}, {"collective", s.collective}, {"check", n.has_check}};
}

IndexedNode node_of(const json& j) {
  IndexedNode n;
  NodeSpec& s = n.spec;
  s.type = j.at("type").get<std::string>();
  s.version = j.at("version").get<std::string>();
  s.doc = j.at("doc").get<std::string>();
  s.category = j.at("category").get<std::string>();
  s.inputs = ports_of(j.at("inputs"));
  s.outputs = ports_of(j.at("outputs"));
  for (const json& p : j.at("params")) s.params.push_back(param_of(p, n));
  s.frames = static_cast<FrameMode>(j.at("frames").get<int>());
  s.disk_cache = j.at("disk_cache").get<bool>();
  s.writes_files = j.at("writes_files").get<bool>();
  s.collective = j.at("collective").get<bool>();
  n.has_check = j.at("check").get<bool>();
  return n;
}

json contents_json(const LibraryContents& c) {
  json nodes = json::array(), types = json::array(), formats = json::array();
  for (const IndexedNode& n : c.nodes) nodes.push_back(node_json(n));
  for (const IndexedType& t : c.types) types.push_back({{"name", t.name}, {"doc", t.doc}});
  for (const FileFormat& f : c.formats)
    formats.push_back({{"name", f.name}, {"extensions", f.extensions}, {"types", f.types}, {"holds", f.holds}, {"doc", f.doc}});
  return {{"nodes", nodes}, {"types", types}, {"formats", formats}};
}

LibraryContents contents_of(const json& j) {
  LibraryContents c;
  for (const json& n : j.at("nodes")) c.nodes.push_back(node_of(n));
  for (const json& t : j.at("types")) c.types.push_back({t.at("name").get<std::string>(), t.at("doc").get<std::string>()});
  for (const json& f : j.at("formats")) {
    FileFormat format;
    format.name = f.at("name").get<std::string>();
    format.extensions = f.at("extensions").get<std::vector<std::string>>();
    format.types = f.at("types").get<std::vector<std::string>>();
    format.holds = f.at("holds").get<std::string>();
    format.doc = f.at("doc").get<std::string>();
    c.formats.push_back(std::move(format));
  }
  return c;
}

fs::path beside(const fs::path& library) { return fs::path(library.string() + ".index"); }

/// The header an index must carry to describe `library` as it is now, with this program.
json expected_header(const fs::path& library) {
  return {{"format", kIndexFormat}, {"spillway", version()}, {"abi", kPluginAbiVersion},
          {"core", core_build_id()}, {"library", identity(library)}};
}

std::optional<LibraryContents> read_one(const fs::path& index, const json& header) {
  std::error_code ec;
  const auto size = fs::file_size(index, ec);
  if (ec || size > (16u << 20)) return std::nullopt;
  std::ifstream in(index, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  const json j = json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("contents") || !j.contains("checksum")) return std::nullopt;
  for (const auto& [key, value] : header.items())
    if (!j.contains(key) || j.at(key) != value) return std::nullopt;  // stale: another library, core or program
  // A damaged or edited index: its own checksum no longer matches what it holds.
  const std::string body = j.at("contents").dump();
  if (j.at("checksum") != checksum64(std::as_bytes(std::span(body.data(), body.size())))) return std::nullopt;
  return contents_of(j.at("contents"));
}

bool write_one(const fs::path& index, const std::string& text) {
  std::error_code ec;
  const fs::path tmp = index.string() + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return false;
    out << text;
    out.close();
    if (!out) {
      fs::remove(tmp, ec);
      return false;
    }
  }
  fs::rename(tmp, index, ec);  // atomic: a reader sees the old index or the new, never half of one
  if (ec) fs::remove(tmp, ec);
  return !ec;
}

}  // namespace

fs::path user_cache_index(const fs::path& library) {
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  fs::path base;
  if (xdg && fs::path(xdg).is_absolute()) base = xdg;
  else if (home && *home) base = fs::path(home) / ".cache";
  else return {};
  std::error_code ec;
  const std::string where = fs::weakly_canonical(library, ec).string();
  return base / "spillway" / "library-index" /
         (library.filename().string() + "-" + checksum64(std::as_bytes(std::span(where.data(), where.size()))) + ".index");
}

std::optional<LibraryContents> read_library_index(const fs::path& library) {
  try {
    const json header = expected_header(library);
    if (header.at("library").is_null() || core_build_id().empty()) return std::nullopt;
    if (auto c = read_one(beside(library), header)) return c;
    if (const fs::path cached = user_cache_index(library); !cached.empty()) return read_one(cached, header);
  } catch (const std::exception&) {
    // Unreadable, or fields of the wrong kinds: as good as no index.
  }
  return std::nullopt;
}

bool write_library_index(const fs::path& library, const LibraryContents& contents) {
  std::string text;
  try {
    json j = expected_header(library);
    if (j.at("library").is_null() || core_build_id().empty()) return false;
    j["contents"] = contents_json(contents);
    const std::string body = j.at("contents").dump();
    j["checksum"] = checksum64(std::as_bytes(std::span(body.data(), body.size())));
    text = j.dump(1) + "\n";
  } catch (const std::exception&) {
    return false;  // e.g. a doc string that is no UTF-8: no index, the library is opened each time
  }
  if (::access(library.parent_path().c_str(), W_OK) == 0 && write_one(beside(library), text)) return true;
  const fs::path cached = user_cache_index(library);
  std::error_code ec;
  if (cached.empty() || (fs::create_directories(cached.parent_path(), ec), ec)) return false;
  return write_one(cached, text);
}

}  // namespace spillway::detail
