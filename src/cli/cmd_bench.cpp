// persona bench io: what the frame pump costs. `persona run --mode passthrough` against a
// plain `ffmpeg` transcode with the same encoder settings on the same clip, alternating,
// several runs, medians; then the latency the flow graph itself adds to a frame.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "cli/command.hpp"
#include "filters/passthrough.hpp"
#include "filters/pipeline.hpp"

namespace persona::cli {
namespace {

namespace fs = std::filesystem;

struct BenchOptions {
  std::string clip;
  int runs = 5;
  ConfigOptions config;
};

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

double seconds_of(const std::string& command) {
  const auto t0 = std::chrono::steady_clock::now();
  if (std::system(command.c_str()) != 0)
    throw std::runtime_error("benchmark command failed: " + command);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// The graph alone: a source that hands out one prepared frame, a passthrough stage and a
// sink that does nothing, so arrival -> sink is the graph's own cost.
Percentiles graph_latency(int max_in_flight) {
  std::vector<std::unique_ptr<Stage>> stages;
  stages.push_back(std::make_unique<Passthrough>());
  Pipeline p(std::move(stages), {SourcePolicy::file, max_in_flight, "source", "sink"});
  p.configure({640, 480, 30});
  const cv::Mat image(480, 640, CV_8UC3, cv::Scalar::all(128));
  int n = 0;
  const RunStats& s = p.run(
      [&](FrameRecord& r) {
        if (n == 20000) return false;
        r.image = image;
        r.pts = n++;
        r.arrival = FrameClock::now();
        return true;
      },
      [](const FrameRecord&) {}, [] { return false; });
  return s.latency_ms;
}

void bench_io(const BenchOptions& o) {
  const Config cfg = o.config.load();
  const std::string clip =
      o.clip.empty() ? (data_dir().parent_path() / "samples/obama/clip01.mp4").string() : o.clip;
  if (!fs::exists(clip)) throw std::runtime_error(clip + ": no such clip (use --clip)");
  const fs::path dir = fs::temp_directory_path() / ("persona-bench-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string out = (dir / "out.mp4").string();
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::string ffmpeg = "ffmpeg -nostdin -v error -y -i " + quoted(clip) + " -c:v libx264 -preset " +
                       cfg.string("encode.preset") + " -crf " +
                       std::to_string(cfg.integer("encode.crf", 0, 51));
  if (!cfg.string("encode.tune").empty()) ffmpeg += " -tune " + cfg.string("encode.tune");
  ffmpeg += " -c:a copy " + quoted(out);
  std::string persona = quoted(self) + " run --mode passthrough -i " + quoted(clip) + " -o " +
                        quoted(out) + " 2>/dev/null";
  for (const auto& f : o.config.files) persona += " --config " + quoted(f);
  for (const auto& s : o.config.sets) persona += " --set " + quoted(s);

  std::vector<double> t_ffmpeg, t_persona;
  seconds_of(ffmpeg);  // warm the page cache and the dynamic loader
  for (int i = 0; i < o.runs; ++i) {
    t_ffmpeg.push_back(seconds_of(ffmpeg));
    t_persona.push_back(seconds_of(persona));
  }
  fs::remove_all(dir);
  const double mf = median(t_ffmpeg), mp = median(t_persona);
  std::printf("clip %s, %d runs each, medians\n", clip.c_str(), o.runs);
  std::printf("  ffmpeg transcode     %.3f s\n", mf);
  std::printf("  persona passthrough  %.3f s\n", mp);
  std::printf("  ratio                %.3f (target <= 1.15)\n", mp / mf);
  const int in_flight = static_cast<int>(cfg.integer("run.max_in_flight", 1, 64));
  const Percentiles g = graph_latency(in_flight);
  std::printf(
      "graph latency per frame (passthrough, %d in flight, no I/O): p50 %.4f ms, p99 %.4f ms\n",
      in_flight, g.p50, g.p99);
}

}  // namespace

void add_bench_command(CLI::App& app) {
  CLI::App* bench = app.add_subcommand("bench", "Standard speed measurements");
  bench->require_subcommand(1);
  auto o = std::make_shared<BenchOptions>();
  CLI::App* io = bench->add_subcommand("io", "Pass-through cost against a plain ffmpeg transcode");
  io->add_option("--clip", o->clip, "Clip to transcode (default: samples/obama/clip01.mp4)")
      ->check(CLI::ExistingFile);
  io->add_option("--runs", o->runs, "Runs of each command (the median counts)")
      ->check(CLI::Range(1, 100));
  add_config_options(*io, o->config);
  io->callback([o] { bench_io(*o); });
}

}  // namespace persona::cli
