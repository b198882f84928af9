#include "spillway/executor.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>

#include "spillway/hash.hpp"
#include "spillway/registry.hpp"

namespace fs = std::filesystem;

namespace spillway {

RunError::RunError(std::string node_name, std::optional<std::int64_t> at_frame, const std::string& message,
                   std::string what_to_change)
    : std::runtime_error("node '" + node_name + "'" + (at_frame ? " at frame " + std::to_string(*at_frame) : "") +
                         ": " + message),
      node(std::move(node_name)),
      frame(at_frame),
      hint(std::move(what_to_change)) {}

fs::path default_cache_dir(const GraphIR& graph) { return graph.base_dir / ".spillway" / "cache"; }

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// What an item needs, as planned. Anything but Run is a hint: the executor still
/// falls back to computing when a hit turns out unusable.
/// SharedLoad (distributed runs): another rank computes the item and stores it in the
/// shared disk cache; this rank loads it from there when it needs it.
enum class Plan : std::uint8_t { None, Elided, MemoryHit, DiskHit, Run, SharedLoad };

std::string params_json(const NodeIR& n) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, entry] : n.params) {
    std::visit([&](const auto& v) { j[name] = v; }, entry.value);
  }
  return j.dump();
}

// Type name, version and the canonical invalidating parameters: the part of a key
// that does not depend on inputs or frame.
std::string key_prefix(const NodeIR& n) {
  Hasher h;
  h.str("spillway-node").str(n.type).str(n.spec->version);
  for (const auto& [name, entry] : n.params) {  // std::map: sorted by name, so canonical
    const ParamSpec* spec = n.spec->find_param(name);
    if (!spec->invalidates) continue;
    h.str(name);
    if (spec->type == ParamType::InputFile) {
      const std::string& file = std::get<std::string>(entry.value);
      h.str("file-content").str(file.empty() ? std::string("no file") : file_hash128(file));
      continue;
    }
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, bool>) h.str("b").u64(v ? 1 : 0);
          else if constexpr (std::is_same_v<T, std::int64_t>) h.str("i").i64(v);
          else if constexpr (std::is_same_v<T, double>) h.str("f").f64(v);
          else if constexpr (std::is_same_v<T, std::string>) h.str("s").str(v);
          else if constexpr (std::is_same_v<T, std::vector<double>>) {
            h.str("fl").u64(v.size());
            for (double d : v) h.f64(d);
          } else {
            h.str("il").u64(v.size());
            for (auto i : v) h.i64(i);
          }
        },
        entry.value);
  }
  return h.hex();
}

class ExecContext final : public ComputeContext {
 public:
  ExecContext(const NodeIR& ir, const Params& params, std::optional<std::int64_t> frame,
              const std::map<std::string, ValuePtr>& inputs, ProgressSink* progress, Communicator* comm)
      : ir_(ir), params_(params), frame_(frame), inputs_(inputs), progress_(progress), comm_(comm) {}
  Communicator* communicator() const override { return comm_; }

  ValuePtr input(const std::string& port) const override {
    auto it = inputs_.find(port);
    if (it != inputs_.end()) return it->second;
    if (!ir_.spec->find_input(port)) throw NodeError("the node asked for an undeclared input '" + port + "'");
    return nullptr;
  }
  const Params& params() const override { return params_; }
  std::optional<std::int64_t> frame() const override { return frame_; }
  void set_output(const std::string& port, ValuePtr value) override {
    const PortSpec* spec = ir_.spec->find_output(port);
    if (!spec) throw NodeError("the node set an undeclared output '" + port + "'");
    if (!value) throw NodeError("the node set output '" + port + "' to nothing");
    if (value->type_name() != spec->type)
      throw NodeError("the node set output '" + port + "' to a " + value->type_name() + ", declared " + spec->type);
    outputs_[port] = std::move(value);
  }
  void metric(const std::string& name, double value) override { metrics_[name] = value; }
  void warning(const std::string& message) override { warnings_.push_back(message); }
  void progress(double fraction) override {
    check_cancelled();
    if (progress_) progress_->node_progress(ir_.name, fraction);
  }
  void check_cancelled() const override {
    if (cancellation::requested()) throw Cancelled();
  }
  const std::string& node_name() const override { return ir_.name; }
  std::uint64_t derive_seed(std::uint64_t base) const override {
    Hasher h;
    // The node's type, not its name: a key does not depend on names, so neither may a value.
    h.str("seed").u64(base).str(ir_.type).i64(frame_.value_or(-1));
    return std::stoull(h.hex().substr(0, 16), nullptr, 16);
  }

  Outputs outputs_;
  std::map<std::string, double> metrics_;
  std::vector<std::string> warnings_;

 private:
  const NodeIR& ir_;
  const Params& params_;
  std::optional<std::int64_t> frame_;
  const std::map<std::string, ValuePtr>& inputs_;
  ProgressSink* progress_;
  Communicator* comm_;
};

