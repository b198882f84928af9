#include "spillway/lazy_libraries.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <mutex>
#include <stdexcept>
#include <string>

#include "spillway/registry.hpp"

namespace spillway {

namespace {

struct Pending {
  // Held while loading, so that a second thread that misses waits for the libraries instead of missing;
  // recursive, since a library's static initialisers may look a name up while it is being loaded.
  std::recursive_mutex mutex;
  std::vector<std::filesystem::path> all;   ///< in the order added
  std::vector<std::filesystem::path> left;  ///< not yet loaded
};

Pending& pending() {
  static Pending p;
  return p;
}

}  // namespace

void add_lazy_library(const std::filesystem::path& file) {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  if (std::find(p.all.begin(), p.all.end(), file) != p.all.end()) return;
  p.all.push_back(file);
  p.left.push_back(file);
}

bool load_lazy_libraries() {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  std::vector<std::filesystem::path> now;
  now.swap(p.left);
  for (const std::filesystem::path& file : now) {
    // RTLD_NOW: an unresolved symbol fails here, with a message. Never closed: the registries keep
    // pointers into the library.
    if (!dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL)) {
      const char* why = dlerror();
      throw std::runtime_error("cannot load the node family library " + file.string() + " (" +
                               (why ? why : "unknown reason") + "): rebuild or reinstall spillway");
    }
  }
  if (!now.empty()) Registry::instance().check();
  return !now.empty();
}

std::vector<std::filesystem::path> lazy_libraries() {
  Pending& p = pending();
  const std::lock_guard<std::recursive_mutex> lock(p.mutex);
  return p.all;
}

}  // namespace spillway
