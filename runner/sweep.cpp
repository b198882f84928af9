// spillway sweep: the instrument behind every "error against run time" figure.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli.hpp"
#include "distributed.hpp"
#include "options.hpp"
#include "spillway/json_text.hpp"

namespace spillway::cli {

namespace {

struct Axis {
  std::string target;  // node.param
  std::vector<std::string> values;
};

// "node.param=v1,v2,..." — commas inside [...] belong to a list value.
Axis parse_vary(const std::string& text) {
  auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || text.find('.') > eq)
    throw UsageError("--vary expects NODE.PARAM=V1,V2,..., got '" + text + "'");
  Axis a{text.substr(0, eq), {}};
  std::string cur;
  int depth = 0;
  for (char c : text.substr(eq + 1)) {
    if (c == '[') ++depth;
    if (c == ']') --depth;
    if (c == ',' && depth == 0) {
      a.values.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  a.values.push_back(cur);
  for (const auto& v : a.values)
    if (v.empty()) throw UsageError("--vary " + a.target + ": empty value in '" + text + "'");
  return a;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string r = "\"";
  for (char c : s) r += c == '"' ? std::string("\"\"") : std::string(1, c);
  return r + "\"";
}

// A varied value as JSON, typed as the parameter is (as the loader parsed it for this point).
nlohmann::json typed_value(const GraphIR& graph, const std::string& target, const std::string& text) {
  auto dot = target.find('.');
  auto node = graph.find(target.substr(0, dot));
  if (node) {
    auto it = graph.nodes[*node].params.find(target.substr(dot + 1));
    if (it != graph.nodes[*node].params.end()) {
      nlohmann::json j;
      std::visit([&](const auto& v) { j = v; }, it->second.value);
      if (j.is_number_float() && !std::isfinite(j.get<double>())) return text;
      return j;
    }
  }
  return text;
}

std::string number_text(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

const char* const kSweepUsage =
    "usage: spillway sweep GRAPH --vary NODE.PARAM=V1,V2,... [--vary ...] [--out PREFIX] [graph options]\n\n"
    "Runs the graph once for every combination of the --vary values (the last --vary varies\n"
    "fastest), reusing the cache for stages a point does not change, and writes PREFIX.csv and\n"
    "PREFIX.json (default PREFIX: sweep): one row per point with the values, each node's status,\n"
    "wall and compute seconds, and the mean of each metric it published.\n\n";

struct SweepArgs {
  GraphOptions g;
  std::vector<Axis> axes;
  std::string out_prefix = "sweep";
};

void print_sweep_help() {
  std::fputs(kSweepUsage, stdout);
  // The shared options, less --report: a sweep writes its own table.
  std::string options = kGraphOptionsHelp;
  auto at = options.find("  --report");
  if (at != std::string::npos) options.erase(at, options.find('\n', at) - at + 1);
  std::fputs(options.c_str(), stdout);
}

// Returns false when --help was printed.
bool parse_sweep_args(Args& args, SweepArgs& s) {
  while (!args.empty()) {
    if (args.is_option()) {
      const std::string option = read_option(args);
      if (wants_help(option)) {
        print_sweep_help();
        return false;
      }
      if (option == "--report")
        throw UsageError("sweep writes its own table (--out PREFIX gives PREFIX.csv and PREFIX.json); --report is for run");
      if (option == "--vary") s.axes.push_back(parse_vary(args.value_of(option)));
      else if (option == "--out") s.out_prefix = args.value_of(option);
      else if (!parse_graph_option(args, option, s.g)) throw UsageError("unknown option '" + option + "'");
    } else {
      if (!s.g.graph.empty()) throw UsageError("unexpected argument '" + args.peek() + "'");
      s.g.graph = args.next();
    }
  }
  if (s.g.graph.empty()) throw UsageError("missing GRAPH file");
  if (s.axes.empty()) throw UsageError("sweep needs at least one --vary NODE.PARAM=V1,V2,...");
  return true;
}

// Every combination of the axes' values, the last axis varying fastest.
std::vector<std::vector<std::string>> grid_points(const std::vector<Axis>& axes) {
  std::vector<std::vector<std::string>> points{{}};
  for (const auto& axis : axes) {
    std::vector<std::vector<std::string>> next;
    for (const auto& p : points)
      for (const auto& v : axis.values) {
        auto q = p;
        q.push_back(v);
        next.push_back(q);
      }
    points = std::move(next);
  }
  return points;
}

// The graph of every point, each loaded and validated (before anything runs).
std::vector<GraphIR> load_points(const SweepArgs& s, const std::vector<std::vector<std::string>>& points) {
  std::vector<GraphIR> graphs;
  for (const auto& p : points) {
    GraphOptions gp = s.g;
    for (std::size_t k = 0; k < s.axes.size(); ++k) gp.overrides.push_back(Override{s.axes[k].target + "=" + p[k]});
    graphs.push_back(load(gp));
  }
  return graphs;
}

// Runs one point as a one-process run into `r`; returns its status ("ok" or "failed", the
// error reported and `code` set), or nothing when interrupted. A GraphError is thrown on.
std::optional<std::string> run_point(const GraphIR& graph, const GraphOptions& g, TerminalProgress& progress,
                                     MemoryStore& memory, RunReport& r, int& code) {
  RunOptions o = to_run_options(g, graph, &progress);
  o.comm = nullptr;  // a point is one process's run
  o.memory = &memory;
  try {
    r = run(graph, o, &r);
  } catch (const GraphError&) {
    throw;
  } catch (const Interrupted& e) {
    progress.finish();
    code = report_error(e);
    return std::nullopt;
  } catch (const std::exception& e) {
    progress.finish();
    report_error(e);
    code = kExitFailure;
    return "failed";
  }
  return "ok";
}

// The sweep's table: a row per point, as CSV cells and as JSON, and the CSV's columns in
// the order they first appear.
class SweepTable {
 public:
  explicit SweepTable(const std::vector<Axis>& axes) {
    add_col("point");
    for (const auto& a : axes) add_col(a.target);
    add_col("status");
    add_col("wall_seconds");
    fixed_columns_ = columns_.size();
  }

  void add(std::size_t i, const std::vector<Axis>& axes, const std::vector<std::string>& point, const GraphIR& graph,
           const std::string& status, const RunReport& r);
  // Under mpirun: every rank's rows to every rank, then the table in point order, as one process makes it.
  void gather(Communicator& comm, int& code);
  std::string csv() const;
  const nlohmann::json& rows() const { return rows_; }
  std::size_t size() const { return csv_rows_.size(); }

 private:
  void add_col(const std::string& c) {
    if (std::find(columns_.begin(), columns_.end(), c) == columns_.end()) columns_.push_back(c);
  }

  nlohmann::json rows_ = nlohmann::json::array();
  std::vector<std::string> columns_;
  std::size_t fixed_columns_ = 0;
  std::vector<std::map<std::string, std::string>> csv_rows_;
  std::vector<std::vector<std::string>> row_columns_;  // the node columns each row added, in order
};

void SweepTable::add(std::size_t i, const std::vector<Axis>& axes, const std::vector<std::string>& point,
                     const GraphIR& graph, const std::string& status, const RunReport& r) {
  std::map<std::string, std::string> row;
  nlohmann::json jrow;
  row["point"] = std::to_string(i);
  jrow["point"] = i;
  for (std::size_t k = 0; k < axes.size(); ++k) {
    row[axes[k].target] = point[k];
    jrow["params"][axes[k].target] = typed_value(graph, axes[k].target, point[k]);
  }
  row["status"] = status;
  jrow["status"] = status;
  jrow["error"] = r.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(r.error);
  row["wall_seconds"] = number_text(r.wall_seconds);
  jrow["wall_seconds"] = r.wall_seconds;
  // Node columns are NODE:FIELD, so that they cannot clash with a varied NODE.PARAM.
  std::vector<std::string> added;
  auto add_node_col = [&](const std::string& c) {
    add_col(c);
    added.push_back(c);
  };
  for (const auto& n : r.nodes) {
    if (!n.needed) continue;
    add_node_col(n.name + ":status");
    add_node_col(n.name + ":wall_seconds");
    add_node_col(n.name + ":compute_seconds");
    row[n.name + ":status"] = n.status();
    row[n.name + ":wall_seconds"] = number_text(n.wall_seconds);
    row[n.name + ":compute_seconds"] = number_text(n.compute_seconds);
    nlohmann::json jn = {{"status", n.status()}, {"wall_seconds", n.wall_seconds},
                         {"compute_seconds", n.compute_seconds}};
    for (const auto& [m, s] : n.metrics) {
      add_node_col(n.name + ":" + m);
      row[n.name + ":" + m] = number_text(s.mean());
      jn["metrics"][m] = s.mean();
    }
    jrow["nodes"][n.name] = jn;
  }
  rows_.push_back(jrow);
  csv_rows_.push_back(row);
  row_columns_.push_back(added);
}

void SweepTable::gather(Communicator& comm, int& code) {
  nlohmann::json mine = nlohmann::json::array();
  for (std::size_t k = 0; k < rows_.size(); ++k)
    mine.push_back({{"json", rows_[k]}, {"csv", csv_rows_[k]}, {"columns", row_columns_[k]}});
  // Values, paths and messages may hold bytes that are not UTF-8 (--set, --vary): they go as \xHH.
  const auto all = comm.allgather(detail::dump_json(nlohmann::json{{"rows", mine}, {"code", code}}));
  std::map<std::int64_t, nlohmann::json> by_point;
  for (const auto& text : all) {
    const auto j = nlohmann::json::parse(text);
    code = std::max(code, j.at("code").get<int>());
    for (const auto& e : j.at("rows")) by_point[e.at("json").at("point").get<std::int64_t>()] = e;
  }
  rows_ = nlohmann::json::array();
  csv_rows_.clear();
  columns_.resize(fixed_columns_);
  for (const auto& [point, e] : by_point) {
    rows_.push_back(e.at("json"));
    csv_rows_.push_back(e.at("csv").get<std::map<std::string, std::string>>());
    for (const auto& c : e.at("columns")) add_col(c.get<std::string>());
  }
}

std::string SweepTable::csv() const {
  std::ostringstream csv;
  for (std::size_t c = 0; c < columns_.size(); ++c) csv << (c ? "," : "") << csv_field(columns_[c]);
  csv << "\n";
  for (const auto& row : csv_rows_) {
    for (std::size_t c = 0; c < columns_.size(); ++c) {
      auto it = row.find(columns_[c]);
      csv << (c ? "," : "") << (it == row.end() ? "" : csv_field(it->second));
    }
    csv << "\n";
  }
  return csv.str();
}

void print_point_done(std::size_t i, std::size_t count, const std::vector<Axis>& axes,
                      const std::vector<std::string>& point, const std::string& status, double wall_seconds) {
  std::string desc;
  for (std::size_t k = 0; k < axes.size(); ++k) desc += (k ? " " : "") + axes[k].target + "=" + point[k];
  std::fprintf(stderr, "spillway: %ssweep point %zu/%zu (%s): %s in %.3f s\n", rank_prefix().c_str(), i + 1, count,
               desc.c_str(), status.c_str(), wall_seconds);
}

void write_table(const SweepArgs& s, const SweepTable& table) {
  nlohmann::json doc = {{"spillway_sweep", 1}, {"graph", s.g.graph}, {"rows", table.rows()}};
  for (const auto& a : s.axes) doc["vary"][a.target] = a.values;
  write_file_atomic(s.out_prefix + ".csv", table.csv());
  // A varied value, the graph's path or an error message may hold bytes that are not UTF-8: \xHH, as in reports.
  write_file_atomic(s.out_prefix + ".json", detail::dump_json(doc, 2) + "\n");
  if (!s.g.quiet)
    std::fprintf(stderr, "spillway: wrote %s.csv and %s.json (%zu points)\n", s.out_prefix.c_str(),
                 s.out_prefix.c_str(), table.size());
}

}  // namespace

int cmd_sweep(Args& args) {
  SweepArgs s;
  if (!parse_sweep_args(args, s)) return kExitOk;
  // The grid, and every point validated before anything runs.
  const std::vector<std::vector<std::string>> points = grid_points(s.axes);
  const std::vector<GraphIR> graphs = load_points(s, points);

  cancellation::install_signal_handlers();
  // Under mpirun the points are dealt to the ranks in turn; each point runs as a one-process
  // run on its rank (all share the cache folder), and rank 0 writes the table in point order.
  Communicator* comm = communicator();
  const int ranks = comm ? comm->size() : 1, me = comm ? comm->rank() : 0;
  TerminalProgress progress(s.g.quiet || me != 0);
  MemoryStore memory(s.g.memory_budget);
  SweepTable table(s.axes);
  int code = kExitOk;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (static_cast<int>(i % static_cast<std::size_t>(ranks)) != me) continue;
    RunReport r;
    const std::optional<std::string> status = run_point(graphs[i], s.g, progress, memory, r, code);
    if (!status) break;  // interrupted
    table.add(i, s.axes, points[i], graphs[i], *status, r);
    if (!s.g.quiet) {
      progress.finish();
      print_point_done(i, points.size(), s.axes, points[i], *status, r.wall_seconds);
    }
  }
  if (ranks > 1) {
    table.gather(*comm, code);
    if (me != 0) return code;
  }
  write_table(s, table);
  return code;
}

}  // namespace spillway::cli
