// Face detection (dlib HOG) and the 68 iBUG landmarks (dlib's shape predictor).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona {

struct DetectorParams {
  std::string landmark_model;  ///< dlib shape_predictor_68_face_landmarks.dat
  int detect_max_side = 640;   ///< photos are scaled down to this for detection
  int upsample = 0;            ///< HOG pyramid upsampling steps

  static DetectorParams from_config(const Config& cfg);
};

struct FaceDetection {
  cv::Rect box;                        ///< the largest face, photo pixels
  std::vector<cv::Point2f> landmarks;  ///< its 68 landmarks, photo pixels
  int faces = 0;                       ///< how many faces the detector found
};

/// The landmark model is loaded once and shared; each thread uses its own detector (dlib's
/// HOG scanner keeps scratch state), made by detector().
class FaceDetector {
 public:
  /// Loads the landmark model; throws std::runtime_error naming the file if it cannot.
  explicit FaceDetector(const DetectorParams& params);
  ~FaceDetector();
  FaceDetector(FaceDetector&&) noexcept;

  /// Detects faces in a gray photo and fits landmarks to the largest; nullopt if none.
  /// Not thread-safe: use one FaceDetector per thread, copies share the landmark model.
  std::optional<FaceDetection> detect_largest(const cv::Mat1b& gray);
  /// Fits the 68 landmarks inside a face box, in a gray or BGR photo (thread-safe; see
  /// ShapePredictor::fit).
  std::vector<cv::Point2f> fit(const cv::Mat& image, const cv::Rect& box) const;
  /// Detects all faces (boxes in photo pixels), on a copy scaled so its longer side is at
  /// most max_side (0: the configured detect_max_side).
  std::vector<cv::Rect> detect(const cv::Mat1b& gray, int max_side = 0);

  /// Begins a search of this frame spread over `steps` calls of spread_search_step(), so
  /// that no frame pays for all of it: the HOG pyramid of detect(gray, max_side) split by
  /// levels into `steps` runs of about the same cost (pixels), ascending (fewer runs when
  /// the levels cannot be shared out so: the largest is a third of the search). Beginning a
  /// search drops one under way.
  void begin_spread_search(const cv::Mat1b& gray, int max_side, int steps);
  /// True from begin_spread_search() until its last step has run or it is cancelled.
  bool spread_search_running() const;
  void cancel_spread_search();
  /// Runs the search's next step. After the last, returns the boxes detect() finds in the
  /// frame the search began with, to the pixel; nullopt before.
  std::optional<std::vector<cv::Rect>> spread_search_step();

  /// A detector for another thread, sharing this one's landmark model.
  FaceDetector clone() const;

 private:
  struct Impl;
  FaceDetector() = default;
  std::unique_ptr<Impl> impl_;
};

}  // namespace persona
