#include "face/face_detector.hpp"

#include <algorithm>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "face/shape_predictor.hpp"

namespace persona {

struct FaceDetector::Impl {
  DetectorParams params;
  dlib::frontal_face_detector hog = dlib::get_frontal_face_detector();
  std::shared_ptr<const ShapePredictor> predictor;
};

DetectorParams DetectorParams::from_config(const Config& cfg) {
  DetectorParams p;
  p.landmark_model = cfg.string("detect.landmark_model");
  p.detect_max_side = static_cast<int>(cfg.integer("detect.detect_max_side", 80, 8192));
  p.upsample = static_cast<int>(cfg.integer("detect.upsample", 0, 3));
  return p;
}

FaceDetector::FaceDetector(const DetectorParams& params) : impl_(std::make_unique<Impl>()) {
  impl_->params = params;
  impl_->predictor = std::make_shared<const ShapePredictor>(params.landmark_model);
}

FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;

FaceDetector FaceDetector::clone() const {
  FaceDetector d;
  d.impl_ = std::make_unique<Impl>();
  d.impl_->params = impl_->params;
  d.impl_->predictor = impl_->predictor;
  return d;
}

std::vector<cv::Rect> FaceDetector::detect(const cv::Mat1b& gray, int max_side) {
  const int side = std::max(gray.cols, gray.rows);
  const int limit = max_side > 0 ? max_side : impl_->params.detect_max_side;
  const double scale = std::min(1.0, limit / static_cast<double>(side));
  cv::Mat1b small = gray;
  if (scale < 1) cv::resize(gray, small, cv::Size(), scale, scale, cv::INTER_AREA);
  dlib::cv_image<unsigned char> img(small);
  std::vector<dlib::rectangle> found;
  if (impl_->params.upsample == 0) {
    found = impl_->hog(img);
  } else {
    dlib::array2d<unsigned char> up;
    dlib::assign_image(up, img);
    for (int i = 0; i < impl_->params.upsample; ++i) dlib::pyramid_up(up);
    found = impl_->hog(up);
    const double f = std::pow(2.0, impl_->params.upsample);
    for (auto& r : found)
      r = dlib::rectangle(static_cast<long>(r.left() / f), static_cast<long>(r.top() / f),
                          static_cast<long>(r.right() / f), static_cast<long>(r.bottom() / f));
  }
  std::vector<cv::Rect> boxes;
  for (const auto& r : found)
    boxes.emplace_back(
        cv::Point(static_cast<int>(r.left() / scale), static_cast<int>(r.top() / scale)),
        cv::Point(static_cast<int>((r.right() + 1) / scale),
                  static_cast<int>((r.bottom() + 1) / scale)));
  return boxes;
}

std::vector<cv::Point2f> FaceDetector::fit(const cv::Mat& image, const cv::Rect& box) const {
  return impl_->predictor->fit(image, box);
}

std::optional<FaceDetection> FaceDetector::detect_largest(const cv::Mat1b& gray) {
  const auto boxes = detect(gray);
  if (boxes.empty()) return std::nullopt;
  FaceDetection d;
  d.faces = static_cast<int>(boxes.size());
  d.box = *std::max_element(boxes.begin(), boxes.end(), [](const cv::Rect& a, const cv::Rect& b) {
    return a.area() < b.area();
  });
  d.landmarks = fit(gray, d.box);
  return d;
}

}  // namespace persona
