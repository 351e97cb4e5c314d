// What the render stages show on a frame without a face (run.no_face): the driver's frame as
// it is (a puppet only ever appears over a face), a blank frame, or `hold`: the last puppet
// face laid over the live frame, for at most run.hold_max_s, then the driver's frame. Holding
// the face and not the frame keeps a transcoded clip's faceless shots moving, and covers a
// tracker's brief loss on a camera.
#pragma once

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona {

enum class NoFacePolicy { hold, driver, blank };

struct NoFaceParams {
  NoFacePolicy policy = NoFacePolicy::driver;
  double hold_max_s = 1.0;  ///< `hold`: longest a face is held after the last frame with one

  /// [run] no_face and hold_max_s.
  static NoFaceParams from_config(const Config& cfg);
};

/// The last puppet face as a layer (its colour and coverage where it was drawn), and how long
/// it may still be held.
class HeldFace {
 public:
  explicit HeldFace(const NoFaceParams& params) : params_(params) {}
  /// A new stream at `fps` (<= 0: unknown, 30 assumed): nothing held.
  void configure(double fps);
  /// Whether frames with a face should be kept (only `hold` needs them).
  bool keeps() const { return params_.policy == NoFacePolicy::hold; }
  /// Whether show() may change a frame (`driver` shows it as it is).
  bool alters() const { return params_.policy != NoFacePolicy::driver; }
  /// A frame with a face: its face as drawn at `at` (colour 0-255, coverage 0-1).
  void keep(const cv::Rect& at, const cv::Mat3f& colour, const cv::Mat1f& coverage);
  /// A frame without a face: `panel` (the live frame, or the `face` mode's background) as the
  /// policy shows it.
  void show(cv::Mat3b& panel);

 private:
  NoFaceParams params_;
  int max_frames_ = 30;  // hold_max_s in frames
  int since_face_ = 0;   // frames without a face since the one kept
  cv::Rect at_;          // empty: nothing held
  cv::Mat3f colour_;
  cv::Mat1f coverage_;
};

}  // namespace persona
