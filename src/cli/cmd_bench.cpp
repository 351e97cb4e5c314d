// persona bench: the standard speed measurements (issues 3, 4, 6), plain ffmpeg measured
// beside them in the same run, since the host's speed drifts between runs.
//   persona bench [all]: model build times, the puppet stages on one core, end-to-end mesh
//                        runs on a 512x512 and a 1280x720 clip against an ffmpeg transcode;
//   persona bench stages: only the puppet stages on one core;
//   persona bench io:    `persona run --mode passthrough` against the same ffmpeg transcode,
//                        then the latency the flow graph itself adds to a frame.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/global_control.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "cli/build_pipeline.hpp"
#include "cli/command.hpp"
#include "cli/puppet_stages.hpp"
#include "cli/temp_dir.hpp"
#include "filters/passthrough.hpp"
#include "filters/pipeline.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_file.hpp"

namespace persona::cli {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;  // the table and the file keep the stage order
using Clock = std::chrono::steady_clock;

struct IoOptions {
  std::string clip;
  int runs = 5;
  ConfigOptions config;
};

struct AllOptions {
  fs::path puppet, driver_model, json_path;
  int runs = 3;
  bool quick = false;
  ConfigOptions config;
};

// The paper's seconds per frame on one core (issues 4, 5) and our targets.
constexpr double kPaperMeshMs = 200, kPaperRofMs = 130, kPaperTextureMs = 340;
constexpr double kTargetOnlineMs = 4, kTargetTextureRenderMs = 4;
// The stages issue 4's target covers (ROF is inside transfer), and issue 5's.
const std::vector<std::string> kOnlineStages = {"track", "pose", "driver_flow", "transfer"};
const std::vector<std::string> kTextureStages = {"texture", "relight", "render"};

fs::path samples_dir() {
  return data_dir().parent_path() / "samples";
}

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double seconds_of(const std::string& command) {
  const auto t0 = Clock::now();
  if (std::system(command.c_str()) != 0)
    throw std::runtime_error("benchmark command failed: " + command);
  return seconds_since(t0);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

double load_average() {
  double l = -1;
  return ::getloadavg(&l, 1) == 1 ? l : -1;
}

/// The plain transcode persona is held against: the same [encode] settings.
std::string ffmpeg_transcode(const Config& cfg, const std::string& clip, const std::string& out) {
  std::string c = "ffmpeg -nostdin -v error -y -i " + quoted(clip) + " -c:v libx264 -preset " +
                  cfg.string("encode.preset") + " -crf " +
                  std::to_string(cfg.integer("encode.crf", 0, 51));
  if (!cfg.string("encode.tune").empty()) c += " -tune " + cfg.string("encode.tune");
  return c + " -c:a copy " + quoted(out);
}

/// This executable with `args` and the bench's own --config/--set, quiet.
std::string persona_command(const ConfigOptions& config, const std::string& args) {
  std::string c = quoted(fs::read_symlink("/proc/self/exe").string()) + " " + args;
  for (const auto& f : config.files) c += " --config " + quoted(f);
  for (const auto& s : config.sets) c += " --set " + quoted(s);
  return c + " 2>/dev/null";
}

struct WallTimes {
  double ffmpeg, persona;  // medians, seconds
};

/// The two commands alternately, `runs` times each, after one warm-up transcode (page cache,
/// dynamic loader); `after_persona` sees each persona run's result before the next.
WallTimes alternate(const std::string& ffmpeg, const std::string& persona, int runs,
                    const std::function<void()>& after_persona = {}) {
  std::vector<double> f, p;
  seconds_of(ffmpeg);
  for (int i = 0; i < runs; ++i) {
    f.push_back(seconds_of(ffmpeg));
    p.push_back(seconds_of(persona));
    if (after_persona) after_persona();
  }
  return {median(f), median(p)};
}

// ---- persona bench io ---------------------------------------------------------------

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

void bench_io(const IoOptions& o) {
  const Config cfg = o.config.load();
  const std::string clip = o.clip.empty() ? (samples_dir() / "obama/clip01.mp4").string() : o.clip;
  if (!fs::exists(clip)) throw std::runtime_error(clip + ": no such clip (use --clip)");
  const TempDir dir("bench");
  const std::string out = (dir / "out.mp4").string();
  const WallTimes t = alternate(
      ffmpeg_transcode(cfg, clip, out),
      persona_command(o.config, "run --mode passthrough -i " + quoted(clip) + " -o " + quoted(out)),
      o.runs);
  std::printf("clip %s, %d runs each, medians (load average %.2f)\n", clip.c_str(), o.runs,
              load_average());
  std::printf("  ffmpeg transcode     %.3f s\n", t.ffmpeg);
  std::printf("  persona passthrough  %.3f s\n", t.persona);
  std::printf("  ratio                %.3f (target <= 1.15)\n", t.persona / t.ffmpeg);
  const int in_flight = static_cast<int>(cfg.integer("run.max_in_flight", 1, 64));
  const Percentiles g = graph_latency(in_flight);
  std::printf(
      "graph latency per frame (passthrough, %d in flight, no I/O): p50 %.4f ms, p99 %.4f ms\n",
      in_flight, g.p50, g.p99);
}

// ---- persona bench [all] ------------------------------------------------------------

json timing(const std::vector<double>& ms) {
  const Percentiles p = percentiles(ms);
  return {{"median_ms", p.p50}, {"p99_ms", p.p99}};
}

/// Wall times, and the median of the thread's CPU time: on a host other work loads, the
/// CPU time is what the stage itself costs on one core.
json timing(const std::vector<double>& ms, const std::vector<double>& cpu_ms) {
  json j = timing(ms);
  j["cpu_median_ms"] = percentiles(cpu_ms).p50;
  return j;
}

double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

/// (a) A sample model built as `persona build` builds it (all cores), timed per stage.
json bench_build(const std::string& name, const fs::path& input, const fs::path& out,
                 const Config& cfg) {
  std::fprintf(stderr, "persona bench: building the %s model from %s\n", name.c_str(),
               input.c_str());
  const auto t0 = Clock::now();
  const BuiltModel b = build_model({input}, cfg, out.string());
  io::write_model(b.model, out);
  const double s = seconds_since(t0);
  return {{"input", input.string()},           {"photos", b.photos},
          {"accepted", b.model.photos.size()}, {"seconds", s},
          {"photos_per_s", b.photos / s},      {"detect_seconds", b.detect_seconds},
          {"stage_seconds", b.stage_seconds}};
}

/// (b) The puppet stages run serially, in process, on one thread, over the frames of `clip`
/// (`label` names it in the report).
json bench_stages(const fs::path& puppet, const fs::path& driver_model, const std::string& clip,
                  const std::string& label, const Config& cfg) {
  const std::unique_ptr<PuppetModels> models = load_puppet_models(puppet, driver_model, clip, cfg);
  const tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  const int cv_threads = cv::getNumThreads();
  cv::setNumThreads(1);
  std::vector<std::unique_ptr<Stage>> stages = puppet_stages("composite", *models, cfg);
  io::VideoReader reader(clip);
  FrameFormat format{reader.info().width, reader.info().height, reader.info().fps};
  for (auto& s : stages) format = s->configure(format);
  std::vector<std::vector<double>> ms(stages.size()), cpu(stages.size());
  std::vector<double> online, textured, online_cpu, textured_cpu;
  const auto in = [](const std::vector<std::string>& names, const std::string& name) {
    return std::count(names.begin(), names.end(), name) > 0;
  };
  cv::Mat image;
  for (int i = 0; reader.read(image); ++i) {
    FrameRecord r;
    r.index = i;
    r.image = image;
    r.arrival = FrameClock::now();
    double sum = 0, texture = 0, sum_cpu = 0, texture_cpu = 0;
    for (size_t k = 0; k < stages.size(); ++k) {
      const auto t0 = Clock::now();
      const double c0 = thread_cpu_ms();
      stages[k]->process(r);
      cpu[k].push_back(thread_cpu_ms() - c0);
      ms[k].push_back(1e3 * seconds_since(t0));
      if (in(kOnlineStages, stages[k]->name())) sum += ms[k].back(), sum_cpu += cpu[k].back();
      if (in(kTextureStages, stages[k]->name()))
        texture += ms[k].back(), texture_cpu += cpu[k].back();
    }
    online.push_back(sum);
    textured.push_back(texture);
    online_cpu.push_back(sum_cpu);
    textured_cpu.push_back(texture_cpu);
  }
  cv::setNumThreads(cv_threads);
  json j = {{"clip", label}, {"frames", online.size()}, {"threads", 1}};
  for (size_t k = 0; k < stages.size(); ++k)
    j["per_stage"][stages[k]->name()] = timing(ms[k], cpu[k]);
  j["online"] = timing(online, online_cpu);
  j["online"]["stages"] = kOnlineStages;
  j["texture_render"] = timing(textured, textured_cpu);
  j["texture_render"]["stages"] = kTextureStages;
  return j;
}

/// (c, d) `persona run` (composite) end to end against the ffmpeg transcode of the clip.
json bench_run(const AllOptions& o, const Config& cfg, const std::string& clip,
               const std::string& label, const fs::path& puppet, const fs::path& driver_model,
               const TempDir& dir) {
  const io::VideoReader reader(clip);
  const io::VideoInfo& info = reader.info();
  const std::string out = (dir / "run.mp4").string(), stats = (dir / "run.json").string();
  std::vector<double> fps, p50, p95, p99;
  long frames = 0;
  const WallTimes t = alternate(
      ffmpeg_transcode(cfg, clip, out),
      persona_command(o.config, "run --mode composite -i " + quoted(clip) + " -o " + quoted(out) +
                                    " --puppet " + quoted(puppet) + " --driver-model " +
                                    quoted(driver_model) + " --stats " + quoted(stats)),
      o.runs, [&] {
        std::ifstream f(stats);
        const json s = json::parse(f);
        frames = s["frames_out"];
        fps.push_back(s["fps"]);
        p50.push_back(s["latency_ms"]["p50"]);
        p95.push_back(s["latency_ms"]["p95"]);
        p99.push_back(s["latency_ms"]["p99"]);
      });
  return {{"clip", label},
          {"width", info.width},
          {"height", info.height},
          {"frames", frames},
          {"runs", o.runs},
          {"fps", median(fps)},
          {"latency_ms", {{"p50", median(p50)}, {"p95", median(p95)}, {"p99", median(p99)}}},
          {"seconds", t.persona},
          {"ffmpeg_seconds", t.ffmpeg},
          {"ratio_to_ffmpeg", t.persona / t.ffmpeg}};
}

/// The first `frames` frames of `clip` (re-encoded: a cut must start on a decodable frame),
/// all of them when `frames` is 0, through the ffmpeg filter `vf` when not empty.
std::string cut(const std::string& clip, int frames, const fs::path& out,
                const std::string& vf = "") {
  seconds_of("ffmpeg -nostdin -v error -y -i " + quoted(clip) +
             (frames > 0 ? " -frames:v " + std::to_string(frames) : std::string()) +
             (vf.empty() ? std::string() : " -vf " + vf) +
             " -an -c:v libx264 -preset veryfast -crf 16 " + quoted(out.string()));
  return out.string();
}

void print_stages(const json& j) {
  const json& s = j["stages"];
  std::printf("  stages on one thread, %d frames of %s:\n", s["frames"].get<int>(),
              s["clip"].get<std::string>().c_str());
  for (const auto& [name, t] : s["per_stage"].items())
    std::printf("    %-12s median %7.2f ms  p99 %7.2f ms  (CPU %6.2f ms)\n", name.c_str(),
                t["median_ms"].get<double>(), t["p99_ms"].get<double>(),
                t["cpu_median_ms"].get<double>());
  const json& p = j["paper"];
  std::printf(
      "    track+pose+driver_flow+transfer  median %.2f ms  p99 %.2f ms  CPU %.2f ms  (target <= "
      "%.0f ms; paper %.0f ms, %.0f ms of it ROF)\n",
      s["online"]["median_ms"].get<double>(), s["online"]["p99_ms"].get<double>(),
      s["online"]["cpu_median_ms"].get<double>(), j["targets"]["online_ms"].get<double>(),
      p["mesh_ms"].get<double>(), p["rof_ms"].get<double>());
  std::printf(
      "    texture+render  median %.2f ms  p99 %.2f ms  CPU %.2f ms  (target <= %.0f ms; paper "
      "texture %.0f ms)\n",
      s["texture_render"]["median_ms"].get<double>(), s["texture_render"]["p99_ms"].get<double>(),
      s["texture_render"]["cpu_median_ms"].get<double>(),
      j["targets"]["texture_render_ms"].get<double>(), p["texture_ms"].get<double>());
}

void print_table(const json& j) {
  std::printf("persona bench (load average %.2f at start, %.2f at end)\n",
              j["load_average"]["start"].get<double>(), j["load_average"]["end"].get<double>());
  for (const auto& [name, b] : j["build"].items())
    std::printf("  build %-7s %6.1f s  %5.1f photos/s  (%d photos, detect %.1f s)\n", name.c_str(),
                b["seconds"].get<double>(), b["photos_per_s"].get<double>(), b["photos"].get<int>(),
                b["detect_seconds"].get<double>());
  print_stages(j);
  for (const auto& [name, r] : j["end_to_end"].items())
    std::printf(
        "  run --mode composite %dx%d, %lld frames: %.1f fps, latency p50 %.1f p95 %.1f p99 "
        "%.1f ms; %.2f s vs ffmpeg %.2f s = %.2fx\n",
        r["width"].get<int>(), r["height"].get<int>(), r["frames"].get<long long>(),
        r["fps"].get<double>(), r["latency_ms"]["p50"].get<double>(),
        r["latency_ms"]["p95"].get<double>(), r["latency_ms"]["p99"].get<double>(),
        r["seconds"].get<double>(), r["ffmpeg_seconds"].get<double>(),
        r["ratio_to_ffmpeg"].get<double>());
}

/// The figures every report starts with; the models not given are built and timed.
json bench_start(const AllOptions& o, const Config& cfg, const TempDir& dir, fs::path& puppet,
                 fs::path& driver_model) {
  json j;
  j["load_average"]["start"] = load_average();
  j["quick"] = o.quick;
  j["paper"] = {
      {"mesh_ms", kPaperMeshMs}, {"rof_ms", kPaperRofMs}, {"texture_ms", kPaperTextureMs}};
  j["targets"] = {{"online_ms", kTargetOnlineMs}, {"texture_render_ms", kTargetTextureRenderMs}};

  // The Obama collection is the puppet, the AOC clip the driver (and, for the HD run, the
  // other way round); a model not given is built from the samples, and timed.
  j["build"] = json::object();
  puppet = o.puppet, driver_model = o.driver_model;
  if (puppet.empty()) {
    puppet = dir / "obama.persona";
    j["build"]["obama"] = bench_build("obama", samples_dir() / "obama", puppet, cfg);
  }
  if (driver_model.empty()) {
    driver_model = dir / "aoc.persona";
    j["build"]["aoc"] = bench_build("aoc", samples_dir() / "aoc/aoc.mp4", driver_model, cfg);
  }
  return j;
}

void write_json(const AllOptions& o, const json& j) {
  if (o.json_path.empty()) return;
  std::ofstream f(o.json_path);
  f << j.dump(2) << "\n";
  if (!f) throw std::runtime_error(o.json_path.string() + ": cannot write the benchmark");
}

/// persona bench [all], or with `stages_only` persona bench stages (the puppet stages on one
/// thread, nothing end to end).
void bench_puppet(const AllOptions& o, bool stages_only) {
  const Config cfg = o.config.load();
  const int quick_frames = static_cast<int>(cfg.integer("bench.quick_frames", 2, 100000));
  const TempDir dir("bench");
  fs::path puppet, driver_model;
  json j = bench_start(o, cfg, dir, puppet, driver_model);
  const std::string sd_clip = (samples_dir() / "aoc/aoc.mp4").string();
  const std::string sd = o.quick ? cut(sd_clip, quick_frames, dir / "sd.mp4") : sd_clip;
  std::fprintf(stderr, "persona bench: the puppet stages on one thread\n");
  j["stages"] = bench_stages(puppet, driver_model, sd, sd_clip, cfg);
  if (stages_only) {
    j["load_average"]["end"] = load_average();
    std::printf("persona bench stages (load average %.2f at start, %.2f at end)\n",
                j["load_average"]["start"].get<double>(), j["load_average"]["end"].get<double>());
    print_stages(j);
    write_json(o, j);
    return;
  }
  const std::string hd_clip = (samples_dir() / "obama/clip01.mp4").string();
  const std::string hd = o.quick ? cut(hd_clip, quick_frames, dir / "hd.mp4") : hd_clip;
  // Issue 5's 640x480 target: the AOC clip widened to 640x640 and cut to 4:3 (her face stays
  // whole and undistorted).
  const std::string vga =
      cut(sd_clip, o.quick ? quick_frames : 0, dir / "vga.mp4", "scale=640:640,crop=640:480:0:60");
  std::fprintf(stderr, "persona bench: persona run --mode composite against ffmpeg\n");
  j["end_to_end"]["sd"] = bench_run(o, cfg, sd, sd_clip, puppet, driver_model, dir);
  j["end_to_end"]["vga"] =
      bench_run(o, cfg, vga, sd_clip + " at 640x480", puppet, driver_model, dir);
  j["end_to_end"]["hd"] = bench_run(o, cfg, hd, hd_clip, driver_model, puppet, dir);
  j["load_average"]["end"] = load_average();
  print_table(j);
  write_json(o, j);
}

void add_all_options(CLI::App& cmd, AllOptions& o) {
  cmd.add_option("--puppet", o.puppet, "Puppet model (default: built from samples/obama, timed)")
      ->check(CLI::ExistingFile);
  cmd.add_option("--driver-model", o.driver_model,
                 "Driver model of samples/aoc/aoc.mp4 (default: built from it, timed)")
      ->check(CLI::ExistingFile);
  cmd.add_option("--json", o.json_path, "Write every figure as JSON to this file");
  cmd.add_option("--runs", o.runs, "Runs of each end-to-end command (the median counts)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  cmd.add_flag("--quick", o.quick, "Only the first bench.quick_frames frames of each clip");
  add_config_options(cmd, o.config);
}

}  // namespace

void add_bench_command(CLI::App& app) {
  CLI::App* bench = app.add_subcommand("bench", "Standard speed measurements (all, or io)");
  bench->require_subcommand(0, 1);
  auto a = std::make_shared<AllOptions>();
  add_all_options(*bench, *a);
  CLI::App* all = bench->add_subcommand("all", "Build times, stages on one core, mesh runs");
  add_all_options(*all, *a);
  all->callback([a] { bench_puppet(*a, false); });
  CLI::App* stages = bench->add_subcommand("stages", "Only the puppet stages on one core");
  add_all_options(*stages, *a);
  stages->callback([a] { bench_puppet(*a, true); });
  bench->callback([a, bench] {
    if (bench->get_subcommands().empty()) bench_puppet(*a, false);
  });

  auto o = std::make_shared<IoOptions>();
  CLI::App* io = bench->add_subcommand("io", "Pass-through cost against a plain ffmpeg transcode");
  io->add_option("--clip", o->clip, "Clip to transcode (default: samples/obama/clip01.mp4)")
      ->check(CLI::ExistingFile);
  io->add_option("--runs", o->runs, "Runs of each command (the median counts)")
      ->check(CLI::Range(1, 100));
  add_config_options(*io, o->config);
  io->callback([o] { bench_io(*o); });
}

}  // namespace persona::cli
