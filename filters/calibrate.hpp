// calibrate: the driver's model built from the input's first seconds when none is given for a
// camera or a pipe (issue 4, DESIGN §1). The stage samples frames over a calibration window
// and shows each one with a "calibrating" overlay; then it builds the model in the background
// (a camera's frames keep flowing, still overlaid; a pipe's wait for it), caches it, makes the
// puppet stages for it and from then on hands every frame to them.
#pragma once

#include <atomic>
#include <functional>
#include <future>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "filters/stage.hpp"

namespace persona {

struct CalibrateParams {
  double seconds = 3;  ///< length of the calibration window (seconds of input)
  int frames = 30;     ///< frames sampled evenly over it for the build, at most
  /// Frames wait for the model at the end of the window (a pipe); otherwise they keep
  /// flowing with the overlay while it is built (a camera), and a build that fails (no
  /// usable face) starts a new window.
  bool wait = false;

  /// [run] calibration_seconds and build.max_frames_per_video; `wait` is the caller's.
  static CalibrateParams from_config(const Config& cfg);
};

class CalibrateStage : public Stage {
 public:
  /// What a build gives: the stages to run from then on, and what they refer to (the
  /// models), kept alive as long as they are.
  struct Built {
    std::shared_ptr<const void> models;
    std::vector<std::unique_ptr<Stage>> stages;
  };
  /// Builds the driver's model from the sampled frames (BGR) and makes the stages that run
  /// with it; called on a background thread. `cancel` is set when the stage is destroyed
  /// mid-build: the build should then throw soon.
  using BuildFn =
      std::function<Built(const std::vector<cv::Mat>& frames, const std::atomic<bool>& cancel)>;
  /// What those stages emit for a given input, known before they exist (the overlaid frames
  /// already have that format).
  using FormatFn = std::function<FrameFormat(const FrameFormat&)>;

  CalibrateStage(CalibrateParams params, BuildFn build, FormatFn format);
  /// Stops a build in progress and waits for it.
  ~CalibrateStage() override;

  std::string name() const override { return "calibrate"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

  /// True once the model is built and the puppet stages run.
  bool calibrated() const { return !stages_.empty(); }

 private:
  Built build(std::vector<cv::Mat> frames);
  void overlay(FrameRecord& frame, const std::string& text) const;

  CalibrateParams params_;
  BuildFn build_;
  FormatFn format_;
  FrameFormat input_, output_;
  int window_ = 1;  // frames in the window
  int seen_ = 0;    // frames of the current window so far
  std::vector<cv::Mat> frames_;
  std::atomic<bool> cancel_{false};
  std::future<Built> building_;
  std::shared_ptr<const void> models_;  // before stages_: they refer to it
  std::vector<std::unique_ptr<Stage>> stages_;
};

}  // namespace persona
