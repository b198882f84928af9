#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <thread>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

#include "cli.hpp"
#include "distributed.hpp"
#include "options.hpp"
#include "spillway/exit_cleanup.hpp"
#include "spillway/lazy_libraries.hpp"
#include "spillway/registry.hpp"

namespace fs = std::filesystem;

namespace spillway::cli {

const char* const kGraphOptionsHelp = R"(graph options:
  --set NODE.PARAM=VALUE   override a parameter (VALUE is YAML: 0.5, true, [0, 1, 0], "text"); repeatable
  --target NODE[.PORT]     evaluate this instead of the graph's outputs; repeatable
  --frames FIRST:LAST      inclusive frame range for per-frame nodes (or one FRAME), e.g. 0:999
  --cache-dir DIR          cache folder (default: .spillway/cache beside the graph file)
  --cache MODE             auto (default) | read-only | refresh | off
  --threads N              worker threads (default: all cores); results do not depend on it
  --memory-budget SIZE     in-memory value store, e.g. 2G (default 2G)
  --report FILE            write a JSON report of the run
  --quiet                  no progress and no summary on stderr
)";

std::string Args::value_of(const std::string& option) {
  if (!inline_value.empty()) {
    std::string v = inline_value;
    inline_value.clear();
    return v;
  }
  if (empty()) throw UsageError("option " + option + " needs a value");
  return next();
}

bool parse_graph_option(Args& args, const std::string& option, GraphOptions& out) {
  if (option == "--set") {
    out.overrides.push_back(Override{args.value_of(option)});
  } else if (option == "--target") {
    out.targets.push_back(args.value_of(option));
  } else if (option == "--frames") {
    std::string err;
    auto r = FrameRange::parse(args.value_of(option), &err);
    if (!r) throw UsageError("--frames: " + err);
    out.frames = r;
  } else if (option == "--cache-dir") {
    out.cache_dir = args.value_of(option);
  } else if (option == "--cache") {
    std::string v = args.value_of(option);
    auto m = parse_cache_mode(v);
    if (!m) throw UsageError("--cache: unknown mode '" + v + "'; use auto, read-only, refresh or off");
    out.cache_mode = *m;
  } else if (option == "--threads") {
    std::string v = args.value_of(option);
    char* end = nullptr;
    long n = std::strtol(v.c_str(), &end, 10);
    if (!end || *end || n < 1 || n > 4096) throw UsageError("--threads: expected a positive integer, got '" + v + "'");
    out.threads = static_cast<int>(n);
  } else if (option == "--memory-budget") {
    std::string v = args.value_of(option);
    auto b = parse_size(v);
    if (!b) throw UsageError("--memory-budget: expected a size like 512M or 2G, got '" + v + "'");
    out.memory_budget = *b;
  } else if (option == "--report") {
    out.report_path = args.value_of(option);
  } else if (option == "--quiet" || option == "-q") {
    out.quiet = true;
  } else {
    return false;
  }
  return true;
}

std::string read_option(Args& args) {
  std::string a = args.next();
  auto eq = a.find('=');
  if (a.rfind("--", 0) == 0 && eq != std::string::npos) {
    args.inline_value = a.substr(eq + 1);
    return a.substr(0, eq);
  }
  return a;
}

bool wants_help(const std::string& a) { return a == "--help" || a == "-h"; }

namespace {

// Parses the arguments of a subcommand taking one GRAPH; returns false if --help was printed.
bool parse_graph_command(Args& args, GraphOptions& g, const char* usage, bool takes_run_options,
                         const std::function<bool(Args&, const std::string&)>& extra = {}) {
  while (!args.empty()) {
    if (args.is_option()) {
      std::string option = read_option(args);
      if (wants_help(option)) {
        std::fputs(usage, stdout);
        if (takes_run_options) std::fputs(kGraphOptionsHelp, stdout);
        return false;
      }
      if (extra && extra(args, option)) continue;
      if (takes_run_options ? parse_graph_option(args, option, g)
                            : (option == "--set" && parse_graph_option(args, option, g)))
        continue;
      throw UsageError("unknown option '" + option + "'");
    }
    if (!g.graph.empty()) throw UsageError("unexpected argument '" + args.peek() + "' (one graph file per command)");
    g.graph = args.next();
  }
  if (g.graph.empty()) throw UsageError("missing GRAPH file");
  return true;
}

}  // namespace

