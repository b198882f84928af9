// Cancellation and progress: how a long run reports what it is doing and stops cleanly.
#pragma once

#include <cstdint>
#include <map>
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

/// Draws a one-line progress bar on stderr when it is a terminal, with the time elapsed since it
/// was made, the rate and the time left ("frames 120/300  0:42 elapsed  2.9 frames/s  ETA 1:02");
/// warnings always go to stderr.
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
  std::int64_t start_ns_ = 0;  ///< when the progress began (the run), for the elapsed time
  // The first report of the frames and of each node: rates are measured from there, so that
  // the static nodes before the frames do not count as time spent on them.
  std::int64_t frames_first_ns_ = -1;
  std::int64_t frames_first_done_ = 0;
  std::int64_t frames_done_ = 0, frames_total_ = 0;  ///< the latest report
  /// "frames 120/300  0:42 elapsed  2.9 frames/s  ETA 1:02" at `ns`; the caller holds the draw lock.
  std::string frames_text(std::int64_t ns) const;
  struct NodeClock {
    std::int64_t first_ns = 0;  ///< the first report of the node's current item
    double first_fraction = 0, last_fraction = 0;
  };
  std::map<std::string, NodeClock> node_clocks_;  ///< by node name
};

}  // namespace spillway
