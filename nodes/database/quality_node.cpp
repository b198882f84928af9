// The SequenceQuality node: how seamless an endless sequence is, measured against the
// simulation it came from, in space, where seams live (they travel with the flow).
// See the spec's doc and docs/validation.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include "spillway/common/param_builders.hpp"
#include "assembly.hpp"
#include "group_db.hpp"
#include "seam_measures.hpp"
#include "sequence.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {

using nodes::float_param;
using nodes::int_param;
using nodes::vec3_param;
using nodes::vec3_value;

struct Stats {
  double mean = 0.0, std = 0.0;
};
Stats stats(const std::vector<double>& v) {
  Stats s;
  if (v.empty()) return s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  for (double x : v) s.std += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(s.std / static_cast<double>(v.size()));
  return s;
}

FrameView view(const ParticleFields& p) {
  return {p.origin, p.ids, p.positions, p.velocities, p.weight ? std::span<const float>(*p.weight) : std::span<const float>()};
}
FrameView view(const Particles& p) { return {p.origin(), p.ids(), p.positions(), p.velocities(), p.weight()}; }

std::array<double, 3> unit(std::array<double, 3> v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (double& x : v) x /= n;
  return v;
}

/// What is measured per frame, for the endless frames and the source's alike.
struct Series {
  std::vector<std::vector<double>> cells, slices;
  std::vector<double> count, unweighted, flux;
  std::vector<double> speed_hist, vz_hist;  ///< summed over frames
  SolidDepth solid;
  std::size_t frames_with_deep = 0;

  void add(const FrameView& f, const FrameView* previous, const Slicing& cell, const Slicing& slice,
           const std::array<double, 3>& point, const std::array<double, 3>& normal, std::span<const double> spheres,
           double depth) {
    cells.push_back(slice_counts(f, cell));
    slices.push_back(slice_counts(f, slice));
    double w = 0.0, n = 0.0;
    for (double c : cells.back()) w += c;
    for (double c : slice_counts(f, cell, false)) n += c;
    count.push_back(w);
    unweighted.push_back(n);
    if (previous) flux.push_back(signed_flux(*previous, f, point, normal));
    accumulate(speed_hist, histogram(f, cell, 0.0, 3.0, 12, false));
    accumulate(vz_hist, histogram(f, cell, -1.5, 1.5, 12, true));
    const SolidDepth d = solid_depth(f, spheres, depth);
    solid.deeper += d.deeper;
    solid.max_depth = std::max(solid.max_depth, d.max_depth);
    frames_with_deep += d.deeper > 0 ? 1 : 0;
  }
  static void accumulate(std::vector<double>& sum, const std::vector<double>& h) {
    sum.resize(h.size(), 0.0);
    for (std::size_t i = 0; i < h.size(); ++i) sum[i] += h[i];
  }
  std::vector<double> mean_of(const std::vector<std::vector<double>>& rows) const {
    std::vector<double> m(rows.empty() ? 0 : rows.front().size(), 0.0);
    for (const auto& r : rows)
      for (std::size_t i = 0; i < m.size(); ++i) m[i] += r[i] / static_cast<double>(rows.size());
    return m;
  }
};

/// Half the total variation distance between two summed histograms (0: the same distribution, 1: disjoint).
double distance(std::vector<double> a, std::vector<double> b) {
  double sa = 0.0, sb = 0.0, d = 0.0;
  for (double x : a) sa += x;
  for (double x : b) sb += x;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) d += std::abs(a[i] / sa - b[i] / sb);
  return sa > 0.0 && sb > 0.0 ? 0.5 * d : 0.0;
}

}  // namespace

class SequenceQuality final : public Node {
  static constexpr std::size_t kMaxBins = 10000;  // per frame, so the measures' memory stays bounded

