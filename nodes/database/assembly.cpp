// Frame assembly (see assembly.hpp).
#include "assembly.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <new>
#include <cmath>
#include <stdexcept>
#include <string>

#include <sys/mman.h>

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
/// their neighbours for schema 1's central differences), each asked on first use of the RowStore (or,
/// without one, of the database): a lazily loaded database reads only these from its file.
class EmissionRows {
 public:
  EmissionRows(const GroupDB& db, const RowStore* store, std::size_t group, std::int64_t r0)
      : db_(db), store_(store), group_(group), base_(r0 - 1) {}
  const RowStore::Rows& at(std::size_t r) {
    RowStore::Rows& row = rows_[static_cast<std::size_t>(static_cast<std::int64_t>(r) - base_)];
    if (!row.alive) {
      if (store_) {
        row = store_->row(group_, r);
      } else {
        const GroupRow read = db_.row(group_, r);
        row = {read.trajectory, read.velocity, read.alive, 0};
      }
    }
    return row;
  }
  bool alive(std::size_t r, std::size_t i) { return at(r).alive[i] != 0; }
  const float* position(std::size_t r, std::size_t i) { return at(r).trajectory + 3 * (i - at(r).first); }
  const float* velocity(std::size_t r, std::size_t i) { return at(r).velocity + 3 * (i - at(r).first); }

 private:
  const GroupDB& db_;
  const RowStore* store_;
  std::size_t group_;
  std::int64_t base_;
  std::array<RowStore::Rows, 4> rows_{};
};

/// One emission of a group with a seam list and velocities, as emit_listed() walks it.
struct ListedEmission {
  const SeamList& seam;
  RowStore::Rows rows_a, rows_b;  // rows r0 and r0 + 1 (rows_b is rows_a for a whole row)
  std::int64_t r0;
  float a;  // the fraction between them
  bool whole;
  float fade, scale;
  std::uint64_t id_base;
  float *px, *pv, *pw;  // scratch columns
  std::uint64_t* pid;
  std::size_t m = 0;  // particles in them

  /// Listed particle j, alive or not in each row, at_a and at_b its places in the rows' values: emit()'s
  /// arithmetic, so the same bits.
  void visit(std::size_t j, bool alive_a, bool alive_b, std::size_t at_a, std::size_t at_b) {
    const SeamList::Particle& p = seam.particles[j];  // weight > 1e-6: the list holds no others
    // The rows to read: r0 (and r0 + 1 between frames); at a particle's birth or removal, the nearer alive one.
    std::int64_t ra = r0;
    const RowStore::Rows *from_a = &rows_a, *from_b = &rows_b;
    float t = a;
    if (!alive_a || !alive_b) {
      if (alive_a && a < 0.5f) {
        from_b = from_a;
        at_b = at_a;
      } else if (alive_b && a >= 0.5f) {
        ra = whole ? r0 : r0 + 1;
        from_a = from_b;
        at_a = at_b;
      } else {
        return;
      }
      t = 0.0f;
    }
    // The fade, as in emit().
    const float local = static_cast<float>(ra) + t;
    float w_fade = 1.0f;
    if (fade > 0.0f && p.fade_in) w_fade = std::min(w_fade, smoothstep((local - static_cast<float>(p.born) + 1.0f) / fade));
    if (fade > 0.0f && p.fade_out) w_fade = std::min(w_fade, smoothstep((static_cast<float>(p.dies) - local + 1.0f) / fade));
    const float w = scale * w_fade * p.weight;
    if (w <= 1e-6f) return;
    const float* xa = from_a->trajectory + 3 * at_a;
    const float* xb = from_b->trajectory + 3 * at_b;
    const float* va = from_a->velocity + 3 * at_a;
    const float* vb = from_b->velocity + 3 * at_b;
    for (int k = 0; k < 3; ++k) px[3 * m + k] = xa[k] + t * (xb[k] - xa[k]);
    for (int k = 0; k < 3; ++k) pv[3 * m + k] = va[k] + t * (vb[k] - va[k]);
    pid[m] = id_base + p.index;
    pw[m] = w;
    ++m;
  }

