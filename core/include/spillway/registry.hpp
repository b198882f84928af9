// The node registry: type name -> spec and factory. Built-in nodes register
// statically (SPILLWAY_REGISTER_NODE); plugins are shared objects that do the
// same when loaded and export SPILLWAY_PLUGIN's ABI check.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "spillway/node.hpp"

namespace spillway {

/// Bump on any change to the layout of what plugins share with the engine (node.hpp,
/// param.hpp, value.hpp, registry.hpp): an old plugin is then refused, not crashed into.
inline constexpr int kPluginAbiVersion = 4;  // 2: NodeSpec::check; 3: TypedValue, FormatRegistry, Mesh in core;
                                             // 4: ParamSpec::files_from

struct RegisteredNode {
  NodeSpec spec;
  NodeFactory factory;
  std::string origin;  ///< "built-in" or the plugin's path
};

class Registry {
 public:
  static Registry& instance();

  /// Registers a node type. Returns true (for static initialisers). A duplicate
  /// name is recorded and reported by `check()` (throwing from a static initialiser would abort).
  /// The name carries the plugin ABI version: a plugin built against other headers registers
  /// from its static initialisers while being loaded, before any version check could run, so
  /// it must fail to load ("undefined symbol") rather than hand over a NodeSpec of another layout.
  bool add_node_abi4(NodeSpec spec, NodeFactory factory);
  bool add(NodeSpec spec, NodeFactory factory) { return add_node_abi4(std::move(spec), std::move(factory)); }
  const RegisteredNode* find(const std::string& type) const;
  std::vector<std::string> names() const;
  /// Throws std::runtime_error if a registration was invalid (duplicate name, bad spec).
  void check() const;

  /// Loads a plugin shared object; throws std::runtime_error with a clear message on failure.
  void load_plugin(const std::filesystem::path& path);
  /// Loads every `*.so` in the folders of a ':'-separated search path (SPILLWAY_PLUGIN_PATH).
  void load_plugin_path(const std::string& search_path);

 private:
  std::map<std::string, RegisteredNode> nodes_;
  std::vector<std::string> problems_;
  std::vector<std::filesystem::path> loaded_;
  std::string current_origin_ = "built-in";
};

}  // namespace spillway

#define SPILLWAY_CONCAT_INNER(a, b) a##b
#define SPILLWAY_CONCAT(a, b) SPILLWAY_CONCAT_INNER(a, b)

/// Registers `Class` (with a static `NodeSpec spec()` and a constructor from `const Params&`).
#define SPILLWAY_REGISTER_NODE(Class)                                                        \
  static const bool SPILLWAY_CONCAT(spillway_registered_, __LINE__) =                      \
      ::spillway::Registry::instance().add_node_abi4(Class::spec(), [](const ::spillway::Params& p) { \
        return std::unique_ptr<::spillway::Node>(new Class(p));                             \
      })

/// Put once in a plugin library: lets the loader check it was built against this engine.
#define SPILLWAY_PLUGIN() \
  extern "C" __attribute__((visibility("default"))) int spillway_plugin_abi_version() { return ::spillway::kPluginAbiVersion; }
