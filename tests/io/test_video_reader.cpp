// VideoReader: frames, pts, rotation and errors, against what ffprobe says.
#include <catch2/catch.hpp>

#include "io/media/video_reader.hpp"
#include "tests/support/media_check.hpp"

using namespace persona::test;

TEST_CASE("VideoReader reads every frame of aoc.mp4 with its pts", "[integration]") {
  persona::io::VideoReader r(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  REQUIRE(r.info().width == 512);
  REQUIRE(r.info().height == 512);
  REQUIRE(r.info().fps == Approx(25));
  REQUIRE(r.info().frame_count == 200);
  cv::Mat bgr;
  double pts = -1;
  int n = 0;
  while (r.read(bgr, &pts)) {
    REQUIRE(bgr.type() == CV_8UC3);
    REQUIRE(pts == Approx(n * 0.04).margin(1e-6));
    ++n;
  }
  REQUIRE(n == 200);
}

TEST_CASE("VideoReader turns rotated video upright and names files it cannot read",
          "[integration]") {
  TempDir dir;
  const std::string plain = dir / "plain.mp4", rot = dir / "rot.mp4";
  REQUIRE(sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=320x240:rate=10 -t 1 '" + plain +
             "'") == 0);
  REQUIRE(sh("ffmpeg -nostdin -v error -i '" + plain + "' -c copy -metadata:s:v:0 rotate=90 '" +
             rot + "'") == 0);
  persona::io::VideoReader r(rot);
  REQUIRE(r.info().rotation_deg == 270);
  cv::Mat bgr;
  REQUIRE(r.read(bgr));
  REQUIRE(bgr.cols == 240);
  REQUIRE(bgr.rows == 320);
  REQUIRE_THROWS_WITH(persona::io::VideoReader(dir / "none.mp4"),
                      dir / "none.mp4" + ": cannot open: No such file or directory");
}
