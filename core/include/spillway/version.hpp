// The program's version, written once: the top-level CMakeLists.txt's project(VERSION), compiled
// into core so that the program, the reports and the files the nodes write all say the same.
#pragma once

namespace spillway {

/// "0.1.0".
const char* version() noexcept;

}  // namespace spillway
