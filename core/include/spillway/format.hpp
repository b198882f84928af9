// File formats, as entries of a registry: each node family registers the formats of its own value
// types beside them (one registration list per family, as SPlisHSPlasH keeps one exporter per format),
// and the Writer asks the registry which format a path or a `format` choice names and whether it holds
// the value it is given. Adding a format is one registration; the Writer does not change.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway {

/// Why a value of a type a format holds cannot be written to it all the same (an empty image), with the
/// advice to give.
struct FormatRefusal {
  std::string message;
  std::string hint;
};

struct FileFormat {
  std::string name{};                   ///< the Writer's `format` choice: "ply"
  std::vector<std::string> extensions{};  ///< lower case, with the dot: {".h5", ".hdf5"}; the first is the one advised
  /// The value types (by name) it holds; empty: any value (HDF5). A format that holds `particles` also takes
  /// a sequence of particle frames, one file per frame.
  std::vector<std::string> types{};
  std::string holds{};                  ///< what it holds, for messages: "particles", "meshes"
  std::string doc{};                    ///< one line for `spillway formats` and the node reference
  /// Writes the value to `file` (created or truncated; the Writer makes the write atomic). Throws a
  /// std::exception with the reason on an I/O error.
  std::function<void(const Value&, const std::filesystem::path&)> write{};
  /// Optional: a reason a value of a held type is refused from the file `target` (checked before anything
  /// is written).
  std::function<std::optional<FormatRefusal>(const Value&, const std::filesystem::path& target)> refuse{};
  /// Optional: reads a file back into a value (for tools and tests; the cache never reads these files).
  std::function<ValuePtr(const std::filesystem::path&)> read{};

  bool holds_any() const { return types.empty(); }
  bool holds_type(const std::string& type) const;
};

class FormatRegistry {
 public:
  static FormatRegistry& instance();
  /// Registers a format; returns true (for static initialisers). A second format of the same name, or an
  /// extension already claimed, is ignored: the first registration wins, as for value types.
  bool add(FileFormat format);
  const FileFormat* find(const std::string& name) const;
  /// The format whose extensions include `extension` (any case, with the dot); null when none does.
  const FileFormat* for_extension(const std::string& extension) const;
  /// In registration order (every library loaded first, spillway/lazy_libraries.hpp).
  const std::vector<FileFormat>& formats() const;
  /// The formats that hold values of `type`: those made for it first, then those that hold any value.
  std::vector<const FileFormat*> holding(const std::string& type) const;

 private:
  const FileFormat* find_loaded(const std::string& name) const;
  const FileFormat* for_extension_loaded(const std::string& extension) const;
  std::vector<FileFormat> formats_;
};

/// "a, b or c": items joined for a message.
std::string spoken_list(const std::vector<std::string>& items);

/// "a .ply, .obj or .h5 file": the first extension of each format that holds `type`, for advice.
std::string files_holding(const std::string& type);

}  // namespace spillway

#define SPILLWAY_FORMAT_CONCAT_INNER(a, b) a##b
#define SPILLWAY_FORMAT_CONCAT(a, b) SPILLWAY_FORMAT_CONCAT_INNER(a, b)
/// Registers a FileFormat (an expression) once, from a static initialiser beside its writer.
#define SPILLWAY_REGISTER_FORMAT(...)                                         \
  static const bool SPILLWAY_FORMAT_CONCAT(spillway_format_, __LINE__) = \
      ::spillway::FormatRegistry::instance().add(__VA_ARGS__)
