// The CaptureBox node: which particles form the groups of the database
// (paper section 3.1), captured from steady flow, each group one capture
// interval's worth of water plus an overlap margin for the cross-fade
// (paper sections 3.3 and 3.5). See the spec's doc for the rules.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "spillway/common/param_builders.hpp"
#include "capture.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {
using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;
using nodes::vec3_value;

std::string fixed(double v, int digits = 3) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

std::string percent(double v) { return fixed(100.0 * v, 1) + "%"; }

/// start_time is "auto" or a time in seconds >= 0.
std::optional<double> parse_start(const std::string& text) {
  if (text == "auto") return std::nullopt;
  std::size_t used = 0;
  const double v = std::stod(text, &used);
  if (used != text.size() || !(v >= 0.0) || !std::isfinite(v)) throw std::invalid_argument(text);
  return v;
}

/// The entry-time boundaries b_{-1} = start, b_0, ..., b_{M-1}: b_g is the first frame by which more than
/// n_min particles have entered the box since b_{g-1}.
std::vector<std::int64_t> capture_boundaries(const BoxFlow& flow, std::int64_t start, std::int64_t n_min,
                                             std::int64_t groups) {
  std::vector<std::int64_t> b{start};
  double since = 0.0;
  for (std::int64_t f = start + 1; f < static_cast<std::int64_t>(flow.entries.size()); ++f) {
    if (static_cast<std::int64_t>(b.size()) > groups) break;
    since += flow.entries[static_cast<std::size_t>(f)];
    if (since > static_cast<double>(n_min)) {
      b.push_back(f);
      since = 0.0;
    }
  }
  return b;
}

}  // namespace

