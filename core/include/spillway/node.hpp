// The node interface: what a node declares (NodeSpec) and how it computes (Node::compute).
//
// A node is pure: its outputs depend only on its parameters, its inputs and,
// for per-frame nodes, the frame number. That is what makes content-addressed
// caching and per-frame parallelism sound.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/param.hpp"
#include "spillway/value.hpp"

namespace spillway {

class Communicator;

struct PortSpec {
  std::string name;
  std::string type;       ///< a TypeRegistry name, or "any" (inputs only)
  std::string doc;
  bool optional = false;  ///< inputs only: may be left unconnected
};

enum class FrameMode {
  Static,    ///< computed once per run
  PerFrame,  ///< computed for each frame of the requested range
  Inherit,   ///< per-frame exactly when one of its inputs is per-frame (e.g. a Writer)
  /// Computed once per run, over the run's frame range: an input from a per-frame node is gathered,
  /// its values handed over one frame at a time in frame order (ComputeContext::for_each_frame).
  /// Keyed by its params and the ordered keys of the gathered items (core/src/gather.cpp).
  Gather,
};

/// What the loader knows of a node instance before anything runs (see NodeSpec::check).
struct NodeCheckContext {
  const Params& params;  ///< resolved: defaults applied, paths absolute
  bool per_frame;        ///< whether this instance is evaluated per frame
  std::map<std::string, std::string> input_types;  ///< connected input port -> type of its source
};

/// A problem NodeSpec::check found: the parameter it concerns (empty: the node), what and what to change.
struct ParamProblem {
  std::string param;
  std::string message;
  std::string hint;
};

struct NodeSpec {
  std::string type;          ///< registry name, e.g. "Writer" or "test.Scale"
  std::string version = "1"; ///< bump when the output for the same inputs changes
  std::string doc;           ///< one paragraph for the node reference
  std::string category;      ///< "io", "sph", "test"...
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ParamSpec> params;
  FrameMode frames = FrameMode::Static;
  bool disk_cache = true;  ///< default for graphs; a graph may opt a node out
  /// The node writes files outside the cache. On a cache hit the executor asks
  /// Node::cached_outputs_valid whether those files are still as written.
  bool writes_files = false;
  /// The node can split its own work across the ranks of a distributed run (e.g. the pairs
  /// of a similarity matrix): it is then computed on every rank at once, with
  /// ComputeContext::communicator() set, and must give the same value on every rank (only
  /// rank 0's is stored). Static nodes only.
  bool collective = false;
  /// Optional checks across parameters and wiring that the schema cannot express
  /// (e.g. a per-frame writer needs a frame pattern in its path). Run by the loader,
  /// so `validate` reports them with file:line:col before anything runs.
  std::function<std::vector<ParamProblem>(const NodeCheckContext&)> check;

  const ParamSpec* find_param(const std::string& name) const;
  const PortSpec* find_input(const std::string& name) const;
  const PortSpec* find_output(const std::string& name) const;
};

/// Thrown by ComputeContext::progress and check_cancelled once the run is interrupted.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("interrupted") {}
};

/// A failure the user can act on: `what()` says what went wrong, `hint` what to change.
class NodeError : public std::runtime_error {
 public:
  NodeError(const std::string& message, std::string hint = {})
      : std::runtime_error(message), hint(std::move(hint)) {}
  std::string hint;
};

/// State a long computation saved part way through (see ComputeContext::save_checkpoint).
struct Checkpoint {
  double position = 0.0;                   ///< how far it had got (e.g. simulated seconds)
  std::map<std::string, ValuePtr> state;   ///< what it saved, by the names it gave
};

/// What a node sees while computing. Implemented by the executor.
class ComputeContext {
 public:
  virtual ~ComputeContext() = default;

