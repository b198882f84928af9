#include "schedule.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <functional>

namespace spillway::detail {

const Outputs& Scheduler::obtain_static(std::size_t i) {
  NodeState& ns = st_.nodes[i];
  if (ns.ir->spec->frames == FrameMode::Gather) return obtain_gather(i);
  std::lock_guard lock(ns.item_mutex);
  if (ns.done) return ns.outputs;
  std::optional<Outputs> out;
  if (ns.plan == Plan::SharedLoad) out = cache_.load_shared(i, ns.static_key);
  else if (ns.plan != Plan::Run) out = cache_.load(i, ns.static_key, std::nullopt, &ns.preloaded);
  if (!out) {
    std::map<std::string, ValuePtr> inputs;
    std::map<std::string, std::string> keys;
    for (const auto& e : ns.ir->inputs) {
      inputs[e.port] = obtain_static(e.source).at(e.source_port);
      keys[e.port] = st_.nodes[e.source].static_key;
    }
    out = runner_.compute(i, ns.static_key, std::nullopt, inputs, keys);
  }
  ns.outputs = std::move(*out);
  ns.done = true;
  ns.preloaded.reset();
  return ns.outputs;
}

void Scheduler::run_static() {
  std::vector<std::size_t> to_run;
  std::vector<std::atomic<int>> pending(st_.nodes.size());
  for (std::size_t i : st_.order)
    if (!st_.g.nodes[i].per_frame && !st_.nodes[i].gathered && st_.nodes[i].plan == Plan::Run) to_run.push_back(i);
  for (std::size_t i : to_run) {
    int n = 0;
    for (const auto& e : st_.g.nodes[i].inputs) n += st_.nodes[e.source].plan == Plan::Run ? 1 : 0;
    pending[i] = n;
  }
  tbb::task_group tg;
  std::function<void(std::size_t)> launch = [&](std::size_t i) {
    tg.run([&, i] {
      obtain_static(i);
      for (std::size_t c : st_.nodes[i].static_consumers)
        if (st_.nodes[c].plan == Plan::Run && --pending[c] == 0) launch(c);
    });
  };
  for (std::size_t i : to_run)
    if (pending[i] == 0) launch(i);
  tg.wait();
  // Static targets are results: load (and so verify) them even when cached.
  for (std::size_t i : st_.order)
    if (!st_.g.nodes[i].per_frame && !st_.nodes[i].gathered && st_.nodes[i].is_target) obtain_static(i);
}

// The static items that some rank planned to run (every rank planned its own frames).
std::vector<bool> Scheduler::run_by_any_rank() {
  std::string mine(st_.nodes.size(), '0');
  for (std::size_t i : st_.order)
    if (!st_.g.nodes[i].per_frame && st_.nodes[i].plan == Plan::Run) mine[i] = '1';
  const auto all = st_.opt.comm->allgather(mine);
  std::vector<bool> run_any(st_.nodes.size(), false);
  for (const auto& r : all)
    for (std::size_t i = 0; i < st_.nodes.size() && i < r.size(); ++i) run_any[i] = run_any[i] || r[i] == '1';
  return run_any;
}

// The items any rank must run are computed once: level by level (a level's inputs are all in
// lower levels), a level's items are dealt to the ranks in turn, each rank computes its own (in
// parallel) and stores them in the shared disk cache, and the other ranks load them from there
// when they need them. Collective nodes (Similarity) run on all ranks at once. Items that cannot
// be shared (memory cache policy, or the disk cache off or read-only) are computed by every rank
// that needs them.
void Scheduler::run_static_distributed() {
  Communicator& comm = *st_.opt.comm;
  const GraphIR& g = st_.g;
  const std::vector<bool> run_any = run_by_any_rank();
  std::vector<int> level(st_.nodes.size(), 0);
  int max_level = -1;
  for (std::size_t i : st_.order) {
    if (g.nodes[i].per_frame || !run_any[i]) continue;
    for (const auto& e : g.nodes[i].inputs)
      if (run_any[e.source]) level[i] = std::max(level[i], level[e.source] + 1);
    max_level = std::max(max_level, level[i]);
  }
  for (int l = 0; l <= max_level; ++l) {
    std::vector<std::size_t> own;
    std::size_t dealt = 0;
    for (std::size_t i : st_.order) {
      if (g.nodes[i].per_frame || !run_any[i] || level[i] != l) continue;
      if (g.nodes[i].spec->collective || !cache_.shareable(st_.nodes[i])) continue;
      if (static_cast<int>(dealt++ % static_cast<std::size_t>(comm.size())) == st_.rank()) {
        st_.nodes[i].plan = Plan::Run;
        own.push_back(i);
      } else {
        st_.nodes[i].plan = Plan::SharedLoad;
      }
    }
    tbb::task_group tg;
    for (std::size_t i : own) tg.run([&, i] { obtain_static(i); });
    tg.wait();
    comm.allgather("");  // the level's entries are stored before anyone loads them
    for (std::size_t i : st_.order) {
      if (g.nodes[i].per_frame || !run_any[i] || level[i] != l || !g.nodes[i].spec->collective) continue;
      st_.nodes[i].plan = Plan::Run;
      obtain_static(i);
      comm.allgather("");
    }
  }
  // Static targets are results: rank 0 loads (and so verifies) them even when cached.
  if (st_.rank() == 0)
    for (std::size_t i : st_.order)
      if (!g.nodes[i].per_frame && st_.nodes[i].is_target) obtain_static(i);
}

const Outputs& Scheduler::obtain_frame(FrameState& fs, std::size_t i) {
  if (fs.done[i] && fs.uses[i] >= 0) return fs.outputs[i];
  std::optional<Outputs> out;
  if (fs.plans[i] != Plan::Run) out = cache_.load(i, fs.keys[i], fs.frame, &fs.preloaded[i]);
  if (!out) {
    std::map<std::string, ValuePtr> inputs;
    std::map<std::string, std::string> keys;
    for (const auto& e : st_.g.nodes[i].inputs) {
      if (st_.g.nodes[e.source].per_frame) {
        inputs[e.port] = obtain_frame(fs, e.source).at(e.source_port);
        keys[e.port] = fs.keys[e.source];
      } else {
        inputs[e.port] = obtain_static(e.source).at(e.source_port);
        keys[e.port] = st_.nodes[e.source].static_key;
      }
    }
    out = runner_.compute(i, fs.keys[i], fs.frame, inputs, keys);
    // Inputs that no other item of the frame reads go now, not with the frame.
    for (const auto& e : st_.g.nodes[i].inputs)
      if (st_.g.nodes[e.source].per_frame && fs.uses[e.source] > 0 && --fs.uses[e.source] == 0) {
        fs.outputs[e.source] = {};
        fs.uses[e.source] = -1;
      }
  }
  fs.outputs[i] = std::move(*out);
  fs.done[i] = true;
  fs.uses[i] = std::max(fs.uses[i], 0);
  return fs.outputs[i];
}

void Scheduler::run_frame(FrameState& fs) {
  const GraphIR& g = st_.g;
  const std::size_t n = st_.nodes.size();
  fs.done.assign(n, false);
  fs.outputs.assign(n, {});
  // Every item that may read an input counts: one planned to run, and a planned hit, which
  // computes (and reads its inputs) only if its entry turns out unusable; so a value a hit might
  // still need stays with the frame.
  fs.uses.assign(n, 0);
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame && fs.plans[i] != Plan::None && fs.plans[i] != Plan::Elided)
      for (const auto& e : g.nodes[i].inputs)
        if (g.nodes[e.source].per_frame) ++fs.uses[e.source];
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame && (st_.nodes[i].is_target || st_.nodes[i].feeds_gather) &&
        g.nodes[i].computes_frame(fs.frame))
      obtain_frame(fs, i);
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame && !fs.done[i] && g.nodes[i].computes_frame(fs.frame))
      events_.item_finished(ItemEvent{i, fs.frame, ItemOutcome::Elided});
  // A frame's values are not needed once it is done (the memory store keeps them where something
  // may read them again: RunState::keeps_in_memory).
  fs.outputs = {};
  fs.uses = {};
  if (!st_.gathers) fs.keys = {};  // a gatherer reads the frames' items by their keys
  fs.preloaded = {};
}

