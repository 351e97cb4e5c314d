// The render stage (filters/render) on the Obama sample model with known poses and
// deformations: the mouth interior, the output modes, the colour match and the no-face
// policies, each against what the mode must produce exactly.
#include <catch2/catch.hpp>

#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "eval/realism.hpp"
#include "face/grid_mesh.hpp"
#include "face/landmarks.hpp"
#include "face/skin_colour.hpp"
#include "filters/render.hpp"
#include "filters/texture.hpp"
#include "geometry/rigid_align.hpp"
#include "io/model_file.hpp"
#include "transfer/deformation_transfer.hpp"

using namespace persona;

namespace {

const std::filesystem::path kModels = PERSONA_TEST_MODELS_DIR;
const cv::Size kFrame(640, 480);
const cv::Vec3b kGreen(0, 255, 0);

struct Models {
  PersonaModel puppet = io::read_model(kModels / "obama.persona");
  PersonaModel driver = io::read_model(kModels / "aoc.persona");
};

const Models& models() {
  static const Models m;
  return m;
}

// A frontal driver head 45 cm away, the puppet's mean texture, no deformation.
FrameRecord frame_record(const cv::Mat3b& image) {
  const PersonaModel& p = models().puppet;
  FrameRecord f;
  f.image = image.clone();
  f.pose = Pose{cv::Matx33d::diag({1, -1, -1}), {0, 0, 45}};
  f.camera = Camera{700, {kFrame.width / 2.0, kFrame.height / 2.0}};
  p.average_multiscale.convertTo(f.texture, CV_32F);
  f.puppet_displacement = cv::Mat3f(p.grid.size(), cv::Vec3f(0, 0, 0));
  return f;
}

cv::Mat3b noise_image(unsigned seed) {
  cv::theRNG().state = seed;
  cv::Mat3b img(kFrame);
  cv::randu(img, 0, 256);
  return img;
}

RenderParams params(OutputMode mode) {
  RenderParams p;
  p.mode = mode;
  p.mouth_colour = {0, 255, 0};
  return p;
}

int count_colour(const cv::Mat3b& img, cv::Vec3b c) {
  cv::Mat1b hit;
  cv::inRange(img, c - cv::Vec3b(2, 2, 2), c + cv::Vec3b(2, 2, 2), hit);
  return cv::countNonZero(hit);
}

// The mouth on the puppet's mean grid: its inner-lip line and corners.
struct Mouth {
  float lip_y, left, right;
  /// Below the line, between the corners: what a dropping jaw moves.
  bool below(float u, float v) const { return v > lip_y && u > left && u < right; }
};

Mouth mouth() {
  const auto& f = models().puppet.mean_fiducials;
  return {0.5f * (f[62].y + f[66].y), f[ibug::kMouthRight].x, f[ibug::kMouthLeft].x};
}

// A frame whose mesh moves by `d` (cm) below the mouth's inner-lip line.
FrameRecord lower_lip_moved(const cv::Vec3f& d) {
  FrameRecord f = frame_record(cv::Mat3b(kFrame, cv::Vec3b(20, 20, 20)));
  const Mouth m = mouth();
  for (int v = 0; v < f.puppet_displacement.rows; ++v)
    for (int u = 0; u < f.puppet_displacement.cols; ++u)
      if (m.below(float(u), float(v))) f.puppet_displacement(v, u) = d;
  return f;
}

constexpr float kDropCm = 0.8f;  // the jaw drops (model y is up)

}  // namespace

