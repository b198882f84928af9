// The core value types and the type registry.
//
// HDF5 layout of each type (every group carries the attribute "type"):
//   scalar : attribute "value" (f64)
//   vector : dataset "values" (f64, 1-D)
//   array  : dataset "data" (f32, in the array's shape), attribute "rank"
//            (so that a rank-0 array, stored as one element, loads back as rank 0)
//   table  : attribute "rows"; string datasets "columns" (names, in order) and
//            "kinds" ("f64" or "string" per column); group "data" with one
//            dataset per column, named after the column (escaped, see below)
#include "spillway/value.hpp"
#include "spillway/lazy_libraries.hpp"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <limits>
#include <numeric>
#include <span>
#include <stdexcept>

#include "library_index.hpp"
#include "spillway/hash.hpp"
#include "value_detail.hpp"
#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"

namespace spillway {

namespace {


using detail::corrupt;
using detail::describe_non_finite;
using detail::format_number;

std::string format_shape(const std::vector<std::size_t>& shape) {
  std::string out = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i != 0) out += ",";
    out += std::to_string(shape[i]);
  }
  return out + "]";
}


template <class T>
std::optional<std::size_t> first_non_finite(std::span<const T> values) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) return i;
  }
  return std::nullopt;
}

/// HDF5 link names cannot contain '/' nor be ".", but column names may.
std::string escape_link_name(const std::string& name) {
  if (name == ".") return "%2E";
  std::string out;
  out.reserve(name.size());
  for (char c : name) {
    if (c == '%') {
      out += "%25";
    } else if (c == '/') {
      out += "%2F";
    } else {
      out += c;
    }
  }
  return out;
}

void register_core_types(TypeRegistry& registry) {
  registry.add({Scalar::type(), "One double.", &Scalar::load});
  registry.add({Vector::type(), "A 1-D vector of doubles.", &Vector::load});
  registry.add({Array::type(), "An N-d array of float32 in row-major order.", &Array::load});
  registry.add({Table::type(), "Named columns of equal length, each of doubles or strings.", &Table::load});
  registry.add({Particles::type(), "A particle frame: ids, positions, velocities, density, weight.", &Particles::load});
  registry.add({Mesh::type(), "A triangle mesh: float32 vertex offsets from a double origin, triangles, optional "
                "normals (mesh.hpp).", &Mesh::load});
  registry.add({ParticleFrames::type(), "A sequence of particle frames at a frame rate (a simulation).",
                &ParticleFrames::load});
}

}  // namespace

// ---- TypeRegistry

void throw_load_error(const std::string& what, const std::string& where, const std::string& why) {
  throw std::runtime_error(what + " " + where + ": " + why);
}


TypeRegistry& TypeRegistry::instance() {
  // Built on first use, so that node libraries registering their types from
  // static initialisers never see it unconstructed. Never destroyed: the loaders
  // of plugin types point into plugins, which may be unloaded before exit.
  static TypeRegistry* const registry = [] {
    auto* r = new TypeRegistry();
    register_core_types(*r);
    return r;
  }();
  return *registry;
}

namespace {
/// Value types known from their library's index (spillway/lazy_libraries.hpp): name -> library.
std::map<std::string, std::filesystem::path>& indexed_types() {
  static std::map<std::string, std::filesystem::path> types;
  return types;
}
}  // namespace

void detail::add_indexed_type(const IndexedType& type, const std::filesystem::path& library) {
  indexed_types().try_emplace(type.name, library);
}

const std::filesystem::path* detail::indexed_type_library(const std::string& name) {
  const auto it = indexed_types().find(name);
  return it == indexed_types().end() || library_opened(it->second) ? nullptr : &it->second;
}

bool TypeRegistry::add(TypeInfo info) {
  // "any" is a wildcard for ports, never a stored value; the first registration
  // of a name wins so that a plugin cannot replace a core type's loader, nor a built-in family's
  // whose library is not opened yet (its index reserves the name, unless this is that library).
  if (info.name.empty() || info.name == kAnyType || !info.load) return false;
  if (const auto* library = detail::indexed_type_library(info.name);
      library && !types_.count(info.name) && !detail::library_in_process(*library))
    return false;
  if (!types_.emplace(info.name, info).second) return false;
  detail::note_type(info.name, info.doc);
  return true;
}

const TypeInfo* TypeRegistry::find(const std::string& name) const {
  auto it = types_.find(name);
  if (it != types_.end()) return &it->second;
  // spillway/lazy_libraries.hpp: the library an index names it in, else every library not loaded.
  if (const auto* library = detail::indexed_type_library(name)) detail::open_library(*library);
  it = types_.find(name);
  if (it == types_.end() && load_lazy_libraries()) it = types_.find(name);
  return it == types_.end() ? nullptr : &it->second;
}

std::vector<std::string> TypeRegistry::names() const {
  load_lazy_libraries();
  std::vector<std::string> out;
  out.reserve(types_.size());
  for (const auto& [name, info] : types_) out.push_back(name);
  return out;
}

