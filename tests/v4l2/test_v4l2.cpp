// Against real kernel devices: vivid (capture /dev/video0, output /dev/video1) and
// v4l2loopback (/dev/video10), as ../shared/tools/v4l2vm provides them inside its guest
// (run_in_guest.sh). The cases run in order: the last two remove vivid (the first of them binds
// it again).
#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "io/media/picture_convert.hpp"
#include "io/v4l2/pixel_format.hpp"
#include "io/v4l2/v4l2_capture.hpp"
#include "io/v4l2/v4l2_output.hpp"
#include "tests/support/media_check.hpp"

using namespace persona;
using namespace persona::test;
using namespace std::chrono_literals;

namespace {

const std::string kExe = PERSONA_EXE;
const std::string kAoc = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";
// TCG emulation is slow: the cheapest x264 preset keeps guest runs short.
const std::string kFast = " --set encode.preset=ultrafast";

// vivid's device state (input, standard, controls) outlives an open file descriptor.
struct RawDevice {
  int fd;
  explicit RawDevice(const char* path) : fd(::open(path, O_RDWR)) { REQUIRE(fd >= 0); }
  ~RawDevice() { ::close(fd); }
  void ioctl_ok(unsigned long req, void* arg, const char* what) {
    INFO(what << ": " << std::strerror(errno));
    REQUIRE(::ioctl(fd, req, arg) == 0);
  }
  void set_control(const char* name, int value) {
    v4l2_queryctrl q{};
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (::ioctl(fd, VIDIOC_QUERYCTRL, &q) == 0) {
      if (std::strcmp(reinterpret_cast<const char*>(q.name), name) == 0) {
        v4l2_control c{q.id, value};
        ioctl_ok(VIDIOC_S_CTRL, &c, name);
        return;
      }
      q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    FAIL("no control named " << name);
  }
};

void select_webcam_input() {
  RawDevice cap("/dev/video0");
  int input = 0;
  cap.ioctl_ok(VIDIOC_S_INPUT, &input, "S_INPUT 0");
}

// Capture input 3 (HDMI) shows output 1 (HDMI), unaltered (README of v4l2vm); both
// default to 640x480p59.94, progressive.
void loop_output_to_capture() {
  RawDevice cap("/dev/video0"), out("/dev/video1");
  int input = 3, output = 1;
  cap.ioctl_ok(VIDIOC_S_INPUT, &input, "S_INPUT 3");
  out.ioctl_ok(VIDIOC_S_OUTPUT, &output, "S_OUTPUT 1");
  cap.set_control("Loop Video", 1);
  cap.set_control("OSD Text Mode", 2);
}

cv::Mat pattern(int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      m.at<cv::Vec3b>(y, x) = {static_cast<uchar>(x), static_cast<uchar>(y),
                               static_cast<uchar>(x ^ y)};
  return m;
}

// What `bgr` becomes after a trip through `fourcc` and back, done in software.
cv::Mat round_trip(const cv::Mat& bgr, const std::string& fourcc) {
  const AVPixelFormat f = io::av_pixel_format(io::fourcc_code(fourcc));
  io::FrameFromBgr to(bgr.cols, bgr.rows, f, AVCOL_SPC_UNSPECIFIED, AVCOL_RANGE_MPEG);
  io::FramePtr frame = io::make_frame();
  to.convert(bgr, *frame);
  io::BgrFromFrame back;
  cv::Mat out;
  back.convert(*frame, out);
  return out;
}

// Every frame decodes without an error and the frames' times increase. (ffmpeg -f null is
// no judge here: it forces a camera's irregular times onto its own tick and complains.)
bool plays(const std::string& file) {
  const std::string err = output_of(
      "ffprobe -v error -count_frames -show_entries "
      "stream=nb_read_frames -of csv=p=0 '" +
      file + "' 2>&1 >/dev/null");
  UNSCOPED_INFO(err);
  const auto pts = video_pts(file);
  for (std::size_t i = 1; i < pts.size(); ++i)
    if (!(std::stod(pts[i]) > std::stod(pts[i - 1]))) return false;
  return err.empty() && !pts.empty();
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

}  // namespace

TEST_CASE("persona devices lists vivid's capture and output and the loopback device", "[v4l2]") {
  const std::string out = output_of("'" + kExe + "' devices");
  INFO(out);
  REQUIRE(out.find("/dev/video0  vivid") != std::string::npos);
  REQUIRE(out.find("/dev/video1  vivid") != std::string::npos);
  REQUIRE(out.find("/dev/video10  loopcam") != std::string::npos);
  REQUIRE(out.find("  capture:") != std::string::npos);
  REQUIRE(out.find("  output:") != std::string::npos);
  REQUIRE(out.find("YUYV") != std::string::npos);
}

TEST_CASE("capture from vivid at two sizes and two pixel formats", "[v4l2]") {
  select_webcam_input();
  for (const auto& [w, h] : {std::pair{640, 360}, std::pair{320, 180}}) {
    for (const char* fourcc : {"YUYV", "auto"}) {
      INFO(w << "x" << h << " " << fourcc);
      io::V4l2Capture cam("/dev/video0", {w, h, 30, fourcc, 4});
      REQUIRE(cam.format().width == w);
      REQUIRE(cam.format().height == h);
      REQUIRE(cam.format().pixel_format == (std::string(fourcc) == "auto" ? "BGR3" : fourcc));
      cv::Mat bgr;
      std::chrono::steady_clock::time_point t, last{};
      for (int i = 0; i < 5; ++i) {
        REQUIRE(cam.read(bgr, t, {}));
        REQUIRE(bgr.cols == w);
        REQUIRE(bgr.rows == h);
        REQUIRE(t > last);  // the kernel's buffer times, increasing
        last = t;
        cv::Scalar mean, sd;
        cv::meanStdDev(bgr, mean, sd);
        REQUIRE(sd[0] + sd[1] + sd[2] > 10);  // vivid's test pattern, not a blank frame
      }
    }
  }
}

TEST_CASE("frames written to vivid's output are captured bit-exact", "[v4l2]") {
  loop_output_to_capture();
  for (const char* fourcc : {"YUYV", "UYVY"}) {
    INFO(fourcc);
    const cv::Mat sent = pattern(640, 480), expected = round_trip(sent, fourcc);
    io::V4l2Output out("/dev/video1", 640, 480, 60, fourcc);
    io::V4l2Capture cam("/dev/video0", {640, 480, 60, fourcc, 4});
    REQUIRE(cam.format().width == 640);
    REQUIRE(cam.format().height == 480);
    std::atomic<bool> done{false};
    std::string write_error;
    std::thread writer([&] {
      try {
        while (!done) out.write(sent);
      } catch (const std::exception& e) {
        write_error = e.what();
      }
    });
    cv::Mat got;
    std::chrono::steady_clock::time_point t;
    int exact = 0, frames = 0;
    // The loop starts showing the output within a few frames; after that every frame is it.
    while (frames < 60 && exact < 5) {
      REQUIRE(cam.read(got, t, {}));
      ++frames;
      const bool same = got.size() == expected.size() && cv::norm(got, expected, cv::NORM_INF) == 0;
      if (exact > 0) REQUIRE(same);
      exact += same;
    }
    done = true;
    writer.join();
    REQUIRE(write_error == "");
    REQUIRE(exact == 5);
  }
  select_webcam_input();
}

TEST_CASE("persona run from the camera, then SIGINT: a playable file and its stats", "[v4l2]") {
  select_webcam_input();
  TempDir dir;
  const std::string out = dir / "cam.mp4", stats = dir / "cam.json";
  REQUIRE(sh("'" + kExe + "' run -i /dev/video0 -o '" + out +
             "' --video-size 640x360 --framerate 30 --stats '" + stats + "'" + kFast +
             " & pid=$!; " + wait_for_output(out) + "sleep 3; kill -INT $pid; wait $pid") == 0);
  const auto j = read_json(stats);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 10);
  REQUIRE(j["frames_out"] == frames);
  REQUIRE(j["frames_in"] == j["frames_out"].get<int>() + j["frames_dropped"].get<int>());
  // Latency is reported (it depends on the emulated machine's speed, so it is not judged).
  REQUIRE(j["latency_ms"]["p50"] > 0);
  REQUIRE(j["latency_ms"]["p50"] <= j["latency_ms"]["max"]);
  REQUIRE(!j["stages"].contains("capture"));  // waiting for the camera is not a cost
  REQUIRE(probe(out, "v:0", "width,height") == "640,360");
  REQUIRE(plays(out));
}

TEST_CASE("persona run into v4l2loopback: a reader sees the clip's frames", "[v4l2]") {
  TempDir dir;
  const std::string clip = dir / "clip.mkv", log = dir / "run.log";
  // 30 s of a moving pattern: long enough for a reader to join an emulated writer.
  REQUIRE(
      sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=320x240:rate=25 -t 30 -c:v mpeg4 '" +
         clip + "'") == 0);
  REQUIRE(sh("'" + kExe + "' run -i '" + clip + "' -o /dev/video10 > '" + log +
             "' 2>&1 & echo $! > '" + dir / "pid" + "'") == 0);
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  const auto late = [&] { return std::chrono::steady_clock::now() > deadline; };
  // The device takes the clip's format once the writer has set it.
  std::unique_ptr<io::V4l2Capture> cam;
  while (!cam && !late()) {
    try {
      cam = std::make_unique<io::V4l2Capture>("/dev/video10",
                                              io::CaptureRequest{320, 240, 25, "YUYV", 4});
    } catch (const std::exception&) {
      std::this_thread::sleep_for(250ms);
    }
  }
  REQUIRE(cam);
  REQUIRE(cam->format().width == 320);
  REQUIRE(cam->format().height == 240);
  cv::Mat got, previous;
  std::chrono::steady_clock::time_point t;
  int changed = 0;
  for (int i = 0; i < 20; ++i) {
    REQUIRE(cam->read(got, t, late));
    REQUIRE(got.cols == 320);
    if (!previous.empty() && cv::norm(got, previous, cv::NORM_L1) > 0) ++changed;
    previous = got.clone();
  }
  REQUIRE(changed > 5);  // a moving clip, not one frame repeated
  cam.reset();
  REQUIRE(sh("pid=$(cat '" + dir / "pid" +
             "'); kill -INT $pid; while kill -0 $pid 2>/dev/null; do sleep 0.2; done") == 0);
  const std::string text = output_of("cat '" + log + "'");
  INFO(text);
  REQUIRE(text.find("stopped by signal") != std::string::npos);
  REQUIRE(text.find(", dropped 0;") != std::string::npos);  // a file source never drops
}