TEST_CASE("render: parted lips show the mouth interior, closed lips do not",
          "[integration][render]") {
  const PersonaModel& p = models().puppet;
  RenderStage stage(p, models().driver, params(OutputMode::face));
  stage.configure({kFrame.width, kFrame.height, 30});
  FrameRecord closed = frame_record(cv::Mat3b(kFrame, cv::Vec3b(20, 20, 20)));
  stage.process(closed);
  CHECK(count_colour(closed.image, kGreen) == 0);

  // The jaw drops: every grid point below the inner-lip line, between the mouth corners,
  // moves 0.8 cm down.
  const auto [lip_y, left, right] = mouth();
  const float drop_cm = kDropCm;
  FrameRecord open = lower_lip_moved({0, -kDropCm, 0});
  stage.process(open);
  // The gap, projected: the band of quads the lip line crosses, between the mesh rows
  // above (still) and below it (dropped), over the mouth's middle 80 % where interior is
  // allowed.
  const int step = RenderParams{}.mesh_step;
  const float top = std::floor(lip_y / step) * step, bottom = top + step;
  const float x0 = left + 0.1f * (right - left), x1 = right - 0.1f * (right - left);
  const Pose pose = compose(puppet_to_driver(p, models().driver), *open.pose);
  const auto image_of = [&](float u, float v, float dy) {
    cv::Point3f q = p.grid.point(u, v, p.mean_depth(cvRound(v), cvRound(u)));
    q.y += dy;
    return pose.project(q, open.camera);
  };
  const cv::Point2d a = image_of(x0, top, 0), b = image_of(x1, top, 0);
  const cv::Point2d c = image_of(0.5f * (x0 + x1), bottom, -drop_cm);
  cv::Mat1b hit;
  cv::inRange(open.image, kGreen - cv::Vec3b(2, 2, 2), kGreen + cv::Vec3b(2, 2, 2), hit);
  const cv::Rect box = cv::boundingRect(hit);
  INFO("interior " << box << ", the gap from x " << a.x << " to " << b.x << ", y " << a.y << " to "
                   << c.y);
  CHECK(std::abs(box.x - a.x) < step + 1);
  CHECK(std::abs(box.br().x - b.x) < step + 1);
  CHECK(std::abs(box.br().y - c.y) < 2);
  CHECK(box.y <= 0.5 * (a.y + b.y) + 1);
  // The band is filled: interior covers most of its box (the lips bound it, slightly curved).
  CHECK(cv::countNonZero(hit) > 0.8 * box.area());
}

TEST_CASE("render: parted lips show the photos' mouth interior between the lips",
          "[integration][render]") {
  // The jaw drops as above; the texture stage (neutral mode) makes the interior for the
  // deformed lips from the puppet's photos.
  const PersonaModel& p = models().puppet;
  FrameRecord open = lower_lip_moved({0, -kDropCm, 0});
  open.driver_fiducials = fiducials49(models().driver.mean_fiducials);
  TextureStage texture(p, models().driver, p.mean_fiducials, TextureParams{});
  texture.configure({kFrame.width, kFrame.height, 30});
  texture.process(open);
  REQUIRE(!open.mouth_interior.colour.empty());
  REQUIRE(open.mouth_interior.lips.size() == 20);

  // Where it is drawn: the interior painted blue, against the deformed inner lips projected.
  RenderStage stage(p, models().driver, params(OutputMode::face));
  stage.configure({kFrame.width, kFrame.height, 30});
  FrameRecord marked = open;
  marked.image = open.image.clone();
  marked.mouth_interior.colour = cv::Mat3f(open.mouth_interior.canvas.size(), {255, 0, 0});
  stage.process(marked);
  const Pose pose = compose(puppet_to_driver(p, models().driver), *open.pose);
  std::vector<cv::Point2f> inner;
  for (int i = 60; i < 68; ++i) {
    const float u = p.mean_fiducials[i].x, v = p.mean_fiducials[i].y;
    cv::Point3f q = p.grid.point(u, v, p.mean_depth(cvRound(v), cvRound(u)));
    if (mouth().below(float(cvRound(u)), float(cvRound(v)))) q.y -= kDropCm;
    const cv::Point2d x = pose.project(q, open.camera);
    inner.emplace_back(float(x.x), float(x.y));
  }
  const double area = cv::contourArea(inner);
  cv::Mat1b hit;
  cv::inRange(marked.image, cv::Scalar(250, 0, 0), cv::Scalar(255, 5, 5), hit);
  const cv::Rect box = cv::boundingRect(hit), lips = cv::boundingRect(inner);
  INFO("interior " << box << " (" << cv::countNonZero(hit) << " px), inner lips " << lips << " ("
                   << area << " px)");
  CHECK(count_colour(marked.image, kGreen) == 0);  // no flat interior colour
  // Within the inner lips grown by a mesh step and to the mesh's step (3 grid px each, ~4 px
  // here), covering most of them.
  const int step = 2 * RenderParams{}.mesh_step;
  CHECK((box & (lips + cv::Size(2 * step, 2 * step) - cv::Point(step, step))) == box);
  CHECK(cv::countNonZero(hit) > 0.6 * area);

  // What is drawn: the photos' interior, not one colour (teeth, tongue, the dark between).
  stage.process(open);
  cv::Mat1b gap(kFrame, uchar(0));
  cv::erode(hit, gap, cv::Mat(), {-1, -1}, 2);
  cv::Mat gray;
  cv::cvtColor(open.image, gray, cv::COLOR_BGR2GRAY);
  cv::Scalar mean, sd;
  cv::meanStdDev(gray, mean, sd, gap);
  INFO("interior luma " << mean[0] << " +- " << sd[0]);
  CHECK(sd[0] > 10);
}

