#include "spillway/lazy_libraries.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>

#include "library_index.hpp"
#include "spillway/graph.hpp"
#include "spillway/registry.hpp"

namespace spillway {

namespace {

namespace fs = std::filesystem;

struct Pending {
  // Held while loading, so that a second thread that misses waits for the libraries instead of missing;
  // recursive, since a library's static initialisers may look a name up while it is being loaded.
  std::recursive_mutex mutex;
  std::vector<fs::path> all;   ///< in the order added
  std::vector<fs::path> left;  ///< not yet loaded
  std::set<fs::path> opened;   ///< opened by this process (or being opened)
  std::set<fs::path> indexed;  ///< their names registered from a usable index
  detail::LibraryContents* recording = nullptr;  ///< the library being opened without an index
};

Pending& pending() {
  static Pending p;
  return p;
}

/// Opens `file` (the lock held). A library without a usable index is recorded while its static
/// initialisers register, and the record written as its index once the registrations check out.
void open_one(Pending& p, const fs::path& file) {
  p.left.erase(std::remove(p.left.begin(), p.left.end(), file), p.left.end());
  if (p.opened.count(file)) return;
  // Already in the process as a plugin's dependency: its initialisers ran then, unrecorded.
  const bool record = !p.indexed.count(file) && !detail::library_in_process(file);
  detail::LibraryContents contents;
  detail::LibraryContents* const outer = p.recording;  // a library opened from another's initialiser
  p.recording = record ? &contents : nullptr;
  p.opened.insert(file);
  // RTLD_NOW: an unresolved symbol fails here, with a message. Never closed: the registries keep
  // pointers into the library.
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  p.recording = outer;
  if (!handle) {
    p.opened.erase(file);
    const char* why = dlerror();
    throw std::runtime_error("cannot load the node family library " + file.string() + " (" +
                             (why ? why : "unknown reason") + "): rebuild or reinstall spillway");
  }
  Registry::instance().check();
  if (record) detail::write_library_index(file, contents);  // where it cannot be written: opened each time
}

/// The lower-case extension of a parameter's text, with its dot ("" when none).
std::string extension_of(const std::string& text) {
  std::string e = fs::path(text).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

/// The unopened libraries whose indexed names node `n` uses (added to `wanted`, once each).
void libraries_of(const NodeIR& n, std::vector<fs::path>& wanted) {
  const auto want = [&](const fs::path* library) {
    if (library && std::find(wanted.begin(), wanted.end(), *library) == wanted.end()) wanted.push_back(*library);
  };
  want(detail::indexed_node_library(n.type));
  for (const auto* ports : {&n.spec->inputs, &n.spec->outputs})
    for (const PortSpec& port : *ports) want(detail::indexed_type_library(port.type));
  // A format is named by a parameter's value or its extension (the Writer's `format` and `path`).
  for (const auto& [name, entry] : n.params)
    if (const auto* text = std::get_if<std::string>(&entry.value)) {
      want(detail::indexed_format_library(*text));
      if (const std::string e = extension_of(*text); !e.empty()) want(detail::indexed_format_library(e));
    }
}

}  // namespace

namespace detail {

void note_node(const NodeSpec& spec) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  if (!p.recording) return;
  IndexedNode node{spec, static_cast<bool>(spec.check), {}, {}};
  node.spec.check = nullptr;
  for (ParamSpec& param : node.spec.params) {
    if (param.choices_from) node.choices_from.insert(param.name);
    if (param.files_from) node.files_from.insert(param.name);
    param.choices_from = nullptr;
    param.files_from = nullptr;
  }
  p.recording->nodes.push_back(std::move(node));
}

void note_type(const std::string& name, const std::string& doc) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  if (p.recording) p.recording->types.push_back({name, doc});
}

void note_format(const FileFormat& format) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  if (!p.recording) return;
  FileFormat f;
  f.name = format.name;
  f.extensions = format.extensions;
  f.types = format.types;
  f.holds = format.holds;
  f.doc = format.doc;
  p.recording->formats.push_back(std::move(f));
}

bool library_opened(const fs::path& library) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  return p.opened.count(library) != 0;
}

bool library_in_process(const fs::path& library) {
  if (library_opened(library)) return true;
  void* handle = dlopen(library.c_str(), RTLD_NOLOAD | RTLD_LAZY);  // finds it by name or by file
  if (handle) dlclose(handle);
  return handle != nullptr;
}

void open_library(const fs::path& library) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  open_one(p, library);
}

}  // namespace detail

void add_lazy_library(const fs::path& file) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  if (std::find(p.all.begin(), p.all.end(), file) != p.all.end()) return;
  p.all.push_back(file);
  p.left.push_back(file);
  const std::optional<detail::LibraryContents> index = detail::read_library_index(file);
  if (!index) return;  // none, stale or damaged: the library is opened on a miss, as if it had none
  p.indexed.insert(file);
  for (const detail::IndexedNode& node : index->nodes) detail::add_indexed_node(node, file);
  for (const detail::IndexedType& type : index->types) detail::add_indexed_type(type, file);
  for (const FileFormat& format : index->formats) detail::add_indexed_format(format, file);
}

bool load_lazy_libraries() {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  const std::vector<fs::path> now = p.left;
  for (const fs::path& file : now) open_one(p, file);
  return !now.empty();
}

void load_unindexed_lazy_libraries() {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  const std::vector<fs::path> now = p.left;
  for (const fs::path& file : now)
    if (!p.indexed.count(file)) open_one(p, file);
}

bool open_libraries_for(const GraphIR& graph, const std::vector<std::string>& targets) {
  std::vector<std::size_t> stack;
  if (targets.empty())
    for (const Target& t : graph.outputs) stack.push_back(t.node);
  for (const std::string& text : targets) {
    try {
      stack.push_back(parse_target(graph, text, SourceLoc{"--target", 0, 0}).node);
    } catch (const GraphError&) {
      // Reported by the plan, before anything runs.
    }
  }
  std::vector<bool> needed(graph.nodes.size(), false);
  std::vector<fs::path> wanted;
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    if (i >= needed.size() || needed[i]) continue;
    needed[i] = true;
    libraries_of(graph.nodes[i], wanted);
    for (const InputEdge& e : graph.nodes[i].inputs) stack.push_back(e.source);
  }
  if (wanted.empty()) return false;
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  const std::vector<fs::path> order = p.all;  // the order added, as load_lazy_libraries
  for (const fs::path& file : order)
    if (std::find(wanted.begin(), wanted.end(), file) != wanted.end()) open_one(p, file);
  return true;
}

std::vector<fs::path> lazy_libraries() {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  return p.all;
}

}  // namespace spillway
