#include "spillway/progress.hpp"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <mutex>

namespace spillway {

namespace {
std::atomic<bool> g_cancel{false};
std::mutex g_draw_mutex;

extern "C" void on_signal(int sig) {
  if (g_cancel.load()) {
    // Second signal: the user insists. Restore the default action and re-raise.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_cancel.store(true);
  static const char msg[] = "\nspillway: interrupted, stopping cleanly (press Ctrl-C again to kill)\n";
  ssize_t ignored = write(STDERR_FILENO, msg, sizeof(msg) - 1);
  (void)ignored;
}
}  // namespace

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

TerminalProgress::TerminalProgress(bool quiet) : tty_(isatty(STDERR_FILENO) != 0), quiet_(quiet) {}
TerminalProgress::~TerminalProgress() { finish(); }

void TerminalProgress::draw(const std::string& text) {
  if (!tty_ || quiet_) return;
  auto now = std::chrono::steady_clock::now().time_since_epoch();
  std::int64_t ns = std::chrono::duration_cast<std::chrono::nanoseconds>(now).count();
  std::lock_guard lock(g_draw_mutex);
  if (ns - last_draw_ns_ < 100'000'000) return;  // 10 redraws a second is plenty
  last_draw_ns_ = ns;
  std::fprintf(stderr, "\r\033[K%s", text.c_str());
  std::fflush(stderr);
  line_shown_ = true;
}

void TerminalProgress::node_progress(const std::string& node, double fraction) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "[%s] %5.1f%%", node.c_str(), 100.0 * fraction);
  draw(buf);
}

void TerminalProgress::frames_progress(std::int64_t done, std::int64_t total) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "frames %lld/%lld", static_cast<long long>(done), static_cast<long long>(total));
  draw(buf);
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
}

}  // namespace spillway
