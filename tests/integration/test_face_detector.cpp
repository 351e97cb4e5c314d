// The face search spread over frames (the track stage's periodic search) against dlib's
// detector run whole: the same boxes on still frames of the samples, one face and several.
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/face_detector.hpp"
#include "io/media/video_reader.hpp"

using namespace persona;

namespace {

// Runs a spread search of the image to its end; the boxes, and how many steps ran. The
// frame it began with is overwritten after the first step, as a video's next frame would.
std::vector<cv::Rect> spread(FaceDetector& d, const cv::Mat1b& gray, int max_side, int steps,
                             int& ran) {
  cv::Mat1b frame = gray.clone();
  d.begin_spread_search(frame, max_side, steps);
  frame.setTo(0);
  for (ran = 1; d.spread_search_running(); ++ran)
    if (auto found = d.spread_search_step()) {
      CHECK_FALSE(d.spread_search_running());
      return *found;
    }
  FAIL("the search ended without its faces");
  return {};
}

}  // namespace

TEST_CASE("face detector: a search spread over frames finds what one search finds",
          "[integration][track]") {
  FaceDetector detector(DetectorParams::from_config(Config::load_default()));
  std::vector<cv::Mat1b> images;
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  int index = 0;
  for (cv::Mat bgr; reader.read(bgr); ++index) {
    if (index % 40) continue;
    cv::Mat1b gray;
    cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
    images.push_back(gray);
  }
  // Two faces: a frame beside a copy at half size (as the bad-faces test's driver).
  cv::Mat1b half, two(images[0].rows, images[0].cols * 3 / 2, uchar(0));
  cv::resize(images[0], half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  images[0].copyTo(two(cv::Rect(0, 0, images[0].cols, images[0].rows)));
  half.copyTo(two(cv::Rect(images[0].cols, images[0].rows / 4, half.cols, half.rows)));
  images.push_back(two);
  const cv::Mat still =
      cv::imread(std::string(PERSONA_SAMPLES_DIR) + "/stills/astronaut.png", cv::IMREAD_GRAYSCALE);
  REQUIRE_FALSE(still.empty());
  images.push_back(still);

  for (std::size_t k = 0; k < images.size(); ++k)
    for (int max_side : {320, 640}) {
      const std::vector<cv::Rect> whole = detector.detect(images[k], max_side);
      CHECK_FALSE(whole.empty());
      // The half-size face is too small for the window at 320 px.
      if (images[k].data == two.data && max_side == 640) CHECK(whole.size() == 2);
      for (int steps : {1, 2, 3, 4, 8}) {
        INFO("image " << k << " (" << images[k].size() << "), max side " << max_side << ", "
                      << steps << " steps");
        int ran = 0;
        CHECK(spread(detector, images[k], max_side, steps, ran) == whole);
        // As many steps as asked, up to 4; more can take the small levels one each and
        // run out (the largest level alone is a third of the search).
        if (steps <= 4) CHECK(ran == steps);
        CHECK(ran <= steps);
      }
    }

  // With the pyramid upsampled first (detect.upsample), as detect() does.
  DetectorParams up = DetectorParams::from_config(Config::load_default());
  up.upsample = 1;
  FaceDetector upsampled(up);
  const std::vector<cv::Rect> whole = upsampled.detect(two, 320);
  CHECK(whole.size() == 2);  // the half-size face is found at 320 px upsampled
  for (int steps : {1, 3}) {
    INFO(steps << " steps, upsampled");
    int ran = 0;
    CHECK(spread(upsampled, two, 320, steps, ran) == whole);
  }
}
