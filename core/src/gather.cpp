// Gather nodes (FrameMode::Gather): an item computed once per run over the run's frame range, whose
// inputs from per-frame nodes it reads one frame at a time, in frame order. That is all core knows of
// them; what a node makes of the frames (a film, an index of the files written) is its own affair.
//
// Keys and plans: a gatherer's key is its key prefix (type, version, params), its static inputs' keys
// and, per gathered port, what fixes the keys of the items it gathers (the range, the selections and
// the source's frame pattern: gathered_key); so one changed frame recomputes it, and it is cached and
// published whole like any item. A gatherer that must run demands its per-frame inputs in every
// frame, so it is planned before the frames' plans (Planner::plan_frames). What it feeds is static
// (the loader refuses a per-frame consumer) and is keyed and planned with it. A --target of its inputs alone never reaches it: the
// needed set is what is upstream of the targets.
//
// Running: the frames run first, in parallel, as always (their items stored in the caches, the
// gathered ones in the memory store too); then the gatherer reads each frame's items back from the
// memory store or the disk cache, one frame at a time (a frame not planned one by one is keyed
// again), so memory holds one frame of them however long the range. An item neither holds any more (a
// memory-only node whose items the memory budget evicted) is pulled again: loaded or recomputed.
//
// A distributed run is refused (mark_gathered): each rank plans only its block of the frames, so no
// rank knows the whole range's keys. The hint says how to do it instead: the frames on the ranks into
// the shared cache, then the gatherer in one process, which finds them there.
#include <algorithm>

#include "plan.hpp"
#include "schedule.hpp"
#include "spillway/hash.hpp"

