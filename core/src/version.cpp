#include "spillway/version.hpp"

#ifndef SPILLWAY_VERSION
#error "SPILLWAY_VERSION is defined by core/CMakeLists.txt from the project's version"
#endif

namespace spillway {

const char* version() noexcept { return SPILLWAY_VERSION; }

}  // namespace spillway
