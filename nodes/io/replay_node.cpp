// The Replay node: a sequence of particle frames (an SPHSolver's output, or frames read from
// outside) played back one frame per run frame, as `particles`. It is the bridge from the
// static world of simulations to the per-frame one of MarchingCubes, Preview and the
// per-frame Writer, so that the source simulation can be meshed and looked at beside the
// endless water. It copies nothing: run frame f's output is the sequence's own frame f.
#include <cstdint>
#include <string>

#include "spillway/common/param_builders.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::io {

namespace {

using nodes::enum_param;

/// The sequence's frame that run frame `frame` shows, or nothing where `wrap` is error and
/// the frame is past the end. `count` > 0.
std::optional<std::size_t> sequence_frame(std::int64_t frame, std::size_t count, const std::string& wrap) {
  const auto n = static_cast<std::int64_t>(count);
  if (frame >= 0 && frame < n) return static_cast<std::size_t>(frame);
  if (wrap == "loop") return static_cast<std::size_t>(((frame % n) + n) % n);
  if (wrap == "hold") return frame < 0 ? 0 : count - 1;
  return std::nullopt;
}

}  // namespace

class Replay final : public Node {
 public:
  explicit Replay(const Params& p) : wrap_(p.has("wrap") ? p.get_string("wrap") : "error") {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Replay";
    s.version = "1";
    s.category = "io";
    s.frames = FrameMode::PerFrame;
    // Its output is a frame already stored in the sequence's own entry: a disk entry per frame
    // would store the whole simulation a second time, to save a copy of a pointer.
    s.disk_cache = false;
    s.doc =
        "Plays a sequence of particle frames back, one frame per run frame: run frame f gives the sequence's "
        "frame f as `particles` (its particles, ids, velocities and time as recorded; nothing is copied). "
        "Connect it to an SPHSolver's `frames` (or a ParticleReader's) to mesh, preview or write the source "
        "simulation frame by frame with MarchingCubes, Preview and the per-frame Writer (PLY, OBJ, VDB, PNG), "
        "beside the endless water. A frame past the end of the sequence is an error naming its frame count, "
        "unless `wrap` says otherwise. Kept out of the disk cache by default (its frames are already in the "
        "sequence's entry; `cache: disk` on the node overrides).";
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the sequence to play (SPHSolver, ParticleReader)", false}};
    s.outputs = {PortSpec{"particles", Particles::type(), "the sequence's frame at this run frame", false}};
    s.params = {enum_param("wrap", "error", {"error", "hold", "loop"},
                           "frames past the sequence's end: error stops the run and says how many frames "
                           "there are, hold repeats the last frame, loop starts again at frame 0 (frame f "
                           "shows f mod the frame count)")};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto sequence = ctx.input_as<ParticleFrames>("frames");
    const std::int64_t frame = *ctx.frame();
    if (sequence->size() == 0)
      throw NodeError("the sequence on input 'frames' has no frames",
                      "give the simulation a duration of at least one frame");
    const auto k = sequence_frame(frame, sequence->size(), wrap_);
    if (!k) {
      const std::string last = std::to_string(sequence->size() - 1);
      throw NodeError("frame " + std::to_string(frame) + " is past the end of the sequence on input 'frames': it has " +
                          std::to_string(sequence->size()) + " frames (0 to " + last + ")",
                      "run frames 0:" + last + " (--frames 0:" + last + "), give this node 'frames: 0:" + last +
                          "', or set its parameter 'wrap' to hold (repeat the last frame) or loop");
    }
    ctx.metric("sequence_frame", static_cast<double>(*k));
    ctx.metric("particles", static_cast<double>(sequence->frame(*k).size()));
    ctx.set_output("particles", sequence->frame_ptr(*k));
  }

 private:
  std::string wrap_;
};

SPILLWAY_REGISTER_NODE(Replay);

}  // namespace spillway::io