  /// The value on an input port; null if an optional input is unconnected.
  virtual ValuePtr input(const std::string& port) const = 0;
  /// The input cast to its C++ type; throws NodeError naming the port on a type mismatch.
  template <class T>
  std::shared_ptr<const T> input_as(const std::string& port) const {
    ValuePtr v = input(port);
    if (!v) return nullptr;
    auto typed = std::dynamic_pointer_cast<const T>(v);
    if (!typed) throw NodeError("input '" + port + "' holds a " + v->type_name() + ", expected " + T::type());
    return typed;
  }
  virtual const Params& params() const = 0;
  /// The frame being computed, for per-frame nodes.
  virtual std::optional<std::int64_t> frame() const = 0;
  virtual void set_output(const std::string& port, ValuePtr value) = 0;
  /// Publishes a metric into the run report (errors, counts, iterations...).
  virtual void metric(const std::string& name, double value) = 0;
  /// A warning for the user (printed, and kept in the run report's warnings, prefixed with the node's name):
  /// the result is usable but something about it needs their attention. Say what was measured and what to change.
  virtual void warning(const std::string& message) = 0;
  /// Reports the fraction done in [0,1]; throws Cancelled if the run was interrupted.
  virtual void progress(double fraction) = 0;
  /// Throws Cancelled if the run was interrupted.
  virtual void check_cancelled() const = 0;
  /// Name of this node in the graph, for messages.
  virtual const std::string& node_name() const = 0;
  /// A seed derived from `base`, the node's type and the frame: independent of thread order and
  /// of the node's name (equal type, params and inputs give an equal value, as the cache assumes).
  virtual std::uint64_t derive_seed(std::uint64_t base) const = 0;
  /// The ranks of a distributed run, for a `collective` node computed on all of them at
  /// once; null otherwise (one process, or a node that is not collective).
  virtual Communicator* communicator() const { return nullptr; }

  /// Checkpoints, for a computation long enough that losing it hurts (a simulation): the node saves
  /// state of its own at `position` (how far it has got; a later save should be further on) as a
  /// cache entry of its own, keyed by this item's key and the position, published atomically; the
  /// previous checkpoint of the item is then removed, and all of them once the item's entry is stored.
  /// A rerun after an interruption (Ctrl-C, a killed process, a lost machine) asks for the latest and
  /// continues from it. The state must let the node continue exactly as if never interrupted (the
  /// outputs still depend only on inputs, params and frame). Returns false when nothing was saved: the
  /// disk cache is off or read-only for this node, or the write failed (the engine has warned; go on).
  virtual bool save_checkpoint(double /*position*/, const std::map<std::string, ValuePtr>& /*state*/) {
    return false;
  }
  /// The checkpoint of this item that is furthest on and readable, left by an earlier run; none in
  /// `--cache refresh` or `off` mode. The engine says on stderr that the node resumes from it.
  virtual std::optional<Checkpoint> load_latest_checkpoint() { return std::nullopt; }

  /// For a FrameMode::Gather node: calls `fn` once for each frame its gathered inputs are computed
  /// for, in frame order, with that frame's values on the gathered ports (input() gives null for
  /// them). A frame's values are released when `fn` returns, so memory stays that of one frame
  /// however long the range. Throws Cancelled between frames once the run is interrupted.
  virtual void for_each_frame(
      const std::function<void(std::int64_t frame, const std::map<std::string, ValuePtr>& inputs)>& /*fn*/) {
    throw NodeError("for_each_frame is for nodes whose frame mode is Gather");
  }
  /// How many frames for_each_frame hands over (0 for a node that does not gather).
  virtual std::int64_t gathered_frames() const { return 0; }
};

class Node {
 public:
  virtual ~Node() = default;
  /// Computes every output port. Must not depend on anything but inputs, params and frame.
  virtual void compute(ComputeContext& ctx) = 0;
  /// For nodes with NodeSpec::writes_files: are the files recorded in these
  /// cached outputs still on disk as written? Default: yes.
  virtual bool cached_outputs_valid(const std::map<std::string, ValuePtr>& /*outputs*/) const { return true; }
};

using NodeFactory = std::function<std::unique_ptr<Node>(const Params&)>;

}  // namespace spillway
