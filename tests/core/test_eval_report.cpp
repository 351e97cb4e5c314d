// persona eval's figures on synthetic runs with known answers: the template face rendered
// at known poses with a known expression track, as the driver and as the output.
#include <catch2/catch.hpp>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "eval/evaluation.hpp"
#include "eval/observe.hpp"
#include "eval/requirements.hpp"
#include "face/landmarks.hpp"
#include "synthetic_face.hpp"

using namespace persona;
using Catch::Matchers::Contains;

namespace {

const cv::Size kFrame(480, 360);
constexpr int kFrames = 12;

/// The template with its mouth and eyes opened by (mouth, eyes) cm: the inner lower lip
/// and the lower eyelids move down, so the openings are known functions of time.
std::vector<cv::Point3f> expressive(const FrontalizationShape& s, double mouth, double eyes) {
  auto p = s.landmarks3d;
  for (int i : {65, 66, 67, 56, 57, 58}) p[i].y -= static_cast<float>(mouth);
  for (int i : {40, 41, 46, 47}) p[i].y -= static_cast<float>(eyes);
  return p;
}

struct SyntheticVideo {
  std::vector<eval::FaceFrame> faces;
  std::vector<cv::Mat3b> frames;
  std::vector<eval::FaceObservation> obs;
};

/// Frame t: head turning and nodding, mouth and eyes opening on their own rhythms (their
/// swings scaled by `opening`, the mouth's about `mouth_rest` cm); `yaw_offset` turns every
/// frame further.
SyntheticVideo make_video(const test::TemplateFixture& T, double yaw_offset, bool render,
                          int freeze_at = -1, double opening = 1, double mouth_rest = 0.3) {
  const FrontalizeParams params = FrontalizeParams::from_config(T.config);
  const Camera cam = Camera::for_image(kFrame, params.focal_factor);
  const cv::Mat3b texture = test::grid_texture(T.grid.size());
  SyntheticVideo v;
  for (int t = 0; t < kFrames; ++t) {
    const int k = freeze_at >= 0 ? freeze_at : t;
    const Pose pose =
        pose_from_angles({-12 + 2.0 * k + yaw_offset, 6 * std::sin(k * 0.7), 3}, {0.5, -0.5, 42});
    std::vector<cv::Point2f> lm;
    for (const auto& X : expressive(T.frontal, mouth_rest + opening * 0.3 * std::sin(k * 0.9),
                                    opening * 0.1 * std::cos(k * 1.3)))
      lm.push_back(cv::Point2f(pose.project(X, cam)));
    cv::Mat3b frame;
    if (render) frame = test::render_face(T.shape, texture, T.grid, pose, cam, kFrame);
    auto o = eval::observe_landmarks(lm, kFrame, frame, T.frontal, T.grid, params);
    v.faces.push_back({true, o.frontal.fiducials, o.frontal.pose});
    v.frames.push_back(frame);
    v.obs.push_back(std::move(o));
  }
  return v;
}

/// Records of a run, with the stability streams fed as `persona eval` feeds them.
std::vector<eval::FrameRecord> records(const test::TemplateFixture& T, SyntheticVideo d,
                                       SyntheticVideo o) {
  std::vector<eval::FrameRecord> r(kFrames);
  eval::StabilityStream sd(T.shape.mask, 2.0), so(T.shape.mask, 2.0);
  for (int t = 0; t < kFrames; ++t) {
    r[t].pts = t / 25.0;
    r[t].driver = d.faces[t], r[t].output = o.faces[t];
    for (auto [s, v, side] : {std::tuple{&sd, &d, &eval::FrameRecord::driver},
                              std::tuple{&so, &o, &eval::FrameRecord::output}}) {
      if (v->frames[t].empty()) continue;
      cv::Mat1b gray;
      cv::cvtColor(v->frames[t], gray, cv::COLOR_BGR2GRAY);
      const auto step = s->push(gray, eval::face_region(kFrame, v->obs[t].landmarks),
                                v->obs[t].texture, v->obs[t].frontal.visible);
      (r[t].*side).motion = step.motion;
      if (t > 0) (r[t - 1].*side).flicker = step.previous_flicker;
    }
  }
  return r;
}

nlohmann::json report_of(const std::vector<eval::FrameRecord>& r, bool reference = false) {
  eval::RunCounts c;
  c.driver_frames = c.output_frames = static_cast<long>(r.size());
  c.reference = reference;
  c.reference_frames = reference ? c.driver_frames : 0;
  return eval::make_report(r, c, eval::EvalParams::from_config(Config::load_default()));
}

double fig(const nlohmann::json& r, const std::string& key) {
  return eval::report_value(r, key);
}

}  // namespace

