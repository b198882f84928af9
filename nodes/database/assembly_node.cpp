// The FrameAssembly node: the particles of one endless frame, assembled from
// the emission schedule and the database, with no simulation. Any frame is
// computed on its own (frame 1,000,000 without the frames before it).
#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>

#include <tbb/enumerable_thread_specific.h>

#include "spillway/common/param_builders.hpp"
#include "assembly.hpp"
#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::float_param;
}  // namespace

class FrameAssembly final : public Node {
 public:
  explicit FrameAssembly(const Params& p) : fade_(p.get_float("fade_frames")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "FrameAssembly";
    s.version = "4";  // 2: float arithmetic; 3: cross-fade of overlapping emissions; 4: fade only where cut short
    s.category = "database";
    s.frames = FrameMode::PerFrame;
    s.doc =
        "The particles of endless frame f: every emission of the schedule active at f, each of its particles at "
        "its recorded position for the emission's local time (emission k replays its group's trajectories with "
        "the centre of the group's capture interval at frame k x interval, offset so that frame 0 is already in "
        "the steady state; positions between recorded frames are interpolated), with its simulated velocity and "
        "a weight in [0, 1]: successive emissions overlap by the database's `overlap_frames` (CaptureBox) and "
        "their particles' weights cross-fade there, summing to 1, so the weighted density at a seam is the "
        "source's (paper sections 3.3 and 3.5; MarchingCubes uses the weights); where a particle's recording was cut short "
        "by the end of the simulation (it was still in the scene), its weight fades out over its last `fade_frames` "
        "frames (no fade where the source's particle itself was emitted or removed: the source shows those "
        "abruptly too; a database of unknown source, such as a blend's, fades both ends). Ids: emission k's particle i "
        "is k x 2^24 + i (k mod K in a closed loop of K emissions). Any frame is computed on its own.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"sequence", Sequence::type(), "the emission schedule (MarkovSequencer)", false}};
    s.outputs = {PortSpec{"particles", Particles::type(), "the particles of this frame, with weights", false}};
    s.params = {float_param("fade_frames", 3.0, "frames", "length of the fade where a recording ends before its particle leaves the scene", 0.0)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const auto seq = ctx.input_as<Sequence>("sequence");
    if (seq->groups() != db->group_count()) {  // group_count(), not groups(): that would read them all
      throw NodeError("the sequence is over " + std::to_string(seq->groups()) + " groups, the database has " +
                          std::to_string(db->group_count()),
                      "connect the MarkovSequencer built from this database");
    }
    try {
      check_overlap(*db, *seq);
    } catch (const std::invalid_argument& e) {
      throw NodeError(e.what(), "raise the CaptureBox's overlap_frames (it widens the margins), or lower the "
                                "MarkovSequencer's interval to the database's mean capture interval (0)");
    }
    AssemblyStats stats;
    const auto run = run_for(db, seq);
    SequenceCursor& cursor = run->cursors.local();  // the blocks the thread's last frame read, kept
    auto particles = std::make_shared<Particles>(
        assemble_frame(*db, *seq, *ctx.frame(), fade_, cursor, &stats, &run->seams, &run->rows));
    ctx.metric("emissions_active", static_cast<double>(stats.emissions_active));
    ctx.metric("particles", static_cast<double>(particles->size()));
    ctx.set_output("particles", std::move(particles));
  }

 private:
  // What the frames of one database and schedule share (every frame of a run has the same): the seam
  // lists, the rows read so far (RowStore), which hold the database while they live, and a schedule
  // cursor per thread (a thread's frames are mostly consecutive, so the next frame's emissions lie in
  // the blocks the last one drew).
  struct Run {
    Run(std::shared_ptr<const GroupDB> d, std::shared_ptr<const Sequence> s)
        : db(std::move(d)), seq(std::move(s)), seams(seam_lists(*db, *seq)), rows(*db, seams),
          cursors([q = seq.get()] { return SequenceCursor(*q); }) {}
    std::shared_ptr<const GroupDB> db;
    std::shared_ptr<const Sequence> seq;
    std::vector<SeamList> seams;
    RowStore rows;
    mutable tbb::enumerable_thread_specific<SequenceCursor> cursors;
  };
  std::shared_ptr<const Run> run_for(const std::shared_ptr<const GroupDB>& db,
                                     const std::shared_ptr<const Sequence>& seq) {
    std::lock_guard lock(run_mutex_);
    if (!run_ || db != run_->db || seq != run_->seq) run_ = std::make_shared<const Run>(db, seq);
    return run_;
  }

  double fade_;
  std::mutex run_mutex_;
  std::shared_ptr<const Run> run_;
};

SPILLWAY_REGISTER_NODE(FrameAssembly);

}  // namespace spillway::database
