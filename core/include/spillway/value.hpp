// Values that flow along the ports of a graph, and the registry of their types.
//
// Values are immutable once produced and shared by pointer (ValuePtr), so a
// frame of tens of millions of floats passes from node to node without a copy.
// Each type can save itself to an HDF5 group and be loaded back by name; that
// is all the cache needs to know about it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "spillway/h5.hpp"

namespace spillway {

class Hasher;

class Value {
 public:
  virtual ~Value() = default;
  /// The port type name, e.g. "scalar", "array", "table".
  virtual const std::string& type_name() const = 0;
  /// Approximate in-memory size, for the memory budget and reports.
  virtual std::size_t bytes() const = 0;
  /// Writes the value into `group` (which it owns alone).
  virtual void save(h5::Group& group) const = 0;
  /// Feeds the value's content to a hasher (used by tests and by writers' manifests).
  virtual void hash(Hasher& hasher) const = 0;
  /// First non-finite number, described ("element 12 is NaN"), if any.
  virtual std::optional<std::string> find_non_finite() const { return std::nullopt; }
  /// One line for logs: "array float32[1000,3]".
  virtual std::string summary() const { return type_name(); }
};

using ValuePtr = std::shared_ptr<const Value>;

/// The base of a concrete value type (in the spirit of OpenVDB's TypedMetadata<T>): `Derived` declares
/// `static constexpr const char* kTypeName` and a `static ValuePtr load(const h5::Group&)`, writes its own
/// content in `save_fields` and `hash_fields`, and registers itself once with SPILLWAY_REGISTER_VALUE_TYPE.
/// The base gives the type name, and the parts every stored value shares: the "type" attribute that
/// load_value checks, written first, and the type name hashed first (so equal content of two types
/// never shares a hash).
template <class Derived>
class TypedValue : public Value {
 public:
  static const std::string& type() {
    static const std::string name(Derived::kTypeName);
    return name;
  }
  const std::string& type_name() const final { return type(); }
  void save(h5::Group& group) const final {
    group.set_attr("type", type());
    save_fields(group);
  }
  void hash(Hasher& hasher) const final;

 protected:
  /// Writes the value's datasets and attributes into `group` (the "type" attribute is written already).
  virtual void save_fields(h5::Group& group) const = 0;
  /// Feeds the value's content to the hasher (its type name is fed already).
  virtual void hash_fields(Hasher& hasher) const = 0;
};

/// Throws the error a loader raises on a stored group that does not hold what its type promises:
/// "<what> <where>: <why>" (e.g. "mesh /cache/…/data.h5:/: triangles is not M x 3").
[[noreturn]] void throw_load_error(const std::string& what, const std::string& where, const std::string& why);

/// How to load a value type back from HDF5.
struct TypeInfo {
  std::string name;
  std::string doc;
  std::function<ValuePtr(const h5::Group&)> load;
};

/// Port type names; "any" is a wildcard that only input ports may use.
class TypeRegistry {
 public:
  static TypeRegistry& instance();
  /// Registers a type; returns true so it can initialise a static.
  bool add(TypeInfo info);
  const TypeInfo* find(const std::string& name) const;
  std::vector<std::string> names() const;

 private:
  std::map<std::string, TypeInfo> types_;
};

inline constexpr const char* kAnyType = "any";

// ---- The core's own types. `particles` (spillway/particles.hpp) is core too: points with
// attributes, no physics; `mesh` (spillway/mesh.hpp) is core as well. The node families register theirs
// (volumes, images, databases) from their own libraries.

/// One double.
class Scalar final : public TypedValue<Scalar> {
 public:
  static constexpr const char* kTypeName = "scalar";
  explicit Scalar(double v) : value(v) {}
  std::size_t bytes() const override { return sizeof(double); }
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const double value;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
};

/// A 1-D vector of doubles.
class Vector final : public TypedValue<Vector> {
 public:
  static constexpr const char* kTypeName = "vector";
  explicit Vector(std::vector<double> v) : values(std::move(v)) {}
  std::size_t bytes() const override { return values.size() * sizeof(double); }
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const std::vector<double> values;

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
};

/// An N-d array of float32 in row-major order (bulk data: positions, fields).
class Array final : public TypedValue<Array> {
 public:
  static constexpr const char* kTypeName = "array";
  Array(std::vector<std::size_t> shape, std::vector<float> data);
  std::size_t bytes() const override { return data_.size() * sizeof(float); }
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const std::vector<std::size_t>& shape() const { return shape_; }
  const std::vector<float>& data() const { return data_; }
  std::size_t size() const { return data_.size(); }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::vector<std::size_t> shape_;
  std::vector<float> data_;
};

/// A table of named columns of equal length; each column holds doubles or strings.
/// Column order is kept (it is the order of CSV columns).
class Table final : public TypedValue<Table> {
 public:
  static constexpr const char* kTypeName = "table";
  using Column = std::variant<std::vector<double>, std::vector<std::string>>;
  Table() = default;
  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  /// Adds a column; throws std::invalid_argument on a duplicate name or a length mismatch.
  Table& add(std::string name, Column column);
  std::size_t rows() const;
  const std::vector<std::string>& names() const { return names_; }
  const Column& column(const std::string& name) const;  ///< throws std::out_of_range
  const std::vector<Column>& columns() const { return columns_; }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::vector<std::string> names_;
  std::vector<Column> columns_;
};

/// Loads a value saved by Value::save, by its type name. Throws on unknown type.
ValuePtr load_value(const std::string& type_name, const h5::Group& group);

}  // namespace spillway

#include "spillway/hash.hpp"

namespace spillway {

template <class Derived>
void TypedValue<Derived>::hash(Hasher& hasher) const {
  hasher.str(type());
  hash_fields(hasher);
}

/// Registration of a value type's loader, once, beside its implementation:
///   SPILLWAY_REGISTER_VALUE_TYPE(Mesh, "A triangle mesh.");
#define SPILLWAY_REGISTER_VALUE_TYPE(Class, doc)                                 \
  static const bool SPILLWAY_VALUE_CONCAT(spillway_value_type_, __LINE__) =     \
      ::spillway::TypeRegistry::instance().add({Class::type(), doc, &Class::load})
#define SPILLWAY_VALUE_CONCAT_INNER(a, b) a##b
#define SPILLWAY_VALUE_CONCAT(a, b) SPILLWAY_VALUE_CONCAT_INNER(a, b)

}  // namespace spillway