TEST_CASE("render: lips that move in depth only are not parted", "[integration][render]") {
  // Below the inner-lip line, between the mouth corners, the mesh steps 0.8 cm towards the
  // camera: the triangles across the step are three times their rest area in 3-D, but the
  // lips have not moved apart along the face.
  const PersonaModel& p = models().puppet;
  RenderStage stage(p, models().driver, params(OutputMode::face));
  stage.configure({kFrame.width, kFrame.height, 30});
  FrameRecord forward = lower_lip_moved({0, 0, 0.8f});
  stage.process(forward);
  CHECK(count_colour(forward.image, kGreen) == 0);
}

TEST_CASE(
    "render: composite leaves the driver outside the face, side-by-side is driver | "
    "composite, face is on the background",
    "[integration][render]") {
  const PersonaModel& p = models().puppet;
  const cv::Mat3b driver = noise_image(3);
  RenderStage composite(p, models().driver, params(OutputMode::composite));
  RenderStage both(p, models().driver, params(OutputMode::side_by_side));
  RenderStage face(p, models().driver, params(OutputMode::face));
  CHECK(composite.configure({640, 480, 30}).width == 640);
  CHECK(both.configure({640, 480, 30}).width == 1280);
  face.configure({640, 480, 30});

  FrameRecord c = frame_record(driver), s = frame_record(driver), fr = frame_record(driver);
  composite.process(c);
  both.process(s);
  face.process(fr);
  REQUIRE(s.image.size() == cv::Size(1280, 480));
  CHECK(cv::norm(s.image.colRange(0, 640), driver, cv::NORM_INF) == 0);
  CHECK(cv::norm(s.image.colRange(640, 1280), c.image, cv::NORM_INF) == 0);

  // The face changed the middle of the frame, and nothing far from it.
  cv::Mat diff;
  cv::absdiff(c.image, driver, diff);
  const cv::Rect border_band(0, 0, 640, 40);  // the head spans ~ rows 140-340
  CHECK(cv::norm(diff(border_band), cv::NORM_INF) == 0);
  const double centre_change = cv::mean(diff(cv::Rect(290, 200, 60, 60)))[0];
  CHECK(centre_change > 20);

  // Face mode: the background where the head is not.
  const cv::Vec3b bg = RenderParams{}.background;
  CHECK(fr.image.at<cv::Vec3b>(10, 10) == bg);
  CHECK(fr.image.at<cv::Vec3b>(470, 630) == bg);
  CHECK(fr.image.at<cv::Vec3b>(240, 320) != bg);
}