  /// `count` listed particles alive in both rows, at places at_a.. and at_b.. of the compact rows, their
  /// places in the seam list `listed`: most of an emission. visit()'s arithmetic for that case (row r0,
  /// fraction a), arranged so that the compiler vectorises most of it: the rows hold the run's positions
  /// and velocities side by side, so they are interpolated as two spans of floats; then the weights and
  /// ids, particle by particle; and only where some weight is at most visit()'s 1e-6 (seldom: the seam
  /// lists hold none, so only a fade can) are the run's particles moved up over the ones left out.
  void visit_alive_in_both(const std::uint32_t* __restrict listed, std::size_t at_a, std::size_t at_b,
                           std::size_t count) {
    interpolate(rows_a.trajectory + 3 * at_a, rows_b.trajectory + 3 * at_b, a, 3 * count, px + 3 * m);
    interpolate(rows_a.velocity + 3 * at_a, rows_b.velocity + 3 * at_b, a, 3 * count, pv + 3 * m);
    const SeamList::Particle* __restrict list = seam.particles.data();
    float* __restrict w_out = pw + m;
    std::uint64_t* __restrict id = pid + m;
    const float fade_frames = fade, w_scale = scale, local = static_cast<float>(r0) + a;
    const bool fades = fade_frames > 0.0f;
    const std::uint64_t base = id_base;
    bool all_kept = true;
    for (std::size_t c = 0; c < count; ++c) {
      const SeamList::Particle& p = list[listed[c]];
      // The fade as visit() has it, asked only where it can be below 1: smoothstep(n / fade) is exactly 1
      // for n >= fade (the quotient is >= 1, and clamped), so the test needs no division, and it is
      // seldom true, so its branch is predicted (a branch on the fade flags alone was not: they vary
      // from particle to particle).
      const float n_in = local - static_cast<float>(p.born) + 1.0f;
      const float n_out = static_cast<float>(p.dies) - local + 1.0f;
      float w_fade = 1.0f;
      if (fades & p.fade_in & (n_in < fade_frames)) w_fade = std::min(w_fade, smoothstep(n_in / fade_frames));
      if (fades & p.fade_out & (n_out < fade_frames)) w_fade = std::min(w_fade, smoothstep(n_out / fade_frames));
      const float w = w_scale * w_fade * p.weight;
      id[c] = base + p.index;
      w_out[c] = w;
      all_kept &= !(w <= 1e-6f);
    }
    if (all_kept) {
      m += count;
      return;
    }
    std::size_t kept = 0;
    for (std::size_t c = 0; c < count; ++c) {
      if (w_out[c] <= 1e-6f) continue;
      std::copy_n(px + 3 * (m + c), 3, px + 3 * (m + kept));
      std::copy_n(pv + 3 * (m + c), 3, pv + 3 * (m + kept));
      id[kept] = id[c];
      w_out[kept] = w_out[c];
      ++kept;
    }
    m += kept;
  }

  /// to[i] = from_a[i] + t (from_b[i] - from_a[i]): visit()'s interpolation, over a span.
  static void interpolate(const float* __restrict from_a, const float* __restrict from_b, float t, std::size_t n,
                          float* __restrict to) {
    for (std::size_t i = 0; i < n; ++i) to[i] = from_a[i] + t * (from_b[i] - from_a[i]);
  }
};

/// How many of a[0..n) and b[0..n) agree from the start: compared eight at a time without a branch per
/// place (the compiler vectorises the block), then one at a time where they part.
std::size_t agreeing(const std::uint32_t* a, const std::uint32_t* b, std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint32_t differ = 0;
    for (std::size_t q = 0; q < 8; ++q) differ |= a[i + q] ^ b[i + q];
    if (differ != 0) break;
  }
  while (i < n && a[i] == b[i]) ++i;
  return i;
}

