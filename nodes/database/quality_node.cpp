// The SequenceQuality node: how seamless an endless sequence is, measured
// against the simulation it came from (the paper only looked; DESIGN.md asks
// for a number). Over `frames` endless frames it measures:
//  - the change of the splatted particle count between consecutive frames (on a
//    grid of `cell` metres), at emission boundaries (a frame where an emission's
//    capture instant falls) against the median change at the other frames;
//  - the particle count per frame and the flux through the plane x = plane_x
//    (particles crossing it per frame, by id), against the source simulation's
//    mean and spread over the frames the database was captured from.
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "../common/param_builders.hpp"
#include "assembly.hpp"
#include "group_db.hpp"
#include "sequence.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::database {

namespace {

using nodes::float_param;
using nodes::int_param;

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
double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// Particle counts on a grid (keys of integer cells), weighted.
std::unordered_map<std::uint64_t, double> splat(const ParticleFields& p, double cell) {
  std::unordered_map<std::uint64_t, double> grid;
  const std::size_t n = p.ids.size();
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t key = 0;
    for (int a = 0; a < 3; ++a) {
      const auto c = static_cast<std::int64_t>(std::floor((p.origin[a] + p.positions[3 * i + a]) / cell));
      key = key * 0x100000001B3ull ^ static_cast<std::uint64_t>(c + (1ll << 40));
    }
    grid[key] += p.weight ? (*p.weight)[i] : 1.0;
  }
  return grid;
}

double change(const std::unordered_map<std::uint64_t, double>& a, const std::unordered_map<std::uint64_t, double>& b) {
  double total = 0.0;
  for (const auto& [k, v] : a) {
    const auto it = b.find(k);
    total += std::abs(v - (it == b.end() ? 0.0 : it->second));
  }
  for (const auto& [k, v] : b)
    if (!a.count(k)) total += v;
  return total;
}

/// Particles crossing x = plane between two frames (matched by id), either way.
double flux(const std::vector<std::uint64_t>& ids_a, const std::vector<double>& x_a, const std::vector<std::uint64_t>& ids_b,
            const std::vector<double>& x_b, double plane) {
  std::unordered_map<std::uint64_t, double> before;
  before.reserve(ids_a.size());
  for (std::size_t i = 0; i < ids_a.size(); ++i) before[ids_a[i]] = x_a[i];
  double crossed = 0.0;
  for (std::size_t i = 0; i < ids_b.size(); ++i) {
    const auto it = before.find(ids_b[i]);
    if (it != before.end() && it->second < plane && x_b[i] >= plane) crossed += 1.0;
  }
  return crossed;
}

}  // namespace

