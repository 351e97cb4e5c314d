#include "face/face_detector.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgproc.hpp>

#include "face/shape_predictor.hpp"

namespace persona {
namespace {

using Scanner = dlib::frontal_face_detector::image_scanner_type;
using Pyramid = Scanner::pyramid_type;
using Window = std::pair<double, dlib::rectangle>;  // a window's score and detection-image box

}  // namespace

// A search spread over frames: its detection image, the pyramid levels each step runs, the
// level the pyramid has been built to, and what the steps run so far found, per detector.
struct SpreadSearch {
  dlib::array2d<unsigned char> image;  // the pyramid's level 0 (a copy: the frame moves on)
  double scale = 1;
  int upsample = 0;
  std::vector<unsigned long> ends;  // step s runs levels [ends[s - 1], ends[s])
  int next = -1;                    // the next step; -1: no search under way
  unsigned long built = 0;          // `level` holds the pyramid's level `built` (0: image)
  dlib::array2d<unsigned char> level, scratch;
  std::vector<std::vector<Window>> found;
};

struct FaceDetector::Impl {
  DetectorParams params;
  dlib::frontal_face_detector hog = dlib::get_frontal_face_detector();
  std::shared_ptr<const ShapePredictor> predictor;
  // The spread search runs dlib's detectors a level at a time, with the filter banks dlib
  // builds from their weights on every call made once, and their thresholds.
  std::vector<Scanner::fhog_filterbank> banks;
  std::vector<double> thresholds;
  SpreadSearch spread;