TEST_CASE("eval: an output identical to the driver: correlation 1, pose error 0, stability 1",
          "[eval]") {
  test::TemplateFixture T;
  const SyntheticVideo d = make_video(T, 0, true);
  const auto r = report_of(records(T, d, d));
  CHECK(fig(r, "frames") == kFrames);
  CHECK(fig(r, "expression.mouth_corr") == Approx(1).margin(1e-9));
  CHECK(fig(r, "expression.eye_corr") == Approx(1).margin(1e-9));
  CHECK(fig(r, "expression.residual") == Approx(0).margin(1e-9));
  CHECK(fig(r, "pose.median_deg") == Approx(0).margin(1e-4));
  CHECK(fig(r, "pose.p95_deg") == Approx(0).margin(1e-4));
  CHECK(fig(r, "stability.ratio") == Approx(1).epsilon(1e-12));
  CHECK(fig(r, "stability.flicker") == Approx(1).epsilon(1e-12));
  CHECK(fig(r, "stability.driver_motion") > 1);  // the head moves: the ratio means something
  CHECK(fig(r, "coverage.tracked") == kFrames);
  CHECK(fig(r, "coverage.fallback") == 0);
  CHECK(fig(r, "coverage.dropped") == 0);
  // Nothing is suspect but what was not measured.
  CHECK(r["flags"].dump() == R"x(["identity: not measured (no recogniser)"])x");
  CHECK(r["per_frame"].size() == kFrames);
}

TEST_CASE(
    "eval: an output opening half as far: gains 0.5; faces on the driver's faceless "
    "frames: ghosts",
    "[eval]") {
  test::TemplateFixture T;
  const SyntheticVideo d = make_video(T, 0, false);
  SECTION("the same openings: gains 1") {
    const auto r = report_of(records(T, d, d));
    CHECK(fig(r, "expression.mouth_gain") == Approx(1).margin(1e-9));
    CHECK(fig(r, "expression.eye_gain") == Approx(1).margin(1e-9));
    CHECK(fig(r, "expression.mouth_offset") == Approx(0).margin(1e-9));
    CHECK(fig(r, "coverage.ghost") == 0);
  }
  SECTION("a mouth 0.2 cm more open in every frame: the gain 1, the offset 0.2 cm") {
    const auto r = report_of(records(T, d, make_video(T, 0, false, -1, 1, 0.5)));
    const auto& l = T.frontal.landmarks3d;
    const double iod_cm = cv::norm(l[ibug::kRightEyeOuter] - l[ibug::kLeftEyeOuter]);
    CHECK(fig(r, "expression.mouth_gain") == Approx(1).margin(0.03));
    CHECK(fig(r, "expression.mouth_offset") == Approx(0.2 / iod_cm).epsilon(0.05));
  }
  SECTION("half the swing: gains 0.5, the correlation still 1") {
    const auto r = report_of(records(T, d, make_video(T, 0, false, -1, 0.5)));
    CHECK(fig(r, "expression.mouth_corr") == Approx(1).margin(0.01));
    CHECK(fig(r, "expression.mouth_gain") == Approx(0.5).margin(0.03));
    CHECK(fig(r, "expression.eye_gain") == Approx(0.5).margin(0.03));
  }
  SECTION("three frames where the driver shows no face but the output does") {
    auto r = records(T, d, d);
    for (int t : {2, 5, 6}) r[t].driver.found = false;
    const auto rep = report_of(r);
    CHECK(fig(rep, "coverage.ghost") == 3);
    CHECK(fig(rep, "coverage.tracked") == kFrames - 3);
  }
}

TEST_CASE("eval: the canonical frame recovers the synthetic openings through head motion",
          "[eval]") {
  test::TemplateFixture T;
  const SyntheticVideo d = make_video(T, 0, false);
  // The mouth opening follows its known sin(0.9 t) track, not the head's turn and nod.
  std::vector<double> measured, truth;
  for (int t = 0; t < kFrames; ++t) {
    measured.push_back(eval::expression_features(d.faces[t].grid_landmarks).mouth);
    truth.push_back(std::sin(t * 0.9));
  }
  CHECK(eval::correlate(measured, truth, 1e-6).r > 0.99);
}

