#include "cache_io.hpp"

#include <nlohmann/json.hpp>

#include "checkpoints.hpp"
#include "json_text.hpp"

namespace spillway::detail {

namespace {

std::string params_json(const NodeIR& n) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& param : n.params) {  // not a structured binding: clang 14 (the fuzz build) cannot capture one
    const std::string& name = param.first;
    std::visit([&](const auto& v) { j[name] = v; }, param.second.value);
  }
  return dump_json(j);  // a path parameter may hold bytes that are not UTF-8
}

}  // namespace

std::string item_name(const NodeIR& n, std::optional<std::int64_t> frame) {
  return "node '" + n.name + "'" + (frame ? " frame " + std::to_string(*frame) : std::string());
}

std::uint64_t outputs_bytes(const Outputs& outputs) {
  std::uint64_t bytes = 0;
  for (const auto& [p, v] : outputs) bytes += v->bytes();
  return bytes;
}

CacheIO::CacheIO(const RunState& state, Events& events)
    : st_(state),
      events_(events),
      disk_(state.opt.cache_dir.empty() ? default_cache_dir(state.g) : state.opt.cache_dir, state.opt.cache_mode),
      own_memory_(state.opt.memory_budget),
      memory_(state.opt.memory ? *state.opt.memory : own_memory_) {}

Plan CacheIO::probe(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                    const std::function<const Node*()>& node, std::optional<LoadedEntry>* preloaded) {
  const NodeState& ns = st_.nodes[i];
  if (st_.opt.cache_mode == CacheMode::Refresh) return Plan::Run;
  if (memory_.contains(key)) return Plan::MemoryHit;
  if (!disk_enabled(ns) || !disk_.reads()) return Plan::Run;
  std::string why;
  auto m = disk_.probe(ns.ir->type, key, &why);
  if (!m) {
    if (!why.empty())
      events_.warning("cache entry of " + item_name(*ns.ir, frame) + " is unusable (" + why +
                      (st_.planning ? "); a run would recompute it" : "); recomputing it"));
    return Plan::Run;
  }
  if (ns.ir->spec->writes_files && !st_.planning) {
    // A writer's cached result is only good while its files are still as it wrote them.
    std::string load_why;
    LoadedEntry entry;
    auto outputs = disk_.load(ns.ir->type, key, &entry.manifest, &load_why);
    if (!outputs || !node()->cached_outputs_valid(*outputs)) {
      events_.warning("files written by " + item_name(*ns.ir, frame) + " are missing or changed; writing them again");
      return Plan::Run;
    }
    entry.outputs = std::move(*outputs);
    *preloaded = std::move(entry);
  }
  return Plan::DiskHit;
}

// Every declared output is there (an entry written by an older version of a node may lack one).
bool CacheIO::usable(const NodeState& ns, const Outputs& outputs) {
  for (const auto& port : ns.ir->spec->outputs)
    if (!outputs.count(port.name)) {
      events_.warning("cache entry of node '" + ns.ir->name + "' lacks output '" + port.name + "'; recomputing it");
      return false;
    }
  return true;
}

std::optional<Outputs> CacheIO::load(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                                     std::optional<LoadedEntry>* preloaded) {
  const NodeState& ns = st_.nodes[i];
  if (st_.opt.cache_mode == CacheMode::Refresh) return std::nullopt;
  auto t0 = Clock::now();
  if (auto m = memory_.get(key)) {
    events_.item_finished(ItemEvent{i, frame, ItemOutcome::MemoryHit, seconds_since(t0), m->compute_seconds,
                                    &m->metrics, outputs_bytes(m->outputs), &m->outputs});
    return std::move(m->outputs);
  }
  if (!disk_enabled(ns) || !disk_.reads()) return std::nullopt;
  std::optional<Outputs> outputs;
  EntryManifest manifest;
  if (preloaded && *preloaded) {  // read while planning
    outputs = std::move((*preloaded)->outputs);
    manifest = std::move((*preloaded)->manifest);
    preloaded->reset();
  } else {
    std::string why;
    outputs = disk_.load(ns.ir->type, key, &manifest, &why);
    if (!outputs) {
      if (!why.empty())
        events_.warning("cache entry of " + item_name(*ns.ir, frame) + " is unusable (" + why + "); recomputing it");
      return std::nullopt;
    }
  }
  if (!usable(ns, *outputs)) return std::nullopt;
  if (st_.keeps_in_memory(i)) memory_.put(key, Recorded{*outputs, manifest.metrics, manifest.compute_seconds});
  for (const auto& w : manifest.warnings)
    events_.warning(item_name(*ns.ir, frame) + ": " + w + " (recorded when it was computed)");
  events_.item_finished(ItemEvent{i, frame, ItemOutcome::DiskHit, seconds_since(t0), manifest.compute_seconds,
                                  &manifest.metrics, outputs_bytes(*outputs), &*outputs});
  return outputs;
}

