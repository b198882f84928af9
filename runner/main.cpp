// spillway: runs Spillway graph files headless.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "cli.hpp"
#include "distributed.hpp"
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
  cache CMD        ls | gc --max-size SIZE | clear
  dot GRAPH        write the graph in Graphviz dot form

Every command takes --help. Plugins load from --plugin and from the folders in
SPILLWAY_PLUGIN_PATH (':'-separated). Exit codes: 0 success, 2 invalid usage or
graph, 1 failure while running.
)";

int dispatch(const std::string& command, spillway::cli::Args& args);

}  // namespace

int main(int argc, char** argv) {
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
    if (const char* path = std::getenv("SPILLWAY_PLUGIN_PATH")) Registry::instance().load_plugin_path(path);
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