ValuePtr load_value(const std::string& type_name, const h5::Group& group) {
  const TypeInfo* info = TypeRegistry::instance().find(type_name);
  if (info == nullptr) {
    std::string known;
    for (const std::string& name : TypeRegistry::instance().names()) known += (known.empty() ? "" : ", ") + name;
    throw std::runtime_error("unknown value type '" + type_name + "' (known types: " + known + ")");
  }
  if (group.has_attr("type")) {
    const std::string stored = group.attr_string("type");
    if (stored != type_name) corrupt(group, "holds a value of type '" + stored + "', expected '" + type_name + "'");
  }
  ValuePtr value = info->load(group);
  if (!value) corrupt(group, "the " + type_name + " loader returned nothing");
  return value;
}

// ---- Scalar

void Scalar::save_fields(h5::Group& group) const {
  group.set_attr("value", value);
}

void Scalar::hash_fields(Hasher& hasher) const {
  hasher.f64(value);
}

std::optional<std::string> Scalar::find_non_finite() const {
  if (std::isfinite(value)) return std::nullopt;
  return "value is " + describe_non_finite(value);
}

std::string Scalar::summary() const {
  return "scalar " + format_number(value);
}

ValuePtr Scalar::load(const h5::Group& group) {
  return std::make_shared<Scalar>(group.attr_double("value"));
}

// ---- Vector

void Vector::save_fields(h5::Group& group) const {
  group.write("values", std::span<const double>(values));
}

void Vector::hash_fields(Hasher& hasher) const {
  hasher.f64s(values);
}

std::optional<std::string> Vector::find_non_finite() const {
  const auto i = first_non_finite(std::span<const double>(values));
  if (!i) return std::nullopt;
  return "element " + std::to_string(*i) + " is " + describe_non_finite(values[*i]);
}

std::string Vector::summary() const {
  return "vector float64[" + std::to_string(values.size()) + "]";
}

ValuePtr Vector::load(const h5::Group& group) {
  if (group.shape("values").size() != 1) corrupt(group, "vector 'values' is not 1-D");
  return std::make_shared<Vector>(group.read<double>("values"));
}

// ---- Array

Array::Array(std::vector<std::size_t> shape, std::vector<float> data)
    : shape_(std::move(shape)), data_(std::move(data)) {
  std::size_t product = 1;
  for (std::size_t d : shape_) {
    if (d != 0 && product > std::numeric_limits<std::size_t>::max() / d) {
      throw std::invalid_argument("array shape " + format_shape(shape_) + " overflows");
    }
    product *= d;
  }
  if (product != data_.size()) {
    throw std::invalid_argument("array shape " + format_shape(shape_) + " holds " + std::to_string(product) +
                                " elements, data has " + std::to_string(data_.size()));
  }
}

void Array::save_fields(h5::Group& group) const {
  group.set_attr("rank", static_cast<std::int64_t>(shape_.size()));
  // Rank 0 has no HDF5 simple-dataspace form here: store its one element as 1-D.
  group.write("data", std::span<const float>(data_), shape_.empty() ? std::vector<std::size_t>{1} : shape_);
}

void Array::hash_fields(Hasher& hasher) const {
  hasher.u64(shape_.size());
  for (std::size_t d : shape_) hasher.u64(d);
  hasher.f32s(data_);
}

std::optional<std::string> Array::find_non_finite() const {
  const auto i = first_non_finite(std::span<const float>(data_));
  if (!i) return std::nullopt;
  std::string where = "element " + std::to_string(*i);
  if (shape_.size() > 1) {
    // The multi-index is what a user can look up in their own data.
    std::vector<std::size_t> index(shape_.size());
    std::size_t rest = *i;
    for (std::size_t k = shape_.size(); k-- > 0;) {
      index[k] = rest % shape_[k];
      rest /= shape_[k];
    }
    // Two appends, not `" " + ...`: GCC 12 warns falsely (-Wrestrict) on that form.
    where += ' ';
    where += format_shape(index);
  }
  return where + " is " + describe_non_finite(data_[*i]);
}

std::string Array::summary() const {
  return "array float32" + format_shape(shape_);
}

ValuePtr Array::load(const h5::Group& group) {
  const std::int64_t rank = group.attr_int("rank");
  std::vector<std::size_t> shape = group.shape("data");
  if (rank == 0) {
    if (shape != std::vector<std::size_t>{1}) corrupt(group, "rank-0 array does not hold one element");
    shape.clear();
  } else if (rank < 0 || static_cast<std::size_t>(rank) != shape.size()) {
    corrupt(group, "array rank " + std::to_string(rank) + " does not match its data's shape " + format_shape(shape));
  }
  std::vector<float> data = group.read<float>("data");
  try {
    return std::make_shared<Array>(std::move(shape), std::move(data));
  } catch (const std::invalid_argument& e) {
    corrupt(group, e.what());
  }
}

// ---- Table

