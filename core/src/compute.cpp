#include "compute.hpp"

#include <tbb/task_arena.h>

#include "checkpoints.hpp"
#include "spillway/hash.hpp"
#include "spillway/registry.hpp"

namespace spillway::detail {

namespace {

class ExecContext final : public ComputeContext {
 public:
  ExecContext(const NodeIR& ir, const Params& params, std::optional<std::int64_t> frame,
              const std::map<std::string, ValuePtr>& inputs, ProgressSink* progress, Communicator* comm)
      : ir_(ir), params_(params), frame_(frame), inputs_(inputs), progress_(progress), comm_(comm) {}
  Communicator* communicator() const override { return comm_; }
  void set_checkpoints(Checkpoints* checkpoints) { checkpoints_ = checkpoints; }
  bool save_checkpoint(double position, const std::map<std::string, ValuePtr>& state) override {
    return checkpoints_ && checkpoints_->save(position, state);
  }
  std::optional<Checkpoint> load_latest_checkpoint() override {
    return checkpoints_ ? checkpoints_->load_latest() : std::nullopt;
  }
  void set_feed(const FrameFeed* feed) { feed_ = feed; }
  void for_each_frame(const FrameFeed::Each& fn) override {
    if (!feed_) ComputeContext::for_each_frame(fn);
    else feed_->each(fn);
  }
  std::int64_t gathered_frames() const override { return feed_ ? feed_->frames : 0; }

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
  Checkpoints* checkpoints_ = nullptr;
  const FrameFeed* feed_ = nullptr;
};

}  // namespace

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

Node* NodeRunner::construct(std::size_t i) {
  NodeState& ns = st_.nodes[i];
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

void NodeRunner::check_outputs(const NodeState& ns, std::optional<std::int64_t> frame, const Outputs& outputs) const {
  for (const auto& port : ns.ir->spec->outputs)
    if (!outputs.count(port.name))
      throw RunError(ns.ir->name, frame, "the node did not produce its output '" + port.name + "'",
                     "this is a bug in node type " + ns.ir->type);
  // Every value is checked where it is made, so no node ever receives NaN or infinity.
  for (const auto& [port, value] : outputs)
    if (auto bad = value->find_non_finite())
      throw RunError(ns.ir->name, frame, "output '" + port + "' holds a non-finite number (" + *bad + ")",
                     "the computation diverged or divided by zero; check the parameters of '" + ns.ir->name +
                         "' and the values it was given");
}

Outputs NodeRunner::compute(std::size_t i, const std::string& key, std::optional<std::int64_t> frame,
                            const std::map<std::string, ValuePtr>& inputs,
                            const std::map<std::string, std::string>& input_keys, const FrameFeed* feed) {
  NodeState& ns = st_.nodes[i];
  if (cancellation::requested()) throw Interrupted();
  auto t0 = Clock::now();
  Node* node = construct(i);
  // A collective node in a distributed run is computed on every rank at once, with the ranks.
  const bool collective = st_.distributed() && ns.ir->spec->collective && !ns.ir->per_frame;
  const bool counted = !collective || st_.rank() == 0;  // one rank stores and reports it
  // Another process (a rank, a sweep point, a second run) computing the same entry: wait
  // for it and load its result rather than compute it twice at once. Once claimed, the entry
  // may be there even without a wait: the other process finished it after this one planned.
  DiskCache::Claim claim;
  if (!collective && cache_.shareable(ns)) {
    claim = cache_.claim(key);
    if (cancellation::requested()) throw Interrupted();
    if (auto done = cache_.load_published(i, key, frame, *node)) return std::move(*done);
  }
  ExecContext ctx(*ns.ir, ns.params, frame, inputs, st_.opt.progress, collective ? st_.opt.comm : nullptr);
  // The item's checkpoints: written where its entry will be (under its claim), read unless refreshing.
  EntryManifest base;
  base.key = key;
  base.node_type = ns.ir->type;
  base.node_version = ns.ir->spec->version;
  base.node_name = ns.ir->name;
  base.frame = frame;
  base.inputs = input_keys;
  Checkpoints checkpoints(cache_.disk(), events_, std::move(base), !collective && cache_.shareable(ns),
                          !collective && cache_.disk_enabled(ns) && cache_.disk().reads());
  ctx.set_checkpoints(&checkpoints);
  ctx.set_feed(feed);
  auto tc = Clock::now();
  try {
    // Isolation: a node's own parallel loops must not pick up other items while
    // waiting, or a thread could block on an item it is itself computing.
    tbb::this_task_arena::isolate([&] { node->compute(ctx); });
  } catch (...) {
    rethrow_as_run_error(ns, frame, std::current_exception(), "failed");
  }
  double compute_s = seconds_since(tc);
  for (const auto& w : ctx.warnings_) events_.warning(item_name(*ns.ir, frame) + ": " + w);
  check_outputs(ns, frame, ctx.outputs_);
  if (cancellation::requested()) throw Interrupted();
  Recorded recorded{ctx.outputs_, ctx.metrics_, compute_s};
  cache_.remember(i, key, recorded);
  if (!counted) {
    events_.item_finished(ItemEvent{i, frame, ItemOutcome::Collective, seconds_since(t0)});
    return std::move(ctx.outputs_);
  }
  cache_.store(i, key, frame, input_keys, recorded, ctx.warnings_);
  events_.item_finished(
      ItemEvent{i, frame, ItemOutcome::Ran, seconds_since(t0), compute_s, &ctx.metrics_, outputs_bytes(ctx.outputs_),
                &ctx.outputs_});
  return std::move(ctx.outputs_);
}

}  // namespace spillway::detail
