// The Movie node: an MP4 film of a per-frame image (e.g. a Preview of every frame), made once per run
// over the frame range (FrameMode::Gather). The encoder is movie.hpp; this file is the node.
#include <filesystem>
#include <optional>
#include <utility>

#include "spillway/common/files_table.hpp"
#include "spillway/common/param_builders.hpp"
#include "spillway/common/temporary_file.hpp"
#include "image.hpp"
#include "movie.hpp"
#include "spillway/node.hpp"
#include "spillway/registry.hpp"

namespace fs = std::filesystem;

namespace spillway::preview {

namespace {
using nodes::enum_param;
using nodes::float_param;
using nodes::int_param;

std::vector<ParamProblem> check_movie(const NodeCheckContext& c) {
  std::vector<ParamProblem> problems;
  const fs::path path = c.params.get_string("path");
  if (path.extension() != ".mp4")
    problems.push_back({"path", "must end in .mp4, got '" + path.filename().string() + "'",
                        "name the film e.g. out/river/preview.mp4 (one file for the whole range: no frame pattern)"});
  if (c.params.get_string("codec") == "h264" && !have_h264())
    problems.push_back({"codec", "is h264, but this program's libavcodec has no H.264 encoder (libx264)",
                        "use codec: auto (MPEG-4 part 2 where H.264 is missing) or mpeg4"});
  return problems;
}

}  // namespace

class Movie final : public Node {
 public:
  explicit Movie(const Params& p) : path_(p.get_string("path")) {
    settings_.fps = p.get_float("fps");
    settings_.codec = p.get_string("codec");
    settings_.crf = static_cast<int>(p.get_int("crf"));
  }

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "Movie";
    s.version = "1";
    s.category = "preview";
    s.frames = FrameMode::Gather;
    s.writes_files = true;
    s.check = check_movie;
    s.doc =
        "An MP4 film of a per-frame image (a Preview of every frame), to judge the water by how it moves. Made "
        "once per run over the run's frame range: the images arrive one frame at a time in frame order and go "
        "straight to the encoder, so memory holds one frame however long the range. H.264 (libx264, yuv420p) "
        "where this build's libavcodec has it, else MPEG-4 part 2 (codec auto); odd widths or heights are scaled "
        "to the next even size. The film's frame k is the k-th frame gathered, shown for 1/fps s: a `frames:` "
        "selection on the Preview (e.g. every 10th frame) gives a time-lapse. Cached like any result: a rerun "
        "with the same frames is a cache hit (the film is rewritten if it was deleted or changed), and one "
        "changed frame makes it again. Written to a temporary beside `path` and renamed, so an interrupted run "
        "leaves no partial film. Needs FFmpeg's libraries at build time (the node is missing otherwise); under "
        "mpirun with several ranks it is refused (run it in one process, see docs/distributed.md).";
    s.inputs = {PortSpec{"image", Image::type(), "the picture of each frame (e.g. preview.image), gathered", false}};
    s.outputs = {PortSpec{"files", Table::type(), "the film written: path, bytes, checksum (XXH3-64)", false}};
    ParamSpec path;
    path.name = "path";
    path.type = ParamType::OutputPath;
    path.doc = "the film, an .mp4 file, relative to the graph file";
    s.params = {path,
                float_param("fps", 30.0, "1/s", "frames per second of the film (the simulation's fps: real time)",
                            0.1, 1000.0),
                enum_param("codec", "auto", {"auto", "h264", "mpeg4"},
                           "auto: H.264 where libx264 is there, else MPEG-4 part 2; h264 or mpeg4 to insist"),
                int_param("crf", 20, "quality, 0 (best, largest) to 51 (worst): x264's CRF, or the matching "
                          "MPEG-4 qscale", 0, 51)};
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const fs::path target(path_);
    std::int64_t frames = 0;
    std::string codec;
    try {
      nodes::AtomicOutput film(target);  // a second Ctrl-C removes its temporary too
      std::optional<MovieEncoder> encoder;
      std::pair<std::size_t, std::size_t> size;
      ctx.for_each_frame([&](std::int64_t frame, const std::map<std::string, ValuePtr>& inputs) {
        auto image = std::dynamic_pointer_cast<const Image>(inputs.at("image"));
        if (!image || image->empty())
          throw NodeError("the image of frame " + std::to_string(frame) + " is empty",
                          "feed the film images of at least 1 x 1 pixels (a Preview's image)");
        if (!encoder) {
          encoder.emplace(film.temporary(), image->width(), image->height(), settings_);
          size = {image->width(), image->height()};
        } else if (size != std::pair{image->width(), image->height()}) {
          throw NodeError("the image of frame " + std::to_string(frame) + " is " + std::to_string(image->width()) +
                              " x " + std::to_string(image->height()) + " pixels, the film's first frame " +
                              std::to_string(size.first) + " x " + std::to_string(size.second),
                          "give every frame the same size (the Preview's width and height)");
        }
        encoder->add(*image);
        ++frames;
        ctx.progress(static_cast<double>(frames) / static_cast<double>(ctx.gathered_frames()));
      });
      if (!encoder) throw NodeError("no frames to make a film of", "give a frame range that the image's node computes");
      encoder->finish();
      codec = encoder->codec_name();
      film.commit(ctx);  // the last chance to honour Ctrl-C before the film appears
    } catch (const NodeError&) {
      throw;
    } catch (const Cancelled&) {
      throw;
    } catch (const std::exception& e) {
      throw NodeError("cannot write the film '" + target.string() + "': " + e.what(),
                      "check that the folder is writable and the disk is not full");
    }
    const auto bytes = static_cast<double>(fs::file_size(target));
    ctx.metric("frames", static_cast<double>(frames));
    ctx.metric("bytes_written", bytes);
    ctx.metric("seconds_of_film", static_cast<double>(frames) / settings_.fps);
    if (codec != "libx264" && settings_.codec == "auto")
      ctx.warning("H.264 is missing from this libavcodec: the film is MPEG-4 part 2 (" + codec + ")");
    ctx.set_output("files", nodes::file_table(target));
  }

  bool cached_outputs_valid(const std::map<std::string, ValuePtr>& outputs) const override {
    return nodes::recorded_file_intact(outputs);  // rewritten if it was deleted or changed
  }

 private:
  std::string path_;
  MovieSettings settings_;
};

SPILLWAY_REGISTER_NODE(Movie);

}  // namespace spillway::preview
