#include "face/face_detector.hpp"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"

namespace persona {

struct FaceDetector::Impl {
  DetectorParams params;
  dlib::frontal_face_detector hog = dlib::get_frontal_face_detector();
  std::shared_ptr<const dlib::shape_predictor> predictor;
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
  auto sp = std::make_shared<dlib::shape_predictor>();
  if (!std::filesystem::is_regular_file(params.landmark_model))
    throw std::runtime_error(params.landmark_model +
                             ": landmark model not found (install Debian's libdlib-data)");
  try {
    dlib::deserialize(params.landmark_model) >> *sp;
  } catch (const std::exception& e) {
    throw std::runtime_error(params.landmark_model + ": not a dlib shape predictor (" + e.what() +
                             ")");
  }
  if (sp->num_parts() != kLandmarks)
    throw std::runtime_error(params.landmark_model + ": predicts " +
                             std::to_string(sp->num_parts()) + " landmarks, not 68");
  impl_->predictor = std::move(sp);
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

std::vector<cv::Point2f> FaceDetector::fit(const cv::Mat1b& gray, const cv::Rect& box) const {
  dlib::cv_image<unsigned char> img(gray);
  const dlib::full_object_detection shape = (*impl_->predictor)(
      img, dlib::rectangle(box.x, box.y, box.x + box.width - 1, box.y + box.height - 1));
  std::vector<cv::Point2f> pts(kLandmarks);
  for (int i = 0; i < kLandmarks; ++i)
    pts[i] = {static_cast<float>(shape.part(i).x()), static_cast<float>(shape.part(i).y())};
  return pts;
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
