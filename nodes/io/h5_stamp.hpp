// What the Writer knows of the frame it is writing and a value cannot tell by itself (its frame
// number, a sequence's frame rate), for the attributes of the HDF5 file (write_h5, formats.cpp).
// FileFormat::write takes the value and the file only, the same for every family's formats, so
// the Writer sets the stamp on its thread for the length of one write instead.
#pragma once

#include <cstdint>
#include <optional>

namespace spillway::io {

struct FrameStamp {
  std::optional<std::int64_t> frame;  ///< the engine's frame (what --frames selects)
  std::optional<double> fps;          ///< known when the frame comes from a sequence of particle frames
  char up_axis = 'z';                 ///< the Writer's up_axis: the axis that is up in the file
};

/// Sets this thread's stamp until the end of the scope.
class StampScope {
 public:
  explicit StampScope(FrameStamp stamp);
  ~StampScope();
  StampScope(const StampScope&) = delete;
  StampScope& operator=(const StampScope&) = delete;

 private:
  FrameStamp previous_;
};

/// The stamp of the write in progress on this thread (empty outside a StampScope).
const FrameStamp& current_frame_stamp();

}  // namespace spillway::io