/// emit() for a group with a seam list and velocities (the river's): the rows it shows asked for once, and
/// from compact RowStore rows only the particles alive in them visited, found by merging the rows' lists.
/// The seam list's fades were worked out for the database's source_last_frame, which emit() is given.
void emit_listed(const GroupDB& db, const RowStore* store, std::size_t group, const SeamList& seam, double s,
                 std::uint64_t id_base, float fade, float scale, Out& out) {
  if (seam.index.empty()) return;
  const Group& g = db.outline(group);
  const double row = s - static_cast<double>(g.first_frame);
  const auto r0 = static_cast<std::int64_t>(std::floor(row));
  const float a = static_cast<float>(row - static_cast<double>(r0));
  const auto rows = static_cast<std::int64_t>(db.info(group).frames);
  const bool whole = a < 1e-6f;
  const auto fetch = [&](std::int64_t r) -> RowStore::Rows {
    if (r < 0 || r >= rows) return {};
    if (store) return store->row(group, static_cast<std::size_t>(r));
    const GroupRow in = db.row(group, static_cast<std::size_t>(r));
    return {in.trajectory, in.velocity, in.alive, 0, false};
  };
  const RowStore::Rows rows_a = fetch(r0), rows_b = whole ? rows_a : fetch(r0 + 1);
  // The emission's particles go to scratch memory first (small enough to stay in cache, and written
  // through plain pointers), then to the frame's columns in one copy each.
  const std::size_t listed = seam.index.size();
  thread_local std::vector<float> scratch_x, scratch_v, scratch_w;
  thread_local std::vector<std::uint64_t> scratch_id;
  if (scratch_w.size() < listed) {
    scratch_x.resize(3 * listed);
    scratch_v.resize(3 * listed);
    scratch_w.resize(listed);
    scratch_id.resize(listed);
  }
  ListedEmission e{seam, rows_a, rows_b, r0, a, whole, fade, scale, id_base, scratch_x.data(), scratch_v.data(),
                   scratch_w.data(), scratch_id.data()};
  if ((rows_a.compact || !rows_a.alive) && (rows_b.compact || !rows_b.alive)) {
    // Compact rows list the particles alive in them: a merge of the two lists visits, in list order, the
    // particles alive in either row (the others show nothing), and counts their places as it goes.
    const std::size_t na = rows_a.alive ? rows_a.count : 0, nb = whole || !rows_b.alive ? 0 : rows_b.count;
    constexpr std::size_t kEnd = std::numeric_limits<std::size_t>::max();
    std::size_t ca = 0, cb = 0;
    while (ca < na || cb < nb) {
      // A run of particles alive in both rows (all of a whole row's): the lists agree place by place.
      std::size_t run = whole ? na - ca : agreeing(rows_a.listed + ca, rows_b.listed + cb, std::min(na - ca, nb - cb));
      if (run > 0) {
        e.visit_alive_in_both(rows_a.listed + ca, ca, whole ? ca : cb, run);
        ca += run;
        cb += whole ? 0 : run;
        continue;
      }
      const std::size_t ja = ca < na ? rows_a.listed[ca] : kEnd, jb = cb < nb ? rows_b.listed[cb] : kEnd;
      const std::size_t j = std::min(ja, jb);
      const bool alive_a = ja == j, alive_b = whole ? alive_a : jb == j;
      e.visit(j, alive_a, alive_b, ca, whole ? ca : cb);
      ca += alive_a ? 1 : 0;
      cb += !whole && alive_b ? 1 : 0;
    }
  } else {  // rows in place (a database in memory): every listed particle, alive or not
    for (std::size_t j = 0; j < listed; ++j) {
      const std::size_t i = seam.index[j];
      const bool alive_a = rows_a.alive && rows_a.alive[i] != 0;
      const bool alive_b = whole ? alive_a : rows_b.alive && rows_b.alive[i] != 0;
      e.visit(j, alive_a, alive_b, i - rows_a.first, whole ? i - rows_a.first : i - rows_b.first);
    }
  }
  out.f.positions.insert(out.f.positions.end(), e.px, e.px + 3 * e.m);
  out.f.velocities.insert(out.f.velocities.end(), e.pv, e.pv + 3 * e.m);
  out.f.ids.insert(out.f.ids.end(), e.pid, e.pid + e.m);
  out.f.weight->insert(out.f.weight->end(), e.pw, e.pw + e.m);
}