TEST_CASE("a camera that stops delivering: a timeout, the frames before it written", "[v4l2]") {
  select_webcam_input();
  TempDir dir;
  const std::string out = dir / "quiet.mp4", stats = dir / "quiet.json", log = dir / "run.log";
  REQUIRE(sh("( '" + kExe + "' run -i /dev/video0 -o '" + out +
             "' --video-size 640x360 --framerate 30 --set run.input_timeout_s=2 --stats '" + stats +
             "'" + kFast + " > '" + log + "' 2>&1; echo \"rc=$?\" >> '" + log +
             "' ) & echo $! > '" + dir / "pid" + "'; " + wait_for_output(out) + "sleep 2") == 0);
  {
    // vivid keeps every buffer it was given from now on: the camera goes quiet.
    RawDevice cap("/dev/video0");
    cap.set_control("Percentage of Dropped Buffers", 100);
  }
  REQUIRE(sh("pid=$(cat '" + dir / "pid" +
             "'); for i in $(seq 600); do kill -0 $pid 2>/dev/null || break; sleep 0.2; done; "
             "! kill -0 $pid 2>/dev/null") == 0);
  RawDevice("/dev/video0").set_control("Percentage of Dropped Buffers", 0);
  const std::string text = output_of("cat '" + log + "'");
  INFO(text);
  REQUIRE(text.find("persona: /dev/video0: no frame for 2 s; the input stalled "
                    "(run.input_timeout_s)") != std::string::npos);
  REQUIRE(text.find("rc=1") != std::string::npos);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 5);
  REQUIRE(read_json(stats)["frames_out"] == frames);
  REQUIRE(plays(out));
}

