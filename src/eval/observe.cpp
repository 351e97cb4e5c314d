#include "eval/observe.hpp"

#include <opencv2/imgproc.hpp>

namespace persona::eval {

FaceObservation observe_landmarks(const std::vector<cv::Point2f>& landmarks, cv::Size size,
                                  const cv::Mat3b& frame, const FrontalizationShape& shape,
                                  const CanonicalGrid& grid, const FrontalizeParams& params) {
  FaceObservation o;
  o.landmarks = landmarks;
  o.frontal = frontalize(landmarks, size, shape, grid, params);
  if (!frame.empty()) o.texture = warp_to_grid(frame, o.frontal.map);
  return o;
}

std::optional<FaceObservation> observe_frame(FaceDetector& detector, const cv::Mat3b& frame,
                                             const FrontalizationShape& shape,
                                             const CanonicalGrid& grid,
                                             const FrontalizeParams& params) {
  cv::Mat1b gray;
  cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  const auto det = detector.detect_largest(gray);
  if (!det) return std::nullopt;
  return observe_landmarks(det->landmarks, frame.size(), frame, shape, grid, params);
}

cv::Mat3b warp_to_grid(const cv::Mat3b& frame, const cv::Mat2f& map) {
  cv::Mat3b out;
  cv::remap(frame, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

cv::Mat1b face_region(cv::Size size, const std::vector<cv::Point2f>& landmarks) {
  cv::Mat1b mask(size, uchar(0));
  std::vector<cv::Point> pts, hull;
  for (const auto& p : landmarks) pts.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::convexHull(pts, hull);
  cv::fillConvexPoly(mask, hull, cv::Scalar(255), cv::LINE_8);
  return mask;
}

}  // namespace persona::eval
