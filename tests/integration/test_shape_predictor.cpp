// Our evaluation of dlib's 68-landmark model against dlib's own: exactly the same landmarks on
// the driver sample, fitted frame after frame from the previous frame's landmarks as the track
// stage does, and from boxes reaching outside the photo; bad model files are named.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/face_detector.hpp"
#include "face/shape_predictor.hpp"
#include "io/media/video_reader.hpp"
#include "tests/support/command.hpp"

using namespace persona;

namespace {

std::vector<cv::Point2f> dlib_fit(const dlib::shape_predictor& sp, const cv::Mat1b& gray,
                                  const cv::Rect& box) {
  const dlib::full_object_detection d =
      sp(dlib::cv_image<unsigned char>(gray),
         dlib::rectangle(box.x, box.y, box.x + box.width - 1, box.y + box.height - 1));
  std::vector<cv::Point2f> pts;
  for (unsigned long i = 0; i < d.num_parts(); ++i)
    pts.emplace_back(static_cast<float>(d.part(i).x()), static_cast<float>(d.part(i).y()));
  return pts;
}

}  // namespace

TEST_CASE("shape predictor: dlib's landmarks exactly on every frame of aoc.mp4",
          "[integration][track]") {
  const DetectorParams params = DetectorParams::from_config(Config::load_default());
  const ShapePredictor ours(params.landmark_model);
  dlib::shape_predictor theirs;
  dlib::deserialize(params.landmark_model) >> theirs;
  FaceDetector detector(params);

  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  int frames = 0;
  cv::Rect box;
  cv::Rect2f box_from_landmarks;  // the detector's box relative to its landmarks' bounds
  for (cv::Mat bgr; reader.read(bgr); ++frames) {
    cv::Mat1b gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    const cv::Rect whole(0, 0, gray.cols, gray.rows);
    if (frames == 0) {
      const auto boxes = detector.detect(gray);
      REQUIRE(boxes.size() == 1);
      box = boxes[0];
    }
    INFO("frame " << frames << ", box " << box);
    const auto expected = dlib_fit(theirs, gray, box & whole);
    REQUIRE(expected.size() == 68);
    CHECK(ours.fit(gray, box & whole) == expected);
    CHECK(ours.fit(bgr, box & whole) == expected);  // the BGR frame read as its gray
    // Boxes hanging over the left and top edges, and over the right and bottom ones: dlib
    // reads the pixels outside as 0.
    for (const cv::Point shift :
         {cv::Point(-box.x - box.width / 2, -box.y - box.height / 3),
          cv::Point(gray.cols - box.x - box.width / 2, gray.rows - box.y - box.height / 3)}) {
      INFO("box shifted by " << shift);
      const auto shifted = dlib_fit(theirs, gray, box + shift);
      CHECK(ours.fit(gray, box + shift) == shifted);
      CHECK(ours.fit(bgr, box + shift) == shifted);
    }
    // The next box from these landmarks, as the track stage predicts it.
    const cv::Rect2f lb = cv::boundingRect(expected);
    if (frames == 0)
      box_from_landmarks = {(box.x - lb.x) / lb.width, (box.y - lb.y) / lb.height,
                            box.width / lb.width, box.height / lb.height};
    const cv::Rect2f& r = box_from_landmarks;
    box = cv::Rect(cv::Rect2f(lb.x + r.x * lb.width, lb.y + r.y * lb.height, r.width * lb.width,
                              r.height * lb.height));
  }
  CHECK(frames == 200);
}

TEST_CASE("shape predictor: a BGR pixel reads as cv::cvtColor's gray, for every colour",
          "[integration][track]") {
  cv::Mat3b bgr(4096, 4096);  // all 2^24 colours
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) {
      const int c = y * bgr.cols + x;
      bgr(y, x) = {static_cast<uchar>(c & 255), static_cast<uchar>((c >> 8) & 255),
                   static_cast<uchar>(c >> 16)};
    }
  cv::Mat1b gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  long long different = 0;
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) different += gray_of_bgr(bgr(y, x).val) != gray(y, x);
  CHECK(different == 0);
  const ShapePredictor sp(DetectorParams::from_config(Config::load_default()).landmark_model);
  CHECK_THROWS_AS(sp.fit(cv::Mat1f(100, 100, 0.f), cv::Rect(0, 0, 50, 50)), std::invalid_argument);
}

TEST_CASE("shape predictor: a missing or truncated or 5-landmark model is named",
          "[integration][track]") {
  const std::string model = DetectorParams::from_config(Config::load_default()).landmark_model;
  const test::TempDir dir("shape_predictor");

  REQUIRE_THROWS_WITH(
      ShapePredictor(dir / "none.dat"),
      dir / "none.dat" + ": landmark model not found (install Debian's libdlib-data)");

  // The first megabyte of the real model ends inside the first cascade level's trees.
  {
    std::ifstream in(model, std::ios::binary);
    std::vector<char> head(1 << 20);
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    std::ofstream(dir / "truncated.dat", std::ios::binary)
        .write(head.data(), static_cast<std::streamsize>(head.size()));
  }
  REQUIRE_THROWS_WITH(
      ShapePredictor(dir / "truncated.dat"),
      Catch::StartsWith(dir / "truncated.dat" + ": not a dlib shape predictor (tree ") &&
          Catch::Contains("of cascade level 0: "));

  // A well-formed dlib model of 5 landmarks: one level, one tree of one split.
  dlib::matrix<float, 0, 1> shape(10);
  for (long i = 0; i < shape.size(); ++i) shape(i) = 0.1f * static_cast<float>(i);
  dlib::impl::regression_tree tree;
  tree.splits.push_back({0, 1, 0.f});
  tree.leaf_values.assign(2, dlib::zeros_matrix<float>(10, 1));
  const dlib::shape_predictor five(
      shape, {{tree}}, {{dlib::vector<float, 2>(0.2f, 0.3f), dlib::vector<float, 2>(0.6f, 0.5f)}});
  dlib::serialize(dir / "five.dat") << five;
  REQUIRE_THROWS_WITH(ShapePredictor(dir / "five.dat"),
                      dir / "five.dat" + ": predicts 5 landmarks, not 68");
}
