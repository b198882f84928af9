// spillway: runs Spillway graph files headless.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "cli.hpp"
#include "distributed.hpp"
#include "spillway/lazy_libraries.hpp"
#include "spillway/registry.hpp"
#include "spillway/version.hpp"

namespace {

const char* const kUsage = R"(spillway — endless procedural water from a database of simulated particles

usage: spillway [--plugin LIB.so]... COMMAND [ARGS]

commands:
  run GRAPH        evaluate the graph's outputs (or --target nodes) and write them
  plan GRAPH       show which nodes would run, hit the cache, or be skipped
  validate GRAPH   load and check a graph without running anything
  nodes            list node types with their ports and parameters (--markdown for docs)
  formats          list the file formats the Writer writes, and what each holds
  sweep GRAPH      run a grid of parameter values and tabulate times and metrics
  cache CMD        ls | gc --max-size SIZE | clear | verify
  dot GRAPH        write the graph in Graphviz dot form

Every command takes --help. Plugins load from --plugin and from the folders in
SPILLWAY_PLUGIN_PATH (':'-separated). Exit codes: 0 success, 2 invalid usage or
graph, 1 failure while running.
)";

int dispatch(const std::string& command, spillway::cli::Args& args);

/// The node families loaded on demand (nodes/CMakeLists.txt), from the lib/ folder beside the
/// program's bin/ (the build tree and an installation alike).
void add_lazy_families() {
  std::error_code ec;
  const std::filesystem::path program = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return;  // then nothing is lazy: every lookup that misses stays a miss, with its message
  const std::filesystem::path lib = program.parent_path().parent_path() / "lib";
  const std::string files = SPILLWAY_LAZY_FAMILIES;
  for (std::size_t start = 0; start < files.size();) {
    const std::size_t end = std::min(files.find(':', start), files.size());
    if (end > start) spillway::add_lazy_library(lib / files.substr(start, end - start));
    start = end + 1;
  }
}

// A frame's values are a few MB (an endless river frame's columns 1.5 MB, in blocks of 0.2-0.5 MB),
// allocated for each frame and freed once its consumers have read it. glibc's malloc gives blocks
// above its mmap threshold (128 KiB at first, raised as such blocks are freed) fresh pages of their
// own, and trims the freed top of its heaps past a threshold (twice the mmap one): each frame's values
// were then new memory often enough that the kernel's page faults and zeroing took 30-50% of a
// 1,000-frame FrameAssembly run's CPU (perf stat: 20,000-80,000 faults per 1,000 river frames, 10,000
// with the thresholds fixed). So for the whole process: blocks under 8 MiB come from the heaps, and
// up to 32 MiB freed at a heap's top is kept for the next frame. No result depends on it.
void keep_freed_frames() {
#if defined(__GLIBC__)
  (void)mallopt(M_MMAP_THRESHOLD, 8 << 20);
  (void)mallopt(M_TRIM_THRESHOLD, 32 << 20);
#endif
}
}  // namespace

int main(int argc, char** argv) {
  keep_freed_frames();
  using namespace spillway;
  using namespace spillway::cli;
  std::vector<std::string> rest;
  std::vector<std::string> plugins;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--plugin" && i + 1 < argc) {
      plugins.push_back(argv[++i]);
    } else if (a.rfind("--plugin=", 0) == 0) {
      plugins.push_back(a.substr(9));
    } else {
      rest.push_back(a);
    }
  }
  try {
    Registry::instance().check();
    add_lazy_families();
    // Built-in nodes, types and formats come before a plugin's (the first registration of a format
    // or type wins): the names of a family with an index are reserved by it, and with plugins the
    // families without one are loaded first.
    const char* plugin_path = std::getenv("SPILLWAY_PLUGIN_PATH");
    if (!plugins.empty() || (plugin_path && *plugin_path)) spillway::load_unindexed_lazy_libraries();
    if (plugin_path) Registry::instance().load_plugin_path(plugin_path);
    for (const auto& p : plugins) Registry::instance().load_plugin(p);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spillway: error: %s\n", e.what());
    return kExitUsage;
  }
  // `spillway help CMD` is `spillway CMD --help`.
  if (rest.size() >= 2 && rest[0] == "help") rest = {rest[1], "--help"};
  if (rest.empty() || rest[0] == "--help" || rest[0] == "-h" || rest[0] == "help") {
    std::fputs(kUsage, rest.empty() ? stderr : stdout);
    return rest.empty() ? kExitUsage : kExitOk;
  }
  if (rest[0] == "--version") {
    std::printf("spillway %s\n", spillway::version());  // the project's version, from CMakeLists.txt
    return kExitOk;
  }
  std::string command = rest[0];
  Args args(std::vector<std::string>(rest.begin() + 1, rest.end()));
  try {
    start_distributed(&argc, &argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spillway: error: %s\n", e.what());
    return kExitUsage;
  }
  const int code = dispatch(command, args);
  stop_distributed();
  return code;
}

namespace {

int dispatch(const std::string& command, spillway::cli::Args& args) {
  using namespace spillway;
  using namespace spillway::cli;
  try {
    if (command == "run") return cmd_run(args, false);
    if (command == "plan") return cmd_run(args, true);
    if (command == "validate") return cmd_validate(args);
    if (command == "nodes") return cmd_nodes(args);
    if (command == "formats") return cmd_formats(args);
    if (command == "dot") return cmd_dot(args);
    if (command == "cache") return cmd_cache(args);
    if (command == "sweep") return cmd_sweep(args);
    std::vector<std::string> known = {"run", "plan", "validate", "nodes", "formats", "sweep", "cache", "dot"};
    std::string hint;
    if (auto m = did_you_mean(command, known)) hint = " (did you mean '" + *m + "'?)";
    std::fprintf(stderr, "spillway: error: unknown command '%s'%s\n\n%s", command.c_str(), hint.c_str(), kUsage);
    return kExitUsage;
  } catch (const std::exception& e) {
    return report_error(e);
  }
}

}  // namespace
