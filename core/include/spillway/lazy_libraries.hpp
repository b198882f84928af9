// Shared libraries that register nodes, value types and formats (from their static initialisers) and
// are loaded only when first needed: a registry that misses a name, or is asked for all of its names,
// loads them first. The program names its heavy node families here (those that bring OpenVDB, whose
// relocations are most of a start's cost), so that a run that uses none of their nodes never loads
// them. Misses happen while a graph is loaded and checked, on the thread that loads it, before
// anything runs in parallel.
//
// A library opened once leaves an index (core/src/library_index.hpp): its node types, value types and
// formats, with each node spec's schema. While the index matches the library, a start registers those
// names from it without opening the library, and a graph is checked against the indexed specs (every
// schema error, with the same messages); the library is opened only when a run needs one of its nodes,
// value types or formats (open_libraries_for), and then checks those nodes with its own specs. A node
// type's own `check` of a node that no target needs is therefore not run, except by `validate`, which
// opens every library.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace spillway {

struct GraphIR;

/// Adds a library to load on demand (in the order added), and registers the names its index holds when
/// it has a usable one. A second add of the same path is ignored.
void add_lazy_library(const std::filesystem::path& file);

/// Loads every library added and not yet loaded, in the order added, and checks the registrations
/// they made. Returns whether any was loaded (so a lookup that missed is worth repeating). Throws
/// std::runtime_error naming a library that cannot be loaded and why (that library is then dropped).
bool load_lazy_libraries();

/// Loads every library added that has no usable index, so that a plugin loaded next cannot take a
/// built-in name: the names of the others are reserved by their indexes (the first registration wins).
void load_unindexed_lazy_libraries();

/// Opens the libraries whose indexed names the nodes needed by `targets` (none: the graph's outputs) and
/// everything upstream of them use: their node types, their ports' value types, and the formats their
/// parameters name (a Writer's path extension or `format`). Returns whether any was opened; the graph
/// must then be loaded again, so that those nodes are checked by their libraries' own specs. A target
/// that names no node is left to the plan to report.
bool open_libraries_for(const GraphIR& graph, const std::vector<std::string>& targets);

/// The libraries added (loaded or not), for messages and tests.
std::vector<std::filesystem::path> lazy_libraries();

}  // namespace spillway