namespace {

// Nodes of a library known from its index are checked by their schema alone (lazy_libraries.hpp):
// with the libraries that the nodes named (or, with none, the graph's outputs) need opened, those nodes
// are checked again by their own specs.
GraphIR load_for(const GraphOptions& g, const std::vector<std::string>& targets) {
  GraphIR graph = load_graph(g.graph, Registry::instance(), g.overrides);
  if (open_libraries_for(graph, targets)) graph = load_graph(g.graph, Registry::instance(), g.overrides);
  return graph;
}

/// For `validate`: every node checked by its own library's spec, needed by the targets or not.
GraphIR load_checking_every_node(const GraphOptions& g) {
  const GraphIR first = load_graph(g.graph, Registry::instance(), g.overrides);
  std::vector<std::string> names;
  for (const NodeIR& n : first.nodes) names.push_back(n.name);
  return open_libraries_for(first, names) ? load_graph(g.graph, Registry::instance(), g.overrides) : first;
}

}  // namespace

GraphIR load(const GraphOptions& g) { return load_for(g, g.targets); }

RunOptions to_run_options(const GraphOptions& g, const GraphIR& /*graph*/, ProgressSink* progress) {
  RunOptions o;
  o.targets = g.targets;
  o.frames = g.frames;
  o.cache_dir = g.cache_dir;
  o.cache_mode = g.cache_mode;
  o.threads = g.threads;
  o.memory_budget = g.memory_budget;
  o.progress = progress;
  o.comm = communicator();
  if (o.comm && o.comm->size() > 1 && o.threads == 0) {
    // Ranks on one machine share its cores: each takes its share unless --threads says otherwise.
    int local = 0;
    for (const char* v : {"OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS", "SLURM_NTASKS_PER_NODE"})
      if (const char* e = std::getenv(v); e && std::atoi(e) > 0) {
        local = std::atoi(e);
        break;
      }
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    if (local > 0) o.threads = std::max(1, cores / local);
  }
  return o;
}

void write_file_atomic(const std::string& path, const std::string& content) {
  fs::path p = path;
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  fs::path tmp = p.parent_path() / ("." + p.filename().string() + ".tmp-" + std::to_string(getpid()));
  const exit_cleanup::Tracked tracked(tmp);  // a second Ctrl-C removes it too
  {
    std::ofstream out(tmp, std::ios::binary);
    out << content;
    out.close();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw std::runtime_error("cannot write '" + path + "'");
    }
  }
  fs::rename(tmp, p);
}

int report_error(const std::exception& e) {
  // Every rank of a distributed run loads the same graph: one copy of its errors is enough.
  const bool echo = this_rank() == 0;
  if (auto* ge = dynamic_cast<const GraphError*>(&e)) {
    if (!echo) return kExitUsage;
    for (const auto& d : ge->diagnostics) std::fprintf(stderr, "%s\n", d.str().c_str());
    std::fprintf(stderr, "spillway: %zu error%s; nothing was run\n", ge->diagnostics.size(),
                 ge->diagnostics.size() == 1 ? "" : "s");
    return kExitUsage;
  }
  if (auto* ue = dynamic_cast<const UsageError*>(&e)) {
    if (!echo) return kExitUsage;
    std::fprintf(stderr, "spillway: error: %s (see --help)\n", ue->what());
    return kExitUsage;
  }
  const std::string who = rank_prefix();
  if (auto* re = dynamic_cast<const RunError*>(&e)) {
    std::fprintf(stderr, "spillway: error: %s%s\n", who.c_str(), re->what());
    if (!re->hint.empty()) std::fprintf(stderr, "  hint: %s\n", re->hint.c_str());
    return kExitFailure;
  }
  if (dynamic_cast<const Interrupted*>(&e)) {
    std::fprintf(stderr, "spillway: %sinterrupted; finished cache entries are kept, nothing partial was written\n",
                 who.c_str());
    return kExitFailure;
  }
  std::fprintf(stderr, "spillway: error: %s%s\n", who.c_str(), e.what());
  return kExitFailure;
}