TEST_CASE("the output device vanishing mid-run: a clear error, the input stops, no hang",
          "[v4l2]") {
  TempDir dir;
  const std::string clip = dir / "clip.mkv", stats = dir / "sink.json";
  // 30 s at 25 fps, played into vivid's output at its own pace: 750 frames if nothing fails.
  REQUIRE(
      sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=640x480:rate=25 -t 30 -c:v mpeg4 '" +
         clip + "'") == 0);
  // Started once persona holds the device open; vivid is bound again afterwards for the
  // camera case below.
  const std::string err = output_of(
      "'" + kExe + "' run -i '" + clip + "' -o /dev/video1 --stats '" + stats +
      "' 2>&1 & pid=$!; for i in $(seq 600); do ls -l /proc/$pid/fd 2>/dev/null | grep -q "
      "/dev/video1 && break; sleep 0.2; done; sleep 2; "
      "echo vivid.0 > /sys/bus/platform/drivers/vivid/unbind; wait $pid; echo \"rc=$?\"; "
      "echo vivid.0 > /sys/bus/platform/drivers/vivid/bind; "
      "for i in $(seq 100); do [ -e /dev/video0 ] && break; sleep 0.1; done");
  INFO(err);
  REQUIRE(err.find("persona: /dev/video1: device disconnected") != std::string::npos);
  REQUIRE(err.find("rc=1") != std::string::npos);
  const auto j = read_json(stats);
  REQUIRE(j["frames_out"] > 0);
  REQUIRE(j["frames_in"] < 750);  // the input stopped with the output
  REQUIRE(std::filesystem::exists("/dev/video0"));
}

TEST_CASE("the camera vanishing mid-run ends it with a clear message and a finalised file",
          "[v4l2]") {
  select_webcam_input();
  TempDir dir;
  const std::string out = dir / "gone.mp4", stats = dir / "gone.json";
  const std::string err = output_of(
      "'" + kExe + "' run -i /dev/video0 -o '" + out + "' --video-size 640x360 --stats '" + stats +
      "'" + kFast + " 2>&1 & pid=$!; " + wait_for_output(out) +
      "sleep 3; echo vivid.0 > /sys/bus/platform/drivers/vivid/unbind; wait $pid; echo \"rc=$?\"");
  INFO(err);
  REQUIRE(err.find("persona: /dev/video0: device disconnected") != std::string::npos);
  REQUIRE(err.find("rc=1") != std::string::npos);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 5);
  REQUIRE(read_json(stats)["frames_out"] == frames);
  REQUIRE(plays(out));
}
