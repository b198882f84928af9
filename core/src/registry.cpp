#include "spillway/registry.hpp"

#include "spillway/lazy_libraries.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <set>
#include <stdexcept>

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

bool Registry::add_node_abi4(NodeSpec spec, NodeFactory factory) {
  if (auto problem = spec_problem(spec)) {
    problems_.push_back("node type '" + spec.type + "' (" + current_origin_ + "): " + *problem);
    return true;
  }
  auto it = nodes_.find(spec.type);
  if (it != nodes_.end()) {
    problems_.push_back("node type '" + spec.type + "' is registered twice: by " + it->second.origin + " and by " +
                        current_origin_);
    return true;
  }
  std::string name = spec.type;
  nodes_.emplace(name, RegisteredNode{std::move(spec), std::move(factory), current_origin_});
  return true;
}

const RegisteredNode* Registry::find(const std::string& type) const {
  auto it = nodes_.find(type);
  if (it == nodes_.end() && load_lazy_libraries()) it = nodes_.find(type);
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
