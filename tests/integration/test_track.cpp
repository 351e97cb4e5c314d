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
  // So do the lids, as eval measures them: a blink lasts a few frames.
  std::vector<double> lids_raw, lids_smooth;
  for (size_t i = 0; i < raw.size(); ++i) {
    lids_raw.push_back(eval::expression_features(raw[i]).eyes);
    lids_smooth.push_back(eval::expression_features(smooth[i]).eyes);
  }
  const double c = eval::correlate(lids_raw, lids_smooth, 0).r;
  INFO("eye opening correlation, smoothed vs raw: " << c);
  CHECK(c > 0.9);
}

TEST_CASE(
    "track: a larger face coming into view is followed after the periodic search, "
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

namespace {

std::vector<cv::Mat> aoc_frames(int n) {
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  std::vector<cv::Mat> frames;
  for (cv::Mat img; static_cast<int>(frames.size()) < n && reader.read(img);)
    frames.push_back(img.clone());
  REQUIRE(static_cast<int>(frames.size()) == n);
  return frames;
}

struct Tracked {
  std::vector<std::vector<cv::Point2f>> landmarks;
  std::vector<bool> new_track;
};

Tracked track_frames(const std::vector<cv::Mat>& frames, const Config& cfg) {
  TrackStage stage(TrackParams::from_config(cfg));
  stage.configure({frames[0].cols, frames[0].rows, 25});
  Tracked t;
  FrameRecord rec;
  for (const cv::Mat& f : frames) {
    rec.image = f;
    stage.process(rec);
    t.landmarks.push_back(rec.landmarks);
    t.new_track.push_back(rec.new_track);
    ++rec.index;
  }
  return t;
}

}  // namespace

TEST_CASE("track: a cut to black and back: no face on the black frames, found again at once",
          "[integration][track]") {
  // AOC frames 0-49, 30 black frames, AOC frames 80-129: cuts on frames 50 and 80.
  auto frames = aoc_frames(130);
  for (int i = 50; i < 80; ++i) frames[i] = cv::Mat::zeros(frames[i].size(), frames[i].type());
  const Tracked t = track_frames(frames, Config::load_default());
  for (int i = 0; i < 130; ++i) {
    INFO("frame " << i);
    const bool black = i >= 50 && i < 80;
    // Loss within 2 frames of the cut, the face again within 5 of its return.
    if (black && i >= 52) CHECK(t.landmarks[i].empty());
    if (!black && !(i >= 80 && i < 85)) CHECK(t.landmarks[i].size() == 68);
    CHECK(t.new_track[i] == (i == 0 || i == 80));
  }
}

TEST_CASE("track: two shots joined: the second shot's face from its first frame, tracked anew",
          "[integration][track]") {
  // 60 AOC frames, then 60 of an Obama cut (its 512x512 middle, scaled from 1280x720).
  auto frames = aoc_frames(60);
  io::VideoReader obama(std::string(PERSONA_SAMPLES_DIR) + "/obama/clip01.mp4");
  for (cv::Mat img; frames.size() < 120 && obama.read(img);) {
    cv::Mat scaled;
    cv::resize(img, scaled, {910, 512}, 0, 0, cv::INTER_AREA);
    frames.push_back(scaled(cv::Rect(199, 0, 512, 512)).clone());
  }
  REQUIRE(frames.size() == 120);
  Config cfg = Config::load_default();
  cfg.set("track.smoothing=none");  // the fit's own landmarks, to compare with a fresh fit
  const Tracked t = track_frames(frames, cfg);
  for (int i = 0; i < 120; ++i) {
    INFO("frame " << i);
    REQUIRE(t.landmarks[i].size() == 68);
    CHECK(t.new_track[i] == (i == 0 || i == 60));
  }
  // On the first frame of the new shot the landmarks are those a fresh detection finds, not
  // the last shot's face carried over.
  const Tracked fresh = track_frames({frames[60]}, cfg);
  REQUIRE(fresh.landmarks[0].size() == 68);
  double worst = 0;
  for (int k = 0; k < 68; ++k)
    worst = std::max(worst, cv::norm(t.landmarks[60][k] - fresh.landmarks[0][k]));
  CHECK(worst < 1.0);
}

TEST_CASE("track: a face panned out of the frame and back: let go as it leaves, never squeezed",
          "[integration][track]") {
  // The AOC frame slides right by 16 px a frame until it has left the 512x512 frame (frame
  // 35), stays out 10 frames, and slides back (in whole again from frame 80). Wherever the
  // face is followed, the landmarks are the unmoved frame's moved by the slide: a face is never
  // squeezed into the part of it still inside.
  const auto frames = aoc_frames(90);
  std::vector<int> shift;
  for (int i = 0; i < 90; ++i)
    shift.push_back(std::max(0, std::min({16 * i, 560, 560 - 16 * (i - 45)})));
  Config cfg = Config::load_default();
  cfg.set("track.smoothing=none");
  const Tracked still = track_frames(frames, cfg);
  std::vector<cv::Mat> moved;
  std::vector<double> visible;  // the share of the true landmarks inside the frame
  for (int i = 0; i < 90; ++i) {
    REQUIRE(still.landmarks[i].size() == 68);
    cv::Mat m = cv::Mat::zeros(frames[i].size(), frames[i].type());
    if (shift[i] < m.cols)
      frames[i].colRange(0, m.cols - shift[i]).copyTo(m.colRange(shift[i], m.cols));
    moved.push_back(m);
    int inside = 0;
    for (const auto& p : still.landmarks[i]) inside += p.x + shift[i] < m.cols;
    visible.push_back(inside / 68.0);
  }
  const Tracked t = track_frames(moved, cfg);
  const auto all = [&](int from, int to, auto pred) {
    for (int j = std::max(0, from); j <= to; ++j)
      if (!pred(visible[j])) return false;
    return true;
  };
  for (int i = 0; i < 90; ++i) {
    INFO("frame " << i << ": shifted " << shift[i] << " px, " << visible[i] * 100
                  << " % of the face inside");
    // Lost within 2 frames of the face going below half inside; found within 5 of its being
    // whole again.
    if (i >= 2 && all(i - 2, i, [](double v) { return v < 0.5; })) CHECK(t.landmarks[i].empty());
    if (all(i - 5, i, [](double v) { return v == 1; })) CHECK(t.landmarks[i].size() == 68);
    if (t.landmarks[i].size() == 68) {
      const double iod = cv::norm(still.landmarks[i][36] - still.landmarks[i][45]);
      double err = 0;
      for (int k = 0; k < 68; ++k)
        err += cv::norm(t.landmarks[i][k] - still.landmarks[i][k] -
                        cv::Point2f(static_cast<float>(shift[i]), 0)) /
               68;
      CHECK(err < 0.05 * iod);
    }
  }
}
