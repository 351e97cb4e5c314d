#include "filters/track.hpp"

#include <algorithm>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"

namespace persona {
namespace {

// iBUG 37, 38, 40, 41, 43, 44, 46, 47: the lids (36, 39, 42, 45 are the eyes' corners).
bool is_lid(int i) {
  return i > 36 && i < 48 && i != 39 && i != 42 && i != 45;
}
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
  p.cut = ShotCutParams::from_config(cfg);
  p.min_visible = cfg.real("track.min_visible", 0.0, 1.0);
  p.min_contrast = cfg.real("track.min_contrast", 0.0, 255.0);
  p.smooth = cfg.choice("track.smoothing", {"one_euro", "none"}) == "one_euro";
  p.euro.min_cutoff = cfg.real("track.min_cutoff_hz", 1e-3, 1e3);
  p.euro.beta = cfg.real("track.beta", 0.0, 1e3);
  p.euro.d_cutoff = cfg.real("track.d_cutoff_hz", 1e-3, 1e3);
  p.lid_euro = p.euro;
  p.lid_euro.min_cutoff = cfg.real("track.lid_min_cutoff_hz", 1e-3, 1e3);
  p.lid_euro.beta = cfg.real("track.lid_beta", 0.0, 1e3);
  p.mouth_euro = p.euro;
  p.mouth_euro.min_cutoff = cfg.real("track.mouth_min_cutoff_hz", 1e-3, 1e3);
  p.mouth_euro.beta = cfg.real("track.mouth_beta", 0.0, 1e3);
  return p;
}

TrackStage::TrackStage(const TrackParams& params)
    : params_(params), detector_(params.detect), cuts_(params.cut) {}

FrameFormat TrackStage::configure(const FrameFormat& input) {
  frame_dt_ = input.fps > 0 ? 1.0 / input.fps : 1.0 / 30;
  detector_.cancel_spread_search();
  cuts_.reset();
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

void TrackStage::lose() {
  last_.clear();
  box_ = cv::Rect();
  for (auto& f : filters_) f.reset();
  detector_.cancel_spread_search();
}

bool TrackStage::shows_face(const cv::Mat& image, const std::vector<cv::Point2f>& lm) const {
  // A face coming into the frame: its box as the detector draws it around these landmarks
  // must be inside as the tracking box must.
  const cv::Rect2f whole(0, 0, static_cast<float>(image.cols), static_cast<float>(image.rows));
  const cv::Rect2f face = detector_box(box_from_landmarks_, cv::boundingRect(lm));
  if ((face & whole).area() < params_.min_visible * face.area()) return false;
  // The face's area as seen: a black or flat frame gives a fit (the predictor always ends
  // somewhere) but nothing of a face.
  std::vector<cv::Point> hull;
  cv::convexHull(std::vector<cv::Point>(lm.begin(), lm.end()), hull);
  const cv::Rect box = cv::boundingRect(hull) & cv::Rect(0, 0, image.cols, image.rows);
  if (box.area() < 4) return false;
  cv::Mat1b mask(box.size(), uchar(0));
  for (auto& p : hull) p -= box.tl();
  cv::fillConvexPoly(mask, hull, 255);
  cv::Scalar mean, sd;
  cv::meanStdDev(image(box), mean, sd, mask);
  return (sd[0] + sd[1] + sd[2]) / 3 >= params_.min_contrast;
}

void TrackStage::process(FrameRecord& frame) {
  frame_index_ = frame.index;
  const cv::Mat& image = frame.image;  // BGR: a frame is converted to gray only to detect
  const cv::Rect whole(0, 0, image.cols, image.rows);
  std::optional<std::vector<cv::Point2f>> lm;

  // A new shot: whatever was followed is not in it; it is searched whole.
  if (cuts_.next(image) && !last_.empty()) lose();
  frame.new_track = last_.empty();
  if (last_.empty()) {
    // At the start and after a loss: the whole frame at full detection size, at once.
    ++full_detections_;
    last_full_ = frame.index;
    lm = detect_and_fit(image, whole, 0);
  } else {
    // A face leaving the frame is let go once its box is partly outside: the predictor (and
    // the detector) would squeeze it into what is left inside.
    if ((box_ & whole).area() < params_.min_visible * box_.area()) {
      lose();
      frame.landmarks.clear();
      frame.new_track = false;
      return;
    }
    lm = detector_.fit(image, box_);
    if (iou(cv::boundingRect(*lm), cv::boundingRect(last_)) < params_.min_overlap) {
      // The fit has drifted off the face: search a crop twice the box around it.
      ++crop_detections_;
      const cv::Rect crop =
          (box_ + cv::Size(box_.width, box_.height) - cv::Point(box_.width / 2, box_.height / 2)) &
          whole;
      lm = crop.area() > 0 ? detect_and_fit(image, crop, 0) : std::nullopt;
    }
  }
  if (lm && !last_.empty()) {
    last_ = *lm;
    switch (periodic_search(image)) {
      case Search::nothing_new:
        break;
      case Search::new_box:
        box_ = cv::Rect();  // a detection set it anew
        lm = last_;
        break;
      case Search::no_face:
        // Not even at reduced size: the whole frame at full size decides.
        ++full_detections_;
        lm = detect_and_fit(image, whole, 0);
        box_ = cv::Rect();
        break;
    }
  }
  if (!lm || !shows_face(image, *lm)) {
    lose();
    frame.landmarks.clear();
    frame.new_track = false;
    return;
  }
  last_ = *lm;
  // The fitting box follows the face only when it has moved: a box that changes with every
  // frame's landmark noise feeds that noise back into the next fit.
  const cv::Rect next = predicted_box();
  if (box_.area() == 0 || iou(cv::Rect2f(next), cv::Rect2f(box_)) < params_.box_hold_iou)
    box_ = next;
  frame.landmarks.resize(kLandmarks);
  for (int i = 0; i < kLandmarks; ++i) {
    cv::Point2f p = last_[i];
    if (params_.smooth) {
      // Lips and lids move fastest of all: they get their own, quicker cutoffs.
      const OneEuroParams& e = i >= kMouthFirst ? params_.mouth_euro
                               : is_lid(i)      ? params_.lid_euro
                                                : params_.euro;
      p.x = static_cast<float>(filters_[2 * i](p.x, frame_dt_, e));
      p.y = static_cast<float>(filters_[2 * i + 1](p.y, frame_dt_, e));
    }
    frame.landmarks[i] = p;
  }
}

TrackStage::Search TrackStage::periodic_search(const cv::Mat& image) {
  const cv::Rect whole(0, 0, image.cols, image.rows);
  if (!detector_.spread_search_running()) {
    // Begun so that its last step runs on the frame it is due.
    if (frame_index_ - last_full_ + params_.redetect_steps - 1 < params_.redetect_every)
      return Search::nothing_new;
    ++full_detections_;
    last_full_ = frame_index_ + params_.redetect_steps - 1;
    cv::Mat1b gray;
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
    detector_.begin_spread_search(gray, params_.redetect_max_side, params_.redetect_steps);
    search_box_ = box_ & whole;
    search_landmarks_ = cv::boundingRect(last_);
  }
  const auto found = detector_.spread_search_step();
  if (!found) return Search::nothing_new;
  if (found->empty()) return Search::no_face;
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
  if (box.area() == 0) return Search::nothing_new;
  last_ = detector_.fit(image, box);
  box_from_landmarks_ = relative_box(box, cv::boundingRect(last_));
  return Search::new_box;
}

}  // namespace persona