struct NodeState {
  const NodeIR* ir = nullptr;
  bool needed = false;
  bool is_target = false;
  std::string prefix;      // key prefix
  std::string static_key;  // for static nodes
  Params params;
  std::once_flag construct_once;
  std::unique_ptr<Node> instance;
  std::exception_ptr construct_error;
  std::atomic<bool> constructed{false};
  std::vector<std::size_t> static_consumers;

  // Static items only.
  std::mutex item_mutex;
  Plan plan = Plan::None;
  bool done = false;
  Outputs outputs;
  std::atomic<bool> demanded{false};

  std::mutex report_mutex;
  NodeReport report;
  // Metrics by frame (-1 for static), folded into the report in frame order so that
  // the aggregates do not depend on which thread finished first.
  std::map<std::int64_t, std::map<std::string, double>> item_metrics;
};

struct FrameState {
  std::int64_t frame = 0;
  std::vector<std::string> keys;
  std::vector<Plan> plans;
  std::vector<bool> done;
  std::vector<Outputs> outputs;
};

class Executor {
 public:
  Executor(const GraphIR& graph, const RunOptions& options, bool planning)
      : g_(graph),
        opt_(options),
        planning_(planning),
        disk_(options.cache_dir.empty() ? default_cache_dir(graph) : options.cache_dir, options.cache_mode),
        own_memory_(options.memory_budget),
        memory_(options.memory ? *options.memory : own_memory_),
        nodes_(graph.nodes.size()) {
    report_.graph = graph.file.string();
    report_.command = planning ? "plan" : "run";
    report_.cache_dir = disk_.dir().string();
    report_.cache_mode = to_string(options.cache_mode);
    report_.threads = options.threads > 0 ? options.threads : tbb::this_task_arena::max_concurrency();
    if (distributed()) report_.ranks = opt_.comm->size();
  }

  bool distributed() const { return opt_.comm && opt_.comm->size() > 1; }
  int rank() const { return opt_.comm ? opt_.comm->rank() : 0; }

  RunReport& report() { return report_; }

  void prepare() {
    for (std::size_t i = 0; i < g_.nodes.size(); ++i) {
      nodes_[i].ir = &g_.nodes[i];
      nodes_[i].report.name = g_.nodes[i].name;
      nodes_[i].report.type = g_.nodes[i].type;
      nodes_[i].report.per_frame = g_.nodes[i].per_frame;
    }
    select_targets();
    mark_needed();
    order_.clear();
    for (std::size_t i : g_.topological_order())
      if (nodes_[i].needed) order_.push_back(i);
    bool any_per_frame = false;
    for (std::size_t i : order_) any_per_frame |= g_.nodes[i].per_frame;
    if (any_per_frame) {
      frames_ = opt_.frames ? opt_.frames : g_.frames;
      if (!frames_) {
        std::string name;
        for (std::size_t i : order_)
          if (g_.nodes[i].per_frame) {
            name = g_.nodes[i].name;
            break;
          }
        throw GraphError({Diagnostic{SourceLoc{g_.file.string(), 0, 0},
                                     "node '" + name + "' is computed per frame, but no frame range was given",
                                     "pass --frames FIRST:LAST (e.g. --frames 0:99) or add 'frames: 0:99' to the graph"}});
      }
      report_.first_frame = frames_->first;
      report_.last_frame = frames_->last;
      full_frames_ = frames_;
      for (std::size_t i : order_)
        if (g_.nodes[i].per_frame && nodes_[i].is_target && selected_frames(g_.nodes[i]) == 0) {
          std::string sel;
          for (const auto& f : g_.nodes[i].frame_filters) sel += (sel.empty() ? "" : " and ") + f.str();
          warn("node '" + g_.nodes[i].name + "' selects frames " + sel + ", none of which is in the run's range " +
               frames_->str() + ": it computes nothing");
        }
      if (distributed()) {  // this rank's block of the frames
        const FrameBlock b = frame_block(frames_->first, frames_->last, rank(), opt_.comm->size());
        if (b.empty()) frames_.reset();
        else frames_ = FrameRange{b.first, b.last};
      }
    }
    for (std::size_t i : order_) {
      NodeState& ns = nodes_[i];
      ns.params = ns.ir->resolved_params();
      try {
        ns.prefix = key_prefix(*ns.ir);
      } catch (const std::exception& e) {
        throw RunError(ns.ir->name, std::nullopt, std::string("cannot hash an input file: ") + e.what(),
                       "check that the files named by its parameters are readable");
      }
      if (!ns.ir->per_frame) {
        ns.static_key = item_key(i, std::nullopt, nullptr);
        ns.report.keys.push_back(ns.static_key);
      }
      for (const auto& e : ns.ir->inputs)
        if (!g_.nodes[e.source].per_frame && !ns.ir->per_frame) nodes_[e.source].static_consumers.push_back(i);
    }
  }

  void go() {
    auto t0 = Clock::now();
    tbb::task_arena arena(opt_.threads > 0 ? opt_.threads : tbb::task_arena::automatic);
    try {
      arena.execute([&] {
        plan_frames();
        plan_static();
        if (planning_) return;
        if (distributed()) {
          run_static_distributed();
        } else {
          run_static();
        }
        run_frames();
      });
    } catch (...) {
      finish(t0, false);
      throw;
    }
    finish(t0, true);
    if (distributed()) merge_reports();
  }

