// Google Benchmark of the hand-written per-frame kernels at the paper's grid (194 x 244) on
// synthetic faces (the face search on the driver sample's first frame):
// `build/tests/perf/perf_kernels` (one thread; --benchmark_filter=...).
// `persona bench stages` times the stages on real footage; these isolate the kernels.
#include <chrono>
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "../core/synthetic_face.hpp"
#include "config/config.hpp"
#include "face/face_detector.hpp"
#include "face/landmarks.hpp"
#include "flow/driver_flow.hpp"
#include "flow/variational_refinement.hpp"
#include "geometry/pose.hpp"
#include "io/media/video_reader.hpp"
#include "math/rof.hpp"
#include "math/tps.hpp"
#include "render/colour_match.hpp"
#include "render/multiband_blend.hpp"
#include "texture/mouth_interior.hpp"
#include "texture/relight.hpp"
#include "transfer/deformation_transfer.hpp"

using namespace persona;

namespace {

const test::TemplateFixture& fixture() {
  static const test::TemplateFixture T;
  return T;
}

// A driver's translation field: the mouth region moving by `amplitude` cm.
cv::Mat3f mouth_motion(const test::TemplateFixture& T, const cv::Mat3f& normals, float amplitude) {
  const cv::Point2f mouth = T.frontal.landmarks[62];
  cv::Mat3f delta(T.grid.size(), cv::Vec3f(0, 0, 0));
  for (int v = 0; v < delta.rows; ++v)
    for (int u = 0; u < delta.cols; ++u) {
      const float r2 = (u - mouth.x) * (u - mouth.x) + (v - mouth.y) * (v - mouth.y);
      delta(v, u) = amplitude * std::exp(-r2 / (2 * 25.f * 25.f)) *
                    (cv::Vec3f(0.1f, -1.f, 0) + 0.2f * normals(v, u));
    }
  return delta;
}

// ROF-Huber-TV (paper section 4) warm-started frame after frame, as the transfer runs it:
// a noisy piecewise-constant magnitude field whose step moves by a pixel a frame.
void BM_RofHuber(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  const RofParams params = TransferParams::from_config(T.config, T.grid).rof;
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.f, 0.3f);
  std::vector<cv::Mat1f> frames;
  for (int f = 0; f < 8; ++f) {
    cv::Mat1f g(T.grid.size());
    for (int v = 0; v < g.rows; ++v)
      for (int u = 0; u < g.cols; ++u) g(v, u) = (v > 120 + f ? 3.f : 1.f) + noise(rng);
    frames.push_back(g);
  }
  RofState s;
  int iterations = 0, solves = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(rof_huber(frames[solves % frames.size()], T.shape.mask, params, s));
    iterations += s.iterations, ++solves;
  }
  state.counters["iterations"] = double(iterations) / solves;
}
BENCHMARK(BM_RofHuber)->Unit(benchmark::kMillisecond);

// The transfer's per-pixel magnitudes and its ROF (a puppet 1.3x deeper than the driver),
// the mouth opening and closing: arg 1 with the AVX2 loop where the CPU has it, 0 without.
void BM_DeformationTransfer(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  const GridSurface driver = grid_surface(T.shape.depth, T.shape.mask, T.grid);
  const GridSurface puppet = grid_surface(T.shape.depth * 1.3f, T.shape.mask, T.grid);
  DeformationTransfer transfer(driver, puppet, GridCorrespondence::identity(T.grid.size()),
                               TransferParams::from_config(T.config, T.grid));
  transfer.use_simd(state.range(0) != 0);
  std::vector<cv::Mat3f> frames;
  for (int f = 0; f < 10; ++f) frames.push_back(mouth_motion(T, driver.normals, 0.1f * f));
  int n = 0;
  for (auto _ : state) benchmark::DoNotOptimize(transfer.process(frames[n++ % frames.size()]));
}
BENCHMARK(BM_DeformationTransfer)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The frontal warp of a head turned 20 degrees in a 640 x 480 frame.
void BM_FrontalMap(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  const Camera cam = Camera::for_image({640, 480}, 1.0);
  const Pose pose = pose_from_angles({20, 5, 3}, {0, 0, 60});
  const FrontalizeParams params = FrontalizeParams::from_config(T.config);
  cv::Mat2f map;
  cv::Mat1b visible;
  for (auto _ : state) {
    frontal_map(pose, cam, {640, 480}, T.frontal, T.grid, params, map, visible);
    benchmark::DoNotOptimize(visible.data);
  }
}
BENCHMARK(BM_FrontalMap)->Unit(benchmark::kMillisecond);

