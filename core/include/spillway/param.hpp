// Node parameters: their schema, their values, and the canonical form that enters cache keys.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace spillway {

enum class ParamType {
  Bool,
  Int,
  Float,
  String,
  Enum,       ///< one of `choices`
  InputFile,  ///< a file read by the node: its content hash enters the cache key
  OutputPath, ///< a path (pattern) the node writes; relative to the graph file's folder
  FloatList,  ///< e.g. a vec3; `size` fixes the length when non-zero
  IntList,
};

const char* to_string(ParamType type);

using ParamValue = std::variant<bool, std::int64_t, double, std::string, std::vector<double>,
                                std::vector<std::int64_t>>;

class Params;

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::Float;
  std::optional<ParamValue> default_value;  ///< none: the parameter is required
  std::optional<double> min, max;           ///< inclusive bounds (each element of a list)
  std::vector<std::string> choices;         ///< Enum only
  std::size_t size = 0;                     ///< lists: required length, 0 for any
  std::string units;                        ///< "m", "s", "kg/m^3"... empty if none
  std::string doc;                          ///< one line
  bool invalidates = true;                  ///< false: does not enter the cache key
  /// Enum only, instead of `choices`: choices that come from a registry filled as libraries load (the
  /// Writer's formats), asked for each time they are needed.
  std::function<std::vector<std::string>()> choices_from{};
  /// InputFile only, for a value that names several files rather than one (a frame pattern the node
  /// expands over its frame range): given the resolved value and the node's parameters, the files in
  /// order. The loader then checks that each exists (naming the first missing one) instead of the
  /// value itself, and the cache key holds the content of every one. Throws std::invalid_argument,
  /// which the loader reports at the parameter, for a value that names no files.
  std::function<std::vector<std::string>(const std::string& value, const Params& params)> files_from{};
};

/// An Enum's choices: `choices_from()` when set, else `choices`.
std::vector<std::string> enum_choices(const ParamSpec& spec);

/// Human form of a value, as it would be written in YAML: `2.5`, `[0, 1, 0]`, `"text"`.
std::string format_param(const ParamValue& value);

/// Checks a value against its spec; returns an error message ("must be >= 0, got -1") or nullopt.
/// An Int given where a Float is expected is accepted by the caller converting it first.
std::optional<std::string> check_param(const ParamSpec& spec, const ParamValue& value);

class ParamError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The resolved parameters of one node instance (defaults applied, files resolved to absolute paths).
class Params {
 public:
  void set(const std::string& name, ParamValue value) { values_[name] = std::move(value); }
  bool has(const std::string& name) const { return values_.count(name) != 0; }
  const ParamValue& raw(const std::string& name) const;

  bool get_bool(const std::string& name) const;
  std::int64_t get_int(const std::string& name) const;
  double get_float(const std::string& name) const;  ///< accepts Int values too
  const std::string& get_string(const std::string& name) const;  ///< String, Enum and paths
  const std::vector<double>& get_floats(const std::string& name) const;
  const std::vector<std::int64_t>& get_ints(const std::string& name) const;

  const std::map<std::string, ParamValue>& all() const { return values_; }

 private:
  std::map<std::string, ParamValue> values_;
};

}  // namespace spillway