std::size_t Table::bytes() const {
  std::size_t total = 0;
  for (const Column& column : columns_) {
    if (const auto* doubles = std::get_if<std::vector<double>>(&column)) {
      total += doubles->size() * sizeof(double);
    } else {
      for (const std::string& s : std::get<std::vector<std::string>>(column))
        total += sizeof(std::string) + s.capacity();
    }
  }
  return total;
}

Table& Table::add(std::string name, Column column) {
  if (name.empty()) throw std::invalid_argument("table column names must not be empty");
  if (std::find(names_.begin(), names_.end(), name) != names_.end()) {
    throw std::invalid_argument("duplicate table column '" + name + "'");
  }
  const std::size_t length = std::visit([](const auto& values) { return values.size(); }, column);
  if (!columns_.empty() && length != rows()) {
    throw std::invalid_argument("table column '" + name + "' has " + std::to_string(length) + " rows, the table has " +
                                std::to_string(rows()));
  }
  names_.push_back(std::move(name));
  columns_.push_back(std::move(column));
  return *this;
}

std::size_t Table::rows() const {
  if (columns_.empty()) return 0;
  return std::visit([](const auto& values) { return values.size(); }, columns_.front());
}

const Table::Column& Table::column(const std::string& name) const {
  const auto it = std::find(names_.begin(), names_.end(), name);
  if (it == names_.end()) {
    std::string known;
    for (const std::string& n : names_) known += (known.empty() ? "" : ", ") + n;
    throw std::out_of_range("no column '" + name + "' in table (columns: " + known + ")");
  }
  return columns_[static_cast<std::size_t>(it - names_.begin())];
}

void Table::save_fields(h5::Group& group) const {
  group.set_attr("rows", static_cast<std::int64_t>(rows()));
  std::vector<std::string> kinds;
  kinds.reserve(columns_.size());
  h5::Group data = group.create_group("data");
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    const std::string link = escape_link_name(names_[i]);
    if (const auto* doubles = std::get_if<std::vector<double>>(&columns_[i])) {
      kinds.emplace_back("f64");
      data.write(link, std::span<const double>(*doubles));
    } else {
      kinds.emplace_back("string");
      data.write_strings(link, std::get<std::vector<std::string>>(columns_[i]));
    }
  }
  group.write_strings("columns", names_);
  group.write_strings("kinds", kinds);
}

void Table::hash_fields(Hasher& hasher) const {
  hasher.u64(columns_.size());
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    hasher.str(names_[i]);
    if (const auto* doubles = std::get_if<std::vector<double>>(&columns_[i])) {
      hasher.u64(0);
      hasher.f64s(*doubles);
    } else {
      const auto& strings = std::get<std::vector<std::string>>(columns_[i]);
      hasher.u64(1);
      hasher.u64(strings.size());
      for (const std::string& s : strings) hasher.str(s);
    }
  }
}

std::optional<std::string> Table::find_non_finite() const {
  for (std::size_t i = 0; i < columns_.size(); ++i) {
    const auto* doubles = std::get_if<std::vector<double>>(&columns_[i]);
    if (doubles == nullptr) continue;
    if (const auto row = first_non_finite(std::span<const double>(*doubles))) {
      return "column '" + names_[i] + "' row " + std::to_string(*row) + " is " + describe_non_finite((*doubles)[*row]);
    }
  }
  return std::nullopt;
}

std::string Table::summary() const {
  std::string out = "table " + std::to_string(rows()) + " rows x " + std::to_string(columns_.size()) + " columns";
  if (!names_.empty()) {
    out += " (";
    for (std::size_t i = 0; i < names_.size(); ++i) out += (i == 0 ? "" : ", ") + names_[i];
    out += ")";
  }
  return out;
}

ValuePtr Table::load(const h5::Group& group) {
  const std::vector<std::string> names = group.read_strings("columns");
  const std::vector<std::string> kinds = group.read_strings("kinds");
  if (names.size() != kinds.size()) corrupt(group, "table 'columns' and 'kinds' differ in length");
  const std::int64_t rows = group.attr_int("rows");
  auto table = std::make_shared<Table>();
  if (names.empty()) return table;
  const h5::Group data = group.open_group("data");
  try {
    for (std::size_t i = 0; i < names.size(); ++i) {
      const std::string link = escape_link_name(names[i]);
      if (kinds[i] == "f64") {
        table->add(names[i], data.read<double>(link));
      } else if (kinds[i] == "string") {
        table->add(names[i], data.read_strings(link));
      } else {
        corrupt(group, "table column '" + names[i] + "' has unknown kind '" + kinds[i] + "'");
      }
    }
  } catch (const std::invalid_argument& e) {
    corrupt(group, e.what());
  }
  if (static_cast<std::int64_t>(table->rows()) != rows) {
    corrupt(group, "table says " + std::to_string(rows) + " rows but holds " + std::to_string(table->rows()));
  }
  return table;
}

}  // namespace spillway
