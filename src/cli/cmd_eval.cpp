// persona eval --driver IN [--output OUT] --puppet P: objective figures for a run (issue 6).
// Makes the output with the run pipeline when none is given; reads the driver, the output
// (and the reference, for self-reenactment) in lockstep, observes every face the same way,
// and reports through src/eval.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli/command.hpp"
#include "cli/exit_status.hpp"
#include "cli/interrupt.hpp"
#include "cli/progress.hpp"
#include "cli/puppet_stages.hpp"
#include "cli/run_pipeline.hpp"
#include "cli/temp_dir.hpp"
#include "eval/baseline.hpp"
#include "eval/evaluation.hpp"
#include "eval/identity.hpp"
#include "eval/observe.hpp"
#include "eval/plot.hpp"
#include "eval/realism.hpp"
#include "eval/requirements.hpp"
#include "face/lip_mask.hpp"
#include "filters/render.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_file.hpp"

namespace persona::cli {
namespace {

using nlohmann::json;

struct EvalOptions {
  std::string driver, output, reference, stats, mode = "composite";
  std::filesystem::path puppet, driver_model, json_path, plots;
  std::vector<std::string> requirements;
  ConfigOptions config;
};

// Frames decoded and observed together: enough to keep both cores busy.
constexpr int kChunk = 8;

struct Setup {
  Config cfg;
  FaceTemplate face;
  CanonicalGrid grid;
  FaceShape shape;
  FrontalizationShape frontal;
  FrontalizeParams fparams;
  FaceDetector detector;
  double tps_lambda;

  explicit Setup(const Config& c)
      : cfg(c),
        face(load_face_template(data_dir() / "template")),
        grid(CanonicalGrid::from_config(c, face)),
        shape(template_shape(face, grid)),
        frontal(frontalization_shape(shape, template_landmarks(face, grid), grid)),
        fparams(FrontalizeParams::from_config(c)),
        detector(DetectorParams::from_config(c)),
        tps_lambda(c.real("tps.lambda", 0.0, 1e9)) {}
};

// The mouth on the grid: the outer-lip polygon of a face's 68 grid landmarks, grown by a
// fifth of the mouth's width (the lips and what is between and around them).
cv::Mat1b mouth_region(const std::vector<cv::Point2f>& grid68, cv::Size size) {
  return outer_lip_mask(grid68, size,
                        std::max(1, cvRound(0.2 * cv::norm(grid68[54] - grid68[48]))));
}

PersonaModel load_model(const std::filesystem::path& path, const CanonicalGrid& grid) {
  PersonaModel m = io::read_model(path);
  if (m.grid.size() != grid.size())
    throw std::runtime_error(path.string() + ": model grid " + std::to_string(m.grid.width) + "x" +
                             std::to_string(m.grid.height) + " differs from this configuration's " +
                             std::to_string(grid.width) + "x" + std::to_string(grid.height) +
                             " (canonical.width, canonical.height)");
  return m;
}

eval::FaceFrame face_frame(const std::optional<eval::FaceObservation>& o) {
  eval::FaceFrame f;
  if (!o) return f;
  f.found = true;
  f.grid_landmarks = o->frontal.fiducials;
  f.pose = o->frontal.pose;
  return f;
}

/// Feeds one video's frame to its stability stream; the flicker belongs to the frame before.
void push_stability(eval::StabilityStream& s, const cv::Mat3b& frame,
                    const std::optional<eval::FaceObservation>& o,
                    std::vector<eval::FrameRecord>& records,
                    eval::FaceFrame eval::FrameRecord::*side) {
  cv::Mat1b gray;
  cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  const auto step = o ? s.push(gray, eval::face_region(frame.size(), o->landmarks), o->texture,
                               o->frontal.visible)
                      : s.push(gray, {}, {}, {});
  (records.back().*side).motion = step.motion;
  (records.back().*side).contrast = step.contrast;
  if (records.size() >= 2) {
    (records[records.size() - 2].*side).flicker = step.previous_flicker;
    (records[records.size() - 2].*side).detail = step.previous_detail;
  }
}

void read_stats(const std::string& path, eval::RunCounts& counts, json& stats) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open the run statistics");
  try {
    stats = json::parse(f);
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": not a statistics JSON file (" + e.what() + ")");
  }
  if (stats.contains("frames_dropped")) counts.stats_dropped = stats["frames_dropped"].get<long>();
  if (stats.contains("frames_fallback"))
    counts.stats_fallback = stats["frames_fallback"].get<long>();
}

