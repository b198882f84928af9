// The FFmpeg side of the Movie node, built as a module of its own (libspillway_movie.so) that the
// preview family opens only when a film is written: FFmpeg's libraries bring some hundred shared
// libraries with them, which every start of the program would otherwise load and relocate.
#include "movie_ffmpeg.hpp"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/error.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>

namespace spillway::preview {

namespace {

std::string av_error(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}

void check(int code, const std::string& what) {
  if (code < 0) throw std::runtime_error(what + ": " + av_error(code));
}

// libx264 prints its statistics on stderr at the default level; the run's own output says enough.
void quiet_libav() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_level(AV_LOG_ERROR); });
}

const AVCodec* choose_codec(const std::string& name) {
  if (name != "mpeg4")
    if (const AVCodec* c = avcodec_find_encoder_by_name("libx264")) return c;
  if (name == "h264") throw std::runtime_error("this libavcodec has no H.264 encoder (libx264)");
  const AVCodec* c = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  if (!c) throw std::runtime_error("this libavcodec has neither an H.264 (libx264) nor an MPEG-4 encoder");
  return c;
}

}  // namespace

struct FfmpegMovie::Impl {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* scale = nullptr;
  std::size_t width = 0, height = 0;
  std::int64_t next_pts = 0;
  bool finished = false;

  ~Impl() {
    if (format && format->pb) avio_closep(&format->pb);
    avformat_free_context(format);
    avcodec_free_context(&codec);
    av_frame_free(&frame);
    av_packet_free(&packet);
    sws_freeContext(scale);
  }

  void open_codec(const AVCodec* c, const MovieSettings& s) {
    codec = avcodec_alloc_context3(c);
    if (!codec) throw std::runtime_error("out of memory for the encoder");
    codec->width = static_cast<int>(width + (width & 1));  // 4:2:0 needs even sizes
    codec->height = static_cast<int>(height + (height & 1));
    codec->pix_fmt = AV_PIX_FMT_YUV420P;
    // MPEG-4 part 2 allows time bases up to 1/65535.
    codec->framerate = av_d2q(s.fps, 65535);
    codec->time_base = av_inv_q(codec->framerate);
    codec->gop_size = std::max(1, static_cast<int>(std::lround(2.0 * s.fps)));  // a key frame every 2 s
    if (format->oformat->flags & AVFMT_GLOBALHEADER) codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
    AVDictionary* options = nullptr;
    if (c->id == AV_CODEC_ID_H264) {
      av_dict_set(&options, "crf", std::to_string(s.crf).c_str(), 0);
      av_dict_set(&options, "preset", "medium", 0);
    } else {
      // qscale 2 (best) ... 31 (worst) for crf 0 ... 51.
      codec->flags |= AV_CODEC_FLAG_QSCALE;
      codec->global_quality = FF_QP2LAMBDA * (2 + s.crf * 29 / 51);
    }
    const int opened = avcodec_open2(codec, c, &options);
    av_dict_free(&options);
    check(opened, std::string("cannot open the ") + c->name + " encoder");
  }

  // Hands what the encoder has ready to the muxer; `frame` null flushes.
  void encode(const AVFrame* f) {
    check(avcodec_send_frame(codec, f), "cannot encode a frame");
    for (;;) {
      const int got = avcodec_receive_packet(codec, packet);
      if (got == AVERROR(EAGAIN) || got == AVERROR_EOF) return;
      check(got, "cannot encode a frame");
      if (packet->duration == 0) packet->duration = 1;  // in codec time base: one frame
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      check(av_interleaved_write_frame(format, packet), "cannot write to the film");
    }
  }
};

