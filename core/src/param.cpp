#include "spillway/param.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

namespace spillway {

const char* to_string(ParamType type) {
  switch (type) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Float: return "float";
    case ParamType::String: return "string";
    case ParamType::Enum: return "enum";
    case ParamType::InputFile: return "input file";
    case ParamType::OutputPath: return "output path";
    case ParamType::FloatList: return "float list";
    case ParamType::IntList: return "int list";
  }
  return "?";
}

namespace {
// The shortest text that reads back as the same double, e.g. 1000, 0.02, 1e+06.
// (std::to_chars, not a precision loop through std::stod: stod throws on denormals.)
std::string format_double(double v) {
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  if (ec != std::errc()) {
    std::ostringstream os;
    os.precision(17);
    os << v;
    return os.str();
  }
  return std::string(buf, end);
}
}  // namespace

std::string format_param(const ParamValue& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const {
      if (std::isnan(d)) return ".nan";
      if (std::isinf(d)) return d > 0 ? ".inf" : "-.inf";
      return format_double(d);
    }
    std::string operator()(const std::string& s) const { return "\"" + s + "\""; }
    std::string operator()(const std::vector<double>& v) const {
      std::string out = "[";
      for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + (*this)(v[i]);
      return out + "]";
    }
    std::string operator()(const std::vector<std::int64_t>& v) const {
      std::string out = "[";
      for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + std::to_string(v[i]);
      return out + "]";
    }
  };
  return std::visit(Visitor{}, value);
}

namespace {
std::optional<std::string> check_range(const ParamSpec& spec, double v, const std::string& what) {
  if (!std::isfinite(v)) return what + " must be finite, got " + format_param(v);
  if (spec.min && v < *spec.min) return what + " must be >= " + format_param(*spec.min) + ", got " + format_param(v);
  if (spec.max && v > *spec.max) return what + " must be <= " + format_param(*spec.max) + ", got " + format_param(v);
  return std::nullopt;
}
}  // namespace

std::vector<std::string> enum_choices(const ParamSpec& spec) {
  return spec.choices_from ? spec.choices_from() : spec.choices;
}

std::optional<std::string> check_param(const ParamSpec& spec, const ParamValue& value) {
  const std::string expect = std::string("expected ") + to_string(spec.type);
  switch (spec.type) {
    case ParamType::Bool:
      if (!std::holds_alternative<bool>(value)) return expect + " (true or false), got " + format_param(value);
      return std::nullopt;
    case ParamType::Int:
      if (!std::holds_alternative<std::int64_t>(value)) return expect + ", got " + format_param(value);
      return check_range(spec, static_cast<double>(std::get<std::int64_t>(value)), "value");
    case ParamType::Float:
      if (!std::holds_alternative<double>(value)) return expect + ", got " + format_param(value);
      return check_range(spec, std::get<double>(value), "value");
    case ParamType::String:
    case ParamType::InputFile:
    case ParamType::OutputPath:
      if (!std::holds_alternative<std::string>(value)) return expect + ", got " + format_param(value);
      if (spec.type != ParamType::String && std::get<std::string>(value).empty()) return "path must not be empty";
      return std::nullopt;
    case ParamType::Enum: {
      if (!std::holds_alternative<std::string>(value)) return expect + ", got " + format_param(value);
      const auto& s = std::get<std::string>(value);
      const std::vector<std::string> choices = enum_choices(spec);
      for (const auto& c : choices)
        if (c == s) return std::nullopt;
      std::string list;
      for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
      return "'" + s + "' is not one of: " + list;
    }
    case ParamType::FloatList: {
      if (!std::holds_alternative<std::vector<double>>(value)) return expect + ", got " + format_param(value);
      const auto& v = std::get<std::vector<double>>(value);
      if (spec.size && v.size() != spec.size)
        return "expected a list of " + std::to_string(spec.size) + " numbers, got " + std::to_string(v.size());
      for (std::size_t i = 0; i < v.size(); ++i)
        if (auto e = check_range(spec, v[i], "element " + std::to_string(i))) return e;
      return std::nullopt;
    }
    case ParamType::IntList: {
      if (!std::holds_alternative<std::vector<std::int64_t>>(value)) return expect + ", got " + format_param(value);
      const auto& v = std::get<std::vector<std::int64_t>>(value);
      if (spec.size && v.size() != spec.size)
        return "expected a list of " + std::to_string(spec.size) + " integers, got " + std::to_string(v.size());
      for (std::size_t i = 0; i < v.size(); ++i)
        if (auto e = check_range(spec, static_cast<double>(v[i]), "element " + std::to_string(i))) return e;
      return std::nullopt;
    }
  }
  return std::nullopt;
}

const ParamValue& Params::raw(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) throw ParamError("no parameter '" + name + "'");
  return it->second;
}

namespace {
template <class T>
const T& get_as(const ParamValue& v, const std::string& name, const char* what) {
  if (const T* p = std::get_if<T>(&v)) return *p;
  throw ParamError("parameter '" + name + "' is not " + what);
}
}  // namespace

bool Params::get_bool(const std::string& name) const { return get_as<bool>(raw(name), name, "a bool"); }
std::int64_t Params::get_int(const std::string& name) const { return get_as<std::int64_t>(raw(name), name, "an int"); }
double Params::get_float(const std::string& name) const {
  const ParamValue& v = raw(name);
  if (const auto* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
  return get_as<double>(v, name, "a float");
}
const std::string& Params::get_string(const std::string& name) const {
  return get_as<std::string>(raw(name), name, "a string");
}
const std::vector<double>& Params::get_floats(const std::string& name) const {
  return get_as<std::vector<double>>(raw(name), name, "a float list");
}
const std::vector<std::int64_t>& Params::get_ints(const std::string& name) const {
  return get_as<std::vector<std::int64_t>>(raw(name), name, "an int list");
}

}  // namespace spillway
