#include "checkpoints.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>

namespace fs = std::filesystem;

namespace spillway::detail {

namespace {

constexpr const char* kMarker = "-checkpoint-";
constexpr const char* kPositionMetric = "checkpoint_position";

std::string checkpoint_key(const std::string& key, double position) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.6f", position);
  return key + kMarker + buf;
}

/// The names of the item's checkpoint folders, readable or not.
std::vector<std::string> checkpoint_names(const DiskCache& disk, const std::string& node_type, const std::string& key) {
  std::vector<std::string> out;
  std::error_code ec;
  const std::string prefix = key + kMarker;
  for (const auto& entry : fs::directory_iterator(disk.dir() / node_type, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with(prefix)) out.push_back(name);
  }
  return out;
}

/// The item's usable-looking checkpoints as (position, key), furthest on first. The position is read
/// from each manifest (the name holds it rounded).
std::vector<std::pair<double, std::string>> list_checkpoints(const DiskCache& disk, const std::string& node_type,
                                                             const std::string& key) {
  std::vector<std::pair<double, std::string>> out;
  for (const std::string& name : checkpoint_names(disk, node_type, key)) {
    auto m = disk.probe(node_type, name, nullptr);
    if (m && m->metrics.count(kPositionMetric)) out.emplace_back(m->metrics.at(kPositionMetric), name);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  return out;
}

// As DiskCache does: moved aside under a unique name, then deleted, so that a reader sees all or nothing.
void remove_dir(const fs::path& dir) {
  std::error_code ec;
  fs::path trash = dir.parent_path() / (".trash-" + dir.filename().string() + "-" + std::to_string(getpid()));
  fs::rename(dir, trash, ec);
  if (!ec) fs::remove_all(trash, ec);
}

}  // namespace

bool Checkpoints::save(double position, const std::map<std::string, ValuePtr>& state) {
  if (!save_) return false;
  EntryManifest m = base_;
  m.key = checkpoint_key(base_.key, position);
  m.metrics[kPositionMetric] = position;
  try {
    disk_.store(m, state);
  } catch (const std::exception& e) {
    // A full disk or an unwritable folder costs the ability to resume, not the run.
    if (!warned_)
      events_.warning("could not write a checkpoint of node '" + base_.node_name + "' (" + e.what() +
                      "); the run goes on, but an interrupted run would start again from the beginning");
    warned_ = true;
    return false;
  }
  for (const std::string& name : checkpoint_names(disk_, base_.node_type, base_.key))
    if (name != m.key) remove_dir(disk_.entry_dir(base_.node_type, name));
  return true;
}

std::optional<Checkpoint> Checkpoints::load_latest() {
  if (!load_) return std::nullopt;
  for (const auto& [position, key] : list_checkpoints(disk_, base_.node_type, base_.key)) {
    std::string why;
    auto state = disk_.load(base_.node_type, key, nullptr, &why);
    if (!state) {
      events_.warning("checkpoint of node '" + base_.node_name + "' at " + std::to_string(position) +
                      " is unusable (" + why + "); trying an earlier one");
      continue;
    }
    std::cerr << "spillway: node '" << base_.node_name << "' resumes from its checkpoint at " << position
              << " (left by an interrupted run)\n";
    return Checkpoint{position, std::move(*state)};
  }
  return std::nullopt;
}

void remove_checkpoints(const DiskCache& disk, const std::string& node_type, const std::string& key) {
  for (const std::string& name : checkpoint_names(disk, node_type, key)) remove_dir(disk.entry_dir(node_type, name));
}

}  // namespace spillway::detail
