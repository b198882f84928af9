// Reading a subcommand's options, shared by commands.cpp (which defines these) and sweep.cpp.
#pragma once

#include <string>

#include "cli.hpp"

namespace spillway::cli {

/// Reads the next option; splits "--name=value" so that value_of sees the value.
std::string read_option(Args& args);

/// Whether `a` asks for help (--help or -h).
bool wants_help(const std::string& a);

}  // namespace spillway::cli
