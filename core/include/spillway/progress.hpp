// Cancellation and progress: how a long run reports what it is doing and stops cleanly.
#pragma once

#include <cstdint>
#include <string>

namespace spillway {

/// Process-wide interruption flag. The runner's SIGINT handler sets it; the
/// executor and ComputeContext::progress poll it and unwind with Cancelled.
namespace cancellation {
void request() noexcept;  ///< async-signal-safe
bool requested() noexcept;
void reset() noexcept;
/// Installs a SIGINT/SIGTERM handler that calls request(); a second signal kills the process.
void install_signal_handlers();
}  // namespace cancellation

/// Receives progress; implementations must be thread-safe (frames run in parallel).
class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void node_progress(const std::string& node, double fraction) = 0;
  virtual void frames_progress(std::int64_t done, std::int64_t total) = 0;
  virtual void warning(const std::string& message) = 0;
};

/// Draws a one-line progress bar on stderr when it is a terminal; warnings always go to stderr.
class TerminalProgress final : public ProgressSink {
 public:
  explicit TerminalProgress(bool quiet = false);
  ~TerminalProgress() override;
  void node_progress(const std::string& node, double fraction) override;
  void frames_progress(std::int64_t done, std::int64_t total) override;
  void warning(const std::string& message) override;
  void finish();  ///< clears the progress line
  /// Put before every warning, e.g. "rank 1 of 4: " in a distributed run.
  void set_prefix(std::string prefix) { prefix_ = std::move(prefix); }

 private:
  std::string prefix_;
  void draw(const std::string& text);
  bool tty_ = false;
  bool quiet_ = false;
  bool line_shown_ = false;
  std::int64_t last_draw_ns_ = 0;
};

}  // namespace spillway
