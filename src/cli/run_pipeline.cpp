// persona run's pipeline: files, pipes and V4L2 devices in and out of the flow graph.
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "cli/interrupt.hpp"
#include "cli/preview.hpp"
#include "cli/puppet_stages.hpp"
#include "cli/run_pipeline.hpp"
#include "filters/passthrough.hpp"
#include "filters/pipeline.hpp"
#include "io/media/media_input.hpp"
#include "io/media/media_writer.hpp"
#include "io/v4l2/v4l2_capture.hpp"
#include "io/v4l2/v4l2_output.hpp"

namespace persona::cli {
namespace {

bool is_v4l2_device(const std::string& url) {
  return url.rfind("/dev/video", 0) == 0;
}

std::string seconds(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g", s);
  return text;
}

std::vector<std::unique_ptr<Stage>> make_stages(const std::string& mode, const PuppetModels* models,
                                                const Config& cfg) {
  if (models) return puppet_stages(mode, *models, cfg);
  std::vector<std::unique_ptr<Stage>> stages;
  stages.push_back(std::make_unique<Passthrough>());
  return stages;
}

io::EncodeSettings encode_settings(const Config& cfg) {
  io::EncodeSettings s;
  s.codec = cfg.string("encode.codec");
  s.preset = cfg.string("encode.preset");
  s.crf = static_cast<int>(cfg.integer("encode.crf", 0, 51));
  s.tune = cfg.string("encode.tune");
  s.threads = static_cast<int>(cfg.integer("encode.threads", 0, 64));
  s.raw_pixel_format = cfg.string("encode.raw_pixel_format");
  return s;
}

io::CaptureRequest capture_request(const Config& cfg, const RunOptions& o) {
  io::CaptureRequest r;
  r.width = static_cast<int>(cfg.integer("v4l2.width", 16, 8192));
  r.height = static_cast<int>(cfg.integer("v4l2.height", 16, 8192));
  r.fps = cfg.real("v4l2.fps", 1, 240);
  r.pixel_format = cfg.string("v4l2.pixel_format");
  r.buffers = static_cast<int>(cfg.integer("v4l2.buffers", 2, 32));
  if (!o.video_size.empty() && std::sscanf(o.video_size.c_str(), "%dx%d", &r.width, &r.height) != 2)
    throw std::runtime_error("--video-size " + o.video_size + ": expected WIDTHxHEIGHT");
  if (o.framerate > 0) r.fps = o.framerate;
  if (!o.pixel_format.empty()) r.pixel_format = o.pixel_format;
  return r;
}

// Where frames come from: a file or pipe (decoded, audio handed on) or a V4L2 camera.
struct Source {
  std::unique_ptr<io::MediaInput> media;
  std::unique_ptr<io::V4l2Capture> camera;
  FrameFormat format;
  io::OutputVideo video;  // time base, rate and colours the output keeps

  std::string url;
  double timeout_s;  // run.input_timeout_s

  Source(const std::string& url, const Config& cfg, const RunOptions& o, std::function<bool()> stop)
      : url(url), timeout_s(cfg.real("run.input_timeout_s", 0, 86400)) {
    if (is_v4l2_device(url)) {
      camera = std::make_unique<io::V4l2Capture>(url, capture_request(cfg, o));
      const io::CaptureFormat& f = camera->format();
      format = {f.width, f.height, f.fps};
      video.time_base = {1, 1000000};  // pts: microseconds since the first frame
      video.frame_rate = av_d2q(f.fps, 100000);
      return;
    }
    media = std::make_unique<io::MediaInput>(
        url, static_cast<int>(cfg.integer("run.decoder_threads", 0, 64)), std::move(stop),
        timeout_s);
    const io::VideoInfo& info = media->info();
    const AVStream& s = media->video_stream();
    format = {info.width, info.height, info.fps};
    video.time_base = s.time_base;
    video.frame_rate = av_guess_frame_rate(nullptr, const_cast<AVStream*>(&s), nullptr);
    video.color_space = s.codecpar->color_space;
    video.color_range =
        s.codecpar->color_range == AVCOL_RANGE_JPEG ? AVCOL_RANGE_JPEG : AVCOL_RANGE_MPEG;
  }

  FrameSource pull(const std::function<bool()>& stop) {
    if (camera)
      return [this, &stop,
              first = std::optional<FrameClock::time_point>()](FrameRecord& r) mutable {
        const auto since = FrameClock::now();
        const std::chrono::duration<double> timeout(timeout_s);
        bool stalled = false;
        const auto give_up = [&] {
          stalled = timeout_s > 0 && FrameClock::now() - since > timeout;
          return stop() || stalled;
        };
        if (!camera->read(r.image, r.arrival, give_up)) {
          if (stalled && !stop())
            throw std::runtime_error(url + ": no frame for " + seconds(timeout_s) +
                                     " s; the input stalled (run.input_timeout_s)");
          return false;
        }
        if (!first) first = r.arrival;
        r.pts = std::chrono::duration_cast<std::chrono::microseconds>(r.arrival - *first).count();
        return true;
      };
    return [this, frame = io::DecodedFrame()](FrameRecord& r) mutable {
      if (!media->read(frame)) {
        if (media->truncated())
          throw std::runtime_error(media->url() + ": the file is cut short; the " +
                                   "frames before the damage were written");
        return false;
      }
      r.image = std::move(frame.bgr);
      r.pts = frame.pts;
      r.arrival = FrameClock::now();
      return true;
    };
  }
};

// Where frames go: an encoded file or pipe, or a V4L2 output device.
struct Sink {
  std::unique_ptr<io::MediaWriter> writer;
  std::unique_ptr<io::V4l2Output> device;
  // A file played into a device (a virtual camera) goes at its own speed, not as fast as
  // it decodes: each frame waits for its pts.
  std::optional<AVRational> pace_time_base;