class SequenceQuality final : public Node {
 public:
  explicit SequenceQuality(const Params& p)
      : frames_(p.get_int("frames")), cell_(p.get_float("cell")), plane_x_(p.get_float("plane_x")),
        fade_(p.get_float("fade_frames")) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SequenceQuality";
    s.category = "database";
    s.doc =
        "Measures how seamless an endless sequence is (docs/validation.md). Over `frames` endless frames (as "
        "FrameAssembly with `fade_frames` makes them): the change of the particle count splatted on a grid of "
        "`cell` metres between consecutive frames, at emission boundaries against the median elsewhere "
        "(metric boundary_change_ratio: 1 is seamless); the particle count per frame and the flux through the "
        "plane x = plane_x (particles crossing it per frame), with their means and spreads beside the source "
        "simulation's over the frames the database was captured from (count_ratio, flux_ratio: 1 is the source).";
    s.inputs = {PortSpec{"db", GroupDB::type(), "the particle database", false},
                PortSpec{"sequence", Sequence::type(), "the emission schedule", false},
                PortSpec{"frames", ParticleFrames::type(), "the source simulation", false}};
    s.outputs = {PortSpec{"quality", Table::type(), "one row per measure: name, endless, source", false}};
    s.params = {int_param("frames", 300, "endless frames measured", 3, 1000000),
                float_param("cell", 0.05, "m", "grid cell of the splatted particle count", 1e-6),
                float_param("plane_x", 0.0, "m", "x of the plane the flux is measured through"),
                float_param("fade_frames", 3.0, "frames", "as FrameAssembly's", 0.0)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto db = ctx.input_as<GroupDB>("db");
    const auto seq = ctx.input_as<Sequence>("sequence");
    const auto source = ctx.input_as<ParticleFrames>("frames");
    // Endless frames.
    std::vector<std::int64_t> chain;
    std::vector<double> counts, fluxes, changes_boundary, changes_other;
    std::unordered_map<std::uint64_t, double> previous_grid;
    std::vector<std::uint64_t> previous_ids;
    std::vector<double> previous_x;
    std::int64_t before = 0, after = 0;
    for (const Group& g : db->groups()) {
      before = std::max<std::int64_t>(before, static_cast<std::int64_t>(g.capture_row()));
      after = std::max<std::int64_t>(after, static_cast<std::int64_t>(g.frames()) - 1 - static_cast<std::int64_t>(g.capture_row()));
    }
    for (std::int64_t f = 0; f < frames_; ++f) {
      ParticleFields p = assemble_frame(*db, *seq, f, fade_, chain);
      double weighted = 0.0;
      for (float w : *p.weight) weighted += w;
      counts.push_back(weighted);
      std::vector<double> x(p.ids.size());
      for (std::size_t i = 0; i < x.size(); ++i) x[i] = p.origin[0] + p.positions[3 * i];
      auto grid = splat(p, cell_);
      if (f > 0) {
        fluxes.push_back(flux(previous_ids, previous_x, p.ids, x, plane_x_));
        // A boundary: an emission's capture instant falls between f-1 and f.
        const double global = static_cast<double>(f + before + after);
        const double k = global / seq->interval();
        const bool boundary = std::abs(k - std::round(k)) * seq->interval() < 0.5;
        (boundary ? changes_boundary : changes_other).push_back(change(previous_grid, grid));
      }
      previous_grid = std::move(grid);
      previous_ids = std::move(p.ids);
      previous_x = std::move(x);
      ctx.check_cancelled();
    }
    // The source over the captured span.
    const std::int64_t first = db->groups().front().capture_frame;
    const std::int64_t last = db->groups().back().capture_frame;
    std::vector<double> source_counts, source_fluxes;
    for (std::int64_t f = first; f <= last && f < static_cast<std::int64_t>(source->size()); ++f) {
      const Particles& p = source->frame(static_cast<std::size_t>(f));
      source_counts.push_back(static_cast<double>(p.size()));
      if (f > first) {
        const Particles& q = source->frame(static_cast<std::size_t>(f - 1));
        std::vector<std::uint64_t> ia(q.ids().begin(), q.ids().end()), ib(p.ids().begin(), p.ids().end());
        std::vector<double> xa(q.size()), xb(p.size());
        for (std::size_t i = 0; i < q.size(); ++i) xa[i] = q.absolute_position(i)[0];
        for (std::size_t i = 0; i < p.size(); ++i) xb[i] = p.absolute_position(i)[0];
        source_fluxes.push_back(flux(ia, xa, ib, xb, plane_x_));
      }
    }
    const Stats c = stats(counts), sc = stats(source_counts), fl = stats(fluxes), sfl = stats(source_fluxes);
    const double other = median(changes_other);
    const double boundary = stats(changes_boundary).mean;
    const double ratio = other > 0.0 ? boundary / other : 0.0;
    ctx.metric("boundary_change_ratio", ratio);
    ctx.metric("count_mean", c.mean);
    ctx.metric("count_std", c.std);
    ctx.metric("source_count_mean", sc.mean);
    ctx.metric("source_count_std", sc.std);
    ctx.metric("count_ratio", sc.mean > 0 ? c.mean / sc.mean : 0.0);
    ctx.metric("flux_mean", fl.mean);
    ctx.metric("flux_std", fl.std);
    ctx.metric("source_flux_mean", sfl.mean);
    ctx.metric("source_flux_std", sfl.std);
    ctx.metric("flux_ratio", sfl.mean > 0 ? fl.mean / sfl.mean : 0.0);
    auto table = std::make_shared<Table>();
    table->add("measure", std::vector<std::string>{"boundary_change_ratio", "count_mean", "count_std", "flux_mean", "flux_std"});
    table->add("endless", std::vector<double>{ratio, c.mean, c.std, fl.mean, fl.std});
    table->add("source", std::vector<double>{1.0, sc.mean, sc.std, sfl.mean, sfl.std});
    ctx.set_output("quality", std::move(table));
  }

 private:
  std::int64_t frames_;
  double cell_, plane_x_, fade_;
};

SPILLWAY_REGISTER_NODE(SequenceQuality);

}  // namespace spillway::database