// The template's 49 fiducials, and each moved by up to 3 px.
void moved_fiducials(const test::TemplateFixture& T, std::vector<cv::Point2f>& from,
                     std::vector<cv::Point2f>& to) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> jitter(-3.f, 3.f);
  for (int i : kFiducialIndices) {
    from.push_back(T.frontal.landmarks[i]);
    to.push_back(T.frontal.landmarks[i] + cv::Point2f(jitter(rng), jitter(rng)));
  }
}

// The TPS of the 49 fiducials over the grid (eq. 1), exact every `step` px.
void BM_TpsMap(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  std::vector<cv::Point2f> from, to;
  moved_fiducials(T, from, to);
  const ThinPlateSpline tps(from, to, T.config.real("tps.lambda", 0, 1e9));
  for (auto _ : state)
    benchmark::DoNotOptimize(tps.map(T.grid.size(), static_cast<int>(state.range(0))));
}
BENCHMARK(BM_TpsMap)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

// The driver flow's TPS a frame: fitted from the mean fiducials to this frame's and mapped
// every 4 px. Arg 0: solved and evaluated whole; 1: from the factorised system and the basis
// tabulated at the nodes (the same map).
void BM_TpsFrame(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  std::vector<cv::Point2f> from, to;
  moved_fiducials(T, from, to);
  const double lambda = T.config.real("tps.lambda", 0, 1e9);
  const TpsSystem system(from, lambda);
  const TpsNodes nodes(system, T.grid.size(), 4);
  for (auto _ : state) {
    if (state.range(0))
      benchmark::DoNotOptimize(ThinPlateSpline(system, to).map(nodes));
    else
      benchmark::DoNotOptimize(ThinPlateSpline(from, to, lambda).map(T.grid.size(), 4));
  }
}
BENCHMARK(BM_TpsFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Relighting onto a rank-4 appearance subspace (paper section 4) over the grid.
void BM_Relight(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  PersonaModel m;
  m.grid = T.grid;
  m.mask = T.shape.mask;
  m.appearance_basis.create(4, T.grid.width * T.grid.height);
  cv::randu(m.appearance_basis, -1, 1);
  cv::Mat1f frontal(T.grid.size());
  cv::randu(frontal, 0, 255);
  const cv::Mat1b visible(T.grid.size(), 255);
  for (auto _ : state) benchmark::DoNotOptimize(relight(frontal, visible, m));
}
BENCHMARK(BM_Relight)->Unit(benchmark::kMillisecond);

// The neutral mode's mouth interior for an open mouth: Arg photos blended, out of a
// collection of 60 whose inner lips part by 0-12 grid px.
void BM_MouthInterior(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  PersonaModel m;
  m.grid = T.grid;
  m.mean_fiducials = T.frontal.landmarks;
  cv::Mat3b frontal(T.grid.size());
  cv::randu(frontal, 0, 255);
  const auto opened = [&](float gap) {
    std::vector<cv::Point2f> f = T.frontal.landmarks;
    for (int i : {61, 62, 63}) f[i].y -= gap / 2;
    for (int i : {65, 66, 67}) f[i].y += gap / 2;
    return f;
  };
  for (int i = 0; i < 60; ++i) {
    AlignedPhoto p;
    p.frontal = frontal;
    p.frontal_visible = cv::Mat1b(T.grid.size(), 255);
    p.fiducials = opened(0.2f * i);
    m.photos.push_back(p);
  }
  MouthInteriorParams params;
  params.photos = static_cast<int>(state.range(0));
  MouthInterior interior(m, params);
  const std::vector<cv::Point2f> target = opened(8);
  const std::vector<cv::Point2f> lips(target.begin() + 48, target.end());
  for (auto _ : state) benchmark::DoNotOptimize(interior.synthesize(lips));
}
BENCHMARK(BM_MouthInterior)->Arg(1)->Arg(8)->Unit(benchmark::kMillisecond);

// The pose stage's PnP a frame: the 49 fiducials (1 px of noise) from the last frame's pose.
// Arg 1: refine_pose(); 0: cv::solvePnP(SOLVEPNP_ITERATIVE), the same minimum.
void BM_RefinePose(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  std::vector<cv::Point3f> model;
  for (int i : kFiducialIndices) model.push_back(T.frontal.landmarks3d[i]);
  const Camera cam = Camera::for_image({1280, 720}, 1.2);
  const Pose truth = pose_from_angles({15, -5, 3}, {2, -1, 55});
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 1.f);
  std::vector<cv::Point2f> image;
  for (const cv::Point3f& X : model) {
    const cv::Point2d p = truth.project(X, cam);
    image.emplace_back(float(p.x) + noise(rng), float(p.y) + noise(rng));
  }
  const Pose start = pose_from_angles({16, -4, 3.5}, truth.t + cv::Vec3d(0.2, 0.1, 0.5));
  cv::Mat r0, t0 = cv::Mat(start.t).clone(), rvec, tvec;
  cv::Rodrigues(cv::Mat(start.R), r0);
  for (auto _ : state) {
    if (state.range(0)) {
      benchmark::DoNotOptimize(refine_pose(model, image, cam, start));
    } else {
      r0.copyTo(rvec), t0.copyTo(tvec);
      cv::solvePnP(model, image, cam.matrix(), cv::noArray(), rvec, tvec, true,
                   cv::SOLVEPNP_ITERATIVE);
      benchmark::DoNotOptimize(rvec.data);
    }
  }
}
BENCHMARK(BM_RefinePose)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The driver flow's variational refinement at its half-size grid (97 x 122, the config's
// weights and iterations): arg 1 ours, 0 OpenCV's VariationalRefinement (the same flow).
void BM_VariationalRefinement(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  cv::Mat1b texture, from, to;
  cv::cvtColor(test::grid_texture(T.grid.size()), texture, cv::COLOR_BGR2GRAY);
  cv::resize(texture, from, {97, 122}, 0, 0, cv::INTER_AREA);
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0.01, 0.6, -0.01, 1, 0.4);
  cv::warpAffine(from, to, shift, from.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const DriverFlowParams p = DriverFlowParams::from_config(T.config);
  VariationalRefinement ours(
      {float(p.alpha), float(p.delta), float(p.gamma), p.fixed_point_iterations, p.sor_iterations});
  const cv::Ptr<cv::VariationalRefinement> opencv = cv::VariationalRefinement::create();
  opencv->setAlpha(float(p.alpha));
  opencv->setDelta(float(p.delta));
  opencv->setGamma(float(p.gamma));
  opencv->setFixedPointIterations(p.fixed_point_iterations);
  opencv->setSorIterations(p.sor_iterations);
  const cv::Mat2f init(from.size(), cv::Vec2f(0.3f, 0.2f));
  cv::Mat2f flow;
  for (auto _ : state) {
    init.copyTo(flow);
    if (state.range(0))
      ours.refine(from, to, flow);
    else
      opencv->calc(from, to, flow);
    benchmark::DoNotOptimize(flow.data);
  }
}
BENCHMARK(BM_VariationalRefinement)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The track stage's periodic full-frame search (320 px, the driver sample's 512 x 512 first
// frame): arg 0 detect() at once; N > 0 the search spread over N steps, the time of the
// whole and, as `longest_ms`, of its costliest step: what the frame that runs it pays.
void BM_FaceSearch(benchmark::State& state) {
  const Config cfg = Config::load_default();
  FaceDetector detector(DetectorParams::from_config(cfg));
  const int max_side = static_cast<int>(cfg.integer("track.redetect_max_side", 80, 8192));
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  cv::Mat bgr;
  cv::Mat1b gray;
  reader.read(bgr);
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const int steps = static_cast<int>(state.range(0));
  double longest = 0;
  for (auto _ : state) {
    if (steps == 0) {
      benchmark::DoNotOptimize(detector.detect(gray, max_side));
      continue;
    }
    double most = 0;
    auto t0 = std::chrono::steady_clock::now();
    detector.begin_spread_search(gray, max_side, steps);
    while (detector.spread_search_running()) {
      benchmark::DoNotOptimize(detector.spread_search_step());
      const auto t1 = std::chrono::steady_clock::now();
      most = std::max(most, std::chrono::duration<double, std::milli>(t1 - t0).count());
      t0 = t1;
    }
    longest += most;
  }
  if (steps > 0) state.counters["longest_ms"] = longest / static_cast<double>(state.iterations());
}
BENCHMARK(BM_FaceSearch)->Arg(0)->Arg(1)->Arg(3)->Unit(benchmark::kMillisecond);

