#include "filters/calibrate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace persona {

CalibrateParams CalibrateParams::from_config(const Config& cfg) {
  CalibrateParams p;
  p.seconds = cfg.real("run.calibration_seconds", 0.1, 600.0);
  p.frames = static_cast<int>(cfg.integer("build.max_frames_per_video", 1, 100000));
  return p;
}

CalibrateStage::CalibrateStage(CalibrateParams params, BuildFn build, FormatFn format)
    : params_(params), build_(std::move(build)), format_(std::move(format)) {}

CalibrateStage::~CalibrateStage() {
  cancel_ = true;
  if (building_.valid()) building_.wait();
}

FrameFormat CalibrateStage::configure(const FrameFormat& input) {
  input_ = input;
  output_ = format_(input);
  // Seconds of input, counted in frames: a pipe delivers them faster than real time.
  const double fps = input.fps > 0 ? input.fps : 30;
  window_ = std::max(1, static_cast<int>(std::lround(params_.seconds * fps)));
  for (auto& s : stages_) s->configure(input);
  return output_;
}

CalibrateStage::Built CalibrateStage::build(std::vector<cv::Mat> frames) {
  Built b = build_(frames, cancel_);
  FrameFormat f = input_;
  for (auto& s : b.stages) f = s->configure(f);
  if (f.width != output_.width || f.height != output_.height)
    throw std::logic_error("calibrate: the stages emit " + std::to_string(f.width) + "x" +
                           std::to_string(f.height) + ", not the promised " +
                           std::to_string(output_.width) + "x" + std::to_string(output_.height));
  return b;
}

void CalibrateStage::overlay(FrameRecord& frame, const std::string& text) const {
  // The driver as it is (tiled when the puppet stages' output is larger, as side by side),
  // with the text in a dark band at the top.
  cv::Mat out(output_.height, output_.width, CV_8UC3, cv::Scalar::all(0));
  const cv::Mat& in = frame.image;
  for (int y = 0; y + in.rows <= out.rows; y += in.rows)
    for (int x = 0; x + in.cols <= out.cols; x += in.cols)
      in.copyTo(out(cv::Rect(x, y, in.cols, in.rows)));
  const double scale = std::max(0.5, out.rows / 600.0);
  const int thickness = std::max(1, out.rows / 300);
  int base = 0;
  const cv::Size t = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &base);
  const int pad = std::max(4, t.height / 2);
  cv::Mat band = out(cv::Rect(0, 0, out.cols, std::min(out.rows, t.height + base + 2 * pad)));
  band *= 0.35;
  cv::putText(out, text, {pad, pad + t.height}, cv::FONT_HERSHEY_SIMPLEX, scale, {255, 255, 255},
              thickness, cv::LINE_AA);
  frame.image = out;
}

void CalibrateStage::process(FrameRecord& frame) {
  if (!stages_.empty()) {
    for (auto& s : stages_) s->process(frame);
    return;
  }
  if (building_.valid()) {
    using namespace std::chrono_literals;
    if (params_.wait || building_.wait_for(0s) == std::future_status::ready) {
      try {
        Built b = building_.get();
        models_ = std::move(b.models);
        stages_ = std::move(b.stages);
      } catch (const std::runtime_error& e) {
        if (params_.wait) throw;
        // A camera: nobody usable in front of it yet; calibrate again.
        std::fprintf(stderr, "persona run: calibration failed (%s); calibrating again\n", e.what());
        seen_ = 0;
      }
      if (!stages_.empty()) {
        std::fprintf(stderr, "persona run: calibrated; the puppet follows from frame %lld\n",
                     static_cast<long long>(frame.index));
        for (auto& s : stages_) s->process(frame);
        return;
      }
    } else {
      overlay(frame, "calibrating: building the model");
      return;
    }
  }
  // Collecting: params_.frames samples spread evenly over the window (every frame of a
  // shorter one).
  if (seen_ == 0) frames_.clear();
  const long n = params_.frames;
  if (seen_ * n / window_ != (seen_ + 1) * n / window_) frames_.push_back(frame.image.clone());
  ++seen_;
  const double fps = input_.fps > 0 ? input_.fps : 30;
  const int left = static_cast<int>(std::ceil((window_ - seen_) / fps));
  overlay(frame, "calibrating " + std::to_string(left) + " s");
  if (seen_ == window_) {
    std::fprintf(stderr,
                 "persona run: building the driver's model from %zu frames of the first %g s\n",
                 frames_.size(), params_.seconds);
    building_ = std::async(std::launch::async, [this, f = std::move(frames_)]() mutable {
      return build(std::move(f));
    });
    frames_.clear();
  }
}

}  // namespace persona
