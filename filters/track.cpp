#include "filters/track.hpp"

#include <algorithm>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"

namespace persona {
namespace {

constexpr int kMouthFirst = 48;  // iBUG 48-67: outer and inner lips

double iou(const cv::Rect2f& a, const cv::Rect2f& b) {
  const double inter = (a & b).area();
  return inter / std::max(1e-9, a.area() + b.area() - inter);
}

// A detector's box relative to the bounding box of the landmarks fitted in it, and back.
cv::Rect2f relative_box(const cv::Rect& box, const cv::Rect2f& lb) {
  return {(box.x - lb.x) / lb.width, (box.y - lb.y) / lb.height, box.width / lb.width,
          box.height / lb.height};
}
cv::Rect2f detector_box(const cv::Rect2f& relative, const cv::Rect2f& lb) {
  return {lb.x + relative.x * lb.width, lb.y + relative.y * lb.height, relative.width * lb.width,
          relative.height * lb.height};
}

}  // namespace

TrackParams TrackParams::from_config(const Config& cfg) {
  TrackParams p;
  p.detect = DetectorParams::from_config(cfg);
  p.redetect_every = static_cast<int>(cfg.integer("track.redetect_every", 1, 100000));
  p.redetect_max_side = static_cast<int>(cfg.integer("track.redetect_max_side", 80, 8192));
  p.redetect_steps = static_cast<int>(cfg.integer("track.redetect_steps", 1, 16));
  p.min_overlap = cfg.real("track.min_overlap", 0.0, 1.0);
  p.box_hold_iou = cfg.real("track.box_hold_iou", 0.0, 1.0);
  p.smooth = cfg.choice("track.smoothing", {"one_euro", "none"}) == "one_euro";
  p.euro.min_cutoff = cfg.real("track.min_cutoff_hz", 1e-3, 1e3);
  p.euro.beta = cfg.real("track.beta", 0.0, 1e3);
  p.euro.d_cutoff = cfg.real("track.d_cutoff_hz", 1e-3, 1e3);
  p.mouth_euro = p.euro;
  p.mouth_euro.min_cutoff = cfg.real("track.mouth_min_cutoff_hz", 1e-3, 1e3);
  p.mouth_euro.beta = cfg.real("track.mouth_beta", 0.0, 1e3);
  return p;
}

TrackStage::TrackStage(const TrackParams& params) : params_(params), detector_(params.detect) {}

FrameFormat TrackStage::configure(const FrameFormat& input) {
  frame_dt_ = input.fps > 0 ? 1.0 / input.fps : 1.0 / 30;
  detector_.cancel_spread_search();
  last_.clear();
  box_ = {};
  box_from_landmarks_ = {};
  last_full_ = kNeverSearched;
  search_box_ = {};
  search_landmarks_ = {};
  filters_ = {};
  full_detections_ = crop_detections_ = 0;
  frame_index_ = 0;
  several_faces_said_ = false;
  return input;
}

std::optional<std::vector<cv::Point2f>> TrackStage::detect_and_fit(const cv::Mat& image,
                                                                   const cv::Rect& area,
                                                                   int max_side) {
  // The detector works on gray; the fit reads the frame itself.
  cv::Mat1b gray;
  cv::cvtColor(image(area), gray, cv::COLOR_BGR2GRAY);
  auto boxes = detector_.detect(gray, max_side);
  if (boxes.empty()) return std::nullopt;
  say_faces(boxes.size());
  // The largest face, consistently (as persona build does).
  cv::Rect box =
      *std::max_element(boxes.begin(), boxes.end(),
                        [](const cv::Rect& a, const cv::Rect& b) { return a.area() < b.area(); });
  box += area.tl();
  auto lm = detector_.fit(image, box);
  // Remember where the detector's box sits relative to the landmarks, to predict the next.
  box_from_landmarks_ = relative_box(box, cv::boundingRect(lm));
  return lm;
}

void TrackStage::say_faces(std::size_t faces) {
  if (faces < 2 || several_faces_said_) return;
  several_faces_said_ = true;
  std::fprintf(stderr, "persona: track: %zu faces in frame %lld; following the largest\n", faces,
               static_cast<long long>(frame_index_));
}

cv::Rect TrackStage::predicted_box() const {
  return cv::Rect(detector_box(box_from_landmarks_, cv::boundingRect(last_)));
}

void TrackStage::process(FrameRecord& frame) {
  frame_index_ = frame.index;
  const cv::Mat& image = frame.image;  // BGR: a frame is converted to gray only to detect
  const cv::Rect whole(0, 0, image.cols, image.rows);
  std::optional<std::vector<cv::Point2f>> lm;

  if (last_.empty()) {
    // At the start and after a loss: the whole frame at full detection size, at once.
    ++full_detections_;
    last_full_ = frame.index;
    lm = detect_and_fit(image, whole, 0);
  } else {
    const cv::Rect box = box_ & whole;
    lm = detector_.fit(image, box);
    if (iou(cv::boundingRect(*lm), cv::boundingRect(last_)) < params_.min_overlap) {
      // The fit has drifted off the face: search a crop twice the box around it.
      ++crop_detections_;
      const cv::Rect crop =
          (box + cv::Size(box.width, box.height) - cv::Point(box.width / 2, box.height / 2)) &
          whole;
      lm = crop.area() > 0 ? detect_and_fit(image, crop, 0) : std::nullopt;
    }
  }

  if (!lm) {
    last_.clear();
    box_ = cv::Rect();
    frame.landmarks.clear();
    for (auto& f : filters_) f.reset();
    detector_.cancel_spread_search();
    return;
  }
  last_ = *lm;
  if (periodic_search(image)) box_ = cv::Rect();  // a detection sets the box anew
  // The fitting box follows the face only when it has moved: a box that changes with every
  // frame's landmark noise feeds that noise back into the next fit.
  const cv::Rect next = predicted_box();
  if (box_.area() == 0 || iou(cv::Rect2f(next), cv::Rect2f(box_)) < params_.box_hold_iou)
    box_ = next;
  frame.landmarks.resize(kLandmarks);
  for (int i = 0; i < kLandmarks; ++i) {
    cv::Point2f p = last_[i];
    if (params_.smooth) {
      // The lips move fastest of all: they get their own, quicker cutoff.
      const OneEuroParams& e = i >= kMouthFirst ? params_.mouth_euro : params_.euro;
      p.x = static_cast<float>(filters_[2 * i](p.x, frame_dt_, e));
      p.y = static_cast<float>(filters_[2 * i + 1](p.y, frame_dt_, e));
    }
    frame.landmarks[i] = p;
  }
}

bool TrackStage::periodic_search(const cv::Mat& image) {
  const cv::Rect whole(0, 0, image.cols, image.rows);
  if (!detector_.spread_search_running()) {
    // Begun so that its last step runs on the frame it is due.
    if (frame_index_ - last_full_ + params_.redetect_steps - 1 < params_.redetect_every)
      return false;
    ++full_detections_;
    last_full_ = frame_index_ + params_.redetect_steps - 1;
    cv::Mat1b gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    detector_.begin_spread_search(gray, params_.redetect_max_side, params_.redetect_steps);
    search_box_ = box_ & whole;
    search_landmarks_ = cv::boundingRect(last_);
  }
  const auto found = detector_.spread_search_step();
  if (!found || found->empty()) return false;
  say_faces(found->size());
  const cv::Rect largest =
      *std::max_element(found->begin(), found->end(),
                        [](const cv::Rect& a, const cv::Rect& b) { return a.area() < b.area(); });
  // Compared with the box the face followed was fitted in on the frame the search began with.
  const double overlap = iou(cv::Rect2f(largest), cv::Rect2f(search_box_));
  cv::Rect box;
  if (overlap >= params_.min_overlap) {
    // The face followed is the largest: its box set anew from the detector's, moved with the
    // face since the search began. A box left to follow the landmarks alone can drift (a
    // mouth opened wide stretches it, and the fit shrinks in the stretched box).
    const cv::Rect2f now = cv::boundingRect(last_);
    const cv::Point2f moved =
        (now.tl() + now.br() - search_landmarks_.tl() - search_landmarks_.br()) / 2;
    box = (largest + cv::Point(cvRound(moved.x), cvRound(moved.y))) & whole;
  } else {
    // A larger face elsewhere: follow it, with smoothing started afresh (another face's
    // landmarks are no history for it). Its box is a frame or two old; the fit absorbs that.
    box = largest & whole;
    for (auto& f : filters_) f.reset();
  }
  if (box.area() == 0) return false;
  last_ = detector_.fit(image, box);
  box_from_landmarks_ = relative_box(box, cv::boundingRect(last_));
  return true;
}

}  // namespace persona