TEST_CASE("eval: an output frozen on one frame: correlation 0, flagged, stability 0", "[eval]") {
  test::TemplateFixture T;
  const auto r = report_of(records(T, make_video(T, 0, true), make_video(T, 0, true, 3)));
  CHECK(fig(r, "expression.mouth_corr") == 0);
  CHECK(fig(r, "expression.eye_corr") == 0);
  CHECK(r["expression"]["mouth_frozen"] == true);
  CHECK(r["expression"]["eye_frozen"] == true);
  CHECK(fig(r, "expression.residual") > 0.003);
  CHECK(fig(r, "stability.ratio") == Approx(0).margin(1e-9));
  CHECK_THAT(r["flags"].dump(), Contains("expression.mouth_corr: the output's mouth opening "
                                         "does not move (frozen output)"));
}

TEST_CASE("eval: a known yaw offset shows as that offset, not as expression error", "[eval]") {
  test::TemplateFixture T;
  const auto r = report_of(records(T, make_video(T, 0, false), make_video(T, 10, false)));
  CHECK(fig(r, "pose.median_deg") == Approx(10).margin(0.3));
  CHECK(fig(r, "pose.p95_deg") == Approx(10).margin(0.5));
  CHECK(fig(r, "pose.yaw_offset_deg") == Approx(10).margin(0.3));
  CHECK(fig(r, "pose.pitch_offset_deg") == Approx(0).margin(0.3));
  CHECK(fig(r, "pose.roll_offset_deg") == Approx(0).margin(0.3));
  CHECK(fig(r, "expression.mouth_corr") > 0.99);
  CHECK(fig(r, "expression.residual") < 0.001);
}

TEST_CASE("eval: self-reenactment of the reference against itself: PSNR inf, SSIM 1", "[eval]") {
  test::TemplateFixture T;
  const cv::Mat3b face = test::grid_texture(T.grid.size());
  const eval::Fidelity same = eval::fidelity(face, face, T.shape.mask);
  CHECK(same.mse == 0);
  CHECK(same.ssim == Approx(1).epsilon(1e-6));
  CHECK(std::isinf(eval::psnr(same.mse)));

  cv::Mat3b noisy = face.clone();
  cv::randn(noisy, 0, 4);
  noisy += face;
  const eval::Fidelity off = eval::fidelity(noisy, face, T.shape.mask);
  CHECK(eval::psnr(off.mse) == Approx(10 * std::log10(255.0 * 255 / off.mse)));
  CHECK(off.ssim < 0.99);
  CHECK(eval::psnr(1.0) == Approx(48.1308).epsilon(1e-4));

  const SyntheticVideo d = make_video(T, 0, false);
  auto recs = records(T, d, d);
  for (auto& f : recs) f.self = same, f.baseline = off;
  const auto r = report_of(recs, true);
  CHECK(r["self_reenactment"]["psnr"] == "inf");  // the documented JSON form of infinity
  CHECK(std::isinf(fig(r, "self_reenactment.psnr")));
  CHECK(fig(r, "self_reenactment.ssim") == Approx(1).epsilon(1e-6));
  CHECK(fig(r, "self_reenactment.baseline_psnr") == Approx(eval::psnr(off.mse)));
  CHECK(
      eval::failed_requirements(r, {eval::parse_requirement("self_reenactment.psnr>=40")}).empty());
}

TEST_CASE("eval: figures not measured are null, and the report says why", "[eval]") {
  test::TemplateFixture T;
  const SyntheticVideo d = make_video(T, 0, false);  // not rendered: no motion, no texture
  const auto r = report_of(records(T, d, d));
  for (const char* key : {"identity.puppet_share", "self_reenactment.psnr", "self_reenactment.ssim",
                          "self_reenactment.baseline_psnr", "self_reenactment.baseline_ssim",
                          "stability.ratio", "stability.flicker"}) {
    INFO(key);
    CHECK(std::isnan(fig(r, key)));
  }
  CHECK_THAT(r["flags"].dump(), Contains("identity: not measured"));
  const auto failed =
      eval::failed_requirements(r, {eval::parse_requirement("identity.puppet_share>=0.5")});
  REQUIRE(failed.size() == 1);
  CHECK(failed[0] == "identity.puppet_share>=0.5 failed: not measured");
}