namespace {

// Refused before anything runs: a folder (the report's temporary would land beside it, and the
// rename would fail after the run) and the graph file itself (the report would replace it).
void check_report_path(const GraphOptions& g) {
  if (g.report_path.empty()) return;
  const fs::path p = g.report_path;
  std::error_code ec;
  if (!p.has_filename() || fs::is_directory(p, ec))
    throw UsageError("--report: '" + g.report_path + "' is a folder; give the report a file name, e.g. '" +
                     (p / "report.json").lexically_normal().string() + "'");
  if (fs::equivalent(p, g.graph, ec))
    throw UsageError("--report: '" + g.report_path +
                     "' is the graph file itself, which the report would overwrite; give another file, e.g. 'run.json'");
}

}  // namespace

int cmd_run(Args& args, bool plan_only) {
  const char* usage = plan_only ? "usage: spillway plan GRAPH [graph options]\n\n"
                                  "Shows, node by node, what a run with the same options would do: run, load\n"
                                  "from the cache, not load (everything downstream is cached), or skip (not needed).\n\n"
                                : "usage: spillway run GRAPH [graph options]\n\n"
                                  "Evaluates the graph's outputs (or the --target nodes), computing only what\n"
                                  "they need and what is not in the cache.\n\n";
  GraphOptions g;
  if (!parse_graph_command(args, g, usage, true)) return kExitOk;
  check_report_path(g);
  GraphIR graph = load(g);
  if (plan_only) {
    RunOptions o = to_run_options(g, graph, nullptr);
    RunReport r = plan(graph, o);
    if (this_rank() != 0) return kExitOk;  // under mpirun, rank 0 speaks for all
    std::fputs(r.plan_table().c_str(), stdout);
    for (const auto& w : r.warnings) std::fprintf(stderr, "spillway: warning: %s\n", w.c_str());
    if (!g.report_path.empty()) write_file_atomic(g.report_path, r.to_json());
    return kExitOk;
  }
  cancellation::install_signal_handlers();
  // In a distributed run rank 0 speaks for all: progress, the summary and the report.
  const bool lead = this_rank() == 0;
  TerminalProgress progress(g.quiet || !lead);
  progress.set_prefix(rank_prefix());
  RunOptions o = to_run_options(g, graph, &progress);
  RunReport report;
  int code = kExitOk;
  try {
    report = run(graph, o, &report);
  } catch (const GraphError&) {
    throw;
  } catch (const std::exception& e) {
    progress.finish();
    code = report_error(e);
    if (o.comm && o.comm->size() > 1) {
      // The other ranks may be waiting for this one: stop them all. What finished is in the
      // cache, so a rerun computes only what is missing.
      std::fprintf(stderr, "spillway: %sstopping every rank (%s); rerun to resume from the cache\n",
                   rank_prefix().c_str(), o.comm->describe().c_str());
      std::fflush(stderr);
      o.comm->abort(code);
    }
  }
  progress.finish();
  if (!lead) return code;
  if (!g.report_path.empty()) write_file_atomic(g.report_path, report.to_json());
  if (!g.quiet) std::fputs(report.summary().c_str(), stderr);
  return code;
}

int cmd_validate(Args& args) {
  GraphOptions g;
  auto extra = [&](Args& a, const std::string& option) {
    // Targets and a frame range are checked the way run would use them.
    return (option == "--target" || option == "--frames") && parse_graph_option(a, option, g);
  };
  if (!parse_graph_command(args, g,
                           "usage: spillway validate GRAPH [--set NODE.PARAM=VALUE]... [--target NODE[.PORT]]...\n"
                           "                         [--frames FIRST:LAST]\n\n"
                           "Loads and checks the graph (types, connections, parameters, cycles, the nodes' own\n"
                           "checks) and runs nothing. With --target or --frames it also checks the targets and\n"
                           "that every per-frame node they need has a frame range. The cache is not touched.\n",
                           false, extra))
    return kExitOk;
  GraphIR graph = load_checking_every_node(g);
  if (!g.targets.empty() || g.frames) {
    RunOptions o = to_run_options(g, graph, nullptr);
    o.cache_mode = CacheMode::Off;
    plan(graph, o);  // throws GraphError on a bad target or a missing frame range
  }
  if (this_rank() == 0) std::printf("%s: ok (%zu nodes)\n", g.graph.c_str(), graph.nodes.size());
  return kExitOk;
}

