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
