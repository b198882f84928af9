// Library indexes, private to the core library. A lazy library (spillway/lazy_libraries.hpp) is
// described by an index written the first time it is opened: the node types, value types and formats
// it registered, with each node spec's schema. At the next start the registries answer from the index
// (as *indexed* entries) without opening the library, so that a graph that names a MarchingCubes it
// does not run is checked without loading OpenVDB; the library is opened when a run needs one of its
// names. An index is used only while it matches its library (size, modification time, build id, and
// the core library's); a stale or damaged one is ignored, which costs an open, never a wrong answer.
//
// Where indexes live: beside the library (`libspillway_surface.so.index`) when its folder is writable
// (a build tree: every user of the build shares it), else in the user's cache
// ($XDG_CACHE_HOME/spillway/library-index/, or ~/.cache/...), for an installation in a folder the
// user cannot write. Read in that order.
#pragma once

#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "spillway/format.hpp"
#include "spillway/node.hpp"

namespace spillway::detail {

/// A node type as an index holds it: the spec's schema, and what of it only the library can answer.
struct IndexedNode {
  NodeSpec spec;                            ///< no check, choices_from or files_from
  bool has_check = false;                   ///< the library's spec has a `check`
  std::set<std::string> choices_from;       ///< parameters whose choices the library gives
  std::set<std::string> files_from;         ///< parameters whose files the library names
};

struct IndexedType {
  std::string name, doc;
};

/// Everything one library registered, in registration order.
struct LibraryContents {
  std::vector<IndexedNode> nodes;
  std::vector<IndexedType> types;
  std::vector<FileFormat> formats;  ///< name, extensions, types, holds, doc; no functions
};

/// The index of `library` if one (beside it, else in the user cache) matches the library file.
std::optional<LibraryContents> read_library_index(const std::filesystem::path& library);
/// Writes the index, atomically; where it can (see above). False if it could be written nowhere.
bool write_library_index(const std::filesystem::path& library, const LibraryContents& contents);
/// The index's file name for `library` in the user cache (for messages and tests).
std::filesystem::path user_cache_index(const std::filesystem::path& library);

// Recording, while a library without a usable index is opened (lazy_libraries.cpp): the registries
// report every registration they accept, which becomes the library's index.
void note_node(const NodeSpec& spec);
void note_type(const std::string& name, const std::string& doc);
void note_format(const FileFormat& format);

// The libraries (lazy_libraries.cpp).
/// Whether a lazy library has been opened by this process (an indexed entry of it is then no longer
/// answered: its real registration is there).
bool library_opened(const std::filesystem::path& library);
/// Whether the library is in the process at all: opened, or loaded as another library's dependency
/// (a plugin that links a family). A registration of a name an index reserves is accepted only then.
bool library_in_process(const std::filesystem::path& library);
/// Opens one lazy library (a no-op once opened). Throws std::runtime_error as load_lazy_libraries.
void open_library(const std::filesystem::path& library);

// The indexed entries, one kind per registry (registry.cpp, value.cpp, format.cpp). Each answers only
// while its library is not opened, and reserves its name against a plugin's registration meanwhile.
void add_indexed_node(const IndexedNode& node, const std::filesystem::path& library);
void add_indexed_type(const IndexedType& type, const std::filesystem::path& library);
void add_indexed_format(const FileFormat& format, const std::filesystem::path& library);
/// The unopened library whose index names this node type / value type; null if none.
const std::filesystem::path* indexed_node_library(const std::string& type);
const std::filesystem::path* indexed_type_library(const std::string& name);
/// The unopened library whose index names a format called `word` or with `word`'s extension; null if none.
const std::filesystem::path* indexed_format_library(const std::string& word);

}  // namespace spillway::detail
