// The per-frame record `persona eval` keeps of a run, and the report made from it: the
// figures of issue 6 under stable JSON keys. Everything here is plain data, so the tests
// build records with known answers and check the report.
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "eval/metrics.hpp"
#include "eval/realism.hpp"
#include "geometry/pose.hpp"

namespace persona::eval {

inline constexpr double kNotMeasured = std::numeric_limits<double>::quiet_NaN();

/// One video's face in one frame.
struct FaceFrame {
  bool found = false;
  std::vector<cv::Point2f> grid_landmarks;  ///< 68 on the canonical grid
  Pose pose;
  double motion = kNotMeasured;    ///< mean abs change from the previous frame, face region
  double flicker = kNotMeasured;   ///< temporal high-pass of the face detail at this frame
  double contrast = kNotMeasured;  ///< mean gradient magnitude where `motion` was measured
  double detail = kNotMeasured;    ///< RMS of the face detail where `flicker` was measured
};

struct FrameRecord {
  double pts = 0;
  FaceFrame driver, output;
  double identity_puppet = kNotMeasured, identity_driver = kNotMeasured;  ///< distances
  Fidelity self{kNotMeasured, kNotMeasured};                              ///< output vs reference
  Fidelity baseline{kNotMeasured, kNotMeasured};  ///< baseline 1 vs reference
  Fidelity mouth{kNotMeasured, kNotMeasured};     ///< output vs reference, mouth region only
  SeamEnergy seam;                  ///< across the border of the region the output replaced
  double colour_de = kNotMeasured;  ///< the colour step at that border, output minus driver
  double highlight = kNotMeasured;  ///< share of the output face's pixels standing out
};

/// Frame-to-frame motion and flicker of one video, fed frame by frame in order.
class StabilityStream {
 public:
  StabilityStream(const cv::Mat1b& face_mask, double detail_sigma);
  /// Next frame: its gray image and, when a face was found, its face region and its
  /// canonical texture with visibility (empty otherwise). Returns this frame's motion and
  /// the flicker of the frame before it (which needed this one).
  struct Step {
    double motion = kNotMeasured, previous_flicker = kNotMeasured;
    double contrast = kNotMeasured, previous_detail = kNotMeasured;  ///< what they scale with
  };
  Step push(const cv::Mat1b& gray, const cv::Mat1b& region, const cv::Mat3b& texture,
            const cv::Mat1b& visible);

 private:
  cv::Mat1b face_mask_;
  double sigma_;
  cv::Mat1b prev_gray_, prev_region_;
  std::array<cv::Mat1f, 2> detail_;  // the last two frames' detail (empty: no face)
  std::array<cv::Mat1b, 2> visible_;
};

struct EvalParams {
  double still_std = 0.002;   ///< an expression series flatter than this is "still"
  double still_ratio = 0.15;  ///< an output moving less than this x the driver is frozen

  static EvalParams from_config(const Config& cfg);
};

/// What eval knows of the run beyond the frames: counts from the videos and, when the run's
/// --stats JSON was given, its own counts.
struct RunCounts {
  long driver_frames = 0, output_frames = 0, reference_frames = 0;
  std::optional<long> stats_dropped, stats_fallback;
  bool identity = false;                   ///< a recogniser scored the output
  bool reference = false;                  ///< --reference was given
  double photos_highlight = kNotMeasured;  ///< the puppet's photos' own highlight share
};

/// The report: the stable keys of issue 6 plus details, "flags" (what makes a figure
/// suspect) and "per_frame". Unmeasured figures are null; an infinite PSNR is "inf".
nlohmann::json make_report(const std::vector<FrameRecord>& frames, const RunCounts& counts,
                           const EvalParams& params);

/// A human summary table of a report.
std::string report_table(const nlohmann::json& report);

/// Indices of the best, median and worst frames of a per-frame figure (NaN skipped);
/// empty when no frame has it.
std::vector<int> best_median_worst(const std::vector<double>& values, bool lower_is_better);

}  // namespace persona::eval
