#include "spillway/registry.hpp"

#include "spillway/lazy_libraries.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <set>
#include <stdexcept>

#include "library_index.hpp"

namespace spillway {

const ParamSpec* NodeSpec::find_param(const std::string& name) const {
  for (const auto& p : params)
    if (p.name == name) return &p;
  return nullptr;
}
const PortSpec* NodeSpec::find_input(const std::string& name) const {
  for (const auto& p : inputs)
    if (p.name == name) return &p;
  return nullptr;
}
const PortSpec* NodeSpec::find_output(const std::string& name) const {
  for (const auto& p : outputs)
    if (p.name == name) return &p;
  return nullptr;
}

Registry& Registry::instance() {
  static Registry registry;
  return registry;
}

namespace {
std::optional<std::string> spec_problem(const NodeSpec& spec) {
  if (spec.type.empty()) return "a node type has an empty name";
  std::set<std::string> seen;
  for (const auto& p : spec.inputs)
    if (!seen.insert("in:" + p.name).second) return "duplicate input port '" + p.name + "'";
  for (const auto& p : spec.outputs) {
    if (!seen.insert("out:" + p.name).second) return "duplicate output port '" + p.name + "'";
    if (p.type == kAnyType) return "output port '" + p.name + "' may not have type 'any'";
  }
  for (const auto& p : spec.params) {
    if (!seen.insert("param:" + p.name).second) return "duplicate parameter '" + p.name + "'";
    // An input file may default to "" (no file: the node then works from its
    // inputs); a graph that writes "" is still an error.
    const bool no_file_default = p.type == ParamType::InputFile && p.default_value &&
                                 std::holds_alternative<std::string>(*p.default_value) &&
                                 std::get<std::string>(*p.default_value).empty();
    if (p.default_value && !no_file_default)
      if (auto e = check_param(p, *p.default_value)) return "default of parameter '" + p.name + "': " + *e;
  }
  return std::nullopt;
}
}  // namespace

namespace {

/// A node type known from its library's index (spillway/lazy_libraries.hpp), the library not opened.
struct IndexedEntry {
  RegisteredNode node;
  std::filesystem::path library;
};

// Beside the one Registry, as the indexes are the program's (only it adds lazy libraries).
std::map<std::string, IndexedEntry>& indexed_nodes() {
  static std::map<std::string, IndexedEntry> nodes;
  return nodes;
}

const IndexedEntry* live_indexed(const std::string& type) {
  const auto it = indexed_nodes().find(type);
  return it == indexed_nodes().end() || detail::library_opened(it->second.library) ? nullptr : &it->second;
}

/// What only the library can answer, asked of it: opened when first asked (a parameter given a value
/// that a `choices_from` or `files_from` decides). The spec's `check` stays unset: it runs once a run
/// that needs the node has opened the library and the graph is loaded again.
NodeSpec indexed_spec(const detail::IndexedNode& node, const std::filesystem::path& library) {
  NodeSpec spec = node.spec;
  const std::string type = spec.type;
  const auto real_param = [library, type](const std::string& name) -> const ParamSpec* {
    detail::open_library(library);
    const RegisteredNode* real = Registry::instance().find(type);
    const ParamSpec* p = real ? real->spec.find_param(name) : nullptr;
    if (!p || live_indexed(type))
      throw std::runtime_error("the library " + library.string() + " does not register '" + type + "' as its index says");
    return p;
  };
  for (ParamSpec& p : spec.params) {
    const std::string name = p.name;
    if (node.choices_from.count(name)) p.choices_from = [real_param, name] { return enum_choices(*real_param(name)); };
    if (node.files_from.count(name))
      p.files_from = [real_param, name](const std::string& value, const Params& params) {
        return real_param(name)->files_from(value, params);
      };
  }
  return spec;
}

}  // namespace

namespace detail {

void add_indexed_node(const IndexedNode& node, const std::filesystem::path& library) {
  const std::string type = node.spec.type;
  // Constructing one opens the library: a run opens the libraries of the nodes it needs before it
  // constructs any (open_libraries_for), so this is a last resort, not the way.
  NodeFactory factory = [library, type](const Params& params) {
    open_library(library);
    const RegisteredNode* real = Registry::instance().find(type);
    if (!real || live_indexed(type))
      throw std::runtime_error("the library " + library.string() + " does not register '" + type + "' as its index says");
    return real->factory(params);
  };
  indexed_nodes().try_emplace(type, IndexedEntry{RegisteredNode{indexed_spec(node, library), factory, "built-in"}, library});
}

const std::filesystem::path* indexed_node_library(const std::string& type) {
  const IndexedEntry* entry = live_indexed(type);
  return entry ? &entry->library : nullptr;
}

}  // namespace detail

bool Registry::add_node_abi4(NodeSpec spec, NodeFactory factory) {
  if (auto problem = spec_problem(spec)) {
    problems_.push_back("node type '" + spec.type + "' (" + current_origin_ + "): " + *problem);
    return true;
  }
  auto it = nodes_.find(spec.type);
  // A built-in library's index reserves its names: a plugin's node of the same name is refused as if
  // the library were loaded, unless this registration is that library's own (it is in the process).
  const IndexedEntry* indexed = live_indexed(spec.type);
  if (it == nodes_.end() && indexed && !detail::library_in_process(indexed->library)) {
    problems_.push_back("node type '" + spec.type + "' is registered twice: by built-in and by " + current_origin_);
    return true;
  }
  if (it != nodes_.end()) {
    problems_.push_back("node type '" + spec.type + "' is registered twice: by " + it->second.origin + " and by " +
                        current_origin_);
    return true;
  }
  detail::note_node(spec);
  std::string name = spec.type;
  const bool built_in = indexed_nodes().count(name) != 0;  // a family loaded as a plugin's dependency
  nodes_.emplace(name, RegisteredNode{std::move(spec), std::move(factory), built_in ? "built-in" : current_origin_});
  return true;
}

// A name not registered may be an indexed one (answered from the index), or one of a library that
// has no index yet (all of those are loaded: spillway/lazy_libraries.hpp).
const RegisteredNode* Registry::find(const std::string& type) const {
  auto it = nodes_.find(type);
  if (it != nodes_.end()) return &it->second;
  if (const IndexedEntry* indexed = live_indexed(type)) return &indexed->node;
  if (load_lazy_libraries()) it = nodes_.find(type);
  return it == nodes_.end() ? nullptr : &it->second;
}

std::vector<std::string> Registry::names() const {
  load_lazy_libraries();
  std::vector<std::string> out;
  for (const auto& [name, node] : nodes_) out.push_back(name);
  return out;
}

void Registry::check() const {
  if (problems_.empty()) return;
  std::string msg = "invalid node registrations:";
  for (const auto& p : problems_) msg += "\n  " + p;
  throw std::runtime_error(msg);
}

void Registry::load_plugin(const std::filesystem::path& path) {
  std::error_code ec;
  auto canonical = std::filesystem::canonical(path, ec);
  if (ec) throw std::runtime_error("plugin '" + path.string() + "' not found");
  if (std::find(loaded_.begin(), loaded_.end(), canonical) != loaded_.end()) return;
  current_origin_ = "plugin " + canonical.string();
  // RTLD_NOW: an unresolved symbol fails here, with a message, not later mid-run.
  void* handle = dlopen(canonical.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    current_origin_ = "built-in";
    std::string why = dlerror();
    std::string hint = why.find("undefined symbol") != std::string::npos && why.find("spillway") != std::string::npos
                           ? " (it was built against another version of Spillway: rebuild it)"
                           : "";
    throw std::runtime_error("cannot load plugin '" + path.string() + "': " + why + hint);
  }
  current_origin_ = "built-in";
  using AbiFn = int (*)();
  auto abi = reinterpret_cast<AbiFn>(dlsym(handle, "spillway_plugin_abi_version"));
  if (!abi)
    throw std::runtime_error("'" + path.string() +
                             "' is not a Spillway plugin: it does not export spillway_plugin_abi_version "
                             "(add SPILLWAY_PLUGIN() to one of its source files)");
  if (abi() != kPluginAbiVersion)
    throw std::runtime_error("plugin '" + path.string() + "' was built for plugin ABI " + std::to_string(abi()) +
                             ", this spillway has ABI " + std::to_string(kPluginAbiVersion) + ": rebuild it");
  loaded_.push_back(canonical);
  check();
}

void Registry::load_plugin_path(const std::string& search_path) {
  std::size_t start = 0;
  while (start <= search_path.size()) {
    std::size_t end = search_path.find(':', start);
    if (end == std::string::npos) end = search_path.size();
    std::filesystem::path dir = search_path.substr(start, end - start);
    start = end + 1;
    if (dir.empty()) continue;
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) continue;
    std::vector<std::filesystem::path> libs;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec))
      if (entry.path().extension() == ".so") libs.push_back(entry.path());
    std::sort(libs.begin(), libs.end());  // a stable load order, whatever the filesystem's
    for (const auto& lib : libs) load_plugin(lib);
  }
}

}  // namespace spillway
