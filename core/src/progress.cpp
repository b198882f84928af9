#include "spillway/progress.hpp"

#include <limits.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <mutex>

#include "spillway/exit_cleanup.hpp"

namespace spillway {

namespace {
std::atomic<bool> g_cancel{false};
std::atomic<int> g_signals{0};  ///< SIGINT/SIGTERM received; apart from g_cancel, which code may set
std::mutex g_draw_mutex;

// The files a second signal removes. A slot is free (0), being filled (1), tracked (2), or taken
// by the exiting handler (3): once taken nobody refills it, so the handler never reads a path
// that is changing under it, and an untrack that loses the race waits for the _exit.
constexpr int kSlots = 256;
struct Slot {
  std::atomic<int> state{0};
  // Initialised, so that the table is constant-initialised (all zero, in .bss): else every start
  // runs a static initialiser that writes each slot's state, faulting in 256 pages (1 MiB), some
  // 3-4 ms of a start on this VM (issue 16).
  char path[PATH_MAX]{};
};
Slot g_slots[kSlots];

void unlink_tracked() noexcept {
  for (Slot& slot : g_slots) {
    int tracked = 2;
    if (slot.state.compare_exchange_strong(tracked, 3)) ::unlink(slot.path);
  }
}

void say(const char* text) noexcept {
  ssize_t ignored = write(STDERR_FILENO, text, std::strlen(text));
  (void)ignored;
}

extern "C" void on_signal(int sig) {
  if (g_signals.fetch_add(1) > 0) {
    // Second signal: the user insists. No unwinding, no report: remove the outputs being
    // written and exit now, 128 + the signal as a shell reports it.
    unlink_tracked();
    say("\nspillway: interrupted again, exiting at once: no report written; outputs being written were "
        "removed, finished files and cache entries are kept\n");
    ::_exit(128 + sig);
  }
  g_cancel.store(true);
  say("\nspillway: interrupted, stopping cleanly (press Ctrl-C again to exit at once)\n");
}
}  // namespace

namespace exit_cleanup {
int track(const std::filesystem::path& file) noexcept {
  const std::string& text = file.native();
  if (text.size() >= PATH_MAX) return -1;
  for (int i = 0; i < kSlots; ++i) {
    int free = 0;
    if (!g_slots[i].state.compare_exchange_strong(free, 1)) continue;
    std::memcpy(g_slots[i].path, text.c_str(), text.size() + 1);
    g_slots[i].state.store(2);
    return i;
  }
  return -1;
}

void untrack(int slot) noexcept {
  if (slot < 0 || slot >= kSlots) return;
  int tracked = 2;
  if (g_slots[slot].state.compare_exchange_strong(tracked, 0)) return;
  while (true) pause();  // the handler took it and is exiting the process
}
}  // namespace exit_cleanup

namespace cancellation {
void request() noexcept { g_cancel.store(true); }
bool requested() noexcept { return g_cancel.load(std::memory_order_relaxed); }
void reset() noexcept { g_cancel.store(false); }
void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
}  // namespace cancellation

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// "42s", "3:07", "1:02:09": short, and minutes:seconds where a glance wants them.
std::string clock_text(double seconds) {
  if (!(seconds >= 0) || seconds > 1e7) return "--";
  const auto s = static_cast<long long>(seconds + 0.5);
  char buf[32];
  if (s < 60) std::snprintf(buf, sizeof buf, "%llds", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%lld:%02lld", s / 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", s / 3600, s / 60 % 60, s % 60);
  return buf;
}

// Rates are only shown once there is a second of evidence: the first items say little.
constexpr std::int64_t kRateAfterNs = 1'000'000'000;

}  // namespace

TerminalProgress::TerminalProgress(bool quiet)
    : tty_(isatty(STDERR_FILENO) != 0), quiet_(quiet), start_ns_(now_ns()) {}
TerminalProgress::~TerminalProgress() { finish(); }