namespace {

std::string param_default(const ParamSpec& p) { return p.default_value ? format_param(*p.default_value) : "required"; }

std::string param_range(const ParamSpec& p, bool markdown = false) {
  if (p.type == ParamType::Enum) {
    std::string s;
    for (const auto& c : enum_choices(p)) s += (s.empty() ? "" : markdown ? ", " : " | ") + (markdown ? "`" + c + "`" : c);
    return s;
  }
  if (!p.min && !p.max) return "";
  return "[" + (p.min ? format_param(*p.min) : std::string("-inf")) + ", " +
         (p.max ? format_param(*p.max) : std::string("inf")) + "]";
}

const char* frames_text(FrameMode m) {
  switch (m) {
    case FrameMode::Static: return "static";
    case FrameMode::PerFrame: return "per frame";
    case FrameMode::Inherit: return "per frame when an input is";
    case FrameMode::Gather: return "once, over the frame range (gathers its per-frame inputs)";
  }
  return "";
}

// The node reference's title and its list of links to the types' sections.
void write_markdown_index(std::ostringstream& os, const std::vector<std::string>& names) {
  os << "# Node reference\n\n"
     << "Generated by `spillway nodes --markdown`; do not edit by hand.\n\n";
  for (const auto& name : names) {
    std::string anchor;
    for (char c : name)
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') anchor += static_cast<char>(std::tolower(c));
    os << "- [`" << name << "`](#" << anchor << ")\n";
  }
  os << "\n";
}

// A node type's section of the node reference (docs/nodes.md).
void write_node_markdown(std::ostringstream& os, const RegisteredNode& n) {
  const NodeSpec& s = n.spec;
  os << "## " << s.type << "\n\n" << s.doc << "\n\n";
  os << "Version " << s.version << "; evaluated " << frames_text(s.frames)
     << "; disk cache " << (s.disk_cache ? "on" : "off (memory only)") << " by default"
     << (s.writes_files ? "; writes files" : "") << "; " << n.origin << ".\n\n";
  if (!s.inputs.empty()) {
    os << "| input | type | doc |\n| --- | --- | --- |\n";
    for (const auto& p : s.inputs)
      os << "| `" << p.name << "`" << (p.optional ? " (optional)" : "") << " | " << p.type << " | " << p.doc << " |\n";
    os << "\n";
  }
  if (!s.outputs.empty()) {
    os << "| output | type | doc |\n| --- | --- | --- |\n";
    for (const auto& p : s.outputs) os << "| `" << p.name << "` | " << p.type << " | " << p.doc << " |\n";
    os << "\n";
  }
  if (!s.params.empty()) {
    os << "| parameter | type | default | range | units | invalidates cache | doc |\n"
       << "| --- | --- | --- | --- | --- | --- | --- |\n";
    for (const auto& p : s.params)
      os << "| `" << p.name << "` | " << to_string(p.type) << " | `" << param_default(p) << "` | " << param_range(p, true)
         << " | " << p.units << " | " << (p.invalidates ? "yes" : "no") << " | " << p.doc << " |\n";
    os << "\n";
  }
}

// A node type as `spillway nodes` lists it.
void write_node_text(std::ostringstream& os, const RegisteredNode& n) {
  const NodeSpec& s = n.spec;
  os << s.type << "  (v" << s.version << ", " << frames_text(s.frames) << ", " << n.origin << ")\n";
  if (!s.doc.empty()) os << "  " << s.doc << "\n";
  for (const auto& p : s.inputs)
    os << "  in   " << p.name << ": " << p.type << (p.optional ? " (optional)" : "") << "\n";
  for (const auto& p : s.outputs) os << "  out  " << p.name << ": " << p.type << "\n";
  for (const auto& p : s.params) {
    os << "  param " << p.name << ": " << to_string(p.type) << " = " << param_default(p);
    std::string r = param_range(p);
    if (!r.empty()) os << " " << r;
    if (!p.units.empty()) os << " " << p.units;
    if (!p.doc.empty()) os << "  — " << p.doc;
    os << "\n";
  }
  os << "\n";
}

}  // namespace

