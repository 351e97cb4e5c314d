// track: the driver's 68 landmarks in every frame (DESIGN §4.2). Detection is expensive, so
// the full frame is searched only at the start, after a loss and periodically at reduced
// resolution (a face may appear elsewhere), that search spread over a few frames so that no
// frame pays for all of it; otherwise the landmarks are fitted in a box predicted from the
// previous frame's, with a re-detection in a crop around it when the fit degrades. The
// landmarks are smoothed over time with One Euro filters. With several faces in view the
// largest is followed (as persona build keeps the largest), said once on stderr.
// The tracker lets go: the face is lost on a shot cut (src/video/shot_cut.hpp: the frame is
// searched afresh, and the track after it starts anew), when its area is flat (a cut or fade
// to black), when the periodic search and a full-size search of the frame both find no face,
// and once its box reaches outside the frame (the landmark fit would squeeze it into the part
// still inside: the puppet is let go rather than stretched).
#pragma once

#include <array>
#include <optional>

#include "config/config.hpp"
#include "face/face_detector.hpp"
#include "filters/stage.hpp"
#include "math/one_euro.hpp"
#include "video/shot_cut.hpp"

namespace persona {

struct TrackParams {
  DetectorParams detect;
  int redetect_every = 30;      ///< frames between full-frame searches while tracking
  int redetect_max_side = 320;  ///< image size of the periodic full-frame search
  int redetect_steps = 3;       ///< frames the periodic search is spread over
  double min_overlap = 0.5;     ///< IoU of the landmarks' box with the previous frame's below
                                ///< which the fit has degraded
  double box_hold_iou = 0.9;    ///< the fitting box moves when the face's box overlaps it less
  ShotCutParams cut;            ///< a new shot: the track starts anew
  double min_visible = 0.99;    ///< share of the face's box inside the frame, at least
  double min_contrast = 2.0;    ///< standard deviation of the colour channels inside the
                                ///< landmarks' hull (0-255), at least
  bool smooth = true;
  OneEuroParams euro;        ///< for the jaw, brows, nose and eye corners
  OneEuroParams lid_euro;    ///< for the eyelids (iBUG 37, 38, 40, 41, 43, 44, 46, 47)
  OneEuroParams mouth_euro;  ///< for the lips (iBUG 48-67)

  static TrackParams from_config(const Config& cfg);
};

class TrackStage : public Stage {
 public:
  explicit TrackStage(const TrackParams& params);
  std::string name() const override { return "track"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

  /// How often the tracker had to search, for statistics and tests.
  int full_detections() const { return full_detections_; }
  int crop_detections() const { return crop_detections_; }

 private:
  std::optional<std::vector<cv::Point2f>> detect_and_fit(const cv::Mat& image, const cv::Rect& area,
                                                         int max_side);
  cv::Rect predicted_box() const;
  enum class Search { nothing_new, new_box, no_face };
  /// Runs this frame's share of the periodic search, begun when it is due: not due, running
  /// or nothing found to change; done and the fitting box set anew (last_ fitted in it); or
  /// done without any face in the frame.
  Search periodic_search(const cv::Mat& image);
  /// Whether fitted landmarks show a face: on a textured area, not a flat one.
  bool shows_face(const cv::Mat& image, const std::vector<cv::Point2f>& lm) const;
  /// Forgets the face followed: the next frame is searched whole.
  void lose();
  void say_faces(std::size_t faces);

  TrackParams params_;
  FaceDetector detector_;
  ShotCutDetector cuts_;
  double frame_dt_ = 1.0 / 30;
  std::vector<cv::Point2f> last_;  // the last unsmoothed landmarks; empty when lost
  cv::Rect box_;                   // where landmarks are fitted while tracking
  cv::Rect2f box_from_landmarks_;  // detector box relative to the landmarks' bounding box
  static constexpr std::int64_t kNeverSearched = -1'000'000;
  std::int64_t last_full_ = kNeverSearched;  // the frame the last full search was due on
  cv::Rect search_box_;          // the fitting box on the frame the periodic search began on
  cv::Rect2f search_landmarks_;  // the landmarks' box on that frame
  std::array<OneEuroFilter, 2 * 68> filters_;
  int full_detections_ = 0, crop_detections_ = 0;
  std::int64_t frame_index_ = 0;     // of the frame being processed, for messages
  bool several_faces_said_ = false;  // "N faces ... following the largest" is said once
};

}  // namespace persona