 public:
  explicit SequenceQuality(const Params& p)
      : frames_(p.get_int("frames")), cell_(p.get_float("cell")), slice_(p.get_float("slice")),
        fade_(p.get_float("fade_frames")), min_source_(p.get_float("min_source")), axis_(unit(vec3_value(p, "axis"))),
        range_(p.get_floats("range")), flux_point_(p.get_floats("flux_point")), normal_(unit(vec3_value(p, "flux_normal"))),
        spheres_(p.get_floats("solid_spheres")), radius_(p.get_float("particle_radius")),
        shift_(vec3_value(p, "source_shift")), window_(p.get_ints("reference_frames")),
        along_path_(p.get_string("along") == "path") {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SequenceQuality";
    s.version = "3";  // 2: measures in space; 3: velocity distributions within the range
    s.category = "database";
    s.doc =
        "Measures how seamless an endless sequence is, in space, where seams live (docs/validation.md). It makes "
        "`frames` endless frames (as FrameAssembly with `fade_frames` does) and compares them with the source "
        "simulation's steady frames (the database's capture window). Counts are weighted by the particles' "
        "weights. Along the unit `axis` (or, with `along: path`, along the arc length of the database's mean path: "
        "the mean position of its groups' own water at each frame from capture, for flows that turn; particles "
        "farther from it than 1.5 half-diagonals of the capture box are left out), over `range` (m; [0, 0]: the "
        "source's extent): counts in cells of "
        "`cell` m, per frame, over the source's mean there: p01/p99/max of that ratio (cell_ratio_*), beside "
        "the source's own frames' (source_cell_ratio_*); the share of frames with a `slice`-m slice holding "
        "under 20% of the source's water there (thin_frames, source_thin_frames); count_ratio (weighted) and "
        "unweighted_ratio (the excess of particles in overlaps); the signed flux through the plane at "
        "`flux_point` (default: the capture box's centre) along `flux_normal`, its mean and std against the "
        "source's (flux_std_ratio); the speed and vertical-velocity distributions within the range against the source's "
        "(speed_distance, vz_distance: half the total variation, 0 = the same); group usage (largest share, "
        "normalized entropy); and particles deeper than half `particle_radius` inside any of `solid_spheres` "
        "(cx cy cz r, ...). Cells and slices where the source holds under `min_source` particles are left out. "
        "Output: one row per measure (measure, endless, source) and the profile (cell centre, source mean, "
        "source p01/p99, endless p01/median/p99) for plots.";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"sequence", Sequence::type(), "the emission schedule", false},
                PortSpec{"frames", ParticleFrames::type(), "the source simulation", false},
                PortSpec{"reference_db", GroupDB::type(),
                         "for a blend: the database of `frames` (B's), whose capture window is the reference", true}};
    s.outputs = {PortSpec{"quality", Table::type(), "one row per measure: measure, endless, source", false},
                 PortSpec{"profile", Table::type(), "per cell along the axis: the source's band and the endless frames'", false}};
    ParamSpec range = vec3_param("range", std::vector<double>{0.0, 0.0}, "m", "[lo, hi] along the axis; [0, 0]: the source's extent");
    range.size = 2;
    ParamSpec point = vec3_param("flux_point", std::vector<double>{}, "m", "a point of the flux plane; []: the capture box's centre");
    point.size = 0;
    ParamSpec spheres = vec3_param("solid_spheres", std::vector<double>{}, "m", "solids to check, cx cy cz r per sphere");
    spheres.size = 0;
    ParamSpec reference;
    reference.name = "reference_frames";
    reference.type = ParamType::IntList;
    reference.size = 2;
    reference.default_value = std::vector<std::int64_t>{-1, -1};
    reference.doc = "first and last source frame of the reference; [-1, -1]: the database's capture window";
    s.params = {int_param("frames", 1000, "endless frames measured", 3, 100000),
                nodes::enum_param("along", "axis", {"axis", "path"},
                                  "slice along `axis`, or along the database's mean path (arc length, m), for flows that turn"),
                vec3_param("axis", std::vector<double>{1.0, 0.0, 0.0}, "1", "the flow direction the slices run along"),
                range,
                float_param("cell", 0.05, "m", "cell length along the axis", 1e-6),
                float_param("slice", 0.02, "m", "thin-slice length along the axis", 1e-6),
                float_param("min_source", 2.0, "particles", "cells and slices where the source holds fewer are left out", 0.0),
                point,
                vec3_param("flux_normal", std::vector<double>{1.0, 0.0, 0.0}, "1", "normal of the flux plane"),
                spheres,
                float_param("particle_radius", 0.01, "m", "particles deeper than half this inside a solid are counted", 0.0),
                float_param("fade_frames", 3.0, "frames", "as FrameAssembly's", 0.0),
                vec3_param("source_shift", std::vector<double>{0.0, 0.0, 0.0}, "m",
                           "added to the source's positions (a blend: B's translation onto A's capture box)"),
                reference};
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      const auto& fp = c.params.get_floats("flux_point");
      if (!fp.empty() && fp.size() != 3) problems.push_back({"flux_point", "give 3 numbers or none", "e.g. [2.0, 0.2, 0.1]"});
      const auto& r = c.params.get_floats("range");
      if (!(r[0] == 0.0 && r[1] == 0.0) && !(r[1] > r[0]))
        problems.push_back({"range", "needs hi > lo (or [0, 0] for the source's extent)", "e.g. [0.3, 2.8]"});
      if (c.params.get_floats("solid_spheres").size() % 4 != 0)
        problems.push_back({"solid_spheres", "give 4 numbers per sphere (cx, cy, cz, r)", "e.g. [0.8, 0, 0, 0.04]"});
      for (const char* name : {"axis", "flux_normal"}) {
        const auto& v = c.params.get_floats(name);
        if (std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) == 0.0)
          problems.push_back({name, "must not be the zero vector", "e.g. [1, 0, 0]"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const auto seq = ctx.input_as<Sequence>("sequence");
    const auto source = ctx.input_as<ParticleFrames>("frames");
    const auto ref = ctx.input_as<GroupDB>("reference_db");
    const GroupDB& window_db = ref ? *ref : *db;
    std::int64_t first = window_db.has_entry_times() ? window_db.overlap().capture_start : window_db.groups().front().capture_frame;
    std::int64_t last = window_db.groups().back().capture_frame;
    if (window_[0] >= 0) first = window_[0];
    if (window_[1] >= 0) last = window_[1];
    last = std::min<std::int64_t>(last, static_cast<std::int64_t>(source->size()) - 1);
    if (last <= first) throw NodeError("the source has no frames in the database's capture window", "connect the simulation the database came from");
    std::array<double, 3> point{};
    for (int a = 0; a < 3; ++a) point[a] = flux_point_.empty() ? 0.5 * (db->box_lower()[a] + db->box_upper()[a]) : flux_point_[a];
    Slicing cell{axis_, range_[0], range_[1], cell_};
    std::optional<PathCoordinate> path;
    if (along_path_) {
      path.emplace(mean_path(*db), reach(*db));
      if (path->points() < 2) throw NodeError("the database's mean path has fewer than 2 points", "use along: axis");
      cell.path = &*path;
      ctx.metric("path_length", path->length());
    }
    if (!(range_[1] > range_[0])) source_extent(*source, first, last, cell);
    Slicing slice = cell;
    slice.width = slice_;
    for (const Slicing* sl : {&cell, &slice}) {
      if (sl->bins() > kMaxBins) {
        throw NodeError("a " + std::to_string(sl->width) + " m " + (sl == &cell ? "cell" : "slice") + " over the range [" +
                            std::to_string(sl->lo) + ", " + std::to_string(sl->hi) + "] m makes " +
                            std::to_string(sl->bins()) + " bins (at most " + std::to_string(kMaxBins) + ")",
                        std::string("raise '") + (sl == &cell ? "cell" : "slice") + "' or narrow 'range'");
      }
    }
    Series src, end;
    for (std::int64_t f = first; f <= last; ++f) {
      const FrameView v = shifted(view(source->frame(static_cast<std::size_t>(f))));
      const FrameView pv = f > first ? shifted(view(source->frame(static_cast<std::size_t>(f - 1)))) : v;
      src.add(v, f > first ? &pv : nullptr, cell, slice, point, normal_, spheres_, 0.5 * radius_);
    }
    SequenceCursor cursor(*seq);
    ParticleFields previous;
    for (std::int64_t f = 0; f < frames_; ++f) {
      ParticleFields p = assemble_frame(*db, *seq, f, fade_, cursor);
      const FrameView pv = view(previous);
      end.add(view(p), f > 0 ? &pv : nullptr, cell, slice, point, normal_, spheres_, 0.5 * radius_);
      previous = std::move(p);
      ctx.check_cancelled();
    }
    // The groups' use over the emissions the frames showed (the last frame's newest emission and before).
    publish(ctx, src, end, seq->groups_until(emissions_at(*db, *seq, frames_ - 1).second), seq->groups());
    ctx.set_output("profile", profile(src, end, cell));
  }

 private:
  /// The mean absolute position of the groups' own water at each row from their capture, where at least a
  /// quarter of it is alive.
  static std::vector<std::array<double, 3>> mean_path(const GroupDB& db) {
    std::int64_t before = 0, after = 0;
    double core_total = 0.0;
    for (const Group& g : db.groups()) {
      before = std::max<std::int64_t>(before, static_cast<std::int64_t>(g.capture_row()));
      after = std::max<std::int64_t>(after, static_cast<std::int64_t>(g.frames() - 1 - g.capture_row()));
      for (std::size_t k = 0; k < g.size(); ++k) core_total += g.is_core(k) ? 1.0 : 0.0;
    }
    std::vector<std::array<double, 3>> out;
    for (std::int64_t t = -before; t <= after; ++t) {
      std::array<double, 3> sum{};
      double n = 0.0;
      for (const Group& g : db.groups()) {
        const std::int64_t r = static_cast<std::int64_t>(g.capture_row()) + t;
        if (r < 0 || r >= static_cast<std::int64_t>(g.frames())) continue;
        for (std::size_t k = 0; k < g.size(); ++k) {
          if (!g.is_core(k) || !g.is_alive(static_cast<std::size_t>(r), k)) continue;
          const float* x = g.position(static_cast<std::size_t>(r), k);
          for (int a = 0; a < 3; ++a) sum[a] += db.origin()[a] + x[a];
          n += 1.0;
        }
      }
      if (n >= 0.25 * core_total && n > 0.0) out.push_back({sum[0] / n, sum[1] / n, sum[2] / n});
    }
    return out;
  }

  static double reach(const GroupDB& db) {
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) d2 += 0.25 * (db.box_upper()[a] - db.box_lower()[a]) * (db.box_upper()[a] - db.box_lower()[a]);
    return 1.5 * std::sqrt(d2);
  }

  FrameView shifted(FrameView v) const {
    for (int a = 0; a < 3; ++a) v.origin[a] += shift_[a];
    return v;
  }

  /// The range along the axis from the source's positions (its 0.5 and 99.5 percentiles).
  void source_extent(const ParticleFrames& source, std::int64_t first, std::int64_t last, Slicing& s) const {
    std::vector<double> u;
    for (std::int64_t f = first; f <= last; f += std::max<std::int64_t>(1, (last - first) / 10)) {
      const FrameView v = shifted(view(source.frame(static_cast<std::size_t>(f))));
      for (std::size_t i = 0; i < v.ids.size(); ++i) {
        const auto x = v.x(i);
        const double c = s.coordinate(x);
        if (std::isfinite(c)) u.push_back(c);
      }
    }
    s.lo = quantile(u, 0.005);
    s.hi = quantile(u, 0.995);
  }

  void publish(ComputeContext& ctx, const Series& src, const Series& end, const std::vector<std::int64_t>& chain,
               std::size_t groups) const {
    const auto ref_cells = src.mean_of(src.cells), ref_slices = src.mean_of(src.slices);
    const RatioStats ec = ratio_stats(end.cells, ref_cells, min_source_, 0.0), sc = ratio_stats(src.cells, ref_cells, min_source_, 0.0);
    const RatioStats es = ratio_stats(end.slices, ref_slices, min_source_, 0.2), ss = ratio_stats(src.slices, ref_slices, min_source_, 0.2);
    const Stats c = stats(end.count), scs = stats(src.count), u = stats(end.unweighted);
    const Stats fl = stats(end.flux), sfl = stats(src.flux);
    std::vector<double> use(groups, 0.0);
    for (auto g : chain) use[static_cast<std::size_t>(g)] += 1.0;
    double largest = 0.0, entropy = 0.0;
    for (double n : use) {
      const double share = chain.empty() ? 0.0 : n / static_cast<double>(chain.size());
      largest = std::max(largest, share);
      if (share > 0.0) entropy -= share * std::log(share);
    }
    if (groups > 1) entropy /= std::log(static_cast<double>(groups));
    const std::vector<std::pair<std::string, std::array<double, 2>>> rows = {
        {"cell_ratio_p01", {ec.p01, sc.p01}},
        {"cell_ratio_p99", {ec.p99, sc.p99}},
        {"cell_ratio_max", {ec.max, sc.max}},
        {"thin_frames", {es.thin_share, ss.thin_share}},
        {"count_mean", {c.mean, scs.mean}},
        {"count_ratio", {scs.mean > 0 ? c.mean / scs.mean : 0.0, 1.0}},
        {"unweighted_ratio", {c.mean > 0 ? u.mean / c.mean : 0.0, 1.0}},
        {"flux_mean", {fl.mean, sfl.mean}},
        {"flux_std", {fl.std, sfl.std}},
        {"flux_std_ratio", {sfl.std > 0 ? fl.std / sfl.std : 0.0, 1.0}},
        {"speed_distance", {distance(end.speed_hist, src.speed_hist), 0.0}},
        {"vz_distance", {distance(end.vz_hist, src.vz_hist), 0.0}},
        {"usage_largest_share", {largest, 1.0 / static_cast<double>(groups)}},
        {"usage_entropy", {entropy, 1.0}},
        {"solid_deep_particles", {static_cast<double>(end.solid.deeper), static_cast<double>(src.solid.deeper)}},
        {"solid_deep_frames", {static_cast<double>(end.frames_with_deep), static_cast<double>(src.frames_with_deep)}},
        {"solid_max_depth", {end.solid.max_depth, src.solid.max_depth}},
    };
    warn_against_aims(ctx, ec, sc, es, scs.mean > 0 ? c.mean / scs.mean : 0.0, sfl.std > 0 ? fl.std / sfl.std : 0.0,
                      end.solid.deeper);
    std::vector<std::string> names;
    std::vector<double> e, s;
    for (const auto& [name, v] : rows) {
      names.push_back(name);
      e.push_back(v[0]);
      s.push_back(v[1]);
      ctx.metric(name, v[0]);
      ctx.metric("source_" + name, v[1]);
    }
    auto table = std::make_shared<Table>();
    table->add("measure", std::move(names));
    table->add("endless", std::move(e));
    table->add("source", std::move(s));
    ctx.set_output("quality", std::move(table));
  }

  /// The aims of docs/validation.md: a user's graph that misses one is told so, with the figure.
  static void warn_against_aims(ComputeContext& ctx, const RatioStats& ec, const RatioStats& sc, const RatioStats& es,
                                double count, double flux, std::size_t deep) {
    std::vector<std::string> missed;
    auto fmt = [](double v) {
      char b[32];
      std::snprintf(b, sizeof b, "%.3f", v);
      return std::string(b);
    };
    if (es.thin_share > 0.0) missed.push_back(fmt(100.0 * es.thin_share) + "% of the frames have a thin slice (aim 0)");
    if (ec.p99 > std::max(1.3, sc.p99 + 0.1)) missed.push_back("cell ratio p99 " + fmt(ec.p99) + " (aim <= " + fmt(std::max(1.3, sc.p99 + 0.1)) + ")");
    if (ec.p01 < std::min(0.7, sc.p01 - 0.1)) missed.push_back("cell ratio p01 " + fmt(ec.p01) + " (aim >= " + fmt(std::min(0.7, sc.p01 - 0.1)) + ")");
    if (count < 0.97 || count > 1.03) missed.push_back("count ratio " + fmt(count) + " (aim 0.97-1.03)");
    if (flux > 1.5) missed.push_back("flux spread " + fmt(flux) + "x the source's (aim <= 1.5)");
    if (deep > 0) missed.push_back(std::to_string(deep) + " particle-frames deeper than r/2 inside a solid (aim 0)");
    if (missed.empty()) return;
    std::string text = "the endless water misses the seam aims (docs/validation.md): ";
    for (std::size_t i = 0; i < missed.size(); ++i) text += (i ? "; " : "") + missed[i];
    ctx.warning(text + ". Check the CaptureBox's warnings (steady capture, a simulation long enough), raise its "
                       "overlap_frames, or for a blend shorten the Blend's window");
  }

  static std::shared_ptr<Table> profile(const Series& src, const Series& end, const Slicing& cell) {
    const auto mean = src.mean_of(src.cells);
    std::vector<double> x, sp01, sp99, ep01, emed, ep99;
    for (std::size_t b = 0; b < mean.size(); ++b) {
      std::vector<double> s, e;
      for (const auto& r : src.cells) s.push_back(r[b]);
      for (const auto& r : end.cells) e.push_back(r[b]);
      x.push_back(cell.lo + (static_cast<double>(b) + 0.5) * cell.width);
      sp01.push_back(quantile(s, 0.01));
      sp99.push_back(quantile(s, 0.99));
      ep01.push_back(quantile(e, 0.01));
      emed.push_back(quantile(e, 0.5));
      ep99.push_back(quantile(e, 0.99));
    }
    auto t = std::make_shared<Table>();
    t->add("position", std::move(x));
    t->add("source_mean", std::vector<double>(mean));
    t->add("source_p01", std::move(sp01));
    t->add("source_p99", std::move(sp99));
    t->add("endless_p01", std::move(ep01));
    t->add("endless_median", std::move(emed));
    t->add("endless_p99", std::move(ep99));
    return t;
  }

  std::int64_t frames_;
  double cell_, slice_, fade_, min_source_;
  std::array<double, 3> axis_;
  std::vector<double> range_, flux_point_;
  std::array<double, 3> normal_;
  std::vector<double> spheres_;
  double radius_;
  std::array<double, 3> shift_;
  std::vector<std::int64_t> window_;
  bool along_path_;
};

SPILLWAY_REGISTER_NODE(SequenceQuality);

}  // namespace spillway::database
