// The soak run (issue 7): a synthetic live source at a fixed rate through the full puppet
// graph of `persona run --mode composite` (track, pose, driver_flow, transfer, texture,
// render, encode) under the live policy, for a bounded time. Every window it records the resident
// memory and the latency percentiles of the frames written in it; at the end it prints the series,
// writes it as JSON, and fails when the resident memory after the warm-up grew by more
// than --max-growth percent. Latency depends on the machine's load, so it is reported,
// not asserted.
//
//   persona_soak --puppet P.persona --driver-model D.persona --clip CLIP [--seconds N]
//                [--fps 30] [--window 10] [--warmup S] [--max-growth 5] [--json FILE]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli/puppet_stages.hpp"
#include "filters/pipeline.hpp"
#include "io/media/media_input.hpp"
#include "io/media/media_writer.hpp"

namespace {

using namespace persona;
using Seconds = std::chrono::duration<double>;

double resident_mb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(::sysconf(_SC_PAGESIZE)) / 1048576.0;
}

// One window of the run: frames written in it, their latency, the memory at its end.
struct Window {
  double end_s = 0;
  std::int64_t frames_out = 0, frames_in = 0;
  Percentiles latency_ms;
  double rss_mb = 0;
};

// The frames of the clip, played forwards then backwards so the motion never jumps.
std::vector<cv::Mat> load_loop(const std::string& clip) {
  io::MediaInput in(clip, 0);
  std::vector<cv::Mat> frames;
  io::DecodedFrame f;
  while (in.read(f)) frames.push_back(f.bgr.clone());
  if (frames.empty()) throw std::runtime_error(clip + ": no video frames");
  for (size_t i = frames.size() - 1; i-- > 1;) frames.push_back(frames[i]);
  return frames;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("soak run of the live puppet graph");
  std::string puppet, driver_model, clip, json_out;
  double seconds = 120, fps = 30, window_s = 10, warmup_s = -1, max_growth = 5;
  if (const char* s = std::getenv("PERSONA_SOAK_SECONDS")) seconds = std::atof(s);
  app.add_option("--puppet", puppet, "puppet model")->required();
  app.add_option("--driver-model", driver_model, "the clip's driver model")->required();
  app.add_option("--clip", clip, "video whose frames the live source loops")->required();
  app.add_option("--seconds", seconds, "length of the run (default $PERSONA_SOAK_SECONDS or 120)");
  app.add_option("--fps", fps, "rate of the synthetic live source");
  app.add_option("--window", window_s, "seconds per measurement window");
  app.add_option("--warmup", warmup_s, "seconds before the memory baseline (default: a quarter)");
  app.add_option("--max-growth", max_growth,
                 "fail when resident memory grows more than this percent after the warm-up "
                 "(negative: not checked, e.g. under AddressSanitizer's quarantine)");
  app.add_option("--json", json_out, "write the windows as JSON");
  CLI11_PARSE(app, argc, argv);
  if (warmup_s < 0) warmup_s = seconds / 4;

  av_log_set_level(AV_LOG_FATAL);  // as persona run: x264's end-of-stream report is noise here
  try {
    const Config cfg = Config::load_default();
    const auto models = cli::load_puppet_models(puppet, driver_model, clip, cfg);
    const std::vector<cv::Mat> loop = load_loop(clip);
    PipelineSettings settings;
    settings.policy = SourcePolicy::live;
    settings.max_in_flight = static_cast<int>(cfg.integer("run.max_in_flight", 1, 64));
    settings.source_name = "capture";
    Pipeline pipeline(cli::puppet_stages("composite", *models, cfg), settings);
    const FrameFormat out = pipeline.configure({loop[0].cols, loop[0].rows, fps});

    const std::filesystem::path video = std::filesystem::temp_directory_path() /
                                        ("persona_soak_" + std::to_string(::getpid()) + ".mkv");
    io::OutputVideo ov;
    ov.width = out.width;
    ov.height = out.height;
    ov.time_base = {1, static_cast<int>(fps)};
    ov.frame_rate = {static_cast<int>(fps), 1};
    io::MediaWriter writer(video.string(), "", io::EncodeSettings{}, ov, {});

    const auto start = FrameClock::now();
    std::atomic<std::int64_t> frames_in{0};
    std::int64_t tick = 0;
    // A camera: a fresh buffer every 1/fps s, whether or not the graph is ready for it.
    const FrameSource source = [&](FrameRecord& r) {
      const auto due =
          start + std::chrono::duration_cast<FrameClock::duration>(Seconds(tick / fps));
      if (Seconds(due - start).count() >= seconds) return false;
      std::this_thread::sleep_until(due);
      r.image = loop[static_cast<size_t>(tick) % loop.size()].clone();
      r.pts = tick++;
      r.arrival = FrameClock::now();
      ++frames_in;
      return true;
    };
    std::mutex mutex;  // the sink and the memory sampler share the window being filled
    std::vector<double> latencies;
    std::int64_t frames_out = 0;
    const FrameSink sink = [&](const FrameRecord& r) {
      writer.write_video(r.image, r.pts);
      const double ms =
          std::chrono::duration<double, std::milli>(FrameClock::now() - r.arrival).count();
      const std::lock_guard lock(mutex);
      latencies.push_back(ms);
      ++frames_out;
    };

    std::vector<Window> windows;
    std::atomic<bool> done{false};
    std::thread sampler([&] {
      for (int k = 1; !done; ++k) {
        const auto end =
            start + std::chrono::duration_cast<FrameClock::duration>(Seconds(k * window_s));
        while (!done && FrameClock::now() < end)
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
        Window w;
        w.end_s = Seconds(FrameClock::now() - start).count();
        if (done && w.end_s < (k - 0.5) * window_s) break;  // the drain after the source ended
        w.rss_mb = resident_mb();
        const std::lock_guard lock(mutex);
        w.frames_out = frames_out;
        w.frames_in = frames_in;
        w.latency_ms = percentiles(std::move(latencies));
        latencies.clear();
        windows.push_back(w);
      }
    });
    std::exception_ptr error;
    try {
      pipeline.run(source, sink, [] { return false; });
      writer.finish();
    } catch (...) {
      error = std::current_exception();
    }
    done = true;
    sampler.join();
    std::filesystem::remove(video);
    if (error) std::rethrow_exception(error);

    // The memory baseline: the last window that ended within the warm-up.
    const RunStats& stats = pipeline.stats();
    double base = 0, peak = 0;
    nlohmann::json series = nlohmann::json::array();
    std::printf("  t(s)  frames in/out  rss(MB)  latency p50/p99/max (ms)\n");
    std::int64_t prev_in = 0, prev_out = 0;
    for (const Window& w : windows) {
      std::printf("%6.0f  %5lld/%-5lld  %8.1f  %6.1f/%6.1f/%6.1f\n", w.end_s,
                  static_cast<long long>(w.frames_in - prev_in),
                  static_cast<long long>(w.frames_out - prev_out), w.rss_mb, w.latency_ms.p50,
                  w.latency_ms.p99, w.latency_ms.max);
      series.push_back(
          {{"t", w.end_s},
           {"frames_in", w.frames_in - prev_in},
           {"frames_out", w.frames_out - prev_out},
           {"rss_mb", w.rss_mb},
           {"latency_ms",
            {{"p50", w.latency_ms.p50}, {"p99", w.latency_ms.p99}, {"max", w.latency_ms.max}}}});
      prev_in = w.frames_in;
      prev_out = w.frames_out;
      if (w.end_s <= warmup_s + 0.5)
        base = w.rss_mb;
      else
        peak = std::max(peak, w.rss_mb);
    }
    const double growth = base > 0 && peak > 0 ? 100.0 * (peak - base) / base : 0;
    std::printf("%s", stats.summary().c_str());
    std::printf("resident memory after %.0f s warm-up: %.1f MB, peak after it %.1f MB (%+.2f %%)\n",
                warmup_s, base, peak, growth);
    if (!json_out.empty()) {
      std::ofstream f(json_out);
      f << nlohmann::json{{"seconds", seconds},
                          {"fps", fps},
                          {"warmup_s", warmup_s},
                          {"rss_base_mb", base},
                          {"rss_peak_mb", peak},
                          {"rss_growth_pct", growth},
                          {"run", nlohmann::json::parse(stats.to_json())},
                          {"windows", series}}
               .dump(1)
        << "\n";
    }
    // Memory is judged only with a window on each side of the warm-up (a run with
    // --max-growth -1, such as the sanitizer one, only needs to end cleanly).
    if (max_growth >= 0 && (base <= 0 || peak <= 0)) {
      std::fprintf(stderr,
                   "soak: the run is too short for a window within and one after the warm-up\n");
      return 1;
    }
    if (max_growth >= 0 && growth > max_growth) {
      std::fprintf(stderr, "soak: resident memory grew %.2f %% after the warm-up (limit %.1f %%)\n",
                   growth, max_growth);
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 1;
  }
}
