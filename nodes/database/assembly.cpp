// Frame assembly (see assembly.hpp).
#include "assembly.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace spillway::database {

namespace {

float smoothstep(float x) {
  x = std::clamp(x, 0.0f, 1.0f);
  return x * x * (3.0f - 2.0f * x);
}

/// The group's centre in source frames: the middle of its capture interval (schema 2), or its capture
/// frame (schema 1).
double centre_frame(const GroupInfo& g) {
  return g.has_entry ? static_cast<double>(g.capture_frame) - 0.5 * g.duration : static_cast<double>(g.capture_frame);
}

/// Where emission k's capture instant lies in the (shifted) endless timeline, in frames.
double placement(const GroupInfo& g, const Sequence& sequence, std::int64_t k) {
  const double at = static_cast<double>(k) * sequence.interval();
  return g.has_entry ? at : static_cast<double>(std::llround(at));  // schema 1: whole frames, as before
}

}  // namespace

double seam_weight(double entry, double interval, double overlap) {
  if (overlap <= 0.0) return (entry > -0.5 * interval && entry <= 0.5 * interval) ? 1.0 : 0.0;
  auto ramp = [&](double x) {  // 0 below -overlap/2, 1 above +overlap/2, smooth between
    return static_cast<double>(smoothstep(static_cast<float>(x / overlap + 0.5)));
  };
  return ramp(entry + 0.5 * interval) - ramp(entry - 0.5 * interval);
}

EmissionSpan emission_span(const GroupDB& db) {
  EmissionSpan s;
  for (std::size_t k = 0; k < db.group_count(); ++k) {
    const GroupInfo& g = db.info(k);
    const double c = centre_frame(g);
    s.before = std::max(s.before, c - static_cast<double>(g.first_frame));
    s.after = std::max(s.after, static_cast<double>(g.last_frame()) - c);
  }
  return s;
}

void check_overlap(const GroupDB& db, const Sequence& sequence) {
  if (!db.has_entry_times()) return;
  const double need = 0.5 * (sequence.interval() + db.overlap().overlap_frames);
  if (need > db.overlap().margin_frames + 1e-9) {
    throw std::invalid_argument(
        "an emission every " + std::to_string(sequence.interval()) + " frames with a cross-fade of " +
        std::to_string(db.overlap().overlap_frames) + " frames needs the water within " + std::to_string(need) +
        " frames of each group's centre, and the database keeps " + std::to_string(db.overlap().margin_frames));
  }
}

namespace {

// The frame's columns, appended to: reserved for every particle of the active emissions, of which
// only a fraction has weight (the seams), so nothing is written (or zeroed) beyond what is kept.
struct Out {
  ParticleFields& f;
};

/// The rows of one group that an emission's particles read, r0 - 1 .. r0 + 2 (the two it shows, and
/// their neighbours for schema 1's central differences), each asked of the database on first use:
/// a lazily loaded database reads only these from its file.
class EmissionRows {
 public:
  EmissionRows(const GroupDB& db, std::size_t group, std::int64_t r0) : db_(db), group_(group), base_(r0 - 1) {}
  const GroupRow& at(std::size_t r) {
    GroupRow& row = rows_[static_cast<std::size_t>(static_cast<std::int64_t>(r) - base_)];
    if (!row.trajectory) row = db_.row(group_, r);
    return row;
  }
  bool alive(std::size_t r, std::size_t i) { return at(r).alive[i] != 0; }
  const float* position(std::size_t r, std::size_t i) { return at(r).trajectory + 3 * i; }
  const float* velocity(std::size_t r, std::size_t i) { return at(r).velocity + 3 * i; }

