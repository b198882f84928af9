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
// attributes, no physics. Types that need heavy libraries (meshes, volumes) register from nodes/.

/// One double.
class Scalar final : public Value {
 public:
  explicit Scalar(double v) : value(v) {}
  static const std::string& type() { static const std::string n = "scalar"; return n; }
  const std::string& type_name() const override { return type(); }
  std::size_t bytes() const override { return sizeof(double); }
  void save(h5::Group& group) const override;
  void hash(Hasher& hasher) const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const double value;
};

/// A 1-D vector of doubles.
class Vector final : public Value {
 public:
  explicit Vector(std::vector<double> v) : values(std::move(v)) {}
  static const std::string& type() { static const std::string n = "vector"; return n; }
  const std::string& type_name() const override { return type(); }
  std::size_t bytes() const override { return values.size() * sizeof(double); }
  void save(h5::Group& group) const override;
  void hash(Hasher& hasher) const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const std::vector<double> values;
};

/// An N-d array of float32 in row-major order (bulk data: positions, fields).
class Array final : public Value {
 public:
  Array(std::vector<std::size_t> shape, std::vector<float> data);
  static const std::string& type() { static const std::string n = "array"; return n; }
  const std::string& type_name() const override { return type(); }
  std::size_t bytes() const override { return data_.size() * sizeof(float); }
  void save(h5::Group& group) const override;
  void hash(Hasher& hasher) const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  const std::vector<std::size_t>& shape() const { return shape_; }
  const std::vector<float>& data() const { return data_; }
  std::size_t size() const { return data_.size(); }

 private:
  std::vector<std::size_t> shape_;
  std::vector<float> data_;
};

/// A table of named columns of equal length; each column holds doubles or strings.
/// Column order is kept (it is the order of CSV columns).
class Table final : public Value {
 public:
  using Column = std::variant<std::vector<double>, std::vector<std::string>>;
  Table() = default;
  static const std::string& type() { static const std::string n = "table"; return n; }
  const std::string& type_name() const override { return type(); }
  std::size_t bytes() const override;
  void save(h5::Group& group) const override;
  void hash(Hasher& hasher) const override;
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
  std::vector<std::string> names_;
  std::vector<Column> columns_;
};

/// Loads a value saved by Value::save, by its type name. Throws on unknown type.
ValuePtr load_value(const std::string& type_name, const h5::Group& group);

}  // namespace spillway