void TerminalProgress::draw(const std::string& text) {
  if (!tty_ || quiet_) return;
  const std::int64_t ns = now_ns();
  std::lock_guard lock(g_draw_mutex);
  if (ns - last_draw_ns_ < 100'000'000) return;  // 10 redraws a second is plenty
  last_draw_ns_ = ns;
  std::fprintf(stderr, "\r\033[K%s", text.c_str());
  std::fflush(stderr);
  line_shown_ = true;
}

std::string TerminalProgress::frames_text(std::int64_t ns) const {
  std::string rate = "-- frames/s", eta = "--";
  const double seconds = 1e-9 * static_cast<double>(ns - frames_first_ns_);
  if (ns - frames_first_ns_ >= kRateAfterNs && frames_done_ > frames_first_done_) {
    const double per_second = static_cast<double>(frames_done_ - frames_first_done_) / seconds;
    char buf[64];
    std::snprintf(buf, sizeof buf, per_second >= 10 ? "%.0f frames/s" : "%.2g frames/s", per_second);
    rate = buf;
    eta = clock_text(static_cast<double>(frames_total_ - frames_done_) / per_second);
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "frames %lld/%lld  %s elapsed  %s  ETA %s", static_cast<long long>(frames_done_),
                static_cast<long long>(frames_total_), clock_text(1e-9 * static_cast<double>(ns - start_ns_)).c_str(),
                rate.c_str(), eta.c_str());
  return buf;
}

void TerminalProgress::node_progress(const std::string& node, double fraction) {
  if (!tty_ || quiet_) return;
  const std::int64_t ns = now_ns();
  char buf[320];
  {
    std::lock_guard lock(g_draw_mutex);
    if (frames_first_ns_ >= 0) {
      // Once frames finish, their count, rate and ETA lead; a slow frame's node says how far it is.
      std::snprintf(buf, sizeof buf, "%s  [%s] %.0f%%", frames_text(ns).c_str(), node.c_str(), 100.0 * fraction);
    } else {
      // A node's rate is its fraction per second since the first report of its item (a solver's
      // steps); a fraction going back is the node's next item (a per-frame node), timed afresh.
      NodeClock& c = node_clocks_.try_emplace(node, NodeClock{ns, fraction, fraction}).first->second;
      if (fraction < c.last_fraction) c = NodeClock{ns, fraction, fraction};
      c.last_fraction = fraction;
      const double seconds = 1e-9 * static_cast<double>(ns - c.first_ns);
      const std::string eta = ns - c.first_ns >= kRateAfterNs && fraction > c.first_fraction
                                  ? clock_text((1.0 - fraction) * seconds / (fraction - c.first_fraction))
                                  : std::string("--");
      std::snprintf(buf, sizeof buf, "[%s] %5.1f%%  %s elapsed  ETA %s", node.c_str(), 100.0 * fraction,
                    clock_text(1e-9 * static_cast<double>(ns - start_ns_)).c_str(), eta.c_str());
    }
  }
  draw(buf);
}

void TerminalProgress::frames_progress(std::int64_t done, std::int64_t total) {
  if (!tty_ || quiet_) return;
  const std::int64_t ns = now_ns();
  std::string text;
  {
    std::lock_guard lock(g_draw_mutex);
    if (frames_first_ns_ < 0) {
      frames_first_ns_ = ns;
      frames_first_done_ = done;
    }
    frames_done_ = done;
    frames_total_ = total;
    text = frames_text(ns);
    if (done == total) last_draw_ns_ = 0;  // the last count always shows, whatever was drawn just before
  }
  draw(text);
}

void TerminalProgress::warning(const std::string& message) {
  std::lock_guard lock(g_draw_mutex);
  if (line_shown_) std::fprintf(stderr, "\r\033[K");
  line_shown_ = false;
  std::fprintf(stderr, "spillway: warning: %s%s\n", prefix_.c_str(), message.c_str());
}

void TerminalProgress::finish() {
  std::lock_guard lock(g_draw_mutex);
  if (line_shown_) std::fprintf(stderr, "\r\033[K");
  line_shown_ = false;
  // A sweep draws its points' runs on one line in turn: each is timed from its own start.
  start_ns_ = now_ns();
  frames_first_ns_ = -1;
  node_clocks_.clear();
}

}  // namespace spillway