 private:
  const GroupDB& db_;
  std::size_t group_;
  std::int64_t base_;
  std::array<GroupRow, 4> rows_{};
};

/// Appends emission `emission` (group `group` of db, or GroupDB::kLayer; source frame `s`, fractional) to `out`.
void emit(const GroupDB& db, std::size_t group, const SeamList* seam, double s, std::uint64_t id_base, double interval,
          double overlap, float fade, float fps, float scale, std::int64_t source_last, Out& out) {
  const Group& g = db.outline(group);  // the per-particle arrays; the rows come from `rows_read`
  const GroupInfo& info = db.info(group);
  const bool has_velocity = info.has_velocity;
  const double row = s - static_cast<double>(g.first_frame);
  const auto r0 = static_cast<std::int64_t>(std::floor(row));
  EmissionRows rows_read(db, group, r0);
  const float a = static_cast<float>(row - static_cast<double>(r0));
  const std::int64_t rows = static_cast<std::int64_t>(info.frames);
  const bool whole = a < 1e-6f;
  const bool listed = seam && seam->computed;
  const std::size_t n = listed ? seam->index.size() : info.particles;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t i = listed ? seam->index[j] : j;
    const double w_seam = listed ? seam->weight[j] : g.has_entry() ? seam_weight(g.entry[i], interval, overlap) : 1.0;
    if (w_seam <= 1e-6) continue;
    // The rows to read: r0 (and r0 + 1 between frames); at a particle's birth or removal, the nearer alive one.
    std::int64_t ra = r0, rb = whole ? r0 : r0 + 1;
    const bool alive_a = ra >= 0 && ra < rows && rows_read.alive(static_cast<std::size_t>(ra), i);
    const bool alive_b = rb >= 0 && rb < rows && rows_read.alive(static_cast<std::size_t>(rb), i);
    float t = a;
    if (!alive_a || !alive_b) {
      if (alive_a && a < 0.5f) rb = ra;
      else if (alive_b && a >= 0.5f) ra = rb;
      else continue;
      t = 0.0f;
    }
    // The fade: at a recording's ends, except where the source's particle itself appeared (emission) or
    // vanished (removal) there; with the source's last frame unknown, at both ends.
    const float local = static_cast<float>(ra) + t;
    const bool known = source_last >= 0;
    const bool fade_in = !known || g.first_frame + static_cast<std::int64_t>(g.born[i]) == 0;
    const bool fade_out = !known || g.first_frame + static_cast<std::int64_t>(g.dies[i]) == source_last;
    float w_fade = 1.0f;
    if (fade > 0.0f && fade_in) w_fade = std::min(w_fade, smoothstep((local - static_cast<float>(g.born[i]) + 1.0f) / fade));
    if (fade > 0.0f && fade_out) w_fade = std::min(w_fade, smoothstep((static_cast<float>(g.dies[i]) - local + 1.0f) / fade));
    const float w = scale * w_fade * static_cast<float>(w_seam);
    if (w <= 1e-6f) continue;
    const auto ua = static_cast<std::size_t>(ra), ub = static_cast<std::size_t>(rb);
    const float* xa = rows_read.position(ua, i);
    const float* xb = rows_read.position(ub, i);
    for (int k = 0; k < 3; ++k) out.f.positions.push_back(xa[k] + t * (xb[k] - xa[k]));
    if (has_velocity) {
      const float* va = rows_read.velocity(ua, i);
      const float* vb = rows_read.velocity(ub, i);
      for (int k = 0; k < 3; ++k) out.f.velocities.push_back(va[k] + t * (vb[k] - va[k]));
    } else {  // schema 1: central differences of the recorded positions
      const std::uint32_t born = g.born[i], dies = g.dies[i];
      const auto r = static_cast<std::uint32_t>(ra);
      const std::uint32_t rm = r > born ? r - 1 : r, rp = r < dies ? r + 1 : r;
      const float inv_span = rp > rm ? fps / static_cast<float>(rp - rm) : 0.0f;
      const float *xm = rows_read.position(rm, i), *xp = rows_read.position(rp, i);
      for (int k = 0; k < 3; ++k) out.f.velocities.push_back((xp[k] - xm[k]) * inv_span);
    }
    out.f.ids.push_back(id_base + i);
    out.f.weight->push_back(w);
  }
}

}  // namespace

std::vector<LayerCopy> layer_copies(const GroupInfo& layer, const Sequence& sequence, std::int64_t frame) {
  const double rows = static_cast<double>(layer.frames);
  const double fade = std::floor(std::min(15.0, 0.25 * rows));
  double period = rows - 1.0 - fade;  // the last row read is period + fade
  std::uint64_t tags = 2;
  double cycle = 0.0, c = 0.0;
  if (sequence.is_loop()) {  // a whole number of layer periods per loop, so the loop repeats exactly
    const double n = std::round(static_cast<double>(sequence.cycle().size()) * sequence.interval());
    tags = std::max<std::uint64_t>(2, static_cast<std::uint64_t>(std::ceil(n / period)));
    period = n / static_cast<double>(tags);
    const auto g = static_cast<double>(((frame % static_cast<std::int64_t>(n)) + static_cast<std::int64_t>(n)) % static_cast<std::int64_t>(n));
    c = std::floor(g / period);
    cycle = g - c * period;
  } else {
    c = std::floor(static_cast<double>(frame) / period);
    cycle = static_cast<double>(frame) - c * period;
  }
  auto tag = [&](double k) {
    const auto t = static_cast<std::int64_t>(k) % static_cast<std::int64_t>(tags);
    return static_cast<std::uint64_t>(t < 0 ? t + static_cast<std::int64_t>(tags) : t);
  };
  std::vector<LayerCopy> out;
  const double w = fade > 0.0 && cycle < fade ? static_cast<double>(smoothstep(static_cast<float>(cycle / fade))) : 1.0;
  out.push_back({cycle, static_cast<float>(w), tag(c)});
  if (w < 1.0) out.push_back({cycle + period, static_cast<float>(1.0 - w), tag(c - 1.0)});
  return out;
}

