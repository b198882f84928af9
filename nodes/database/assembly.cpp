// Frame assembly (see assembly.hpp).
#include "assembly.hpp"

#include <algorithm>
#include <cmath>

namespace spillway::database {

namespace {
float smoothstep(float x) {
  x = std::clamp(x, 0.0f, 1.0f);
  return x * x * (3.0f - 2.0f * x);
}
}  // namespace

ParticleFields assemble_frame(const GroupDB& db, const Sequence& sequence, std::int64_t frame, double fade_frames,
                              std::vector<std::int64_t>& chain, AssemblyStats* stats) {
  const auto& groups = db.groups();
  std::int64_t before = 0, after = 0;
  for (const Group& g : groups) {
    before = std::max<std::int64_t>(before, static_cast<std::int64_t>(g.capture_row()));
    after = std::max<std::int64_t>(after, static_cast<std::int64_t>(g.frames()) - 1 - static_cast<std::int64_t>(g.capture_row()));
  }
  const double interval = sequence.interval();
  const std::int64_t f = frame + before + after;  // frame 0 already holds every overlapping emission
  const auto k_first = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor(static_cast<double>(f - after) / interval)) - 1);
  const auto k_last = static_cast<std::int64_t>(std::ceil(static_cast<double>(f + before) / interval)) + 1;
  if (chain.empty()) chain.push_back(sequence.start_group());
  while (static_cast<std::int64_t>(chain.size()) <= k_last) {
    chain.push_back(sequence.next(chain.back(), static_cast<std::int64_t>(chain.size())));
  }
  ParticleFields out;
  out.origin = db.origin();
  out.time = static_cast<double>(frame) / db.fps();
  out.weight.emplace();
  std::size_t reserve = 0;
  for (std::int64_t k = k_first; k <= k_last; ++k) reserve += groups[static_cast<std::size_t>(chain[static_cast<std::size_t>(k)])].size();
  // Sized for every particle of the active emissions, written by index, cut to the count.
  out.ids.resize(reserve);
  out.positions.resize(3 * reserve);
  out.velocities.resize(3 * reserve);
  out.weight->resize(reserve);
  std::uint64_t* ids = out.ids.data();
  float* pos = out.positions.data();
  float* vel = out.velocities.data();
  float* wgt = out.weight->data();
  std::size_t count = 0;
  const float fps = static_cast<float>(db.fps());
  const float fade = static_cast<float>(fade_frames);
  std::size_t active = 0;
  for (std::int64_t k = k_first; k <= k_last; ++k) {
    const Group& g = groups[static_cast<std::size_t>(chain[static_cast<std::size_t>(k)])];
    const auto c = static_cast<std::int64_t>(std::llround(static_cast<double>(k) * interval));
    const std::int64_t row = static_cast<std::int64_t>(g.capture_row()) + (f - c);
    if (row < 0 || row >= static_cast<std::int64_t>(g.frames())) continue;
    ++active;
    const auto r = static_cast<std::uint32_t>(row);
    const std::size_t n = g.size();
    const std::uint8_t* alive = &g.alive[r * n];
    const std::uint64_t id_base = static_cast<std::uint64_t>(k) << 24;
    for (std::size_t i = 0; i < n; ++i) {
      if (!alive[i]) continue;
      const std::uint32_t born = g.born[i], dies = g.dies[i];
      const std::uint32_t ra = r > born ? r - 1 : r, rb = r < dies ? r + 1 : r;
      const float* x = g.position(r, i);
      const float* xa = g.position(ra, i);
      const float* xb = g.position(rb, i);
      const float inv_span = rb > ra ? fps / static_cast<float>(rb - ra) : 0.0f;
      ids[count] = id_base + i;
      for (int a = 0; a < 3; ++a) {
        pos[3 * count + a] = x[a];
        vel[3 * count + a] = (xb[a] - xa[a]) * inv_span;
      }
      wgt[count] = fade > 0.0f ? std::min(smoothstep(static_cast<float>(r - born + 1) / fade),
                                          smoothstep(static_cast<float>(dies - r + 1) / fade))
                               : 1.0f;
      ++count;
    }
  }
  out.ids.resize(count);
  out.positions.resize(3 * count);
  out.velocities.resize(3 * count);
  out.weight->resize(count);
  if (stats) stats->emissions_active = active;
  return out;
}

}  // namespace spillway::database
