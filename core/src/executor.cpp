// The executor holds a run's parts together: planning (plan.cpp), cache I/O (cache_io.cpp),
// computing an item (compute.cpp), scheduling (schedule.cpp), and the report, built by an
// observer of the run's events (report_builder.cpp, report_merge.cpp).
#include "spillway/executor.hpp"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "plan.hpp"
#include "report_builder.hpp"
#include "schedule.hpp"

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

namespace detail {

namespace {

std::optional<ItemOutcome> outcome_of(Plan p) {
  switch (p) {
    case Plan::Run: return ItemOutcome::Ran;
    case Plan::DiskHit: return ItemOutcome::DiskHit;
    case Plan::MemoryHit: return ItemOutcome::MemoryHit;
    case Plan::Elided: return ItemOutcome::Elided;
    case Plan::SharedLoad: return ItemOutcome::SharedLoad;
    case Plan::None: break;
  }
  return std::nullopt;
}

}  // namespace

void Events::item_planned(std::size_t node, std::optional<std::int64_t> frame, Plan plan) {
  const auto outcome = outcome_of(plan);
  if (!outcome) return;  // not an item (a frame the node does not select)
  report_.item_planned(node, frame, *outcome);
  if (extra_) extra_->item_planned(node, frame, *outcome);
}

void Events::items_planned(std::size_t node, std::int64_t count, Plan plan,
                           const std::function<void(const std::function<void(std::int64_t)>&)>& each_frame) {
  const auto outcome = outcome_of(plan);
  if (!outcome || count == 0) return;
  report_.items_planned(node, count, *outcome);
  if (extra_) each_frame([&](std::int64_t frame) { extra_->item_planned(node, frame, *outcome); });
}

void Events::node_key(std::size_t node, const std::string& key) {
  report_.node_key(node, key);
  if (extra_) extra_->node_key(node, key);
}

void Events::item_finished(const ItemEvent& event) {
  report_.item_finished(event);
  if (extra_) extra_->item_finished(event);
}

void Events::item_recorded(std::size_t node, const std::map<std::string, double>& metrics, double compute_seconds) {
  report_.item_recorded(node, metrics, compute_seconds);
  if (extra_) extra_->item_recorded(node, metrics, compute_seconds);
}

void Events::warning(const std::string& message) {
  report_.warning(message);
  if (extra_) extra_->warning(message);
  if (progress_) progress_->warning(message);
}

namespace {

class Executor {
 public:
  Executor(const GraphIR& graph, const RunOptions& options, bool planning)
      : st_(graph, options, planning),
        builder_(graph, planning),
        events_(builder_, options.observer, options.progress),
        cache_(st_, events_),
        runner_(st_, cache_, events_),
        planner_(st_, cache_, runner_, events_),
        scheduler_(st_, cache_, runner_, events_, [this](FrameState& fs) { planner_.plan_uncached(fs); }) {
    RunReport& r = builder_.report();
    r.cache_dir = cache_.disk().dir().string();
    r.cache_mode = to_string(options.cache_mode);
    r.threads = options.threads > 0 ? options.threads : tbb::this_task_arena::max_concurrency();
    if (st_.distributed()) r.ranks = options.comm->size();
  }

  RunReport& report() { return builder_.report(); }

  void prepare() {
    planner_.select();
    planner_.choose_frames();
    if (st_.full_frames) {
      report().first_frame = st_.full_frames->first;
      report().last_frame = st_.full_frames->last;
    }
    planner_.hash_keys();
  }

  void go() {
    auto t0 = Clock::now();
    tbb::task_arena arena(st_.opt.threads > 0 ? st_.opt.threads : tbb::task_arena::automatic);
    try {
      arena.execute([&] {
        planner_.plan_frames();
        planner_.plan_static();
        if (st_.planning) return;
        if (st_.distributed()) {
          scheduler_.run_static_distributed();
        } else {
          scheduler_.run_static();
        }
        scheduler_.run_frames();
        scheduler_.run_gathers();  // over the frames just run
      });
    } catch (...) {
      finish(t0, false);
      throw;
    }
    finish(t0, true);
    if (st_.distributed()) builder_.merge_ranks(*st_.opt.comm, st_.g);
  }

 private:
  void finish(Clock::time_point t0, bool completed) {
    // Static items planned but never touched were elided: their consumers all hit the cache.
    // (After a failure, untouched items were simply not reached. A plan counted them when planned.)
    std::vector<std::size_t> recorded;
    for (std::size_t i : st_.order) {
      NodeState& ns = st_.nodes[i];
      if (ns.ir->per_frame || !completed) continue;
      if (!ns.done && ns.plan != Plan::None) {
        if (!st_.planning) events_.item_finished(ItemEvent{i, std::nullopt, ItemOutcome::Elided});
        if (ns.plan == Plan::Elided) recorded.push_back(i);
      }
    }
    // Their recorded metrics still belong in the report (a sweep tabulates them); reading
    // one manifest each is I/O bound, so read them in parallel.
    tbb::parallel_for(std::size_t{0}, recorded.size(), [&](std::size_t k) {
      cache_.add_recorded_metrics(recorded[k], st_.nodes[recorded[k]].static_key);
    });
    report().wall_seconds = seconds_since(t0);
    for (std::size_t i = 0; i < st_.nodes.size(); ++i) {
      const NodeState& ns = st_.nodes[i];
      builder_.finish_node(i, ns.needed, ns.constructed.load(),
                           !ns.needed ? 0 : (st_.g.nodes[i].per_frame ? st_.selected_frames(st_.g.nodes[i]) : 1));
    }
  }

  RunState st_;
  ReportBuilder builder_;
  Events events_;
  CacheIO cache_;
  NodeRunner runner_;
  Planner planner_;
  Scheduler scheduler_;
};

}  // namespace

}  // namespace detail

RunReport plan(const GraphIR& graph, const RunOptions& options) {
  detail::Executor ex(graph, options, true);
  ex.prepare();
  ex.go();
  return ex.report();
}

RunReport run(const GraphIR& graph, const RunOptions& options, RunReport* report_on_failure) {
  detail::Executor ex(graph, options, false);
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