namespace spillway::detail {

namespace {

bool is_gather(const NodeIR& n) { return n.spec->frames == FrameMode::Gather; }

// A gatherer reads the frames that all its per-frame inputs are computed for (their `frames:` selections).
bool gathers_frame(const GraphIR& g, const NodeIR& n, std::int64_t frame) {
  for (const auto& e : n.inputs)
    if (g.nodes[e.source].per_frame && !g.nodes[e.source].computes_frame(frame)) return false;
  return true;
}

// What stands for a gathered input in the gatherer's key and manifest: the gathered frames (the
// run's range and the `frames:` selections that pick from it) and the source's frame pattern,
// which fixes the source's key at each of them. As specific as the list of the items' keys, and
// it costs nothing per frame, so that a plan of a long range need not key every frame.
std::string gathered_key(const RunState& st, const NodeIR& n, const InputEdge& e) {
  Hasher h;
  h.str("gathered-2").i64(st.frames->first).i64(st.frames->last);
  for (const auto& in : n.inputs)
    if (st.g.nodes[in.source].per_frame)
      for (const auto& f : st.g.nodes[in.source].frame_filters) h.str(f.str());
  h.str("pattern").str(st.nodes[e.source].frame_pattern);
  return h.hex();
}

}  // namespace

void Planner::mark_gathered() {
  for (std::size_t i : st_.order) {
    NodeState& ns = st_.nodes[i];
    ns.gathered = is_gather(*ns.ir);
    for (const auto& e : ns.ir->inputs) ns.gathered = ns.gathered || st_.nodes[e.source].gathered;
    st_.gathers = st_.gathers || ns.gathered;
    if (!is_gather(*ns.ir) || !st_.distributed()) continue;
    std::string source;
    for (const auto& e : ns.ir->inputs)
      if (st_.g.nodes[e.source].per_frame) source = st_.g.nodes[e.source].name;
    throw GraphError({Diagnostic{
        ns.ir->loc,
        "node '" + ns.ir->name + "' (" + ns.ir->type + ") gathers every frame of the range, but this run spreads " +
            "the frames over " + std::to_string(st_.opt.comm->size()) + " ranks, none of which sees them all",
        "run '" + ns.ir->name + "' in one process: first the frames on the ranks (e.g. mpirun ... spillway run " +
            "GRAPH --target " + source + "), then 'spillway run GRAPH' without mpirun, which finds them in the " +
            "shared cache"}});
  }
}

std::string Planner::gather_key(std::size_t i) const {
  const NodeState& ns = st_.nodes[i];
  Hasher h;
  h.str("spillway-key-1").str(ns.prefix).str("gather");
  std::vector<const InputEdge*> edges;
  for (const auto& e : ns.ir->inputs) edges.push_back(&e);
  std::sort(edges.begin(), edges.end(), [](auto* a, auto* b) { return a->port < b->port; });
  for (const InputEdge* e : edges) {
    const NodeState& src = st_.nodes[e->source];
    h.str(e->port).str(src.ir->per_frame ? gathered_key(st_, *ns.ir, *e) : src.static_key).str(e->source_port);
  }
  return h.hex();
}

// Keys in topological order (a gatherer's consumers key on its key), plans backwards from the
// targets as plan_static does; a gatherer that runs demands its per-frame inputs in every frame.
void Planner::plan_gathers() {
  if (!st_.gathers) return;
  for (std::size_t i : st_.order) {
    NodeState& ns = st_.nodes[i];
    if (!ns.gathered) continue;
    ns.static_key = is_gather(*ns.ir) ? gather_key(i) : item_key(i, std::nullopt, nullptr);
    events_.node_key(i, ns.static_key);
  }
  for (auto it = st_.order.rbegin(); it != st_.order.rend(); ++it) {
    const std::size_t i = *it;
    NodeState& ns = st_.nodes[i];
    if (!ns.gathered) continue;
    if (!ns.is_target && !ns.demanded) {
      ns.plan = Plan::Elided;
    } else {
      ns.plan = cache_.probe(i, ns.static_key, std::nullopt, [&] { return runner_.construct(i); }, &ns.preloaded);
      if (ns.plan == Plan::Run)
        for (const auto& e : ns.ir->inputs) {
          if (st_.g.nodes[e.source].per_frame) st_.nodes[e.source].feeds_gather = true;
          else st_.nodes[e.source].demanded = true;
        }
    }
    events_.item_planned(i, std::nullopt, ns.plan);
  }
}

void Scheduler::run_gathers() {
  if (!st_.gathers) return;
  // In topological order, so a gatherer is done before what it feeds asks for it.
  for (std::size_t i : st_.order) {
    const NodeState& ns = st_.nodes[i];
    if (ns.gathered && (ns.plan == Plan::Run || ns.is_target)) obtain_static(i);
  }
}

const Outputs& Scheduler::obtain_gather(std::size_t i) {
  NodeState& ns = st_.nodes[i];
  std::lock_guard lock(ns.item_mutex);
  if (ns.done) return ns.outputs;
  std::optional<Outputs> out;
  if (ns.plan != Plan::Run) out = cache_.load(i, ns.static_key, std::nullopt, &ns.preloaded);
  if (!out) {
    std::map<std::string, ValuePtr> inputs;
    std::map<std::string, std::string> keys;
    std::vector<const InputEdge*> gathered;
    for (const auto& e : ns.ir->inputs) {
      if (st_.g.nodes[e.source].per_frame) {
        gathered.push_back(&e);
        keys[e.port] = gathered_key(st_, *ns.ir, e);
        continue;
      }
      inputs[e.port] = obtain_static(e.source).at(e.source_port);
      keys[e.port] = st_.nodes[e.source].static_key;
    }
    const FrameRange range = *st_.frames;
    FrameFeed feed;
    for (std::int64_t f = range.first; f <= range.last; ++f) feed.frames += gathers_frame(st_.g, *ns.ir, f) ? 1 : 0;
    feed.each = [&](const FrameFeed::Each& fn) {
      for (std::int64_t f = range.first; f <= range.last; ++f) {
        if (!gathers_frame(st_.g, *ns.ir, f)) continue;
        if (cancellation::requested()) throw Cancelled();
        FrameState* fs = st_.planned_frame(f);
        FrameState uncached;  // a frame not planned one by one: its keys again
        if (!fs) {
          uncached.frame = f;
          plan_uncached_(uncached);
          fs = &uncached;
        }
        std::map<std::string, ValuePtr> values;
        for (const InputEdge* e : gathered) values[e->port] = frame_outputs(*fs, e->source).at(e->source_port);
        fn(f, values);
      }
    };
    out = runner_.compute(i, ns.static_key, std::nullopt, inputs, keys, &feed);
  }
  ns.outputs = std::move(*out);
  ns.done = true;
  ns.preloaded.reset();
  return ns.outputs;
}

Outputs Scheduler::frame_outputs(FrameState& fs, std::size_t src) {
  if (auto out = cache_.reload(src, fs.keys[src])) return std::move(*out);
  // Gone from both caches: pull the frame's item again, trying the caches first at every step.
  const std::size_t n = st_.nodes.size();
  fs.done.assign(n, false);
  fs.outputs.assign(n, {});
  fs.uses.assign(n, 0);
  fs.preloaded.assign(n, std::nullopt);
  for (Plan& p : fs.plans)
    if (p == Plan::Run) p = Plan::MemoryHit;
  Outputs out = obtain_frame(fs, src);
  fs.outputs = {};
  fs.preloaded = {};
  return out;
}

}  // namespace spillway::detail