void Scheduler::run_frames() {
  if (!st_.frames) return;
  bool any = false;
  for (std::size_t i : st_.order) any |= st_.g.nodes[i].per_frame;
  if (!any) return;
  std::atomic<std::int64_t> frames_done{0};
  const FrameRange range = *st_.frames;
  // By frame number, not by state: a frame not planned one by one gets its state when it runs,
  // so memory holds the frames being run, not the range.
  tbb::parallel_for(tbb::blocked_range<std::int64_t>(range.first, range.last + 1, 1), [&](const auto& r) {
    for (std::int64_t f = r.begin(); f != r.end(); ++f) {
      if (cancellation::requested()) throw Interrupted();
      bool computed = false;  // by the nodes' `frames:` selections, perhaps nothing at all
      for (std::size_t i : st_.order)
        computed = computed || (st_.g.nodes[i].per_frame && st_.g.nodes[i].computes_frame(f));
      FrameState* fs = computed ? st_.planned_frame(f) : nullptr;
      FrameState uncached;
      if (computed && !fs) {
        uncached.frame = f;
        plan_uncached_(uncached);
        fs = &uncached;
      }
      if (computed) run_frame(*fs);
      if (st_.opt.progress) st_.opt.progress->frames_progress(++frames_done, range.count());
    }
  });
}

}  // namespace spillway::detail
