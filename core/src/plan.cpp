#include "plan.hpp"

#include <unistd.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <unordered_map>

#include "frame_classes.hpp"
#include "spillway/hash.hpp"

namespace spillway::detail {

namespace {

// An output path as the key holds it: relative to the graph's folder when it lies inside it, so
// that moving the project folder (graph, outputs and all) keeps every key; absolute otherwise.
std::string output_path_for_key(const std::string& path, const std::filesystem::path& base) {
  if (base.empty()) return path;
  const std::filesystem::path rel = std::filesystem::path(path).lexically_relative(base);
  if (rel.empty() || *rel.begin() == "..") return path;
  return "graph-folder:" + rel.generic_string();
}

// Type name, version and the canonical invalidating parameters: the part of a key
// that does not depend on inputs or frame.
std::string key_prefix(const NodeIR& n, const std::filesystem::path& base) {
  Hasher h;
  h.str("spillway-node").str(n.type).str(n.spec->version);
  for (const auto& [name, entry] : n.params) {  // std::map: sorted by name, so canonical
    const ParamSpec* spec = n.spec->find_param(name);
    if (!spec->invalidates) continue;
    h.str(name);
    if (spec->type == ParamType::InputFile && spec->files_from && !std::get<std::string>(entry.value).empty()) {
      // Every file the value names, in order: editing any frame of a sequence recomputes.
      const std::vector<std::string> files = spec->files_from(std::get<std::string>(entry.value), n.resolved_params());
      h.str("files-content").u64(files.size());
      for (const auto& file : files) h.str(file_hash128(file));
      continue;
    }
    if (spec->type == ParamType::InputFile) {
      const std::string& file = std::get<std::string>(entry.value);
      h.str("file-content").str(file.empty() ? std::string("no file") : file_hash128(file));
      continue;
    }
    if (spec->type == ParamType::OutputPath) {
      h.str("s").str(output_path_for_key(std::get<std::string>(entry.value), base));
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

// The keys of the entries in a node type's folder (its dot-names are in-flight entries and the index).
std::vector<std::string> entry_keys(const DiskCache& disk, const std::string& type) {
  std::vector<std::string> keys;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(disk.dir() / type, ec), end; !ec && it != end; it.increment(ec)) {
    std::string name = it->path().filename().string();
    if (name.front() != '.') keys.push_back(std::move(name));
  }
  return keys;
}

// The frame each of `keys`, entries of `type`, holds (nullopt: none, or an unusable entry): from
// the type's frame index, so that a plan reads no manifest of an indexed entry, else from the
// entry's manifest, whose line is then appended to the index where `heal` (a cache written by an
// older version, or a crash between an entry and its line, costs one run's reads).
std::vector<std::optional<std::int64_t>> entry_frames(const DiskCache& disk, const std::string& type,
                                                      const std::vector<std::string>& keys, bool heal) {
  std::unordered_map<std::string_view, std::size_t> position;
  for (std::size_t k = 0; k < keys.size(); ++k) position.emplace(keys[k], k);
  std::vector<std::optional<std::int64_t>> frames(keys.size());
  std::vector<char> indexed(keys.size(), 0);  // a line names it: its manifest is not read
  disk.read_frame_index(type, [&](std::string_view key, std::optional<std::int64_t> frame) {
    const auto it = position.find(key);  // a stale line (an entry since removed) finds none
    if (it == position.end()) return;
    frames[it->second] = frame;
    indexed[it->second] = 1;
  });
  std::vector<char> usable(keys.size(), 0);
  tbb::parallel_for(std::size_t{0}, keys.size(), [&](std::size_t k) {
    if (indexed[k]) return;
    const auto m = disk.probe(type, keys[k], nullptr);
    if (m) frames[k] = m->frame;
    usable[k] = m.has_value();
  });
  std::vector<std::pair<std::string, std::optional<std::int64_t>>> lines;
  for (std::size_t k = 0; k < keys.size(); ++k)
    if (usable[k]) lines.emplace_back(keys[k], frames[k]);
  if (heal) disk.append_frame_index(type, lines);
  return frames;
}

}  // namespace

std::int64_t RunState::selected_frames(const NodeIR& n) const {
  return full_frames ? selected_frame_count(n, *full_frames) : 0;
}

void Planner::select() {
  const GraphIR& g = st_.g;
  for (std::size_t i = 0; i < g.nodes.size(); ++i) st_.nodes[i].ir = &g.nodes[i];
  std::vector<Target> targets;
  if (!st_.opt.targets.empty()) {
    for (const auto& t : st_.opt.targets) targets.push_back(parse_target(g, t, SourceLoc{"--target " + t, 0, 0}));
  } else {
    targets = g.outputs;
  }
  if (targets.empty())
    throw GraphError({Diagnostic{SourceLoc{g.file.string(), 0, 0}, "nothing to compute: the graph has no outputs",
                                 "add 'outputs: [node]' to the graph or pass --target NODE"}});
  for (const auto& t : targets) st_.nodes[t.node].is_target = true;
  // The needed set: everything upstream of a target.
  std::vector<std::size_t> stack;
  for (std::size_t i = 0; i < st_.nodes.size(); ++i)
    if (st_.nodes[i].is_target) stack.push_back(i);
  while (!stack.empty()) {
    std::size_t i = stack.back();
    stack.pop_back();
    if (st_.nodes[i].needed) continue;
    st_.nodes[i].needed = true;
    for (const auto& e : g.nodes[i].inputs) stack.push_back(e.source);
  }
  st_.order.clear();
  for (std::size_t i : g.topological_order())
    if (st_.nodes[i].needed) st_.order.push_back(i);
  mark_gathered();
}

void Planner::choose_frames() {
  const GraphIR& g = st_.g;
  bool any_per_frame = false;
  for (std::size_t i : st_.order) any_per_frame |= g.nodes[i].per_frame;
  if (!any_per_frame) return;
  st_.frames = st_.opt.frames ? st_.opt.frames : g.frames;
  if (!st_.frames) {
    std::string name;
    for (std::size_t i : st_.order)
      if (g.nodes[i].per_frame) {
        name = g.nodes[i].name;
        break;
      }
    throw GraphError({Diagnostic{SourceLoc{g.file.string(), 0, 0},
                                 "node '" + name + "' is computed per frame, but no frame range was given",
                                 "pass --frames FIRST:LAST (e.g. --frames 0:99) or add 'frames: 0:99' to the graph"}});
  }
  st_.full_frames = st_.frames;
  if (st_.plans_every_frame()) check_frame_state_size();  // before anything walks the range frame by frame
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame && st_.nodes[i].is_target && st_.selected_frames(g.nodes[i]) == 0) {
      std::string sel;
      for (const auto& f : g.nodes[i].frame_filters) sel += (sel.empty() ? "" : " and ") + f.str();
      events_.warning("node '" + g.nodes[i].name + "' selects frames " + sel +
                      ", none of which is in the run's range " + st_.frames->str() + ": it computes nothing");
    }
  if (st_.distributed()) {  // this rank's block of the frames
    const FrameBlock b = frame_block(st_.frames->first, st_.frames->last, st_.rank(), st_.opt.comm->size());
    if (b.empty()) st_.frames.reset();
    else st_.frames = FrameRange{b.first, b.last};
  }
}

void Planner::hash_keys() {
  for (std::size_t i : st_.order) {
    NodeState& ns = st_.nodes[i];
    ns.params = ns.ir->resolved_params();
    try {
      ns.prefix = key_prefix(*ns.ir, st_.g.base_dir);
    } catch (const std::exception& e) {
      throw RunError(ns.ir->name, std::nullopt, std::string("cannot hash an input file: ") + e.what(),
                     "check that the files named by its parameters are readable");
    }
    if (ns.ir->per_frame) ns.frame_pattern = frame_pattern(i);
    if (!ns.ir->per_frame && !ns.gathered) {  // a gathered node's key waits for the frames' (plan_gathers)
      ns.static_key = item_key(i, std::nullopt, nullptr);
      events_.node_key(i, ns.static_key);
    }
    for (const auto& e : ns.ir->inputs)
      if (!st_.g.nodes[e.source].per_frame && !ns.ir->per_frame && !ns.gathered)
        st_.nodes[e.source].static_consumers.push_back(i);
  }
}

std::string Planner::item_key(std::size_t i, std::optional<std::int64_t> frame,
                              const std::vector<std::string>* frame_keys) {
  const NodeState& ns = st_.nodes[i];
  Hasher h;
  h.str("spillway-key-1").str(ns.prefix);
  if (ns.ir->per_frame) h.str("frame").i64(*frame);
  std::vector<const InputEdge*> edges;
  for (const auto& e : ns.ir->inputs) edges.push_back(&e);
  std::sort(edges.begin(), edges.end(), [](auto* a, auto* b) { return a->port < b->port; });
  for (const InputEdge* e : edges) {
    const NodeState& src = st_.nodes[e->source];
    h.str(e->port).str(src.ir->per_frame ? (*frame_keys)[e->source] : src.static_key).str(e->source_port);
  }
  return h.hex();
}

// As item_key, but with the frame left out and the per-frame inputs' patterns for their keys.
std::string Planner::frame_pattern(std::size_t i) const {
  const NodeState& ns = st_.nodes[i];
  Hasher h;
  h.str("spillway-frame-pattern-1").str(ns.prefix);
  std::vector<const InputEdge*> edges;
  for (const auto& e : ns.ir->inputs) edges.push_back(&e);
  std::sort(edges.begin(), edges.end(), [](auto* a, auto* b) { return a->port < b->port; });
  for (const InputEdge* e : edges) {
    const NodeState& src = st_.nodes[e->source];
    h.str(e->port).str(src.ir->per_frame ? src.frame_pattern : src.static_key).str(e->source_port);
  }
  return h.hex();
}

// One frame's keys and plans: backwards from the per-frame targets, a hit stops the walk and a
// miss demands its inputs (a static input is marked for plan_static). `first`: report its keys.
void Planner::frame_keys(FrameState& fs) {
  fs.keys.assign(st_.nodes.size(), {});
  for (std::size_t i : st_.order)
    if (st_.g.nodes[i].per_frame) fs.keys[i] = item_key(i, fs.frame, &fs.keys);
}

void Planner::walk_frame(std::int64_t frame, std::vector<Plan>& plans,
                         const std::function<Plan(std::size_t)>& verdict) {
  const GraphIR& g = st_.g;
  const std::size_t n = st_.nodes.size();
  plans.assign(n, Plan::None);
  std::vector<bool> demanded(n, false);
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame && (st_.nodes[i].is_target || st_.nodes[i].feeds_gather) &&
        g.nodes[i].computes_frame(frame))
      demanded[i] = true;
  for (auto it = st_.order.rbegin(); it != st_.order.rend(); ++it) {
    std::size_t i = *it;
    if (!g.nodes[i].per_frame) continue;
    if (!g.nodes[i].computes_frame(frame)) continue;  // not selected: no item at all (Plan::None)
    if (!demanded[i]) {
      plans[i] = Plan::Elided;
      continue;
    }
    plans[i] = verdict(i);
    if (plans[i] != Plan::Run) continue;
    for (const auto& e : g.nodes[i].inputs) {
      if (g.nodes[e.source].per_frame) demanded[e.source] = true;
      else if (!st_.nodes[e.source].demanded.load(std::memory_order_relaxed)) st_.nodes[e.source].demanded = true;
    }
  }
}

void Planner::plan_frame(FrameState& fs, bool first) {
  const GraphIR& g = st_.g;
  fs.preloaded.assign(st_.nodes.size(), std::nullopt);
  walk_frame(fs.frame, fs.plans, [&](std::size_t i) {
    return cache_.probe(i, fs.keys[i], fs.frame, [&] { return runner_.construct(i); }, &fs.preloaded[i]);
  });
  for (std::size_t i : st_.order)
    if (g.nodes[i].per_frame) events_.item_planned(i, fs.frame, fs.plans[i]);
  if (first)
    for (std::size_t i : st_.order)
      if (g.nodes[i].per_frame) events_.node_key(i, fs.keys[i]);
}

void Planner::plan_uncached(FrameState& fs) {
  frame_keys(fs);
  fs.preloaded.assign(st_.nodes.size(), std::nullopt);
  walk_frame(fs.frame, fs.plans, [](std::size_t) { return Plan::Run; });
}

// The frames the disk cache may hold items of: those its entries of the needed per-frame node
// types hold, as their types' frame indexes (or, for an entry without a line, its manifest) say,
// unless there are no fewer entries than frames (then probing every frame's items reads less).
// Every frame where plans_every_frame(); none where the disk cache is not read. A run that writes
// the cache appends the lines the indexes lack; `plan` and `--cache read-only` write nothing.
std::vector<std::int64_t> Planner::frames_to_plan() const {
  const FrameRange r = *st_.frames;
  std::vector<std::int64_t> frames;
  const auto every = [&] {
    frames.resize(static_cast<std::size_t>(r.count()));
    for (std::size_t k = 0; k < frames.size(); ++k) frames[k] = r.first + static_cast<std::int64_t>(k);
    return frames;
  };
  if (st_.plans_every_frame()) return every();
  if (st_.opt.cache_mode == CacheMode::Refresh || !cache_.disk().reads()) return frames;
  std::set<std::string> types;
  for (std::size_t i : st_.order)
    if (st_.g.nodes[i].per_frame && cache_.disk_enabled(st_.nodes[i])) types.insert(st_.g.nodes[i].type);
  std::vector<std::pair<std::string, std::vector<std::string>>> entries;  // node type, keys
  std::int64_t count = 0;
  for (const auto& type : types) {
    entries.emplace_back(type, entry_keys(cache_.disk(), type));
    count += static_cast<std::int64_t>(entries.back().second.size());
  }
  // A run heals the indexes whatever its range (a cache is mostly run over short ranges, and a
  // later plan of a long one reads them), once per entry; one process of a distributed run does.
  const bool heal = !st_.planning && cache_.disk().writes() && (!st_.distributed() || st_.rank() == 0);
  if (count >= r.count() && !heal) return every();
  for (const auto& [type, keys] : entries)
    for (const auto& frame : entry_frames(cache_.disk(), type, keys, heal))
      if (frame && *frame >= r.first && *frame <= r.last) frames.push_back(*frame);
  if (count >= r.count()) return every();
  std::sort(frames.begin(), frames.end());
  frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
  return frames;
}

// The frames not planned one by one are alike but for the nodes' `frames:` selections: one plan
// for each set of selecting nodes (for_each_selection_class), counted, not stored.
void Planner::count_uncached() {
  const FrameRange r = *st_.frames;
  const auto& planned = st_.frame_states;
  if (planned.empty() || planned.front().frame != r.first) {  // the first frame's keys stand for the nodes
    FrameState fs;
    fs.frame = r.first;
    frame_keys(fs);
    for (std::size_t i : st_.order)
      if (st_.g.nodes[i].per_frame) events_.node_key(i, fs.keys[i]);
  }
  if (r.count() == static_cast<std::int64_t>(planned.size())) return;
  std::vector<const NodeIR*> selecting;  // per-frame nodes with `frames:` selections
  for (std::size_t i : st_.order)
    if (st_.g.nodes[i].per_frame && !st_.g.nodes[i].frame_filters.empty()) selecting.push_back(&st_.g.nodes[i]);
  const auto selection = [&](std::int64_t f) {
    Selection sel;
    for (const NodeIR* n : selecting) sel.push_back(n->computes_frame(f));
    return sel;
  };
  std::map<Selection, std::pair<std::int64_t, std::int64_t>> classes;  // -> (a frame, how many)
  for_each_selection_class(selecting, r, [&](const Selection& sel, std::int64_t f, std::int64_t n) {
    classes.try_emplace(sel, f, 0).first->second.second += n;
  });
  for (const FrameState& fs : planned) --classes[selection(fs.frame)].second;
  for (const auto& entry : classes) {  // not a structured binding: clang 14 (the fuzz build) cannot capture one
    const Selection& sel = entry.first;
    std::vector<Plan> plans;
    walk_frame(entry.second.first, plans, [](std::size_t) { return Plan::Run; });
    const auto each = [&](const std::function<void(std::int64_t)>& fn) {  // for a caller's observer
      for (std::int64_t f = r.first; f <= r.last; ++f)
        if (!st_.planned_frame(f) && selection(f) == sel) fn(f);
    };
    for (std::size_t i : st_.order)
      if (st_.g.nodes[i].per_frame) events_.items_planned(i, entry.second.second, plans[i], each);
  }
}

/// Where every frame of the run's range gets its plan up front (RunState::plans_every_frame: keys,
/// plans, outputs of each per-frame node, measured 11 KB a frame for the river's 7 per-frame nodes,
/// 10.7 GB for 10^6 frames), a range
/// whose state would pass half the machine's memory (at most 16 GiB) is refused with the range that
/// fits, instead of failing in new[] or being killed.
void Planner::check_frame_state_size() const {
  constexpr double kBytesPerFrameNode = 2048.0;
  const double physical = static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  const double kMaxFrameStateBytes = std::min(16.0 * 1024 * 1024 * 1024, physical > 0 ? 0.5 * physical : 1e300);
  double per_frame_nodes = 0.0;
  for (std::size_t i : st_.order) per_frame_nodes += st_.g.nodes[i].per_frame ? 1.0 : 0.0;
  // Each rank plans only its block of the range.
  const double ranks = st_.distributed() ? static_cast<double>(st_.opt.comm->size()) : 1.0;
  const double count = static_cast<double>(st_.frames->count()) / ranks;
  const double bytes = count * per_frame_nodes * kBytesPerFrameNode;
  if (bytes <= kMaxFrameStateBytes) return;
  const auto most = static_cast<std::int64_t>(ranks * kMaxFrameStateBytes / (per_frame_nodes * kBytesPerFrameNode));
  throw GraphError({Diagnostic{
      SourceLoc{st_.g.file.string(), 0, 0},
      "the frame range " + st_.frames->str() + " holds " + std::to_string(st_.frames->count()) +
          " frames; planning them at once would take about " + std::to_string(static_cast<long long>(bytes / (1u << 30))) +
          " GiB (" + std::to_string(static_cast<int>(per_frame_nodes)) + " per-frame nodes)",
      "run at most " + std::to_string(most) + " frames at a time (e.g. --frames " + std::to_string(st_.frames->first) +
          ":" + std::to_string(st_.frames->first + most - 1) + ", then the next range), or spread them over ranks "
          "(mpirun): each rank plans only its block"}});
}

void Planner::plan_frames() {
  if (!st_.frames) return;
  bool any = false;
  for (std::size_t i : st_.order) any |= st_.g.nodes[i].per_frame;
  if (!any) return;
  const std::vector<std::int64_t> frames = frames_to_plan();
  st_.frame_states.resize(frames.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, frames.size()), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      if (cancellation::requested()) throw Interrupted();
      FrameState& fs = st_.frame_states[k];
      fs.frame = frames[k];
      frame_keys(fs);
    }
  });
  plan_gathers();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, frames.size()), [&](const auto& r) {
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      if (cancellation::requested()) throw Interrupted();
      plan_frame(st_.frame_states[k], frames[k] == st_.frames->first);
    }
  });
  count_uncached();
}

void Planner::plan_static() {
  for (auto it = st_.order.rbegin(); it != st_.order.rend(); ++it) {
    NodeState& ns = st_.nodes[*it];
    if (ns.ir->per_frame || ns.gathered) continue;  // gathered: planned by plan_gathers
    if (!ns.is_target && !ns.demanded) {
      ns.plan = Plan::Elided;
    } else {
      const std::size_t i = *it;
      ns.plan = cache_.probe(i, ns.static_key, std::nullopt, [&] { return runner_.construct(i); }, &ns.preloaded);
      if (ns.plan == Plan::Run)
        for (const auto& e : ns.ir->inputs) st_.nodes[e.source].demanded = true;
    }
    events_.item_planned(*it, std::nullopt, ns.plan);
  }
}

}  // namespace spillway::detail
