// Helpers for tests that drive the real `spillway` program on real files.
#pragma once

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace spillway::testing {

inline std::string env_or(const char* name, const std::string& fallback = {}) {
  const char* v = std::getenv(name);
  return v ? std::string(v) : fallback;
}

/// The spillway binary and the test plugin, as built (see tests/CMakeLists.txt).
inline std::string spillway_bin() { return env_or("SPILLWAY_BIN", SPILLWAY_BIN_DEFAULT); }
inline std::string test_plugin() { return env_or("SPILLWAY_TEST_PLUGIN", SPILLWAY_TEST_PLUGIN_DEFAULT); }
inline std::filesystem::path source_dir() { return env_or("SPILLWAY_SOURCE_DIR", SPILLWAY_SOURCE_DIR_DEFAULT); }

/// A fresh folder under the system temp dir, removed at the end of the scope.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("spillway-test-" + std::to_string(getpid()) + "-" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& rel) const { return path_ / rel; }

 private:
  std::filesystem::path path_;
};

inline void write_text(const std::filesystem::path& file, const std::string& text) {
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out << text;
}

inline std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct ProcessResult {
  int exit_code = -1;  ///< -signal if killed by a signal
  std::string out, err;
};

/// A child process running spillway with stdout/stderr sent to files.
class Child {
 public:
  /// `launcher`: a command that starts spillway, e.g. {"mpirun", "-n", "2"} (looked up in PATH).
  Child(const std::vector<std::string>& args, const std::filesystem::path& workdir, bool with_plugin = true,
        const std::vector<std::string>& launcher = {}) {
    static int counter = 0;
    out_ = std::filesystem::temp_directory_path() /
           ("spillway-child-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
    std::vector<std::string> argv = launcher;
    argv.push_back(spillway_bin());
    if (with_plugin && !test_plugin().empty()) {
      argv.push_back("--plugin");
      argv.push_back(test_plugin());
    }
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, (out_.string() + ".out").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, (out_.string() + ".err").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addchdir_np(&fa, workdir.c_str());
    int rc = launcher.empty() ? posix_spawn(&pid_, cargv[0], &fa, nullptr, cargv.data(), environ)
                              : posix_spawnp(&pid_, cargv[0], &fa, nullptr, cargv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
  }
  pid_t pid() const { return pid_; }
  ProcessResult wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    ProcessResult r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    r.out = read_text(out_.string() + ".out");
    r.err = read_text(out_.string() + ".err");
    std::error_code ec;
    std::filesystem::remove(out_.string() + ".out", ec);
    std::filesystem::remove(out_.string() + ".err", ec);
    return r;
  }

 private:
  pid_t pid_ = -1;
  std::filesystem::path out_;
};

/// Runs spillway (with the test plugin) in `workdir` and waits for it.
inline ProcessResult run_spillway(const std::vector<std::string>& args, const std::filesystem::path& workdir = ".",
                                  bool with_plugin = true) {
  return Child(args, workdir, with_plugin).wait();
}

/// Waits until a file exists (or the timeout passes); returns whether it appeared.
inline bool wait_for_file(const std::filesystem::path& file, std::chrono::seconds timeout) {
  auto t0 = std::chrono::steady_clock::now();
  while (!std::filesystem::exists(file)) {
    if (std::chrono::steady_clock::now() - t0 > timeout) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

}  // namespace spillway::testing
