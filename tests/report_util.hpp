// Reading a run report (`spillway run --report FILE`) in tests.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

namespace spillway::testing {

/// The last value of node `node`'s metric `name` in a run report; a test failure (and NaN) when the node is missing.
inline double metric(const nlohmann::json& report, const std::string& node, const std::string& name) {
  for (const auto& n : report["nodes"]) {
    if (n["name"] == node) return n["metrics"].at(name)["last"].get<double>();
  }
  ADD_FAILURE() << "no node " << node;
  return NAN;
}

}  // namespace spillway::testing