// ---- plots -------------------------------------------------------------------------

std::vector<double> per_frame(const json& report, const char* key, int component = -1) {
  std::vector<double> v;
  for (const auto& p : report["per_frame"]) {
    if (!p.contains(key) || p[key].is_null() || p[key].is_string())
      v.push_back(NAN);
    else
      v.push_back(component < 0 ? p[key].get<double>() : p[key][component].get<double>());
  }
  return v;
}

void write_png(const std::filesystem::path& path, const cv::Mat& img) {
  if (!cv::imwrite(path.string(), img)) throw std::runtime_error(path.string() + ": cannot write");
}

cv::Mat3b tile(const cv::Mat3b& frame, int height, const std::string& label) {
  cv::Mat3b t;
  cv::resize(frame, t, {std::max(1, frame.cols * height / frame.rows), height}, 0, 0,
             cv::INTER_AREA);
  cv::Mat3b out(height + 20, t.cols, cv::Vec3b(255, 255, 255));
  t.copyTo(out(cv::Rect(0, 20, t.cols, t.rows)));
  cv::putText(out, label, {3, 14}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  return out;
}

cv::Mat3b row_of(const std::vector<cv::Mat3b>& tiles, int gap) {
  int w = 0, h = 0;
  for (const auto& t : tiles) w += t.cols + gap, h = std::max(h, t.rows);
  cv::Mat3b out(h, std::max(1, w - gap), cv::Vec3b(255, 255, 255));
  int x = 0;
  for (const auto& t : tiles) t.copyTo(out(cv::Rect(x, 0, t.cols, t.rows))), x += t.cols + gap;
  return out;
}

/// Best, median and worst frames of each per-frame figure: driver | output, one row each.
void contact_sheet(const EvalOptions& o, const json& report, int tile_height,
                   const std::filesystem::path& path) {
  struct Metric {
    std::string name;
    std::vector<double> values;
    bool lower_is_better;
  };
  std::vector<double> mouth_err;
  const auto md = per_frame(report, "mouth_driver"), mo = per_frame(report, "mouth_output");
  for (size_t i = 0; i < md.size(); ++i) mouth_err.push_back(std::abs(md[i] - mo[i]));
  std::vector<Metric> metrics = {{"mouth opening error", mouth_err, true},
                                 {"expression residual", per_frame(report, "residual"), true},
                                 {"pose error (deg)", per_frame(report, "pose_deg"), true},
                                 {"identity margin", per_frame(report, "identity_margin"), false},
                                 {"self-reenactment SSIM", per_frame(report, "ssim"), false},
                                 {"seam (output / driver)", per_frame(report, "seam"), true},
                                 {"colour step (dE00)", per_frame(report, "colour_de"), true},
                                 {"highlight share", per_frame(report, "highlight"), true}};
  std::map<int, std::pair<cv::Mat3b, cv::Mat3b>> frames;
  std::vector<std::vector<int>> picks;
  for (const auto& m : metrics) {
    picks.push_back(eval::best_median_worst(m.values, m.lower_is_better));
    for (int i : picks.back()) frames[i];
  }
  if (frames.empty()) return;
  // A second, decode-only pass fetches the chosen frames, so the first kept none.
  for (auto [url, second] : {std::pair{o.driver, false}, std::pair{o.output, true}}) {
    io::VideoReader r(url);
    cv::Mat f;
    for (int i = 0; r.read(f) && i <= frames.rbegin()->first; ++i)
      if (auto it = frames.find(i); it != frames.end())
        (second ? it->second.second : it->second.first) = f.clone();
  }
  std::vector<cv::Mat3b> rows;
  const char* rank[] = {"best", "median", "worst"};
  for (size_t k = 0; k < metrics.size(); ++k) {
    if (picks[k].empty()) continue;
    std::vector<cv::Mat3b> tiles;
    cv::Mat3b name(tile_height + 20, 170, cv::Vec3b(255, 255, 255));
    cv::putText(name, metrics[k].name, {4, tile_height / 2 + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
                {0, 0, 0}, 1, cv::LINE_AA);
    tiles.push_back(name);
    for (int j = 0; j < 3; ++j) {
      const int i = picks[k][j];
      const auto& [d, out] = frames[i];
      if (d.empty() || out.empty()) continue;
      const std::string fig = eval::format_figure(metrics[k].values[i]);
      tiles.push_back(
          row_of({tile(d, tile_height, std::string(rank[j]) + " #" + std::to_string(i) + " driver"),
                  tile(out, tile_height, "output " + fig)},
                 2));
    }
    rows.push_back(row_of(tiles, 14));
  }
  int w = 0, h = 0;
  for (const auto& r : rows) w = std::max(w, r.cols), h += r.rows + 8;
  cv::Mat3b sheet(std::max(1, h), std::max(1, w), cv::Vec3b(255, 255, 255));
  int y = 0;
  for (const auto& r : rows) r.copyTo(sheet(cv::Rect(0, y, r.cols, r.rows))), y += r.rows + 8;
  write_png(path, sheet);
}

void write_plots(const EvalOptions& o, const json& report, const json& stats, int tile_height) {
  std::filesystem::create_directories(o.plots);
  namespace pal = eval::palette;
  const auto t = per_frame(report, "pts");
  eval::LineChart mouth;
  mouth.title = "Mouth (inner lips) and eye opening: driver vs output";
  mouth.x_label = "time (s)";
  mouth.y_label = "opening / inter-ocular distance";
  mouth.series = {{"mouth, driver", t, per_frame(report, "mouth_driver"), pal::kBlue, false},
                  {"mouth, output", t, per_frame(report, "mouth_output"), pal::kOrange, true},
                  {"eyes, driver", t, per_frame(report, "eye_driver"), pal::kGreen, false},
                  {"eyes, output", t, per_frame(report, "eye_output"), pal::kRed, true}};
  write_png(o.plots / "expression.png", eval::draw_line_chart(mouth));

  eval::LineChart pose;
  pose.title = "Head pose: driver (solid) vs output (dashed)";
  pose.x_label = "time (s)";
  pose.y_label = "degrees";
  const char* names[] = {"yaw", "pitch", "roll"};
  const cv::Scalar colours[] = {pal::kBlue, pal::kOrange, pal::kGreen};
  for (int a = 0; a < 3; ++a) {
    pose.series.push_back({std::string(names[a]) + ", driver", t,
                           per_frame(report, "driver_angles", a), colours[a], false});
    pose.series.push_back({std::string(names[a]) + ", output", t,
                           per_frame(report, "output_angles", a), colours[a], true});
  }
  write_png(o.plots / "pose.png", eval::draw_line_chart(pose));

  if (stats.is_object() && stats.contains("stages")) {
    eval::BarChart lat;
    lat.title = "Per-stage time and end-to-end latency of the run (--stats)";
    lat.y_label = "ms";
    lat.bar_labels = {"p50", "p99"};
    lat.bar_colours = {pal::kBlue, pal::kOrange};
    for (const auto& [name, s] : stats["stages"].items()) {
      lat.categories.push_back(name);
      lat.values.push_back({s.value("p50", NAN), s.value("p99", NAN)});
    }
    if (stats.contains("latency_ms")) {
      lat.categories.push_back("end to end");
      lat.values.push_back(
          {stats["latency_ms"].value("p50", NAN), stats["latency_ms"].value("p99", NAN)});
    }
    write_png(o.plots / "latency.png", eval::draw_bar_chart(lat));
  }
  contact_sheet(o, report, tile_height, o.plots / "contact_sheet.png");
}

// ---- the command -------------------------------------------------------------------

/// Runs the driver through `persona run`'s pipeline into `dir`: the output and its stats.
void make_output(EvalOptions& o, const TempDir& dir) {
  RunOptions run;
  run.input = o.driver;
  run.output = (dir / "output.mp4").string();
  run.stats = (dir / "run.json").string();
  run.mode = o.mode;
  run.puppet = o.puppet.string();
  run.driver_model = o.driver_model.string();
  run.config = o.config;
  run_pipeline(run);
  if (install_interrupt_handler()) throw Interrupted();  // a stopped run is not measured
  o.output = run.output;
  o.stats = run.stats;
}

void evaluate(EvalOptions o) {
  std::vector<eval::Requirement> reqs;
  for (const auto& r : o.requirements) reqs.push_back(eval::parse_requirement(r));
  const Config cfg = o.config.load();
  const eval::EvalParams params = eval::EvalParams::from_config(cfg);
  // An empty report has every key: a misspelt requirement fails now, not after the work.
  eval::failed_requirements(eval::make_report({}, {}, params), reqs);
  const eval::IdentityParams id_params = eval::IdentityParams::from_config(cfg);
  const double detail_sigma = cfg.real("eval.detail_sigma", 0.3, 20);
  const int driver_class_frames =
      static_cast<int>(cfg.integer("eval.driver_class_frames", 2, 10000));
  const int tile_height = static_cast<int>(cfg.integer("eval.sheet_tile_height", 48, 1080));
  const eval::RealismParams realism = eval::RealismParams::from_config(cfg);
  std::optional<TempDir> made;
  if (o.output.empty()) make_output(o, made.emplace("eval"));
  // The cheap checks first: a missing video or bad statistics fail before the models load.
  eval::RunCounts counts;
  json stats;
  if (!o.stats.empty()) read_stats(o.stats, counts, stats);
  counts.reference = !o.reference.empty();
  io::VideoReader driver(o.driver), output(o.output);
  std::unique_ptr<io::VideoReader> reference;
  if (counts.reference) reference = std::make_unique<io::VideoReader>(o.reference);

  Setup S(cfg);
  const auto& stop = install_interrupt_handler();
  const PersonaModel puppet = load_model(o.puppet, S.grid);
  std::optional<PersonaModel> driver_model;
  if (!o.driver_model.empty()) driver_model = load_model(o.driver_model, S.grid);
  const long expected = std::max<long>(1, driver.info().frame_count);
  const long class_stride = std::max<long>(1, expected / driver_class_frames);

  const cv::Mat1b& mask = S.shape.mask;
  // With the driver's model given, each face is observed against its own person's shape:
  // with one shape for everyone a difference of proportions reads as pose (the AOC clip
  // driving the Obama model reads as 6.5 degrees of pitch against the template, 1 degree
  // against the models). The output and the reference show the puppet. Without it, the
  // template is everyone's yardstick: the same for both videos, so identical footage
  // measures identical.
  const auto own_shape = [&](const PersonaModel& m) {
    return frontalization_shape(FaceShape{m.mean_depth, m.mask}, m.mean_fiducials, S.grid);
  };
  const FrontalizationShape puppet_shape = driver_model ? own_shape(puppet) : S.frontal;
  const FrontalizationShape driver_shape = driver_model ? own_shape(*driver_model) : S.frontal;
  const std::array<const FrontalizationShape*, 3> shapes = {&driver_shape, &puppet_shape,
                                                            &puppet_shape};

  // Blotches: the output's face against the puppet's own photos.
  std::vector<cv::Mat3b> photo_textures;
  std::vector<cv::Mat1b> photo_visible;
  for (const auto& p : puppet.photos)
    photo_textures.push_back(p.texture), photo_visible.push_back(p.visible);
  const eval::HighlightReference highlights(photo_textures, photo_visible, mask, realism);
  counts.photos_highlight = highlights.photos_share();
  // Baseline 1 is composited by the run's own render stage (its colour match and blend) at the
  // reference's pose, and observed like the output: the margin is the texture's alone.
  // Its mesh is the shape the reference is observed against, so that the observation takes
  // each grid pixel back to itself.
  PersonaModel baseline_shape;
  baseline_shape.grid = S.grid;
  baseline_shape.mean_depth = puppet_shape.shape.depth;
  baseline_shape.mask = puppet_shape.shape.mask;
  baseline_shape.mean_fiducials = puppet_shape.landmarks;
  std::optional<RenderStage> baseline_render;
  bool baseline_new_track = true;
  if (counts.reference) {
    baseline_render.emplace(baseline_shape, baseline_shape,
                            RenderParams::from_config(cfg, "composite"));
    baseline_render->configure(
        {reference->info().width, reference->info().height, reference->info().fps});
  }

  tbb::enumerable_thread_specific<FaceDetector> detectors([&] { return S.detector.clone(); });
  std::vector<eval::FrameRecord> records;
  std::vector<cv::Mat1b> output_identity, driver_class;
  eval::StabilityStream driver_stab(mask, detail_sigma), output_stab(mask, detail_sigma);
  ProgressBar progress;
  bool driver_left = true, output_left = true, reference_left = counts.reference;
  while (driver_left && output_left) {
    if (stop) throw Interrupted();
    // Decode a chunk of lockstep frames (sequential: the readers are not shared).
    std::vector<std::array<cv::Mat3b, 3>> chunk;
    std::vector<double> pts;
    while (static_cast<int>(chunk.size()) < kChunk) {
      cv::Mat d, out, ref;
      double t = 0;
      driver_left = driver.read(d, &t);
      output_left = output.read(out);
      counts.driver_frames += driver_left, counts.output_frames += output_left;
      if (!driver_left || !output_left) break;
      if (reference_left && (reference_left = reference->read(ref))) counts.reference_frames++;
      chunk.push_back({d, out, ref});
      pts.push_back(t);
    }
    // Observe every face of the chunk in parallel.
    std::vector<std::array<std::optional<eval::FaceObservation>, 3>> obs(chunk.size());
    tbb::parallel_for(0, static_cast<int>(chunk.size() * 3), [&](int k) {
      const cv::Mat3b& img = chunk[k / 3][k % 3];
      if (!img.empty())
        obs[k / 3][k % 3] =
            eval::observe_frame(detectors.local(), img, *shapes[k % 3], S.grid, S.fparams);
    });
    for (size_t c = 0; c < chunk.size(); ++c) {
      const auto& [d, out, ref] = chunk[c];
      const auto& [od, oo, orf] = obs[c];
      eval::FrameRecord rec;
      rec.pts = pts[c];
      rec.driver = face_frame(od);
      rec.output = face_frame(oo);
      records.push_back(rec);
      push_stability(driver_stab, d, od, records, &eval::FrameRecord::driver);
      push_stability(output_stab, out, oo, records, &eval::FrameRecord::output);
      output_identity.push_back(
          oo ? eval::identity_image(oo->texture, oo->frontal.visible, mask, id_params)
             : cv::Mat1b());
      if (!driver_model && od && (records.size() - 1) % class_stride == 0)
        driver_class.push_back(
            eval::identity_image(od->texture, od->frontal.visible, mask, id_params));
      if (od && out.size() == d.size()) {
        const cv::Mat1b face = eval::face_region(d.size(), od->landmarks);
        const cv::Mat1b region = eval::replaced_region(d, out, face, realism);
        if (!region.empty()) {
          records.back().seam = eval::seam_energy(d, out, region, realism);
          records.back().colour_de = eval::border_colour_difference(d, out, region, face, realism);
        }
      }
      if (oo) records.back().highlight = highlights.share(oo->texture, oo->frontal.visible);
      baseline_new_track = baseline_new_track || !orf;
      if (orf && out.size() == ref.size()) {
        // The output seen through the reference's frontalization: the same face region.
        const cv::Mat1b where = mask & orf->frontal.visible;
        const cv::Mat3b seen = eval::warp_to_grid(out, orf->frontal.map);
        records.back().self = eval::fidelity(seen, orf->texture, where);
        records.back().mouth = eval::fidelity(
            seen, orf->texture, where & mouth_region(orf->frontal.fiducials, mask.size()));
        FrameRecord base;
        base.image = ref.clone();
        base.new_track = std::exchange(baseline_new_track, false);
        base.pose = orf->frontal.pose;
        base.camera = orf->frontal.camera;
        eval::baseline_texture(puppet.average_dense, puppet.mean_fiducials, orf->frontal.fiducials,
                               S.tps_lambda)
            .convertTo(base.texture, CV_32F);
        baseline_render->process(base);
        records.back().baseline =
            eval::fidelity(eval::warp_to_grid(base.image, orf->frontal.map), orf->texture, where);
      }
    }
    progress.update("eval", static_cast<int>(records.size()), static_cast<int>(expected));
  }
  // The longer video's remaining frames are counted, not compared.
  for (cv::Mat f; driver_left && driver.read(f);) counts.driver_frames++;
  for (cv::Mat f; output_left && output.read(f);) counts.output_frames++;
  for (cv::Mat f; reference_left && reference->read(f);) counts.reference_frames++;
  progress.finish();
  if (counts.reference && counts.output_frames > 0 &&
      std::none_of(records.begin(), records.end(),
                   [](const auto& r) { return !std::isnan(r.self.mse); }))
    std::fprintf(stderr, "eval: no frame of %s had a face of the output's size to compare with\n",
                 o.reference.c_str());

  // Identity: the puppet's aligned photos against the driver's (model photos or frames).
  std::vector<cv::Mat1b> puppet_class;
  for (const auto& p : puppet.photos)
    puppet_class.push_back(eval::identity_image(p.texture, p.visible, mask, id_params));
  if (driver_model)
    for (const auto& p : driver_model->photos)
      driver_class.push_back(eval::identity_image(p.texture, p.visible, mask, id_params));
  if (!puppet_class.empty() && !driver_class.empty()) {
    const eval::IdentityRecogniser recogniser(puppet_class, driver_class, id_params);
    counts.identity = true;
    for (size_t i = 0; i < records.size(); ++i)
      if (!output_identity[i].empty()) {
        const eval::IdentityScore s = recogniser.score(output_identity[i]);
        records[i].identity_puppet = s.puppet, records[i].identity_driver = s.driver;
      }
  }

  const json report = eval::make_report(records, counts, params);
  std::printf("%s", eval::report_table(report).c_str());
  if (!o.json_path.empty()) {
    std::ofstream f(o.json_path);
    f << report.dump(2) << "\n";
    if (!f) throw std::runtime_error(o.json_path.string() + ": cannot write the report");
  }
  if (!o.plots.empty()) write_plots(o, report, stats, tile_height);

  const auto failed = eval::failed_requirements(report, reqs);
  if (!failed.empty()) {
    std::string msg;
    for (const auto& f : failed) msg += (msg.empty() ? "" : "\n") + ("requirement " + f);
    throw ExitStatus(3, msg);
  }
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto o = std::make_shared<EvalOptions>();
  CLI::App* cmd = app.add_subcommand(
      "eval", "Measure a run: expression, pose, identity, stability, self-reenactment, coverage");
  cmd->add_option("--driver", o->driver, "The driver video the run was made from")->required();
  CLI::Option* output = cmd->add_option(
      "--output", o->output,
      "The run's output video (default: made from the driver by persona run --mode MODE)");
  cmd->add_option("--puppet", o->puppet, "The puppet model (persona build)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--driver-model", o->driver_model,
                  "The driver's model: its photos are the driver's class for identity, and the "
                  "made run's driver model (default: frames of the driver video)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--reference", o->reference,
                  "Real footage of the puppet doing what the driver does (self-reenactment): "
                  "PSNR/SSIM of the output and of baseline 1 against it, frame by frame");
  cmd->add_option("--mode", o->mode, "Without --output: the mode of the run that makes it")
      ->capture_default_str()
      ->check(CLI::IsMember(run_modes()))
      ->excludes(output);
  cmd->add_option("--stats", o->stats, "The run's --stats JSON: coverage counts and latency plot")
      ->check(CLI::ExistingFile)
      ->needs(output);
  cmd->add_option("--json", o->json_path, "Write every figure as JSON to this file");
  cmd->add_option("--plots", o->plots, "Write PNG plots to this folder");
  cmd->add_option("--require", o->requirements,
                  "KEY>=VALUE or KEY<=VALUE on a report figure (repeatable): exit 3 when one "
                  "fails");
  add_config_options(*cmd, o->config);
  cmd->callback([o] { evaluate(*o); });
}

}  // namespace persona::cli
