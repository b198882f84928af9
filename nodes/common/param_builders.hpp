// Short builders for node parameter schemas, so a node's spec() reads as a list.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "spillway/param.hpp"

namespace spillway::nodes {

inline ParamSpec float_param(std::string name, std::optional<double> def, std::string units, std::string doc,
                             std::optional<double> min = std::nullopt, std::optional<double> max = std::nullopt) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Float;
  if (def) p.default_value = *def;
  p.units = std::move(units);
  p.doc = std::move(doc);
  p.min = min;
  p.max = max;
  return p;
}

inline ParamSpec int_param(std::string name, std::optional<std::int64_t> def, std::string doc,
                           std::optional<double> min = std::nullopt, std::optional<double> max = std::nullopt) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Int;
  if (def) p.default_value = *def;
  p.doc = std::move(doc);
  p.min = min;
  p.max = max;
  return p;
}

/// A 3-vector; no default makes it required.
inline ParamSpec vec3_param(std::string name, std::optional<std::vector<double>> def, std::string units,
                            std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::FloatList;
  p.size = 3;
  if (def) p.default_value = *def;
  p.units = std::move(units);
  p.doc = std::move(doc);
  return p;
}

inline ParamSpec bool_param(std::string name, bool def, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Bool;
  p.default_value = def;
  p.doc = std::move(doc);
  return p;
}

/// The value of a 3-vector parameter (its schema fixes the length at 3).
inline std::array<double, 3> vec3_value(const Params& p, const std::string& name) {
  const auto& v = p.get_floats(name);
  return {v[0], v[1], v[2]};
}

inline ParamSpec enum_param(std::string name, std::string def, std::vector<std::string> choices, std::string doc) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Enum;
  p.default_value = std::move(def);
  p.choices = std::move(choices);
  p.doc = std::move(doc);
  return p;
}

inline ParamSpec file_param(std::string name, std::string doc, bool required = true) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::InputFile;
  if (!required) p.default_value = std::string();
  p.doc = std::move(doc);
  return p;
}

}  // namespace spillway::nodes
