#include "filters/no_face.hpp"

#include <cmath>

#include "render/multiband_blend.hpp"

namespace persona {

NoFaceParams NoFaceParams::from_config(const Config& cfg) {
  NoFaceParams p;
  const std::string policy = cfg.choice("run.no_face", {"hold", "driver", "blank"});
  p.policy = policy == "hold"     ? NoFacePolicy::hold
             : policy == "driver" ? NoFacePolicy::driver
                                  : NoFacePolicy::blank;
  p.hold_max_s = cfg.real("run.hold_max_s", 0.0, 3600.0);
  return p;
}

void HeldFace::configure(double fps) {
  max_frames_ = static_cast<int>(std::lround(params_.hold_max_s * (fps > 0 ? fps : 30)));
  since_face_ = 0;
  at_ = {};
}

void HeldFace::keep(const cv::Rect& at, const cv::Mat3f& colour, const cv::Mat1f& coverage) {
  if (!keeps()) return;
  at_ = at;
  colour.copyTo(colour_);
  coverage.copyTo(coverage_);
  since_face_ = 0;
}

void HeldFace::show(cv::Mat3b& panel) {
  if (params_.policy == NoFacePolicy::blank) {
    panel.setTo(cv::Scalar::all(0));
    return;
  }
  if (params_.policy == NoFacePolicy::driver || at_.empty()) return;
  if (++since_face_ > max_frames_ || (at_ & cv::Rect(0, 0, panel.cols, panel.rows)) != at_) {
    at_ = {};  // held long enough (or a new frame size): the driver from now on
    return;
  }
  cv::Mat3b held = panel(at_);
  alpha_blend(colour_, coverage_, held);
}

}  // namespace persona