  Sink(const std::string& url, const Config& cfg, const RunOptions& o, const FrameFormat& f,
       io::OutputVideo video, Source& source) {
    if (is_v4l2_device(url)) {
      device = std::make_unique<io::V4l2Output>(url, f.width, f.height, f.fps > 0 ? f.fps : 30,
                                                cfg.string("v4l2.output_pixel_format"));
      if (source.media) pace_time_base = video.time_base;
      return;
    }
    video.width = f.width;
    video.height = f.height;
    std::vector<const AVStream*> audio;
    if (source.media) audio = source.media->audio_streams();
    writer = std::make_unique<io::MediaWriter>(url, o.format, encode_settings(cfg), video, audio);
    if (source.media)
      source.media->on_audio([w = writer.get()](const AVPacket& p) { w->write_audio(p); });
  }

  FrameSink push() {
    if (device && pace_time_base)
      return [this, start = std::optional<std::pair<FrameClock::time_point, std::int64_t>>()](
                 const FrameRecord& r) mutable {
        if (!start) start.emplace(FrameClock::now(), r.pts);
        const double s = static_cast<double>(r.pts - start->second) * av_q2d(*pace_time_base);
        std::this_thread::sleep_until(
            start->first +
            std::chrono::duration_cast<FrameClock::duration>(std::chrono::duration<double>(s)));
        device->write(r.image);
      };
    if (device) return [this](const FrameRecord& r) { device->write(r.image); };
    return [this](const FrameRecord& r) { writer->write_video(r.image, r.pts); };
  }
  /// False when the output got no frame and was left as it was.
  bool finish() { return !writer || writer->finish(); }
};

// "frames 120 in / 118 out / 2 dropped, 29.8 fps" on a terminal, twice a second.
class StatusLine {
 public:
  StatusLine() : enabled_(::isatty(STDERR_FILENO)) {}
  void update(const RunStats& s) {
    if (!enabled_ || s.seconds - last_ < 0.5) return;
    last_ = s.seconds;
    std::fprintf(stderr, "\rframes %lld in / %lld out / %lld dropped, %.1f fps   ",
                 static_cast<long long>(s.frames_in), static_cast<long long>(s.frames_out),
                 static_cast<long long>(s.frames_dropped), s.fps);
  }
  void finish() {
    if (enabled_ && last_ > 0) std::fputc('\n', stderr);
  }

 private:
  bool enabled_;
  double last_ = 0;
};

}  // namespace

void run_pipeline(const RunOptions& o) {
  const Config cfg = o.config.load();
  const std::string mode = run_mode(o.mode, !o.puppet.empty(), cfg);
  const auto& stop = install_interrupt_handler();
  // Our messages name the file and the problem; libav's detail would repeat them.
  av_log_set_level(AV_LOG_FATAL);
  std::optional<Preview> preview;  // opened once the output is, before the run
  // A closed preview window stops the run as the first Ctrl-C does.
  const std::function<bool()> stopping = [&stop, &preview] {
    return stop.load() || (preview && preview->closed());
  };

  // The models first: a bad model fails before any output exists.
  const std::unique_ptr<PuppetModels> models =
      is_puppet_mode(mode) ? load_puppet_models(o.puppet, o.driver_model, o.input, cfg) : nullptr;
  // A stop while the input is opened (a pipe or URL that is slow to answer) ends the run
  // before any output exists.
  Source source = [&] {
    try {
      return Source(o.input, cfg, o, stopping);
    } catch (const std::exception&) {
      if (stopping()) throw Interrupted();
      throw;
    }
  }();
  const bool live = source.camera != nullptr;
  PipelineSettings settings;
  settings.policy = live ? SourcePolicy::live : SourcePolicy::file;
  settings.max_in_flight = static_cast<int>(cfg.integer("run.max_in_flight", 1, 64));
  settings.source_name = live ? "capture" : "decode";
  settings.sink_name = is_v4l2_device(o.output) ? "write" : "encode";
  Pipeline pipeline(make_stages(mode, models.get(), cfg), settings);
  const FrameFormat out = pipeline.configure(source.format);
  Sink sink(o.output, cfg, o, out, source.video, source);

  FrameSink write = sink.push();
  if (o.preview) {
    preview.emplace();
    write = [write = std::move(write), &preview](const FrameRecord& r) {
      write(r);
      preview->show(r.image);
    };
  }

  StatusLine status;
  std::exception_ptr error;
  const auto run = [&] {
    pipeline.run(source.pull(stopping), write, stopping,
                 [&status](const RunStats& s) { status.update(s); });
  };
  try {
    if (preview)
      preview->run(run);
    else
      run();
  } catch (...) {
    error = std::current_exception();
  }
  status.finish();
  // Whatever ended the run, the frames that made it out form a finished, playable file.
  bool written = true;
  try {
    written = sink.finish();
  } catch (...) {
    if (!error) error = std::current_exception();
  }
  const RunStats& stats = pipeline.stats();
  if (!o.stats.empty()) {
    std::ofstream f(o.stats);
    f << stats.to_json();
    if (!f) throw std::runtime_error(o.stats + ": cannot write the statistics");
  }
  const bool closed = preview && preview->closed();
  std::string why = stop     ? "stopped by signal; "
                    : closed ? "stopped: the preview was closed; "
                             : "";
  if (!written)
    why += "no frame was written: " + o.output + " left as it was\n";
  else if (!why.empty())
    why += "output finalised\n";
  std::fprintf(stderr, "%s%s", why.c_str(), stats.summary().c_str());
  if (error) std::rethrow_exception(error);
}

}  // namespace persona::cli
