// Shared libraries that register nodes, value types and formats (from their static initialisers) and
// are loaded only when first needed: a registry that misses a name, or is asked for all of its names,
// loads them first. The program names its heavy node families here (those that bring OpenVDB, whose
// relocations are most of a start's cost), so that a run that uses none of their nodes never loads
// them. Misses happen while a graph is loaded and checked, on the thread that loads it, before
// anything runs in parallel.
#pragma once

#include <filesystem>
#include <vector>

namespace spillway {

/// Adds a library to load on demand (in the order added). A second add of the same path is ignored.
void add_lazy_library(const std::filesystem::path& file);

/// Loads every library added and not yet loaded, in the order added, and checks the registrations
/// they made. Returns whether any was loaded (so a lookup that missed is worth repeating). Throws
/// std::runtime_error naming a library that cannot be loaded and why (that library is then dropped).
bool load_lazy_libraries();

/// The libraries added (loaded or not), for messages and tests.
std::vector<std::filesystem::path> lazy_libraries();

}  // namespace spillway
