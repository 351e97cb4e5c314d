// The track stage on the driver sample: a face on every frame, calm when still, following
// the mouth.
#include <catch2/catch.hpp>

#include <opencv2/imgproc.hpp>

#include "eval/metrics.hpp"
#include "filters/track.hpp"
#include "io/media/video_reader.hpp"

using namespace persona;

namespace {

std::vector<std::vector<cv::Point2f>> track_clip(const std::string& path, bool smooth,
                                                 int* full = nullptr) {
  Config cfg = Config::load_default();
  cfg.set(std::string("track.smoothing=") + (smooth ? "one_euro" : "none"));
  TrackStage stage(TrackParams::from_config(cfg));
  io::VideoReader reader(path);
  stage.configure({reader.info().width, reader.info().height, reader.info().fps});
  std::vector<std::vector<cv::Point2f>> out;
  FrameRecord rec;
  for (cv::Mat img; reader.read(img);) {
    rec.image = img;
    stage.process(rec);
    out.push_back(rec.landmarks);
    ++rec.index;
  }
  if (full) *full = stage.full_detections();
  return out;
}

}  // namespace

TEST_CASE("track: aoc.mp4 has a face on every frame, calm when still, mouth followed",
          "[integration][track]") {
  const std::string clip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";
  int full = 0;
  const auto raw = track_clip(clip, false, &full);
  const auto smooth = track_clip(clip, true);
  REQUIRE(raw.size() == 200);
  for (size_t i = 0; i < raw.size(); ++i) {
    INFO("frame " << i);
    REQUIRE(raw[i].size() == 68);
    REQUIRE(smooth[i].size() == 68);
  }
  // Full-frame searches only at the start and periodically, not every frame.
  CHECK(full <= 1 + 200 / 30 + 1);

  // Eye-corner jitter on the stillest second (25 frames) of the unsmoothed track.
  auto motion = [](const std::vector<std::vector<cv::Point2f>>& t, size_t i) {
    double m = 0;
    for (int k : {36, 39, 42, 45}) m += cv::norm(t[i][k] - t[i - 1][k]);
    return m;
  };
  size_t best = 1;
  double best_sum = 1e18;
  for (size_t s = 1; s + 25 <= raw.size(); ++s) {
    double sum = 0;
    for (size_t i = s; i < s + 25; ++i) sum += motion(raw, i);
    if (sum < best_sum) best_sum = sum, best = s;
  }
  double smooth_sum = 0;
  for (size_t i = best; i < best + 25; ++i) smooth_sum += motion(smooth, i);
  INFO("stillest second from frame " << best << ": eye-corner motion " << best_sum << " px raw, "
                                     << smooth_sum << " px smoothed");
  CHECK(smooth_sum * 2 <= best_sum);

  // The mouth's opening (inner lips 62-66) still follows.
  std::vector<double> open_raw, open_smooth;
  for (size_t i = 0; i < raw.size(); ++i) {
    open_raw.push_back(cv::norm(raw[i][62] - raw[i][66]));
    open_smooth.push_back(cv::norm(smooth[i][62] - smooth[i][66]));
  }
  const double r = eval::correlate(open_raw, open_smooth, 0).r;
  INFO("mouth opening correlation, smoothed vs raw: " << r);
  CHECK(r > 0.95);
}

TEST_CASE("track: a larger face coming into view is followed after the periodic search, "
          "without gliding there",
          "[integration][track]") {
  // 1024x512: the driver at 3/4 size on the left from the start, at full size on the right
  // from frame 45 on. Searched at 640 px, both faces are above the detector's 80 px. The
  // same frames go through a tracker without smoothing, which makes the same decisions.
  Config cfg = Config::load_default();
  cfg.set("track.redetect_max_side=640");
  const TrackParams params = TrackParams::from_config(cfg);
  cfg.set("track.smoothing=none");
  TrackStage smoothed(params), raw(TrackParams::from_config(cfg));
  smoothed.configure({1024, 512, 25});
  raw.configure({1024, 512, 25});
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  REQUIRE(reader.info().width == 512);
  REQUIRE(reader.info().height == 512);
  const int appears = 45;
  const cv::Rect left(0, 64, 384, 384), right(512, 0, 512, 512);
  FrameRecord rec, rec_raw;
  int switched = -1;
  for (cv::Mat img; reader.read(img) && rec.index < 120; ++rec.index, ++rec_raw.index) {
    cv::Mat canvas(512, 1024, CV_8UC3, cv::Scalar::all(0));
    cv::resize(img, canvas(left), left.size(), 0, 0, cv::INTER_AREA);
    if (rec.index >= appears) img.copyTo(canvas(right));
    rec.image = rec_raw.image = canvas;
    smoothed.process(rec);
    raw.process(rec_raw);
    INFO("frame " << rec.index);
    REQUIRE(rec.landmarks.size() == 68);
    REQUIRE(rec_raw.landmarks.size() == 68);
    cv::Point2f centre(0, 0);
    for (const auto& p : rec_raw.landmarks) centre += p / 68.f;
    if (switched < 0 && !left.contains(centre)) {
      switched = static_cast<int>(rec.index);
      // Smoothing starts afresh on the new face: its first landmarks are the fit's own,
      // not a step of a glide from the old face.
      CHECK(right.contains(centre));
      CHECK(rec.landmarks == rec_raw.landmarks);
    }
    CHECK((switched < 0 ? left : right).contains(centre));
  }
  INFO("the larger face appeared on frame " << appears << ", followed from frame " << switched);
  REQUIRE(switched >= appears);
  // The search due next after it appeared, spread over its steps.
  CHECK(switched <= appears + params.redetect_every + params.redetect_steps);
}