  void build_banks() {
    const Scanner& scanner = hog.get_scanner();
    for (unsigned long i = 0; i < hog.num_detectors(); ++i) {
      banks.push_back(scanner.build_fhog_filterbank(hog.get_w(i)));
      thresholds.push_back(hog.get_w(i)(scanner.get_num_dimensions()));
    }
  }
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
  impl_->build_banks();
}

FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;

FaceDetector FaceDetector::clone() const {
  FaceDetector d;
  d.impl_ = std::make_unique<Impl>();
  d.impl_->params = impl_->params;
  d.impl_->predictor = impl_->predictor;
  d.impl_->banks = impl_->banks;
  d.impl_->thresholds = impl_->thresholds;
  return d;
}

namespace {

// The scale of detection and the copy of the photo detect() searches.
double detection_scale(cv::Size photo, int max_side) {
  return std::min(1.0, max_side / static_cast<double>(std::max(photo.width, photo.height)));
}
cv::Mat1b detection_image(const cv::Mat1b& gray, double scale) {
  cv::Mat1b small = gray;
  if (scale < 1) cv::resize(gray, small, cv::Size(), scale, scale, cv::INTER_AREA);
  return small;
}
// A box found in the detection image, `upsample` times upsampled, in photo pixels.
cv::Rect photo_box(dlib::rectangle r, double scale, int upsample) {
  if (upsample > 0) {
    const double f = std::pow(2.0, upsample);
    r = dlib::rectangle(static_cast<long>(r.left() / f), static_cast<long>(r.top() / f),
                        static_cast<long>(r.right() / f), static_cast<long>(r.bottom() / f));
  }
  return {cv::Point(static_cast<int>(r.left() / scale), static_cast<int>(r.top() / scale)),
          cv::Point(static_cast<int>((r.right() + 1) / scale),
                    static_cast<int>((r.bottom() + 1) / scale))};
}

}  // namespace

std::vector<cv::Rect> FaceDetector::detect(const cv::Mat1b& gray, int max_side) {
  const double scale =
      detection_scale(gray.size(), max_side > 0 ? max_side : impl_->params.detect_max_side);
  const cv::Mat1b small = detection_image(gray, scale);
  dlib::cv_image<unsigned char> img(small);
  std::vector<dlib::rectangle> found;
  const int upsample = impl_->params.upsample;
  if (upsample == 0) {
    found = impl_->hog(img);
  } else {
    dlib::array2d<unsigned char> up;
    dlib::assign_image(up, img);
    for (int i = 0; i < upsample; ++i) dlib::pyramid_up(up);
    found = impl_->hog(up);
  }
  std::vector<cv::Rect> boxes;
  for (const auto& r : found) boxes.push_back(photo_box(r, scale, upsample));
  return boxes;
}

namespace {

// The levels of dlib's pyramid for a detection image of this size, as scan_fhog_pyramid
// counts them, split into `steps` runs of about the same number of pixels: the ends of
// the runs (fewer runs when the levels cannot be shared out so).
std::vector<unsigned long> split_levels(const Scanner& scanner, cv::Size image, int steps) {
  Pyramid pyr;
  std::vector<double> running;  // pixels of levels 0..l
  dlib::rectangle rect(image.width, image.height);
  do {
    running.push_back((running.empty() ? 0 : running.back()) + static_cast<double>(rect.area()));
    rect = pyr.rect_down(rect);
  } while (rect.width() >= scanner.get_min_pyramid_layer_width() &&
           rect.height() >= scanner.get_min_pyramid_layer_height() &&
           running.size() < scanner.get_max_pyramid_levels());
  const unsigned long levels = running.size();
  std::vector<unsigned long> ends;
  for (int k = 1; k < steps; ++k) {
    // The end after the last one whose running total is nearest this run's share.
    const double target = running.back() * k / steps;
    unsigned long best = ends.empty() ? 1 : ends.back() + 1;
    for (unsigned long e = best + 1; e < levels; ++e)
      if (std::abs(running[e - 1] - target) < std::abs(running[best - 1] - target)) best = e;
    if (best >= levels) break;
    ends.push_back(best);
  }
  ends.push_back(levels);
  return ends;
}

}  // namespace

// dlib's object_detector<scan_fhog_pyramid>::operator() taken apart by pyramid level: the same
// levels, filters, thresholds, order of windows and non-maximum suppression, so that the steps
// together find what one call finds.
void FaceDetector::begin_spread_search(const cv::Mat1b& gray, int max_side, int steps) {
  assert(steps >= 1 && max_side > 0);
  Impl& d = *impl_;
  SpreadSearch& s = d.spread;
  s.scale = detection_scale(gray.size(), max_side);
  s.upsample = d.params.upsample;
  dlib::assign_image(s.image, dlib::cv_image<unsigned char>(detection_image(gray, s.scale)));
  for (int i = 0; i < s.upsample; ++i) dlib::pyramid_up(s.image);
  s.ends = split_levels(d.hog.get_scanner(),
                        {static_cast<int>(s.image.nc()), static_cast<int>(s.image.nr())}, steps);
  s.next = 0;
  s.built = 0;
  s.found.assign(d.banks.size(), {});
}

bool FaceDetector::spread_search_running() const {
  return impl_->spread.next >= 0;
}
void FaceDetector::cancel_spread_search() {
  impl_->spread.next = -1;
}

std::optional<std::vector<cv::Rect>> FaceDetector::spread_search_step() {
  Impl& d = *impl_;
  SpreadSearch& s = d.spread;
  assert(s.next >= 0);
  const Scanner& scanner = d.hog.get_scanner();
  const auto& fe = scanner.get_feature_extractor();
  const long cell = static_cast<long>(scanner.get_cell_size());
  const long rows_pad = static_cast<long>(scanner.get_fhog_window_height());
  const long cols_pad = static_cast<long>(scanner.get_fhog_window_width());
  const long box_rows = rows_pad - 2 * static_cast<long>(scanner.get_padding());
  const long box_cols = cols_pad - 2 * static_cast<long>(scanner.get_padding());
  Pyramid pyr;
  dlib::array<dlib::array2d<float>> feats;
  dlib::array2d<float> saliency;

  const unsigned long first = s.next == 0 ? 0 : s.ends[s.next - 1], end = s.ends[s.next];
  for (unsigned long l = first; l < end; ++l) {
    // The pyramid as create_fhog_pyramid builds it: each level from the one above.
    for (; s.built < l; ++s.built) {
      if (s.built == 0)
        pyr(s.image, s.level);
      else
        pyr(s.level, s.scratch), dlib::swap(s.level, s.scratch);
    }
    fe(l == 0 ? s.image : s.level, feats, cell, rows_pad, cols_pad);
    for (std::size_t i = 0; i < d.banks.size(); ++i) {
      const dlib::rectangle area = dlib::impl::apply_filters_to_fhog(d.banks[i], feats, saliency);
      for (long r = area.top(); r <= area.bottom(); ++r)
        for (long c = area.left(); c <= area.right(); ++c) {
          if (saliency[r][c] < d.thresholds[i]) continue;
          dlib::rectangle rect = fe.feats_to_image(
              dlib::centered_rect(dlib::point(c, r), box_cols, box_rows), cell, rows_pad, cols_pad);
          rect = pyr.rect_up(rect, l);
          s.found[i].emplace_back(saliency[r][c], rect);
        }
    }
  }
  if (++s.next < static_cast<int>(s.ends.size())) return std::nullopt;
  s.next = -1;

  // As object_detector: each detector's windows by score, all of them by confidence, then
  // the non-maximum suppression of its overlap tester. The sorts see the sequences dlib's
  // see, so they order ties alike.
  std::vector<dlib::rect_detection> all;
  for (std::size_t i = 0; i < s.found.size(); ++i) {
    auto& w = s.found[i];
    std::sort(w.rbegin(), w.rend(),
              [](const Window& a, const Window& b) { return a.first < b.first; });
    for (const Window& x : w) all.push_back({x.first - d.thresholds[i], i, x.second});
  }
  if (s.found.size() > 1) std::sort(all.rbegin(), all.rend());
  const dlib::test_box_overlap& overlaps = d.hog.get_overlap_tester();
  std::vector<dlib::rect_detection> kept;
  for (const auto& c : all)
    if (std::none_of(kept.begin(), kept.end(),
                     [&](const dlib::rect_detection& k) { return overlaps(k.rect, c.rect); }))
      kept.push_back(c);
  std::vector<cv::Rect> faces;
  for (const auto& c : kept) faces.push_back(photo_box(c.rect, s.scale, s.upsample));
  return faces;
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