/// Appends emission `emission` (group `group` of db, or GroupDB::kLayer; source frame `s`, fractional) to `out`.
void emit(const GroupDB& db, const RowStore* store, std::size_t group, const SeamList* seam, double s,
          std::uint64_t id_base, double interval, double overlap, float fade, float fps, float scale,
          std::int64_t source_last, Out& out) {
  const GroupInfo& info = db.info(group);
  const bool has_velocity = info.has_velocity;
  if (seam && seam->computed && has_velocity) {
    emit_listed(db, store, group, *seam, s, id_base, fade, scale, out);
    return;
  }
  const Group& g = db.outline(group);  // the per-particle arrays; the rows come from `rows_read`
  const double row = s - static_cast<double>(g.first_frame);
  const auto r0 = static_cast<std::int64_t>(std::floor(row));
  EmissionRows rows_read(db, store, group, r0);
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
    // Room for every particle up front: grown pair by pair, the lists were copied again and again (a
    // frame read alone spent a tenth of its time in those copies and their fresh memory).
    out[k].index.reserve(g.entry.size());
    out[k].weight.reserve(g.entry.size());
    out[k].particles.reserve(g.entry.size());
    for (std::size_t i = 0; i < g.entry.size(); ++i) {
      const double w = seam_weight(g.entry[i], sequence.interval(), db.overlap().overlap_frames);
      if (w <= 1e-6) continue;
      out[k].index.push_back(static_cast<std::uint32_t>(i));
      out[k].weight.push_back(w);
      const std::int64_t last = db.overlap().source_last_frame;
      const bool known = last >= 0;
      out[k].particles.push_back({static_cast<std::uint32_t>(i), g.born[i], g.dies[i], static_cast<float>(w),
                                  !known || g.first_frame + static_cast<std::int64_t>(g.born[i]) == 0,
                                  !known || g.first_frame + static_cast<std::int64_t>(g.dies[i]) == last});
    }
  }
  return out;
}

struct RowStore::Slot {
  std::size_t frames = 0, particles = 0;
  bool velocity = false;
  /// Kept compact: a row holds only the listed particles alive in it, in list order (a group with a seam
  /// list and velocities); otherwise a row holds particles row_first.. whole (the list's span, or all).
  bool compact = false;
  std::size_t first = 0, count = 0;  ///< the span of particles that may be shown (the seam list's)
  const SeamList* seam = nullptr;
  std::mutex mutex;
  /// Per row: its floats once read (trajectory, then velocity), null before. The first kSmallRows rows
  /// read get memory of their own, the rest a block for the whole group (fresh memory costs a page fault
  /// per 4 KiB page, here more than the read, so a run of many frames gets 2 MiB pages, and a single
  /// frame, which reads a few rows of each group, does not pay for whole blocks).
  std::unique_ptr<std::atomic<float*>[]> data;
  // Per row, the particles kept (measure), worked out when the row is first read, or for every row when
  // the block is made (lay_out); never changed after (rows read are read without the lock).
  std::vector<std::size_t> row_first, row_last, row_count, row_offset;
  std::vector<char> measured;
  std::size_t rows_read = 0;
  struct Free {
    void operator()(float* p) const { std::free(p); }
  };
  std::vector<std::unique_ptr<float, Free>> memory;
  float* block = nullptr;  ///< in `memory`, once kSmallRows rows are read
};

namespace {
constexpr std::size_t kSmallRows = 8;

/// A row's floats kept: positions, velocities, and in a compact row each particle's place in the seam
/// list (a std::uint32_t in a float's room).
std::size_t row_floats(const RowStore::Slot& s, std::size_t r) {
  return ((s.velocity ? 6 : 3) + (s.compact ? 1 : 0)) * s.row_count[r];
}

/// Memory for `floats` floats, not zeroed (each row is written whole before it is read), in 2 MiB pages
/// (a hint) where it is large.
float* take_floats(std::size_t floats) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  const std::size_t bytes = std::max<std::size_t>(64, (4 * floats + 63) & ~std::size_t{63});
  const bool huge = bytes >= kHuge;
  const std::size_t size = huge ? (bytes + kHuge - 1) & ~(kHuge - 1) : bytes;
  void* p = std::aligned_alloc(huge ? kHuge : 64, size);
  if (p == nullptr) throw std::bad_alloc();
  if (huge) (void)::madvise(p, size, MADV_HUGEPAGE);
  return static_cast<float*>(p);
}