// The composite's inputs on the driver sample's first frame, a face of 240 x 280 px there:
// the frame, the face's box, its coverage and the puppet's face drawn there (the frame's own
// with a known cast: another skin).
struct Composite {
  cv::Mat3b frame;
  cv::Rect box{136, 100, 240, 280};
  cv::Mat1f coverage;
  cv::Mat3f puppet;
};
Composite composite() {
  Composite c;
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  reader.read(c.frame);
  c.coverage = cv::Mat1f(c.box.size(), 0.f);
  cv::ellipse(c.coverage, {120, 140}, {110, 135}, 0, 0, 360, 1.f, cv::FILLED, cv::LINE_AA);
  c.frame(c.box).convertTo(c.puppet, CV_32F);
  c.puppet = c.puppet.mul(cv::Scalar(0.8, 0.9, 1.25));
  return c;
}

// The composite's colour match (src/render/colour_match.hpp): arg 0 gain, 1 rct, 2 local
// (with the driver's skin map the rim reads).
void BM_ColourMatch(benchmark::State& state) {
  const Composite c = composite();
  ColourMatchParams params;
  params.mode = static_cast<ColourMode>(state.range(0));
  ColourMatch match(params);
  cv::Mat3f colour;
  for (auto _ : state) {
    c.puppet.copyTo(colour);
    match.apply(c.frame, c.box, c.coverage, colour);
    benchmark::DoNotOptimize(match.driver_skin().data);
  }
}
BENCHMARK(BM_ColourMatch)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// The composite's blend (src/render/multiband_blend.hpp) of the same face, its coverage
// feathered, arg: the levels below the finest (0: the alpha blend).
void BM_MultibandBlend(benchmark::State& state) {
  const Composite c = composite();
  cv::Mat1f mask;
  cv::GaussianBlur(c.coverage, mask, {13, 13}, 3);
  MultibandBlend blend(static_cast<int>(state.range(0)));
  cv::Mat3b out;
  for (auto _ : state) {
    c.frame(c.box).copyTo(out);
    blend.apply(c.puppet, mask, out);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_MultibandBlend)->Arg(0)->Arg(2)->Arg(3)->Arg(4)->Unit(benchmark::kMillisecond);

// The relight stage's shading ratio (src/texture/relight.hpp) over the grid: the texture's
// own light fitted, the deformed mesh's normals (arg 1: a mouth motion; 0: the mean mesh),
// the ratio applied.
void BM_ShadingRatio(benchmark::State& state) {
  const test::TemplateFixture& T = fixture();
  PersonaModel m;
  m.grid = T.grid;
  m.mask = T.shape.mask;
  m.mean_depth = T.shape.depth;
  m.albedo = cv::Mat1f(T.grid.size(), 0.8f);
  cv::Mat3f texture;
  test::grid_texture(T.grid.size()).convertTo(texture, CV_32F);
  const cv::Mat3f delta =
      state.range(0) ? mouth_motion(T, shape_normals(T.shape.depth, T.grid), 0.5f) : cv::Mat3f();
  Relighting relight(m, RelightParams{});
  cv::Mat3f out;
  for (auto _ : state) {
    relight.apply(texture, {}, Illumination(0.4f, 0.3f, 0.2f, 0.8f), delta, out);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_ShadingRatio)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one core, as the targets
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