TEST_CASE("render: composite matches the puppet's colour to the driver's skin",
          "[integration][render]") {
  const PersonaModel& p = models().puppet;
  RenderParams rp = params(OutputMode::composite);
  rp.colour.smoothing = 0;
  rp.colour.mode = ColourMode::gain;
  RenderStage stage(p, models().driver, rp);
  stage.configure({640, 480, 30});
  const cv::Vec3b skin(90, 140, 200);
  FrameRecord f = frame_record(cv::Mat3b(kFrame, skin));
  stage.process(f);
  // The fully covered pixels: those where the puppet on black and on white agree.
  RenderParams on_black = params(OutputMode::face), on_white = on_black;
  on_black.background = {0, 0, 0};
  on_white.background = {255, 255, 255};
  RenderStage black(p, models().driver, on_black), white(p, models().driver, on_white);
  black.configure({640, 480, 30});
  white.configure({640, 480, 30});
  FrameRecord b = frame_record(cv::Mat3b(kFrame)), w = frame_record(cv::Mat3b(kFrame));
  black.process(b);
  white.process(w);
  cv::Mat1b covered;
  cv::inRange(cv::Mat(cv::abs(cv::Mat3s(b.image) - cv::Mat3s(w.image))), cv::Scalar::all(0),
              cv::Scalar::all(0), covered);
  REQUIRE(cv::countNonZero(covered) > 10000);
  // There the puppet's mean colour is the driver's skin (a per-channel gain), to 2 %; the
  // puppet alone is far from it.
  const cv::Scalar matched = cv::mean(f.image, covered), raw = cv::mean(b.image, covered);
  double raw_error = 0;
  for (int k = 0; k < 3; ++k) {
    CHECK(matched[k] == Approx(skin[k]).epsilon(0.02));
    raw_error = std::max(raw_error, std::abs(raw[k] - skin[k]) / skin[k]);
  }
  CHECK(raw_error > 0.1);

  // The local field (the default) takes the puppet's skin there to the driver's: its median
  // colour within 2 CIEDE2000 units of the skin (the puppet alone is far from it).
  RenderParams lp = params(OutputMode::composite);
  lp.colour.smoothing = 0;
  lp.colour.mode = ColourMode::local;
  RenderStage local(p, models().driver, lp);
  local.configure({640, 480, 30});
  FrameRecord l = frame_record(cv::Mat3b(kFrame, skin));
  local.process(l);
  const cv::Mat3f lab = to_lab(l.image), lab_raw = to_lab(b.image);
  const SkinColour face = SkinColour::of(lab, covered), face_raw = SkinColour::of(lab_raw, covered);
  const cv::Vec3f target = to_lab(cv::Mat3b(1, 1, skin))(0, 0);
  INFO("local " << face.centre << ", raw " << face_raw.centre << ", skin " << target);
  CHECK(eval::ciede2000(cv::Vec3d(face.centre), cv::Vec3d(target)) < 2);
  CHECK(eval::ciede2000(cv::Vec3d(face_raw.centre), cv::Vec3d(target)) > 10);
}

TEST_CASE("render: the face's rim is drawn over the driver's skin only, never its hair",
          "[integration][render]") {
  const PersonaModel& p = models().puppet;
  const cv::Vec3b skin(90, 140, 200), hair(30, 30, 40);
  const auto composite = [&](const cv::Mat3b& driver, double rim) {
    RenderParams rp = params(OutputMode::composite);
    rp.skin_rim = rim;
    RenderStage stage(p, models().driver, rp);
    stage.configure({640, 480, 30});
    FrameRecord f = frame_record(driver);
    stage.process(f);
    return cv::Mat3b(f.image);
  };
  // Where the face is drawn over bare skin, and a driver whose hair covers its top eighth.
  const cv::Mat3b bare(kFrame, skin);
  cv::Mat1b drawn;
  cv::inRange(composite(bare, 0.15), skin, skin, drawn);
  drawn = ~drawn;
  const cv::Rect box = cv::boundingRect(drawn);
  REQUIRE(box.height > 100);
  cv::Mat3b haired = bare.clone();
  const cv::Rect band(0, 0, kFrame.width, box.y + box.height / 8);
  haired(band).setTo(hair);
  const cv::Mat3b with_rim = composite(haired, 0.15), without = composite(haired, 0);
  // The hair where the face's rim would have covered it, away from the hairline (the skin
  // map is smooth over a few pixels there): the driver's own, to the level.
  cv::Mat1b covered_hair = drawn & [&] {
    cv::Mat1b m(kFrame, uchar(0));
    m(band).setTo(255);
    return m;
  }();
  cv::erode(covered_hair, covered_hair, cv::getStructuringElement(cv::MORPH_RECT, {15, 15}));
  REQUIRE(cv::countNonZero(covered_hair) > 300);
  CHECK(cv::norm(with_rim, haired, cv::NORM_INF, covered_hair) <= 1);
  CHECK(cv::norm(without, haired, cv::NORM_INF, covered_hair) > 20);
  // The face itself is drawn: its middle is the puppet's, not the driver's skin.
  const cv::Rect middle(box.x + box.width / 3, box.y + box.height / 3, box.width / 3,
                        box.height / 3);
  CHECK(cv::norm(with_rim(middle), haired(middle), cv::NORM_L1) / middle.area() > 10);
}

