// What a second Ctrl-C removes on its way out. The first SIGINT/SIGTERM asks the run to stop
// cleanly; the second exits at once from the signal handler, where nothing may allocate, lock or
// unwind. Output temporaries being written at that moment would be left behind, so their writers
// register them here, and the handler unlinks them (unlink is async-signal-safe) before _exit.
#pragma once

#include <filesystem>

namespace spillway::exit_cleanup {

/// Registers `file` to be unlinked if the process exits at a second signal; returns its slot, or
/// -1 when the table is full or the path too long (then a later run reclaims the file instead).
int track(const std::filesystem::path& file) noexcept;

/// Forgets slot `slot` (from track; -1 is ignored): the file was committed or removed.
void untrack(int slot) noexcept;

/// Registers a file for the scope of this object.
class Tracked {
 public:
  explicit Tracked(const std::filesystem::path& file) noexcept : slot_(track(file)) {}
  ~Tracked() { untrack(slot_); }
  Tracked(const Tracked&) = delete;
  Tracked& operator=(const Tracked&) = delete;

 private:
  int slot_;
};

}  // namespace spillway::exit_cleanup
