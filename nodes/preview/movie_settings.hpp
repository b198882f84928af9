// The Movie node's encoder settings, shared by the node (movie.hpp) and the encoder module
// (movie_ffmpeg.hpp), which includes nothing else of the preview family.
#pragma once

#include <string>

namespace spillway::preview {

struct MovieSettings {
  double fps = 30.0;          ///< frames per second of the film
  std::string codec = "auto"; ///< "auto" (h264 where available, else mpeg4), "h264" or "mpeg4"
  int crf = 20;               ///< quality, 0 (best) ... 51 (worst): x264's CRF; mapped to qscale for MPEG-4
};

}  // namespace spillway::preview