TEST_CASE("render: the mesh samples the texture only where the texture stage blends",
          "[integration][render]") {
  // The texture is exact over the mask grown by region_margin_px (tests/core/test_texture);
  // every texel a triangle's bilinear lookups can read must lie there.
  const PersonaModel& p = models().puppet;
  const Config cfg = Config::load_default();
  const int step = RenderParams::from_config(cfg, "composite").mesh_step;
  const int margin = TextureParams::from_config(cfg).region_margin_px;
  cv::Mat1b region;
  cv::dilate(p.mask, region,
             cv::getStructuringElement(cv::MORPH_RECT, {2 * margin + 1, 2 * margin + 1}));
  const GridMesh mesh = grid_mesh(p.mean_depth, p.mask, p.grid, step);
  REQUIRE(mesh.triangles.size() > 1000);
  int outside = 0;
  for (const cv::Vec3i& t : mesh.triangles) {
    const cv::Point2f a = mesh.grid_uv[t[0]], b = mesh.grid_uv[t[1]], c = mesh.grid_uv[t[2]];
    const int x0 = cvFloor(std::min({a.x, b.x, c.x})), x1 = cvFloor(std::max({a.x, b.x, c.x})) + 1;
    const int y0 = cvFloor(std::min({a.y, b.y, c.y})), y1 = cvFloor(std::max({a.y, b.y, c.y})) + 1;
    for (int y = y0; y <= std::min(y1, region.rows - 1); ++y)
      for (int x = x0; x <= std::min(x1, region.cols - 1); ++x) outside += !region(y, x);
  }
  CHECK(outside == 0);
}

TEST_CASE("render: a frame without a face follows the no-face policy", "[integration][render]") {
  const PersonaModel& p = models().puppet;
  const cv::Mat3b driver = noise_image(5), later = noise_image(6);
  for (const NoFacePolicy policy : {NoFacePolicy::hold, NoFacePolicy::driver, NoFacePolicy::blank})
    for (const OutputMode mode : {OutputMode::composite, OutputMode::side_by_side}) {
      RenderParams rp = params(mode);
      rp.no_face.policy = policy;
      rp.no_face.hold_max_s = 2 / 30.0;  // two frames at 30 fps
      rp.skin_rim = 0;  // noise is no skin: the whole face is drawn opaque, its inside known
      RenderStage stage(p, models().driver, rp);
      stage.configure({640, 480, 30});
      FrameRecord with = frame_record(driver);
      stage.process(with);
      const auto panel_of = [&](const cv::Mat3b& out) {
        return mode == OutputMode::side_by_side ? cv::Mat3b(out.colRange(640, 1280)) : out;
      };
      const cv::Mat3b face = panel_of(with.image);
      // Where the face was drawn (anything but the driver), and its inside (drawn opaque).
      cv::Mat1b drawn(face.size(), 0), inside, near;
      for (int y = 0; y < face.rows; ++y)
        for (int x = 0; x < face.cols; ++x) drawn(y, x) = face(y, x) != driver(y, x) ? 255 : 0;
      const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, {31, 31});
      cv::erode(drawn, inside, disc);
      cv::dilate(drawn, near, disc);
      REQUIRE(cv::countNonZero(inside) > 2000);
      for (int k = 1; k <= 3; ++k) {
        FrameRecord without = frame_record(later);
        without.pose.reset();
        stage.process(without);
        const cv::Mat3b panel = panel_of(without.image);
        INFO("policy " << int(policy) << ", mode " << int(mode) << ", frame " << k
                       << " without a face");
        if (mode == OutputMode::side_by_side)
          CHECK(cv::norm(without.image.colRange(0, 640), later, cv::NORM_INF) == 0);
        if (policy == NoFacePolicy::hold && k <= 2) {
          // The face as it was, over the live frame; the live frame everywhere else.
          CHECK(cv::norm(panel, face, cv::NORM_INF, inside) == 0);
          CHECK(cv::norm(panel, later, cv::NORM_INF, ~near) == 0);
        }
        if ((policy == NoFacePolicy::hold && k > 2) || policy == NoFacePolicy::driver)
          CHECK(cv::norm(panel, later, cv::NORM_INF) == 0);
        if (policy == NoFacePolicy::blank) CHECK(cv::countNonZero(panel.reshape(1)) == 0);
      }
    }
}