class CaptureBox final : public Node {
 public:
  explicit CaptureBox(const Params& p)
      : box_{vec3_value(p, "box_lower"), vec3_value(p, "box_upper")}, n_min_(p.get_int("n_min")),
        groups_(p.get_int("groups")), start_time_(parse_start(p.get_string("start_time"))),
        overlap_(p.get_float("overlap_frames")), tolerance_(p.get_float("steady_tolerance")),
        standing_(p.get_bool("standing_water")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "CaptureBox";
    s.version = "3";  // 3: water that crosses the box between two frames enters it; 2: entry-time groups, steady capture
    s.category = "database";
    s.doc =
        "Forms the groups of a particle database from a simulation's frames (paper section 3.1). Every particle's "
        "entry time into the box [box_lower, box_upper] is measured (interpolated between frames; water that "
        "crosses the whole box between two frames, faster than its depth per frame, enters it too). From the start "
        "of the capture on, a group closes at the first frame by which more than `n_min` particles have entered "
        "since the previous one closed, until `groups` groups have formed: each group is one capture interval's "
        "worth of water (water already in the box when the capture starts belongs to none), so any group can "
        "stand in for any other. Each group also keeps the water that entered within its overlap margin "
        "(half of `overlap_frames`, plus the spread of the intervals) before and after its interval, which "
        "FrameAssembly cross-fades with the neighbouring emission (docs/validation.md has the study that chose "
        "the default). `start_time: auto` (the default) starts the capture at the first frame from which the flow "
        "through the box is steady: the particles in flight, the entry rate and the speed in the box change by "
        "at most `steady_tolerance` between the two halves of the capture window. A given start time is checked "
        "the same way and warned about, with the figures. `standing_water` (default on) keeps the water that no "
        "group holds because it entered the box before the capture (or never) and that stays in the scene from the "
        "capture's start to the simulation's end (a pool at a waterfall's foot) as a layer of its own, which "
        "FrameAssembly replays as a loop. If the frames run out first, the error says how many "
        "groups formed and what to change. Output: one row per (group, particle).";
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the simulation (an SPHSolver's frames)", false}};
    s.outputs = {PortSpec{"captures", Table::type(),
                          "per (group, particle): group, frame (the group's capture frame), id, entry (frames from "
                          "the centre of the group's interval), core (1: the group's own water), duration (frames "
                          "of the interval), and the database-wide margin, overlap and start (frames)",
                          false},
                 PortSpec{"box", Vector::type(), "the capture box: lower x y z, upper x y z", false}};
    ParamSpec start;
    start.name = "start_time";
    start.type = ParamType::String;
    start.default_value = std::string("auto");
    start.units = "s";
    start.doc = "when the capture starts: a time in seconds, or auto (the first steady window)";
    s.params = {
        vec3_param("box_lower", std::nullopt, "m", "lower corner of the capture box"),
        vec3_param("box_upper", std::nullopt, "m", "upper corner of the capture box"),
        int_param("n_min", 100, "a group closes once more than this many particles have entered since the last", 0),
        int_param("groups", 20, "M: how many groups to form", 1, 1000000),
        start,
        float_param("overlap_frames", 6.0, "frames", "length of the cross-fade between successive emissions", 0.0, 1000.0),
        nodes::bool_param("standing_water", true,
                          "keep the water no group holds that stays in the scene (a pool) as a layer of its own"),
        float_param("steady_tolerance", 0.01, "1", "the largest relative change over the capture window still called steady",
                    1e-6, 10.0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& lo = c.params.get_floats("box_lower");
      const auto& hi = c.params.get_floats("box_upper");
      for (int a = 0; a < 3; ++a) {
        if (!(hi[a] > lo[a])) {
          problems.push_back({"box_upper", "the capture box needs box_upper > box_lower on every axis",
                              "set the box's corners across the flow"});
          break;
        }
      }
      try {
        parse_start(c.params.get_string("start_time"));
      } catch (const std::exception&) {
        problems.push_back({"start_time", "must be auto or a time in seconds >= 0, not '" + c.params.get_string("start_time") + "'",
                            "write start_time: auto, or e.g. start_time: 7.0"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto frames = ctx.input_as<ParticleFrames>("frames");
    const BoxFlow flow = measure_box_flow(*frames, box_);
    ctx.check_cancelled();
    const auto n_frames = static_cast<std::int64_t>(frames->size());
    std::int64_t start = choose_start(ctx, *frames, flow, 0);
    std::vector<std::int64_t> b = capture_boundaries(flow, start, n_min_, groups_);
    // auto: the window the groups actually took must be steady too; if not, try later starts.
    while (!start_time_ && static_cast<std::int64_t>(b.size()) - 1 == groups_ &&
           steadiness(flow, static_cast<std::size_t>(start), static_cast<std::size_t>(b.back()) + 1).worst() > tolerance_) {
      bool found = false;
      const std::int64_t next = choose_start(ctx, *frames, flow, start + 1, &found);
      if (!found) break;
      auto nb = capture_boundaries(flow, next, n_min_, groups_);
      if (static_cast<std::int64_t>(nb.size()) - 1 < groups_) break;
      start = next;
      b = std::move(nb);
    }
    const std::int64_t formed = static_cast<std::int64_t>(b.size()) - 1;
    if (formed < groups_) {
      throw NodeError("only " + std::to_string(formed) + " of " + std::to_string(groups_) + " groups formed in the " +
                          std::to_string(n_frames) + " frames (capture from frame " + std::to_string(start) +
                          "); " + fixed(entry_rate(flow, start), 1) + " particles enter the box per frame, n_min is " +
                          std::to_string(n_min_),
                      "lower n_min, simulate longer (the SPHSolver's duration), make the box bigger, or ask for fewer groups");
    }
    double d_max = 0.0;
    for (std::size_t g = 1; g < b.size(); ++g) d_max = std::max(d_max, static_cast<double>(b[g] - b[g - 1]));
    const double d_mean = static_cast<double>(b.back() - b.front()) / static_cast<double>(formed);
    if (overlap_ > 10.0 * d_mean) {  // each group would hold many times its own water: bounded memory
      throw NodeError("overlap_frames " + fixed(overlap_, 1) + " is more than 10 capture intervals (" + fixed(d_mean, 2) +
                          " frames each): every group would hold about " + fixed(1.0 + overlap_ / d_mean, 0) +
                          " times its own water",
                      "use an overlap_frames of at most " + fixed(10.0 * d_mean, 1) + " (the default, 6, suits most flows)");
    }
    const double margin = 0.5 * (d_max + overlap_) + 1.0;
    report_steadiness(ctx, flow, start, b.back(), n_frames, margin, frames->fps());
    report_ungrouped(ctx, *frames, flow, b, margin);
    const std::vector<std::uint64_t> layer = standing_ ? standing_water(*frames, flow, b, margin) : std::vector<std::uint64_t>{};
    if (standing_) ctx.metric("standing_water_particles", static_cast<double>(layer.size()));
    auto table = members(flow, b, margin, layer, static_cast<double>(frames->size() - 1));
    ctx.set_output("captures", std::move(table));
    ctx.metric("groups", static_cast<double>(formed));
    ctx.metric("capture_start_frame", static_cast<double>(start));
    ctx.metric("first_capture_frame", static_cast<double>(b[1]));
    ctx.metric("last_capture_frame", static_cast<double>(b.back()));
    ctx.metric("margin_frames", margin);
    ctx.set_output("box", std::make_shared<Vector>(std::vector<double>{box_.lower[0], box_.lower[1], box_.lower[2],
                                                                       box_.upper[0], box_.upper[1], box_.upper[2]}));
  }

 private:
  static double entry_rate(const BoxFlow& flow, std::int64_t from) {
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t f = static_cast<std::size_t>(std::max<std::int64_t>(from, 0)); f < flow.entries.size(); ++f, ++count)
      sum += flow.entries[f];
    return count ? sum / static_cast<double>(count) : 0.0;
  }

  std::int64_t choose_start(ComputeContext& ctx, const ParticleFrames& frames, const BoxFlow& flow, std::int64_t from,
                            bool* found_out = nullptr) const {
    const auto n_frames = static_cast<std::int64_t>(frames.size());
    if (start_time_) {
      std::int64_t f = 0;
      while (f < n_frames && frames.frame(static_cast<std::size_t>(f)).time() + 1e-12 < *start_time_) ++f;
      return f;
    }
    // The capture window's length from the entry rate over the last third, and the frames it needs after.
    const double rate = entry_rate(flow, 2 * n_frames / 3);
    if (!(rate > 0.0)) {
      throw NodeError("no particle enters the capture box in the last third of the simulation",
                      "place the box across the flow (box_lower, box_upper), or simulate longer");
    }
    // n_min + 1 entries per group at least, rounded up to whole frames: half a frame more per group on average;
    // and a margin, so that the window actually captured is steady too.
    const double per_group = std::ceil(static_cast<double>(n_min_ + 1) / rate);
    const auto length = static_cast<std::size_t>(std::ceil(1.25 * static_cast<double>(groups_) * per_group)) + 1;
    const auto tail = static_cast<std::size_t>(std::ceil(flow.travel_p99 + 0.5 * overlap_)) + 4;
    bool found = false;
    const std::size_t s = steady_start(flow, length, tail, tolerance_, found, static_cast<std::size_t>(from));
    if (found_out) {  // a retry: the caller decides
      *found_out = found;
      return static_cast<std::int64_t>(s);
    }
    if (!found) {
      ctx.warning("start_time auto: no window of " + std::to_string(length) + " frames (and " + std::to_string(tail) +
                  " after it, for the last groups' water to leave) is steady within " + percent(tolerance_) +
                  "; capturing from the steadiest, frame " + std::to_string(s) +
                  " (simulate longer: the SPHSolver's duration)");
    }
    return static_cast<std::int64_t>(s);
  }

  void report_steadiness(ComputeContext& ctx, const BoxFlow& flow, std::int64_t start, std::int64_t end,
                         std::int64_t n_frames, double margin, double fps) const {
    const Steadiness st = steadiness(flow, static_cast<std::size_t>(start), static_cast<std::size_t>(end) + 1);
    ctx.metric("steady_count_change", st.count);
    ctx.metric("steady_flux_change", st.flux);
    ctx.metric("steady_speed_change", st.speed);
    if (st.worst() > tolerance_) {
      ctx.warning("the flow through the capture box is not steady over the capture (frames " + std::to_string(start) + "-" +
                  std::to_string(end) + "): between its halves the particles in flight change by " + percent(st.count) +
                  ", the entry rate by " + percent(st.flux) + ", the speed in the box by " + percent(st.speed) +
                  " (steady_tolerance " + percent(tolerance_) +
                  "); groups replayed out of order will crowd or gap. Use start_time: auto, start later, or simulate longer");
    }
    const double needed = static_cast<double>(end) + margin + flow.travel_p99;
    ctx.metric("frames_after_capture_needed", needed - static_cast<double>(end));
    if (needed > static_cast<double>(n_frames - 1)) {
      ctx.warning("the simulation ends " + fixed(needed - static_cast<double>(n_frames - 1), 0) +
                  " frames too early: the last groups' water (and its overlap margin) is still in flight at its end, "
                  "so it vanishes mid-stream in the endless frames; raise the SPHSolver's duration by " +
                  fixed((needed - static_cast<double>(n_frames - 1)) / fps, 2) + " s or capture earlier");
    }
  }

  /// How much of the water in the capture window no group holds: particles that never entered the box,
  /// and those that entered before the first group's margin (standing water that arrived before the capture).
  void report_ungrouped(ComputeContext& ctx, const ParticleFrames& frames, const BoxFlow& flow,
                        const std::vector<std::int64_t>& b, double margin) const {
    double total = 0.0, never = 0.0, before = 0.0;
    const double first = static_cast<double>(b.front()) - margin;
    for (std::int64_t f = b.front(); f <= b.back() && f < static_cast<std::int64_t>(frames.size()); ++f) {
      const Particles& p = frames.frame(static_cast<std::size_t>(f));
      for (std::uint64_t id : p.ids()) {
        total += 1.0;
        const auto it = flow.entry.find(id);
        if (it == flow.entry.end()) never += 1.0;
        else if (it->second < first) before += 1.0;
      }
    }
    ctx.metric("ungrouped_never_entered_share", total > 0 ? never / total : 0.0);
    ctx.metric("ungrouped_entered_before_share", total > 0 ? before / total : 0.0);
  }

  /// The standing water: particles in the scene in every frame from the capture's start to the simulation's
  /// end that entered the box before the first group's margin, or never (sorted ids).
  static std::vector<std::uint64_t> standing_water(const ParticleFrames& frames, const BoxFlow& flow,
                                                   const std::vector<std::int64_t>& b, double margin) {
    const auto start = static_cast<std::size_t>(b.front());
    const double first = static_cast<double>(b.front()) - margin;
    std::unordered_map<std::uint64_t, std::size_t> seen;
    for (std::uint64_t id : frames.frame(start).ids()) {
      const auto it = flow.entry.find(id);
      if (it == flow.entry.end() || it->second < first) seen.emplace(id, 0);
    }
    for (std::size_t f = start; f < frames.size(); ++f)
      for (std::uint64_t id : frames.frame(f).ids())
        if (auto it = seen.find(id); it != seen.end()) ++it->second;
    std::vector<std::uint64_t> ids;
    for (const auto& [id, count] : seen)
      if (count == frames.size() - start) ids.push_back(id);
    std::sort(ids.begin(), ids.end());
    return ids;
  }

  /// The rows of the captures table: every particle whose entry time is within `margin` of a group's centre,
  /// then the standing water `layer` (group -1), recorded from the capture's start to `layer_end`.
  std::shared_ptr<Table> members(const BoxFlow& flow, const std::vector<std::int64_t>& b, double margin,
                                 const std::vector<std::uint64_t>& layer, double layer_end) const {
    std::vector<std::pair<double, std::uint64_t>> by_entry;
    by_entry.reserve(flow.entry.size());
    for (const auto& [id, t] : flow.entry) by_entry.emplace_back(t, id);
    std::sort(by_entry.begin(), by_entry.end());
    std::vector<double> group_col, frame_col, id_col, entry_col, core_col, duration_col;
    for (std::size_t g = 0; g + 1 < b.size(); ++g) {
      const double lo = static_cast<double>(b[g]), hi = static_cast<double>(b[g + 1]), centre = 0.5 * (lo + hi);
      auto it = std::lower_bound(by_entry.begin(), by_entry.end(), std::make_pair(centre - margin, std::uint64_t{0}));
      for (; it != by_entry.end() && it->first <= centre + margin; ++it) {
        group_col.push_back(static_cast<double>(g));
        frame_col.push_back(hi);
        id_col.push_back(static_cast<double>(it->second));
        entry_col.push_back(it->first - centre);
        core_col.push_back(it->first > lo && it->first <= hi ? 1.0 : 0.0);
        duration_col.push_back(hi - lo);
      }
    }
    const auto start = static_cast<double>(b.front());
    for (std::uint64_t id : layer) {
      group_col.push_back(-1.0);
      frame_col.push_back(start);
      id_col.push_back(static_cast<double>(id));
      entry_col.push_back(0.0);
      core_col.push_back(0.0);
      duration_col.push_back(0.0);
    }
    const std::size_t rows = id_col.size();
    auto table = std::make_shared<Table>();
    table->add("group", std::move(group_col));
    table->add("frame", std::move(frame_col));
    table->add("id", std::move(id_col));
    table->add("entry", std::move(entry_col));
    table->add("core", std::move(core_col));
    table->add("duration", std::move(duration_col));
    table->add("margin", std::vector<double>(rows, margin));
    table->add("overlap", std::vector<double>(rows, overlap_));
    table->add("start", std::vector<double>(rows, start));
    if (!layer.empty()) table->add("layer_end", std::vector<double>(rows, layer_end));
    return table;
  }

  Box box_;
  std::int64_t n_min_, groups_;
  std::optional<double> start_time_;
  double overlap_, tolerance_;
  bool standing_;
};

SPILLWAY_REGISTER_NODE(CaptureBox);

}  // namespace spillway::database