int cmd_nodes(Args& args) {
  bool markdown = false;
  std::vector<std::string> only;
  while (!args.empty()) {
    std::string a = args.next();
    if (wants_help(a)) {
      std::fputs("usage: spillway [--plugin LIB.so] nodes [--markdown] [TYPE...]\n\n"
                 "Lists the registered node types with their ports and parameters.\n"
                 "--markdown writes the node reference (docs/nodes.md).\n",
                 stdout);
      return kExitOk;
    }
    if (a == "--markdown") markdown = true;
    else if (a.rfind("-", 0) == 0) throw UsageError("unknown option '" + a + "'");
    else only.push_back(a);
  }
  const Registry& reg = Registry::instance();
  for (const auto& t : only)
    if (!reg.find(t)) {
      auto m = did_you_mean(t, reg.names());
      throw UsageError("unknown node type '" + t + "'" + (m ? "; did you mean '" + *m + "'?" : ""));
    }
  std::vector<std::string> names = only.empty() ? reg.names() : only;
  std::ostringstream os;
  if (markdown) write_markdown_index(os, names);
  for (const auto& name : names) {
    if (markdown) write_node_markdown(os, *reg.find(name));
    else write_node_text(os, *reg.find(name));
  }
  std::fputs(os.str().c_str(), stdout);
  return kExitOk;
}

int cmd_dot(Args& args) {
  GraphOptions g;
  std::string out_path;
  auto extra = [&](Args& a, const std::string& option) {
    if (option == "-o" || option == "--output") {
      out_path = a.value_of(option);
      return true;
    }
    return false;
  };
  if (!parse_graph_command(args, g,
                           "usage: spillway dot GRAPH [--set ...] [-o FILE]\n\n"
                           "Writes the graph in Graphviz form (render with: dot -Tpng FILE -o graph.png).\n"
                           "Per-frame nodes have a double border; graph outputs are filled.\n",
                           false, extra))
    return kExitOk;
  GraphIR graph = load_checking_every_node(g);
  std::set<std::size_t> outputs;
  for (const auto& t : graph.outputs) outputs.insert(t.node);
  auto esc = [](const std::string& s) {
    std::string r;
    for (char c : s) r += (c == '"' || c == '\\') ? std::string("\\") + c : std::string(1, c);
    return r;
  };
  std::ostringstream os;
  os << "digraph \"" << esc(graph.file.filename().string()) << "\" {\n  rankdir=LR;\n  node [shape=box, fontname=\"Helvetica\"];\n";
  for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
    const auto& n = graph.nodes[i];
    os << "  \"" << esc(n.name) << "\" [label=\"" << esc(n.name) << "\\n" << esc(n.type) << "\"";
    if (n.per_frame) os << ", peripheries=2";
    if (outputs.count(i)) os << ", style=filled, fillcolor=\"#cde4ff\"";
    os << "];\n";
  }
  for (const auto& n : graph.nodes)
    for (const auto& e : n.inputs)
      os << "  \"" << esc(graph.nodes[e.source].name) << "\" -> \"" << esc(n.name) << "\" [label=\""
         << esc(e.source_port + " → " + e.port) << "\", fontsize=10];\n";
  os << "}\n";
  if (out_path.empty()) std::fputs(os.str().c_str(), stdout);
  else write_file_atomic(out_path, os.str());
  return kExitOk;
}

namespace {
// `cache verify`: every entry read whole, whatever its stamp says (docs/formats.md, "Verification stamps").
int verify_cache(const DiskCache& cache, const std::string& dir) {
  std::size_t good = 0, bad = 0;
  for (const auto& e : cache.list()) {
    std::string why;
    if (cache.verify(e.manifest.node_type, e.manifest.key, &why)) {
      ++good;
      continue;
    }
    ++bad;
    std::printf("damaged: %s/%s (node '%s'%s): %s\n", e.manifest.node_type.c_str(), e.manifest.key.c_str(),
                e.manifest.node_name.c_str(),
                e.manifest.frame ? (", frame " + std::to_string(*e.manifest.frame)).c_str() : "", why.c_str());
  }
  std::printf("%zu entries verified, %zu damaged in %s\n", good + bad, bad, dir.c_str());
  return bad == 0 ? kExitOk : kExitFailure;
}
}  // namespace

