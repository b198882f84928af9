#include "frame_classes.hpp"

#include <algorithm>
#include <numeric>

#include "spillway/executor.hpp"
#include "spillway/progress.hpp"

namespace spillway::detail {

namespace {

// A period past this is not worth finding: the frames of such a stretch are looked at one by one.
constexpr std::int64_t kMaxPeriod = 1 << 16;

// The frames where some selection's span starts or ends (one past its last frame), in `range`.
std::vector<std::int64_t> cuts_of(const std::vector<const NodeIR*>& nodes, FrameRange range) {
  std::vector<std::int64_t> cuts{range.first, range.last + 1};
  for (const NodeIR* n : nodes)
    for (const auto& f : n->frame_filters)
      for (const auto& s : f.spans)
        for (std::int64_t c : {s.first, s.last < range.last ? s.last + 1 : range.last + 1})
          if (c > range.first && c <= range.last) cuts.push_back(c);
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
  return cuts;
}

// The least common multiple of the steps of the spans that cover [a, b) (the others hold none of
// it), or 0 past kMaxPeriod.
std::int64_t period_of(const std::vector<const NodeIR*>& nodes, std::int64_t a, std::int64_t b) {
  std::int64_t period = 1;
  for (const NodeIR* n : nodes)
    for (const auto& f : n->frame_filters)
      for (const auto& s : f.spans) {
        if (s.step <= 1 || s.first > a || s.last < b - 1) continue;
        period = std::lcm(period, s.step);
        if (period > kMaxPeriod) return 0;
      }
  return period;
}

}  // namespace

void for_each_selection_class(const std::vector<const NodeIR*>& nodes, FrameRange range,
                              const std::function<void(const Selection&, std::int64_t, std::int64_t)>& fn) {
  const auto selection = [&](std::int64_t f) {
    Selection sel(nodes.size());
    for (std::size_t k = 0; k < nodes.size(); ++k) sel[k] = nodes[k]->computes_frame(f);
    return sel;
  };
  const std::vector<std::int64_t> cuts = cuts_of(nodes, range);
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    const std::int64_t a = cuts[k], b = cuts[k + 1];
    const std::int64_t period = period_of(nodes, a, b);
    const std::int64_t look = period == 0 ? b - a : std::min(period, b - a);
    for (std::int64_t f = a; f < a + look; ++f) {
      if (((f - a) & 0xffff) == 0 && cancellation::requested()) throw Interrupted();
      fn(selection(f), f, period == 0 ? 1 : (b - 1 - f) / period + 1);
    }
  }
}

std::int64_t selected_frame_count(const NodeIR& n, FrameRange range) {
  if (n.frame_filters.empty()) return range.count();
  std::int64_t count = 0;
  for_each_selection_class({&n}, range, [&](const Selection& sel, std::int64_t, std::int64_t c) {
    if (sel[0]) count += c;
  });
  return count;
}

}  // namespace spillway::detail