namespace {
/// The schedule's frame that endless frame `frame` shows: frame 0 already holds every overlapping emission.
double shown_frame(const GroupDB& db, std::int64_t frame) {
  const EmissionSpan span = emission_span(db);
  return static_cast<double>(frame) + std::ceil(span.before) + std::ceil(span.after);
}
}  // namespace

std::pair<std::int64_t, std::int64_t> emissions_at(const GroupDB& db, const Sequence& sequence, std::int64_t frame) {
  const EmissionSpan span = emission_span(db);
  const double interval = sequence.interval();
  const double f = shown_frame(db, frame);
  return {std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor((f - span.after) / interval)) - 1),
          static_cast<std::int64_t>(std::ceil((f + span.before) / interval)) + 1};
}

std::vector<SeamList> seam_lists(const GroupDB& db, const Sequence& sequence) {
  std::vector<SeamList> out(db.group_count());
  for (std::size_t k = 0; k < out.size(); ++k) {
    if (!db.info(k).has_entry) continue;
    const Group& g = db.outline(k);  // its entry times: no rows are read
    out[k].computed = true;
    for (std::size_t i = 0; i < g.entry.size(); ++i) {
      const double w = seam_weight(g.entry[i], sequence.interval(), db.overlap().overlap_frames);
      if (w <= 1e-6) continue;
      out[k].index.push_back(static_cast<std::uint32_t>(i));
      out[k].weight.push_back(w);
    }
  }
  return out;
}

ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              SequenceCursor& cursor, AssemblyStats* stats, const std::vector<SeamList>* seams) {
  const double interval = sequence.interval();
  const double overlap = db.overlap().overlap_frames;
  const double f = shown_frame(db, frame);
  const std::pair<std::int64_t, std::int64_t> range = emissions_at(db, sequence, frame);
  const std::int64_t k_first = range.first, k_last = range.second;  // named (clang 14 captures no structured binding)
  std::vector<std::int64_t> active_groups;  // emissions k_first..k_last
  for (std::int64_t k = k_first; k <= k_last; ++k) active_groups.push_back(cursor.group(k));
  const auto group_of = [&](std::int64_t k) {
    return static_cast<std::size_t>(active_groups[static_cast<std::size_t>(k - k_first)]);
  };
  const auto seam_of = [&](std::int64_t k) -> const SeamList* {
    return seams ? &(*seams)[static_cast<std::size_t>(active_groups[static_cast<std::size_t>(k - k_first)])] : nullptr;
  };
  ParticleFields out;
  out.origin = db.origin();
  out.time = static_cast<double>(frame) / db.fps();
  out.weight.emplace();
  std::size_t reserve = 0;
  for (std::int64_t k = k_first; k <= k_last; ++k) {
    const SeamList* seam = seam_of(k);
    reserve += seam && seam->computed ? seam->index.size() : db.info(group_of(k)).particles;
  }
  if (db.has_layer()) reserve += 2 * db.info(GroupDB::kLayer).particles;
  // Room for every particle of the active emissions that may have weight (with seam lists, about the
  // frame's count, so that the allocator reuses the last frame's blocks): nothing is zeroed first.
  out.ids.reserve(reserve);
  out.positions.reserve(3 * reserve);
  out.velocities.reserve(3 * reserve);
  out.weight->reserve(reserve);
  Out o{out};
  const auto loop = static_cast<std::int64_t>(sequence.cycle().size());
  std::size_t active = 0;
  for (std::int64_t k = k_first; k <= k_last; ++k) {
    const GroupInfo& g = db.info(group_of(k));
    const double s = centre_frame(g) + (f - placement(g, sequence, k));  // the source frame shown
    if (s < static_cast<double>(g.first_frame) - 1.0 || s > static_cast<double>(g.last_frame()) + 1.0) continue;
    ++active;
    const std::uint64_t id_base = static_cast<std::uint64_t>(loop > 0 ? k % loop : k) << 24;
    emit(db, group_of(k), seam_of(k), s, id_base, interval, overlap, static_cast<float>(fade_frames), static_cast<float>(db.fps()),
         1.0f, db.overlap().source_last_frame, o);
  }
  if (db.has_layer()) {
    const GroupInfo& layer = db.info(GroupDB::kLayer);
    for (const LayerCopy& c : layer_copies(layer, sequence, frame)) {
      emit(db, GroupDB::kLayer, nullptr, static_cast<double>(layer.first_frame) + c.row, kLayerIds | (c.tag << 40), interval,
           overlap, 0.0f, static_cast<float>(db.fps()), c.weight, db.overlap().source_last_frame, o);
    }
  }
  if (stats) stats->emissions_active = active;
  return out;
}

}  // namespace spillway::database