 private:
  void finish(Clock::time_point t0, bool completed) {
    // Items planned but never touched were elided: their consumers all hit the cache.
    // (After a failure, untouched items were simply not reached.)
    std::vector<std::size_t> recorded;
    for (std::size_t i : order_) {
      NodeState& ns = nodes_[i];
      if (ns.ir->per_frame || !completed) continue;
      if (!ns.done && ns.plan != Plan::None) {
        if (planning_) count_plan(ns, ns.plan);
        else ++ns.report.elided;
        if (ns.plan == Plan::Elided) recorded.push_back(i);
      }
    }
    // Their recorded metrics still belong in the report (a sweep tabulates them); reading
    // one manifest each is I/O bound, so read them in parallel.
    tbb::parallel_for(std::size_t{0}, recorded.size(),
                      [&](std::size_t k) { add_recorded_metrics(nodes_[recorded[k]], nodes_[recorded[k]].static_key); });
    report_.wall_seconds = seconds_since(t0);
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      NodeState& ns = nodes_[i];
      for (const auto& [frame, metrics] : ns.item_metrics)
        for (const auto& [k, v] : metrics) ns.report.metrics[k].add(v);
      ns.report.needed = ns.needed;
      ns.report.constructed = ns.constructed.load();
      ns.report.items = !ns.needed ? 0 : (ns.ir->per_frame ? selected_frames(*ns.ir) : 1);
      report_.nodes.push_back(ns.report);
    }
  }

  // How many frames of the run's range node `n` is computed for (its `frames:` selection).
  std::int64_t selected_frames(const NodeIR& n) const {
    if (!full_frames_) return 0;
    if (n.frame_filters.empty()) return full_frames_->count();
    std::int64_t c = 0;
    for (std::int64_t f = full_frames_->first; f <= full_frames_->last; ++f) c += n.computes_frame(f) ? 1 : 0;
    return c;
  }

  void count_plan(NodeState& ns, Plan p) {
    std::lock_guard lock(ns.report_mutex);
    switch (p) {
      case Plan::Run: ++ns.report.ran; break;
      case Plan::DiskHit: ++ns.report.disk_hits; break;
      case Plan::MemoryHit: ++ns.report.memory_hits; break;
      case Plan::Elided: ++ns.report.elided; break;
      case Plan::None: case Plan::SharedLoad: break;
    }
  }

  void add_recorded_metrics(NodeState& ns, const std::string& key) {
    if (ns.ir->cache != CachePolicy::Disk || !disk_.reads()) return;
    if (auto m = disk_.probe(ns.ir->type, key, nullptr)) {
      std::lock_guard lock(ns.report_mutex);
      ns.item_metrics[-1] = m->metrics;
      ns.report.compute_seconds += m->compute_seconds;
    }
  }

  void warn(const std::string& message) {
    {
      std::lock_guard lock(warn_mutex_);
      report_.warnings.push_back(message);
    }
    if (opt_.progress) opt_.progress->warning(message);
  }

  void select_targets() {
    std::vector<Target> targets;
    if (!opt_.targets.empty()) {
      for (const auto& t : opt_.targets) targets.push_back(parse_target(g_, t, SourceLoc{"--target " + t, 0, 0}));
    } else {
      targets = g_.outputs;
    }
    if (targets.empty())
      throw GraphError({Diagnostic{SourceLoc{g_.file.string(), 0, 0}, "nothing to compute: the graph has no outputs",
                                   "add 'outputs: [node]' to the graph or pass --target NODE"}});
    for (const auto& t : targets) nodes_[t.node].is_target = true;
  }

  void mark_needed() {
    std::vector<std::size_t> stack;
    for (std::size_t i = 0; i < nodes_.size(); ++i)
      if (nodes_[i].is_target) stack.push_back(i);
    while (!stack.empty()) {
      std::size_t i = stack.back();
      stack.pop_back();
      if (nodes_[i].needed) continue;
      nodes_[i].needed = true;
      for (const auto& e : g_.nodes[i].inputs) stack.push_back(e.source);
    }
  }

  // Key of node i at `frame` (nullopt for static nodes); `frame_keys` holds this frame's keys of upstream per-frame nodes.
  std::string item_key(std::size_t i, std::optional<std::int64_t> frame, const std::vector<std::string>* frame_keys) {
    const NodeState& ns = nodes_[i];
    Hasher h;
    h.str("spillway-key-1").str(ns.prefix);
    if (ns.ir->per_frame) h.str("frame").i64(*frame);
    std::vector<const InputEdge*> edges;
    for (const auto& e : ns.ir->inputs) edges.push_back(&e);
    std::sort(edges.begin(), edges.end(), [](auto* a, auto* b) { return a->port < b->port; });
    for (const InputEdge* e : edges) {
      const NodeState& src = nodes_[e->source];
      h.str(e->port).str(src.ir->per_frame ? (*frame_keys)[e->source] : src.static_key).str(e->source_port);
    }
    return h.hex();
  }

  bool disk_enabled(const NodeState& ns) const { return ns.ir->cache == CachePolicy::Disk; }

  // Is a cached copy of this item usable? Cheap: no checksum, no value loaded (but for writers).
  Plan probe(std::size_t i, const std::string& key, std::optional<std::int64_t> frame) {
    NodeState& ns = nodes_[i];
    if (opt_.cache_mode == CacheMode::Refresh) return Plan::Run;
    if (memory_.contains(key)) return Plan::MemoryHit;
    if (!disk_enabled(ns) || !disk_.reads()) return Plan::Run;
    std::string why;
    auto m = disk_.probe(ns.ir->type, key, &why);
    if (!m) {
      if (!why.empty())
        warn("cache entry of node '" + ns.ir->name + "'" + (frame ? " frame " + std::to_string(*frame) : "") +
             " is unusable (" + why + (planning_ ? "); a run would recompute it" : "); recomputing it"));
      return Plan::Run;
    }
    if (ns.ir->spec->writes_files && !planning_) {
      // A writer's cached result is only good while its files are still as it wrote them.
      std::string load_why;
      auto outputs = disk_.load(ns.ir->type, key, nullptr, &load_why);
      if (!outputs || !construct(i)->cached_outputs_valid(*outputs)) {
        warn("files written by node '" + ns.ir->name + "'" + (frame ? " frame " + std::to_string(*frame) : "") +
             " are missing or changed; writing them again");
        return Plan::Run;
      }
    }
    return Plan::DiskHit;
  }

  void plan_frames() {
    if (!frames_) return;
    bool any = false;
    for (std::size_t i : order_) any |= g_.nodes[i].per_frame;
    if (!any) return;
    frame_states_.resize(static_cast<std::size_t>(frames_->count()));
    tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, frames_->count()), [&](const auto& r) {
      for (std::int64_t k = r.begin(); k != r.end(); ++k) {
        if (cancellation::requested()) throw Interrupted();
        FrameState& fs = frame_states_[static_cast<std::size_t>(k)];
        fs.frame = frames_->first + k;
        fs.keys.assign(nodes_.size(), {});
        fs.plans.assign(nodes_.size(), Plan::None);
        for (std::size_t i : order_)
          if (g_.nodes[i].per_frame) fs.keys[i] = item_key(i, fs.frame, &fs.keys);
        // Backwards from the per-frame targets: a hit stops the walk; a miss demands its inputs.
        std::vector<bool> demanded(nodes_.size(), false);
        for (std::size_t i : order_)
          if (g_.nodes[i].per_frame && nodes_[i].is_target && g_.nodes[i].computes_frame(fs.frame)) demanded[i] = true;
        for (auto it = order_.rbegin(); it != order_.rend(); ++it) {
          std::size_t i = *it;
          if (!g_.nodes[i].per_frame) continue;
          if (!g_.nodes[i].computes_frame(fs.frame)) continue;  // not selected: no item at all (Plan::None)
          if (!demanded[i]) {
            fs.plans[i] = Plan::Elided;
            continue;
          }
          fs.plans[i] = probe(i, fs.keys[i], fs.frame);
          if (fs.plans[i] != Plan::Run) continue;
          for (const auto& e : g_.nodes[i].inputs) {
            if (g_.nodes[e.source].per_frame) demanded[e.source] = true;
            else nodes_[e.source].demanded = true;
          }
        }
        if (planning_)
          for (std::size_t i : order_)
            if (g_.nodes[i].per_frame) count_plan(nodes_[i], fs.plans[i]);
        if (nodes_.size() && frames_->count() > 1 && k == 0)
          for (std::size_t i : order_)
            if (g_.nodes[i].per_frame) nodes_[i].report.keys.push_back(fs.keys[i]);
      }
    });
    if (frames_->count() == 1)
      for (std::size_t i : order_)
        if (g_.nodes[i].per_frame) nodes_[i].report.keys.push_back(frame_states_[0].keys[i]);
  }

  void plan_static() {
    for (auto it = order_.rbegin(); it != order_.rend(); ++it) {
      NodeState& ns = nodes_[*it];
      if (ns.ir->per_frame) continue;
      if (!ns.is_target && !ns.demanded) {
        ns.plan = Plan::Elided;
        continue;
      }
      ns.plan = probe(*it, ns.static_key, std::nullopt);
      if (ns.plan == Plan::Run)
        for (const auto& e : ns.ir->inputs) nodes_[e.source].demanded = true;
    }
  }

  Node* construct(std::size_t i) {
    NodeState& ns = nodes_[i];
    std::call_once(ns.construct_once, [&] {
      try {
        ns.instance = Registry::instance().find(ns.ir->type)->factory(ns.params);
        ns.constructed = true;
      } catch (...) {
        ns.construct_error = std::current_exception();
      }
    });
    if (ns.construct_error) rethrow_as_run_error(ns, std::nullopt, ns.construct_error, "cannot be set up");
    return ns.instance.get();
  }

  [[noreturn]] void rethrow_as_run_error(const NodeState& ns, std::optional<std::int64_t> frame, std::exception_ptr ep,
                                         const std::string& context) {
    try {
      std::rethrow_exception(ep);
    } catch (const Cancelled&) {
      throw Interrupted();
    } catch (const Interrupted&) {
      throw;
    } catch (const RunError&) {
      throw;
    } catch (const NodeError& e) {
      throw RunError(ns.ir->name, frame, std::string(e.what()), e.hint);
    } catch (const std::exception& e) {
      throw RunError(ns.ir->name, frame, context + ": " + e.what(), "");
    }
  }

  static std::string node_warning(const NodeState& ns, std::optional<std::int64_t> frame, const std::string& w) {
    return "node '" + ns.ir->name + "'" + (frame ? " frame " + std::to_string(*frame) : std::string()) + ": " + w;
  }

  // Loads from memory or disk; nullopt (after a warning if the entry was bad) to compute instead.
  std::optional<Outputs> try_cached(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                                    bool shared = false) {
    NodeState& ns = nodes_[i];
    if (shared) return load_shared(i, key);
    if (opt_.cache_mode == CacheMode::Refresh) return std::nullopt;
    auto t0 = Clock::now();
    if (auto m = memory_.get(key)) {
      std::lock_guard lock(ns.report_mutex);
      ++ns.report.memory_hits;
      ns.report.wall_seconds += seconds_since(t0);
      ns.report.compute_seconds += m->compute_seconds;
      ns.item_metrics[frame.value_or(-1)] = m->metrics;
      for (const auto& [p, v] : m->outputs) ns.report.bytes += v->bytes();
      return std::move(m->outputs);
    }
    if (!disk_enabled(ns) || !disk_.reads()) return std::nullopt;
    std::string why;
    EntryManifest manifest;
    auto outputs = disk_.load(ns.ir->type, key, &manifest, &why);
    if (!outputs) {
      if (!why.empty())
        warn("cache entry of node '" + ns.ir->name + "'" + (frame ? " frame " + std::to_string(*frame) : "") +
             " is unusable (" + why + "); recomputing it");
      return std::nullopt;
    }
    for (const auto& port : ns.ir->spec->outputs)
      if (!outputs->count(port.name)) {
        warn("cache entry of node '" + ns.ir->name + "' lacks output '" + port.name + "'; recomputing it");
        return std::nullopt;
      }
    memory_.put(key, Recorded{*outputs, manifest.metrics, manifest.compute_seconds});
    for (const auto& w : manifest.warnings) warn(node_warning(ns, frame, w) + " (recorded when it was computed)");
    std::lock_guard lock(ns.report_mutex);
    ++ns.report.disk_hits;
    ns.report.wall_seconds += seconds_since(t0);
    ns.report.compute_seconds += manifest.compute_seconds;
    ns.item_metrics[frame.value_or(-1)] = manifest.metrics;
    for (const auto& [p, v] : *outputs) ns.report.bytes += v->bytes();
    return outputs;
  }

  // A static value another rank computed in this run and stored in the shared disk cache.
  std::optional<Outputs> load_shared(std::size_t i, const std::string& key) {
    NodeState& ns = nodes_[i];
    auto t0 = Clock::now();
    if (auto m = memory_.get(key)) return std::move(m->outputs);
    std::string why;
    EntryManifest manifest;
    auto outputs = disk_.load(ns.ir->type, key, &manifest, &why);
    if (!outputs) {
      warn("rank " + std::to_string(rank()) + " could not load node '" + ns.ir->name +
           "', computed by another rank, from the cache folder " + disk_.dir().string() + " (" +
           (why.empty() ? "no entry" : why) + "); computing it here. Is the cache folder on a file system every rank sees?");
      return std::nullopt;
    }
    memory_.put(key, Recorded{*outputs, manifest.metrics, manifest.compute_seconds});
    std::lock_guard lock(ns.report_mutex);
    ++ns.report.shared_loads;
    ns.report.wall_seconds += seconds_since(t0);
    return outputs;
  }

  Outputs compute(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                  const std::map<std::string, ValuePtr>& inputs, const std::map<std::string, std::string>& input_keys) {
    NodeState& ns = nodes_[i];
    if (cancellation::requested()) throw Interrupted();
    auto t0 = Clock::now();
    Node* node = construct(i);
    // A collective node in a distributed run is computed on every rank at once, with the ranks.
    const bool collective = distributed() && ns.ir->spec->collective && !ns.ir->per_frame;
    const bool counted = !collective || rank() == 0;  // one rank stores and reports it
    // Another process (a rank, a sweep point, a second run) computing the same entry: wait
    // for it and load its result rather than compute it twice at once.
    DiskCache::Claim claim;
    if (!collective && disk_enabled(ns) && disk_.writes()) {
      claim = disk_.claim(key);
      if (claim.waited())
        if (auto done = try_cached(i, key, frame)) return std::move(*done);
    }
    ExecContext ctx(*ns.ir, ns.params, frame, inputs, opt_.progress, collective ? opt_.comm : nullptr);
    auto tc = Clock::now();
    try {
      // Isolation: a node's own parallel loops must not pick up other items while
      // waiting, or a thread could block on an item it is itself computing.
      tbb::this_task_arena::isolate([&] { node->compute(ctx); });
    } catch (...) {
      rethrow_as_run_error(ns, frame, std::current_exception(), "failed");
    }
    double compute_s = seconds_since(tc);
    for (const auto& w : ctx.warnings_) warn(node_warning(ns, frame, w));
    for (const auto& port : ns.ir->spec->outputs)
      if (!ctx.outputs_.count(port.name))
        throw RunError(ns.ir->name, frame, "the node did not produce its output '" + port.name + "'",
                       "this is a bug in node type " + ns.ir->type);
    // Every value is checked where it is made, so no node ever receives NaN or infinity.
    for (const auto& [port, value] : ctx.outputs_)
      if (auto bad = value->find_non_finite())
        throw RunError(ns.ir->name, frame, "output '" + port + "' holds a non-finite number (" + *bad + ")",
                       "the computation diverged or divided by zero; check the parameters of '" + ns.ir->name +
                           "' and the values it was given");
    if (cancellation::requested()) throw Interrupted();
    memory_.put(key, Recorded{ctx.outputs_, ctx.metrics_, compute_s});
    if (!counted) {
      std::lock_guard lock(ns.report_mutex);
      ns.report.wall_seconds += seconds_since(t0);
      return std::move(ctx.outputs_);
    }
    if (disk_enabled(ns) && disk_.writes()) {
      EntryManifest m;
      m.key = key;
      m.node_type = ns.ir->type;
      m.node_version = ns.ir->spec->version;
      m.node_name = ns.ir->name;
      m.frame = frame;
      m.params_json = params_json(*ns.ir);
      m.inputs = input_keys;
      m.metrics = ctx.metrics_;
      m.warnings = ctx.warnings_;
      m.compute_seconds = compute_s;
      try {
        disk_.store(m, ctx.outputs_);
      } catch (const std::exception& e) {
        warn("could not write the cache entry of node '" + ns.ir->name + "': " + e.what());
      }
    }
    std::lock_guard lock(ns.report_mutex);
    ++ns.report.ran;
    ns.report.wall_seconds += seconds_since(t0);
    ns.report.compute_seconds += compute_s;
    ns.item_metrics[frame.value_or(-1)] = ctx.metrics_;
    for (const auto& [p, v] : ctx.outputs_) ns.report.bytes += v->bytes();
    return std::move(ctx.outputs_);
  }

  const Outputs& obtain_static(std::size_t i) {
    NodeState& ns = nodes_[i];
    std::lock_guard lock(ns.item_mutex);
    if (ns.done) return ns.outputs;
    std::optional<Outputs> out;
    if (ns.plan != Plan::Run) out = try_cached(i, ns.static_key, std::nullopt, ns.plan == Plan::SharedLoad);
    if (!out) {
      std::map<std::string, ValuePtr> inputs;
      std::map<std::string, std::string> keys;
      for (const auto& e : ns.ir->inputs) {
        inputs[e.port] = obtain_static(e.source).at(e.source_port);
        keys[e.port] = nodes_[e.source].static_key;
      }
      out = compute(i, ns.static_key, std::nullopt, inputs, keys);
    }
    ns.outputs = std::move(*out);
    ns.done = true;
    return ns.outputs;
  }

  // Static items that must run, in parallel as their inputs become ready.
  void run_static() {
    std::vector<std::size_t> to_run;
    std::vector<std::atomic<int>> pending(nodes_.size());
    for (std::size_t i : order_)
      if (!g_.nodes[i].per_frame && nodes_[i].plan == Plan::Run) to_run.push_back(i);
    for (std::size_t i : to_run) {
      int n = 0;
      for (const auto& e : g_.nodes[i].inputs) n += nodes_[e.source].plan == Plan::Run ? 1 : 0;
      pending[i] = n;
    }
    tbb::task_group tg;
    std::function<void(std::size_t)> launch = [&](std::size_t i) {
      tg.run([&, i] {
        obtain_static(i);
        for (std::size_t c : nodes_[i].static_consumers)
          if (nodes_[c].plan == Plan::Run && --pending[c] == 0) launch(c);
      });
    };
    for (std::size_t i : to_run)
      if (pending[i] == 0) launch(i);
    tg.wait();
    // Static targets are results: load (and so verify) them even when cached.
    for (std::size_t i : order_)
      if (!g_.nodes[i].per_frame && nodes_[i].is_target) obtain_static(i);
  }

  // Static items of a distributed run. Every rank planned its own frames; the items any rank
  // must run are computed once: level by level (a level's inputs are all in lower levels),
  // a level's items are dealt to the ranks in turn, each rank computes its own (in parallel)
  // and stores them in the shared disk cache, and the other ranks load them from there when
  // they need them. Collective nodes (Similarity) run on all ranks at once. Items that cannot
  // be shared (memory cache policy, or the disk cache off or read-only) are computed by every
  // rank that needs them.
  void run_static_distributed() {
    Communicator& comm = *opt_.comm;
    std::string mine(nodes_.size(), '0');
    for (std::size_t i : order_)
      if (!g_.nodes[i].per_frame && nodes_[i].plan == Plan::Run) mine[i] = '1';
    const auto all = comm.allgather(mine);
    std::vector<bool> run_any(nodes_.size(), false);
    for (const auto& r : all)
      for (std::size_t i = 0; i < nodes_.size() && i < r.size(); ++i) run_any[i] = run_any[i] || r[i] == '1';
    std::vector<int> level(nodes_.size(), 0);
    int max_level = -1;
    for (std::size_t i : order_) {
      if (g_.nodes[i].per_frame || !run_any[i]) continue;
      for (const auto& e : g_.nodes[i].inputs)
        if (run_any[e.source]) level[i] = std::max(level[i], level[e.source] + 1);
      max_level = std::max(max_level, level[i]);
    }
    auto shareable = [&](std::size_t i) { return disk_enabled(nodes_[i]) && disk_.writes(); };
    for (int l = 0; l <= max_level; ++l) {
      std::vector<std::size_t> own;
      std::size_t dealt = 0;
      for (std::size_t i : order_) {
        if (g_.nodes[i].per_frame || !run_any[i] || level[i] != l) continue;
        if (g_.nodes[i].spec->collective || !shareable(i)) continue;
        if (static_cast<int>(dealt++ % static_cast<std::size_t>(comm.size())) == rank()) {
          nodes_[i].plan = Plan::Run;
          own.push_back(i);
        } else {
          nodes_[i].plan = Plan::SharedLoad;
        }
      }
      tbb::task_group tg;
      for (std::size_t i : own) tg.run([&, i] { obtain_static(i); });
      tg.wait();
      comm.allgather("");  // the level's entries are stored before anyone loads them
      for (std::size_t i : order_) {
        if (g_.nodes[i].per_frame || !run_any[i] || level[i] != l || !g_.nodes[i].spec->collective) continue;
        nodes_[i].plan = Plan::Run;
        obtain_static(i);
        comm.allgather("");
      }
    }
    // Static targets are results: rank 0 loads (and so verifies) them even when cached.
    if (rank() == 0)
      for (std::size_t i : order_)
        if (!g_.nodes[i].per_frame && nodes_[i].is_target) obtain_static(i);
  }

  // Folds every rank's counts into one report, the same on every rank and equal in its totals
  // to a one-process run: per-frame counts add up (the ranks' frames are disjoint); a static item
  // counts once, as computed if any rank computed it, else as a hit if any rank loaded it.
  void merge_reports() {
    nlohmann::json mine = nlohmann::json::array();
    for (const auto& n : report_.nodes) {
      mine.push_back({{"ran", n.ran}, {"disk", n.disk_hits}, {"mem", n.memory_hits}, {"elided", n.elided},
                      {"shared", n.shared_loads}, {"wall", n.wall_seconds}, {"compute", n.compute_seconds},
                      {"bytes", n.bytes}, {"constructed", n.constructed}});
    }
    nlohmann::json items = nlohmann::json::object();  // node index -> [[frame, {metric: value}], ...]
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      nlohmann::json list = nlohmann::json::array();
      for (const auto& [frame, m] : nodes_[i].item_metrics) {
        std::map<std::string, double> finite;
        for (const auto& [k, v] : m)
          if (std::isfinite(v)) finite[k] = v;
        list.push_back({frame, finite});
      }
      if (!list.empty()) items[std::to_string(i)] = list;
    }
    const auto all = opt_.comm->allgather(nlohmann::json{{"nodes", mine}, {"items", items}, {"warnings", report_.warnings}}.dump());
    std::vector<nlohmann::json> ranks;
    for (const auto& text : all) ranks.push_back(nlohmann::json::parse(text));
    std::vector<std::string> warnings;
    for (const auto& r : ranks)
      for (const auto& w : r.at("warnings"))
        if (std::find(warnings.begin(), warnings.end(), w.get<std::string>()) == warnings.end())
          warnings.push_back(w.get<std::string>());
    report_.warnings = warnings;
    for (std::size_t i = 0; i < report_.nodes.size(); ++i) {
      NodeReport& n = report_.nodes[i];
      const bool per_frame = g_.nodes[i].per_frame;
      std::int64_t ran = 0, disk = 0, mem = 0, elided = 0, shared = 0;
      double wall = 0, compute = 0;
      std::uint64_t bytes = 0;
      bool constructed = false;
      for (const auto& r : ranks) {
        const auto& x = r.at("nodes").at(i);
        ran += x.at("ran").get<std::int64_t>();
        disk += x.at("disk").get<std::int64_t>();
        mem += x.at("mem").get<std::int64_t>();
        elided += x.at("elided").get<std::int64_t>();
        shared += x.at("shared").get<std::int64_t>();
        wall += x.at("wall").get<double>();
        if (per_frame) {
          compute += x.at("compute").get<double>();
          bytes += x.at("bytes").get<std::uint64_t>();
        } else {  // one value, however many ranks loaded it
          compute = std::max(compute, x.at("compute").get<double>());
          bytes = std::max(bytes, x.at("bytes").get<std::uint64_t>());
        }
        constructed = constructed || x.at("constructed").get<bool>();
      }
      if (!per_frame) {
        // One item: computed, else loaded (hit), else elided, as in one process.
        const bool any_ran = ran > 0, any_hit = !any_ran && disk + mem > 0;
        ran = any_ran ? 1 : 0;
        disk = any_hit && disk > 0 ? 1 : 0;
        mem = any_hit && disk == 0 && mem > 0 ? 1 : 0;
        elided = !any_ran && !any_hit && elided > 0 ? 1 : 0;
      }
      n.ran = ran;
      n.disk_hits = disk;
      n.memory_hits = mem;
      n.elided = elided;
      n.shared_loads = shared;
      n.wall_seconds = wall;
      n.compute_seconds = compute;
      n.bytes = bytes;
      n.constructed = constructed;
      // Metrics folded in frame order over all ranks, as one process folds them.
      std::map<std::int64_t, std::map<std::string, double>> folded;
      for (const auto& r : ranks) {
        const auto& it = r.at("items");
        auto f = it.find(std::to_string(i));
        if (f == it.end()) continue;
        for (const auto& e : *f) folded[e.at(0).get<std::int64_t>()] = e.at(1).get<std::map<std::string, double>>();
      }
      n.metrics.clear();
      for (const auto& [frame, metrics] : folded)
        for (const auto& [k, v] : metrics) n.metrics[k].add(v);
    }
  }

  const Outputs& obtain_frame(FrameState& fs, std::size_t i) {
    if (fs.done[i]) return fs.outputs[i];
    std::optional<Outputs> out;
    if (fs.plans[i] != Plan::Run) out = try_cached(i, fs.keys[i], fs.frame);
    if (!out) {
      std::map<std::string, ValuePtr> inputs;
      std::map<std::string, std::string> keys;
      for (const auto& e : g_.nodes[i].inputs) {
        if (g_.nodes[e.source].per_frame) {
          inputs[e.port] = obtain_frame(fs, e.source).at(e.source_port);
          keys[e.port] = fs.keys[e.source];
        } else {
          inputs[e.port] = obtain_static(e.source).at(e.source_port);
          keys[e.port] = nodes_[e.source].static_key;
        }
      }
      out = compute(i, fs.keys[i], fs.frame, inputs, keys);
    }
    fs.outputs[i] = std::move(*out);
    fs.done[i] = true;
    return fs.outputs[i];
  }

  void run_frames() {
    if (frame_states_.empty()) return;
    std::atomic<std::int64_t> frames_done{0};
    const std::int64_t total = static_cast<std::int64_t>(frame_states_.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, frame_states_.size(), 1), [&](const auto& r) {
      for (std::size_t k = r.begin(); k != r.end(); ++k) {
        if (cancellation::requested()) throw Interrupted();
        FrameState& fs = frame_states_[k];
        fs.done.assign(nodes_.size(), false);
        fs.outputs.assign(nodes_.size(), {});
        for (std::size_t i : order_)
          if (g_.nodes[i].per_frame && nodes_[i].is_target && g_.nodes[i].computes_frame(fs.frame)) obtain_frame(fs, i);
        for (std::size_t i : order_)
          if (g_.nodes[i].per_frame && !fs.done[i] && g_.nodes[i].computes_frame(fs.frame)) {
            std::lock_guard lock(nodes_[i].report_mutex);
            ++nodes_[i].report.elided;
          }
        // A frame's values are not needed once it is done; the memory store keeps recent ones.
        fs.outputs = {};
        fs.keys = {};
        if (opt_.progress) opt_.progress->frames_progress(++frames_done, total);
      }
    });
  }

  const GraphIR& g_;
  const RunOptions& opt_;
  bool planning_;
  DiskCache disk_;
  MemoryStore own_memory_;
  MemoryStore& memory_;
  std::vector<NodeState> nodes_;
  std::vector<std::size_t> order_;
  std::optional<FrameRange> frames_;       ///< this rank's frames (all of them in one process)
  std::optional<FrameRange> full_frames_;  ///< the run's whole range
  std::vector<FrameState> frame_states_;
  std::mutex warn_mutex_;
  RunReport report_;
};

}  // namespace

RunReport plan(const GraphIR& graph, const RunOptions& options) {
  Executor ex(graph, options, true);
  ex.prepare();
  ex.go();
  return ex.report();
}

RunReport run(const GraphIR& graph, const RunOptions& options, RunReport* report_on_failure) {
  Executor ex(graph, options, false);
  try {
    ex.prepare();
    ex.go();
  } catch (const Interrupted&) {
    ex.report().interrupted = true;
    ex.report().error = "interrupted";
    if (report_on_failure) *report_on_failure = ex.report();
    throw;
  } catch (const std::exception& e) {
    ex.report().error = e.what();
    if (report_on_failure) *report_on_failure = ex.report();
    throw;
  }
  return ex.report();
}

}  // namespace spillway