/// take_floats, owned by the slot.
float* take(RowStore::Slot& s, std::size_t floats) {
  s.memory.reserve(s.memory.size() + 1);  // first: the push below cannot fail and drop the memory
  s.memory.emplace_back(take_floats(floats));
  return s.memory.back().get();
}
}  // namespace

RowStore::RowStore(const GroupDB& db, const std::vector<SeamList>& seams) : db_(db) {
  if (seams.size() != db.group_count()) throw std::invalid_argument("RowStore: seam lists of another database");
  count_ = db.group_count() + (db.has_layer() ? 1 : 0);
  slots_ = std::make_unique<Slot[]>(count_);
  for (std::size_t j = 0; j < count_; ++j) {
    const bool layer = j == db.group_count();
    const GroupInfo& info = db.info(layer ? GroupDB::kLayer : j);
    Slot& s = slots_[j];
    s.frames = info.frames;
    s.particles = info.particles;
    s.velocity = info.has_velocity;
    s.count = info.particles;
    if (!layer && seams[j].computed) {  // the listed particles' span (none: nothing to keep)
      s.seam = &seams[j];
      s.compact = info.has_velocity;
      s.first = seams[j].index.empty() ? 0 : seams[j].index.front();
      s.count = seams[j].index.empty() ? 0 : seams[j].index.back() + 1 - s.first;
    }
    s.data = std::make_unique<std::atomic<float*>[]>(s.frames);  // value-initialised: null
    s.row_first.assign(s.frames, 0);
    s.row_last.assign(s.frames, 0);
    s.row_count.assign(s.frames, 0);
    s.row_offset.assign(s.frames, 0);
    s.measured.assign(s.frames, 0);
  }
}

RowStore::~RowStore() = default;

RowStore::Slot& RowStore::slot(std::size_t k) const {
  const std::size_t j = k == GroupDB::kLayer ? db_.group_count() : k;
  if (j >= count_) throw std::out_of_range("RowStore: no group " + std::to_string(k));
  return slots_[j];
}

// Row r's particles to read: a group holds each particle's whole time in the scene, so at any row many
// are not there yet or gone. Compact: the listed particles alive at the row (read as the run of indices
// from the first to the last of them); otherwise those in the span whose time in the scene (born..dies)
// covers the row, which schema 1's central differences read around.
void RowStore::measure(Slot& s, std::size_t k, std::size_t r) const {
  if (s.measured[r]) return;
  std::size_t lo = std::numeric_limits<std::size_t>::max(), hi = 0, count = 0;
  if (s.compact) {
    const std::uint8_t* alive = db_.alive_row(k, r);
    for (std::uint32_t i : s.seam->index) {
      if (!alive[i]) continue;
      lo = std::min<std::size_t>(lo, i);
      hi = i;
      ++count;
    }
  } else {
    const Group& g = db_.outline(k);  // born and dies
    for (std::size_t i = s.first; i < s.first + s.count; ++i) {
      if (g.born[i] > r || g.dies[i] < r) continue;
      lo = std::min(lo, i);
      hi = i;
    }
    count = lo <= hi ? hi + 1 - lo : 0;
  }
  if (count > 0) {
    s.row_first[r] = lo;
    s.row_last[r] = hi;
    s.row_count[r] = count;
  }
  s.measured[r] = 1;
}

// The block for every row of the group, made once kSmallRows rows are read (those keep their own memory).
float* RowStore::lay_out(Slot& s, std::size_t k) const {
  std::size_t floats = 0;
  for (std::size_t r = 0; r < s.frames; ++r) {
    measure(s, k, r);
    s.row_offset[r] = floats;
    floats += row_floats(s, r);
  }
  return take(s, floats);
}