std::optional<Outputs> CacheIO::load_published(std::size_t i, const std::string& key,
                                               std::optional<std::int64_t> frame, const Node& node) {
  const NodeState& ns = st_.nodes[i];
  if (st_.opt.cache_mode == CacheMode::Refresh || !disk_enabled(ns) || !disk_.reads()) return std::nullopt;
  if (memory_.contains(key)) return load(i, key, frame);
  // An entry that is absent, or still as unusable as when planning warned of it, is no news.
  if (!disk_.probe(ns.ir->type, key, nullptr)) return std::nullopt;
  if (!ns.ir->spec->writes_files) return load(i, key, frame);
  // A writer planned to run because its files changed must write them again, entry or not.
  std::optional<LoadedEntry> entry = LoadedEntry{};
  auto outputs = disk_.load(ns.ir->type, key, &entry->manifest, nullptr);
  if (!outputs || !node.cached_outputs_valid(*outputs)) return std::nullopt;
  entry->outputs = std::move(*outputs);
  return load(i, key, frame, &entry);
}

std::optional<Outputs> CacheIO::load_shared(std::size_t i, const std::string& key) {
  const NodeState& ns = st_.nodes[i];
  auto t0 = Clock::now();
  if (auto m = memory_.get(key)) return std::move(m->outputs);
  std::string why;
  EntryManifest manifest;
  auto outputs = disk_.load(ns.ir->type, key, &manifest, &why);
  if (!outputs) {
    events_.warning("rank " + std::to_string(st_.rank()) + " could not load node '" + ns.ir->name +
                    "', computed by another rank, from the cache folder " + disk_.dir().string() + " (" +
                    (why.empty() ? "no entry" : why) +
                    "); computing it here. Is the cache folder on a file system every rank sees?");
    return std::nullopt;
  }
  memory_.put(key, Recorded{*outputs, manifest.metrics, manifest.compute_seconds});
  events_.item_finished(ItemEvent{i, std::nullopt, ItemOutcome::SharedLoad, seconds_since(t0)});
  return outputs;
}

std::optional<Outputs> CacheIO::reload(std::size_t i, const std::string& key) {
  const NodeState& ns = st_.nodes[i];
  if (auto m = memory_.get(key)) return std::move(m->outputs);
  // Keys are content addresses, so an entry this run refreshed is as good as one it read.
  if (!disk_enabled(ns) || !(disk_.reads() || disk_.writes())) return std::nullopt;
  auto outputs = disk_.load(ns.ir->type, key, nullptr, nullptr);
  if (!outputs || !usable(ns, *outputs)) return std::nullopt;
  return outputs;
}

void CacheIO::add_recorded_metrics(std::size_t i, const std::string& key) {
  const NodeState& ns = st_.nodes[i];
  if (ns.ir->cache != CachePolicy::Disk || !disk_.reads()) return;
  if (auto m = disk_.probe(ns.ir->type, key, nullptr)) events_.item_recorded(i, m->metrics, m->compute_seconds);
}

void CacheIO::store(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                    const std::map<std::string, std::string>& input_keys, const Recorded& recorded,
                    const std::vector<std::string>& warnings) {
  const NodeState& ns = st_.nodes[i];
  if (!disk_enabled(ns) || !disk_.writes()) return;
  EntryManifest m;
  m.key = key;
  m.node_type = ns.ir->type;
  m.node_version = ns.ir->spec->version;
  m.node_name = ns.ir->name;
  m.frame = frame;
  m.params_json = params_json(*ns.ir);
  m.inputs = input_keys;
  m.metrics = recorded.metrics;
  m.warnings = warnings;
  m.compute_seconds = recorded.compute_seconds;
  try {
    disk_.store(m, recorded.outputs);
    remove_checkpoints(disk_, m.node_type, key);  // the entry holds what they were for
  } catch (const std::exception& e) {
    events_.warning("could not write the cache entry of node '" + ns.ir->name + "': " + e.what());
  }
}

}  // namespace spillway::detail