FfmpegMovie::FfmpegMovie(const std::filesystem::path& file, std::size_t width, std::size_t height,
                         const MovieSettings& s)
    : impl_(std::make_unique<Impl>()) {
  quiet_libav();
  if (width == 0 || height == 0) throw std::runtime_error("an empty image cannot be a frame of a film");
  if (!(s.fps > 0.0)) throw std::runtime_error("fps must be positive");
  Impl& m = *impl_;
  m.width = width;
  m.height = height;
  check(avformat_alloc_output_context2(&m.format, nullptr, "mp4", file.c_str()), "cannot set up an MP4 file");
  m.open_codec(choose_codec(s.codec), s);
  m.stream = avformat_new_stream(m.format, nullptr);
  if (!m.stream) throw std::runtime_error("cannot add a video stream");
  m.stream->time_base = m.codec->time_base;
  m.stream->avg_frame_rate = m.codec->framerate;
  check(avcodec_parameters_from_context(m.stream->codecpar, m.codec), "cannot describe the video stream");
  check(avio_open(&m.format->pb, file.c_str(), AVIO_FLAG_WRITE), "cannot open '" + file.string() + "'");
  // The index (moov) first, so that a browser plays the film while it downloads.
  AVDictionary* muxer = nullptr;
  av_dict_set(&muxer, "movflags", "+faststart", 0);
  const int header = avformat_write_header(m.format, &muxer);
  av_dict_free(&muxer);
  check(header, "cannot write the MP4 header");
  m.frame = av_frame_alloc();
  m.packet = av_packet_alloc();
  if (!m.frame || !m.packet) throw std::runtime_error("out of memory for a frame");
  m.frame->format = m.codec->pix_fmt;
  m.frame->width = m.codec->width;
  m.frame->height = m.codec->height;
  check(av_frame_get_buffer(m.frame, 0), "cannot allocate a frame");
  m.scale = sws_getContext(static_cast<int>(width), static_cast<int>(height), AV_PIX_FMT_RGB24, m.codec->width,
                           m.codec->height, AV_PIX_FMT_YUV420P, SWS_BICUBIC, nullptr, nullptr, nullptr);
  if (!m.scale) throw std::runtime_error("cannot set up the RGB to YUV conversion");
}

FfmpegMovie::~FfmpegMovie() = default;

void FfmpegMovie::add(const std::uint8_t* rgb, std::size_t width, std::size_t height) {
  Impl& m = *impl_;
  if (width != m.width || height != m.height)
    throw std::runtime_error("the frame is " + std::to_string(width) + " x " + std::to_string(height) +
                             " pixels, the film's first was " + std::to_string(m.width) + " x " +
                             std::to_string(m.height));
  check(av_frame_make_writable(m.frame), "cannot reuse a frame");
  const std::uint8_t* source[1] = {rgb};
  const int stride[1] = {static_cast<int>(3 * m.width)};
  sws_scale(m.scale, source, stride, 0, static_cast<int>(m.height), m.frame->data, m.frame->linesize);
  m.frame->pts = m.next_pts++;
  m.encode(m.frame);
}

void FfmpegMovie::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  m.encode(nullptr);
  check(av_write_trailer(m.format), "cannot write the MP4 index");
  check(avio_closep(&m.format->pb), "cannot close the film");
  m.finished = true;
}

std::string FfmpegMovie::codec_name() const { return impl_->codec->codec->name; }

}  // namespace spillway::preview

// The module's C interface (movie_ffmpeg.hpp): exceptions stop here, their text kept per thread.
namespace {

thread_local std::string last_error;

template <class F>
int guarded(const F& f) {
  try {
    f();
    return 0;
  } catch (const std::exception& e) {
    last_error = e.what();
  } catch (...) {
    last_error = "unknown error in the film encoder";
  }
  return -1;
}

using spillway::preview::FfmpegMovie;

}  // namespace

extern "C" {

SPILLWAY_MOVIE_API int spillway_movie_abi(void) { return SPILLWAY_MOVIE_ABI; }

SPILLWAY_MOVIE_API int spillway_movie_have_h264(void) {
  return avcodec_find_encoder_by_name("libx264") != nullptr ? 1 : 0;
}

SPILLWAY_MOVIE_API void* spillway_movie_open(const char* path, size_t width, size_t height, double fps,
                                             const char* codec, int crf) {
  FfmpegMovie* movie = nullptr;
  guarded([&] {
    spillway::preview::MovieSettings s;
    s.fps = fps;
    s.codec = codec;
    s.crf = crf;
    movie = new FfmpegMovie(path, width, height, s);
  });
  return movie;
}

SPILLWAY_MOVIE_API int spillway_movie_add(void* movie, const unsigned char* rgb, size_t width, size_t height) {
  return guarded([&] { static_cast<FfmpegMovie*>(movie)->add(rgb, width, height); });
}

SPILLWAY_MOVIE_API int spillway_movie_finish(void* movie) {
  return guarded([&] { static_cast<FfmpegMovie*>(movie)->finish(); });
}

SPILLWAY_MOVIE_API int spillway_movie_codec(void* movie, char* name, size_t size) {
  return guarded([&] {
    const std::string codec = static_cast<FfmpegMovie*>(movie)->codec_name();
    if (size > 0) {
      const std::size_t n = std::min(size - 1, codec.size());
      std::copy_n(codec.data(), n, name);
      name[n] = '\0';
    }
  });
}

SPILLWAY_MOVIE_API void spillway_movie_close(void* movie) { delete static_cast<FfmpegMovie*>(movie); }

SPILLWAY_MOVIE_API const char* spillway_movie_error(void) { return last_error.c_str(); }

}  // extern "C"