// Reads row r of slot s into `to` (under the slot's lock): the span whole, or, compact, the run of
// indices read into scratch memory and the listed particles alive at r gathered from it.
void RowStore::fill(Slot& s, std::size_t k, std::size_t r, float* to) const {
  const std::size_t n = s.row_count[r];
  if (n == 0) return;
  float* velocity = s.velocity ? to + 3 * n : nullptr;
  if (!s.compact) {
    db_.read_span(k, r, s.row_first[r], n, to, velocity);
    return;
  }
  const std::size_t lo = s.row_first[r], span = s.row_last[r] + 1 - lo;
  thread_local std::vector<float> scratch;  // reused: warm memory
  if (scratch.size() < 6 * span) scratch.resize(6 * span);
  db_.read_span(k, r, lo, span, scratch.data(), scratch.data() + 3 * span);
  const std::uint8_t* alive = db_.alive_row(k, r);
  auto* listed = reinterpret_cast<std::uint32_t*>(to + 6 * n);  // after the velocities (row_floats)
  std::size_t c = 0;
  for (std::size_t j = 0; j < s.seam->index.size(); ++j) {
    const std::uint32_t i = s.seam->index[j];
    if (!alive[i]) continue;
    const float* x = scratch.data() + 3 * (i - lo);
    const float* v = scratch.data() + 3 * span + 3 * (i - lo);
    std::copy_n(x, 3, to + 3 * c);
    std::copy_n(v, 3, velocity + 3 * c);
    listed[c] = static_cast<std::uint32_t>(j);
    ++c;
  }
}

RowStore::Rows RowStore::row(std::size_t k, std::size_t r) const {
  if (!db_.reads_file()) {  // in memory: read in place
    const GroupRow in = db_.row(k, r);
    return {in.trajectory, in.velocity, in.alive, 0, false, nullptr, 0};
  }
  Slot& s = slot(k);
  const std::uint8_t* alive = db_.alive_row(k, r);  // checks r, and reads the outline first
  float* at = s.data[r].load(std::memory_order_acquire);
  if (at == nullptr) {
    std::lock_guard lock(s.mutex);
    at = s.data[r].load(std::memory_order_relaxed);
    if (at == nullptr) {
      if (s.rows_read >= kSmallRows && !s.block) s.block = lay_out(s, k);
      measure(s, k, r);
      const std::size_t floats = row_floats(s, r);
      at = s.block ? s.block + s.row_offset[r] : take(s, floats);
      fill(s, k, r, at);
      ++s.rows_read;
      bytes_ += 4 * floats;
      s.data[r].store(at, std::memory_order_release);
    }
  }
  const std::size_t n = s.row_count[r];
  const auto* listed = s.compact ? reinterpret_cast<const std::uint32_t*>(at + 6 * n) : nullptr;
  return {at, s.velocity ? at + 3 * n : nullptr, alive, s.row_first[r], s.compact, listed, n};
}

ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              SequenceCursor& cursor, AssemblyStats* stats, const std::vector<SeamList>* seams,
                              const RowStore* rows) {
  if (rows && !seams) throw std::invalid_argument("assemble_frame: a RowStore needs the seam lists it was made for");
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
    emit(db, rows, group_of(k), seam_of(k), s, id_base, interval, overlap, static_cast<float>(fade_frames),
         static_cast<float>(db.fps()), 1.0f, db.overlap().source_last_frame, o);
  }
  if (db.has_layer()) {
    const GroupInfo& layer = db.info(GroupDB::kLayer);
    for (const LayerCopy& c : layer_copies(layer, sequence, frame)) {
      emit(db, rows, GroupDB::kLayer, nullptr, static_cast<double>(layer.first_frame) + c.row,
           kLayerIds | (c.tag << 40), interval, overlap, 0.0f, static_cast<float>(db.fps()), c.weight,
           db.overlap().source_last_frame, o);
    }
  }
  if (stats) stats->emissions_active = active;
  return out;
}

}  // namespace spillway::database
