// The frames of a range sorted by what the nodes' `frames:` selections make of them, without
// walking the range: how a plan counts the items of a long range (plan.cpp).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "spillway/graph.hpp"

namespace spillway::detail {

/// Which of `nodes` compute a frame (NodeIR::computes_frame), in the order of `nodes`.
using Selection = std::vector<bool>;

/// Calls `fn(selection, frame, count)` for groups of the frames of `range` alike under the
/// selections of `nodes`: `count` frames, `frame` one of them, each computed by exactly the nodes
/// `selection` says. A selection is a union of stepped spans, so between the spans' ends the
/// pattern repeats with the steps' least common multiple and one period is looked at; only where
/// that period is huge are the frames looked at one by one. A group may be reported more than once.
void for_each_selection_class(const std::vector<const NodeIR*>& nodes, FrameRange range,
                              const std::function<void(const Selection&, std::int64_t, std::int64_t)>& fn);

/// How many frames of `range` node `n` computes.
std::int64_t selected_frame_count(const NodeIR& n, FrameRange range);

}  // namespace spillway::detail