int cmd_cache(Args& args) {
  const char* usage =
      "usage: spillway cache ls    [--cache-dir DIR | GRAPH] [--json]\n"
      "       spillway cache gc    --max-size SIZE [--cache-dir DIR | GRAPH]\n"
      "       spillway cache clear [--cache-dir DIR | GRAPH]\n"
      "       spillway cache verify [--cache-dir DIR | GRAPH]\n\n"
      "The cache folder is --cache-dir, or .spillway/cache beside GRAPH, or ./.spillway/cache.\n"
      "gc removes least recently used entries until the cache is at most SIZE (e.g. 10G).\n"
      "verify reads every entry's data whole and checks it against its checksum, whatever its\n"
      "verification stamp says (a damaged entry is listed, and recomputed by the next run).\n";
  if (args.empty()) throw UsageError("missing cache command: ls, gc, clear or verify");
  std::string sub = args.next();
  if (wants_help(sub)) {
    std::fputs(usage, stdout);
    return kExitOk;
  }
  if (sub != "ls" && sub != "gc" && sub != "clear" && sub != "verify")
    throw UsageError("unknown cache command '" + sub + "'; use ls, gc, clear or verify");
  std::string dir, graph_file;
  std::optional<std::uint64_t> max_size;
  bool json_out = false;
  while (!args.empty()) {
    if (args.is_option()) {
      std::string option = read_option(args);
      if (wants_help(option)) {
        std::fputs(usage, stdout);
        return kExitOk;
      }
      if (option == "--cache-dir") dir = args.value_of(option);
      else if (option == "--max-size" && sub == "gc") {
        std::string v = args.value_of(option);
        max_size = parse_size(v);
        if (!max_size) throw UsageError("--max-size: expected a size like 500M or 10G, got '" + v + "'");
      } else if (option == "--json" && sub == "ls") json_out = true;
      else throw UsageError("unknown option '" + option + "' for cache " + sub);
    } else {
      if (!graph_file.empty()) throw UsageError("unexpected argument '" + args.peek() + "'");
      graph_file = args.next();
    }
  }
  if (sub == "gc" && !max_size) throw UsageError("cache gc needs --max-size SIZE");
  if (dir.empty())
    dir = graph_file.empty() ? ".spillway/cache" : (fs::absolute(graph_file).parent_path() / ".spillway" / "cache").string();
  DiskCache cache(dir, CacheMode::Auto);
  if (sub == "ls") {
    auto entries = cache.list();
    std::uint64_t total = 0;
    if (json_out) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& e : entries) {
        j.push_back({{"node_type", e.manifest.node_type}, {"node", e.manifest.node_name}, {"key", e.manifest.key},
                     {"frame", e.manifest.frame ? nlohmann::json(*e.manifest.frame) : nlohmann::json(nullptr)},
                     {"bytes", e.disk_bytes}, {"compute_seconds", e.manifest.compute_seconds},
                     {"created", e.manifest.created}});
      }
      std::printf("%s\n", j.dump(2).c_str());
      return kExitOk;
    }
    std::printf("%-20s %-20s %-8s %-34s %10s %10s\n", "TYPE", "NODE", "FRAME", "KEY", "SIZE", "COMPUTE");
    for (const auto& e : entries) {
      total += e.disk_bytes;
      std::printf("%-20s %-20s %-8s %-34s %10s %9.3fs\n", e.manifest.node_type.c_str(), e.manifest.node_name.c_str(),
                  e.manifest.frame ? std::to_string(*e.manifest.frame).c_str() : "-", e.manifest.key.c_str(),
                  format_bytes(e.disk_bytes).c_str(), e.manifest.compute_seconds);
    }
    std::printf("%zu entries, %s in %s\n", entries.size(), format_bytes(total).c_str(), dir.c_str());
  } else if (sub == "verify") {
    return verify_cache(cache, dir);
  } else if (sub == "gc") {
    std::uint64_t freed = cache.gc(*max_size);
    std::printf("freed %s in %s\n", format_bytes(freed).c_str(), dir.c_str());
  } else {
    std::size_t n = cache.clear();
    std::printf("removed %zu entries from %s\n", n, dir.c_str());
  }
  return kExitOk;
}

}  // namespace spillway::cli
