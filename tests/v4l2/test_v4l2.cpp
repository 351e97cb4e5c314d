// Against real kernel devices: vivid (capture /dev/video0, output /dev/video1) and
// v4l2loopback (/dev/video10), as ../shared/tools/v4l2vm provides them inside its guest
// (run_in_guest.sh). The cases run in order: the last two remove vivid (the first of them binds
// it again).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <thread>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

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

// Opens the loopback device for reading once a writer has set its format (until `late`).
std::unique_ptr<io::V4l2Capture> open_loopback(const io::CaptureRequest& want,
                                               const std::function<bool()>& late) {
  while (!late()) {
    try {
      return std::make_unique<io::V4l2Capture>("/dev/video10", want);
    } catch (const std::exception&) {
      std::this_thread::sleep_for(250ms);
    }
  }
  return nullptr;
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
  auto cam = open_loopback({320, 240, 25, "YUYV", 4}, late);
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

namespace {

// The AOC clip played in a loop into vivid's output, at the clip's pace, so that /dev/video0
// captures a real face: 640x480, the clip scaled to 480x480 between two black bars. The
// writer is `persona run --mode passthrough` fed by ffmpeg through a pipe (vivid loops a
// streaming output; ffmpeg's own V4L2 writer does not stream).
class LoopedFace {
 public:
  explicit LoopedFace(const TempDir& dir) : log_(dir / "writer.log") {
    loop_output_to_capture();
    REQUIRE(sh("( ffmpeg -nostdin -v error -re -stream_loop -1 -i '" + kAoc +
               "' -vf scale=480:480,pad=640:480:80:0 -c:v rawvideo -pix_fmt yuv420p -f nut - | '" +
               kExe + "' run -i - -o /dev/video1 --mode passthrough ) >'" + log_ + "' 2>&1 & " +
               wait_for_device("/dev/video1")) == 0);
  }
  ~LoopedFace() {
    // The pipe ends with ffmpeg, and the writer with it, letting the output go; a puppet run
    // a failed check left running is ended too. No check here: this runs while unwinding.
    sh("pkill -f 'ffmpeg -nostdin -v error -re -stream_loop'; pkill -KILL -f 'run -i /dev/video0 "
       "-o "
       "/dev/video10'; for i in $(seq 300); do ls -l /proc/[0-9]*/fd 2>/dev/null | grep -q "
       "'/dev/video[01]$' || break; sleep 0.2; done");
    const int fd = ::open("/dev/video0", O_RDWR);
    int input = 0;
    if (fd >= 0) ::ioctl(fd, VIDIOC_S_INPUT, &input), ::close(fd);
  }
  static std::string wait_for_device(const std::string& dev) {
    return "for i in $(seq 1500); do ls -l /proc/[0-9]*/fd 2>/dev/null | grep -q '" + dev +
           "' && break; sleep 0.2; done; ";
  }

 private:
  std::string log_;
};

// What a side-by-side frame (driver | output, 1280x480) of the looped face shows.
enum class Shown { driver, calibrating, puppet };

// The bars (x < 80, x >= 560 of each half) are the capture's own pixels; the synthetic mark
// sits in the output half's bottom-right corner, on every frame of a puppet mode.
const cv::Rect kMark(640 - 220, 480 - 48, 220, 48);

// `frame`, as an image file (PPM) that comes back from the guest where there is a way back.
void keep_frame(const cv::Mat3b& frame, const std::string& name) {
  const char* out = std::getenv("V4L2VM_OUT");
  if (!out) return;
  std::ofstream f(std::string(out) + "/" + name + ".ppm", std::ios::binary);
  f << "P6\n" << frame.cols << " " << frame.rows << "\n255\n";
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x) {
      const cv::Vec3b p = frame(y, x);
      f.put(static_cast<char>(p[2])).put(static_cast<char>(p[1])).put(static_cast<char>(p[0]));
    }
}

// What the frame shows, or nothing, saying why in `why`.
std::optional<Shown> classify(const cv::Mat& frame, std::string& why) {
  REQUIRE(frame.cols == 1280);
  REQUIRE(frame.rows == 480);
  const cv::Mat driver = frame.colRange(0, 640), out = frame.colRange(640, 1280);
  cv::Mat diff;
  cv::absdiff(driver, out, diff);
  cv::Mat1b changed;
  cv::cvtColor(diff, changed, cv::COLOR_BGR2GRAY);
  cv::threshold(changed, changed, 24, 255, cv::THRESH_BINARY);
  changed(kMark) = 0;
  // v4l2loopback's reader shares its buffers with the writer: a frame read while a later one
  // is written into the same buffer has rows where the writer was (one per stripe the reader
  // converts in parallel), their left half from one frame and their right from the other.
  // So the halves may differ along a few rows, by a few px (consecutive frames differ little):
  // a tear, not content.
  const auto torn = [](const cv::Mat1b& m) {
    int rows = 0;
    for (int y = 0; y < m.rows; ++y) rows += cv::countNonZero(m.row(y)) > 0;
    return rows <= 4 && cv::countNonZero(m) <= 640;
  };
  // Calibrating: the driver on both halves under a dark band across the top, the text on the
  // left half: below the band the halves are the same pixels.
  const int band = 40;
  if (torn(changed.rowRange(band, 480))) {
    const double top = cv::mean(frame.rowRange(0, 12))[1],
                 rest = cv::mean(frame.rowRange(band, 480))[1];
    return top < 0.6 * rest ? Shown::calibrating : Shown::driver;
  }
  const int inside = cv::countNonZero(changed.colRange(80, 560));
  const int outside = cv::countNonZero(changed) - inside;
  cv::Mat1b bars = changed.clone();
  bars.colRange(80, 560).setTo(0);
  // A puppet face: a face-sized part of the clip's area changed, nothing outside it.
  if (torn(bars) && inside > 480 * 480 / 100 && inside < 480 * 480 * 2 / 5) return Shown::puppet;
  why = std::to_string(inside) + " px of the clip's area and " + std::to_string(outside) +
        " px of the bars differ from the captured frame";
  return std::nullopt;
}

// Reads side-by-side frames from the loopback device until `puppets` puppet frames came (a
// watchdog only catches a hang: the emulated machine takes minutes to build a model). `log`:
// the run's, shown on failure.
std::vector<Shown> read_until_puppet(int puppets, const std::string& log) {
  const auto deadline = std::chrono::steady_clock::now() + 900s;
  const auto late = [&] { return std::chrono::steady_clock::now() > deadline; };
  std::vector<Shown> seen;
  const auto count = [&](Shown what) { return std::count(seen.begin(), seen.end(), what); };
  const auto said = [&] {
    return std::to_string(seen.size()) + " frames read (" + std::to_string(count(Shown::driver)) +
           " the driver's, " + std::to_string(count(Shown::calibrating)) + " calibrating, " +
           std::to_string(count(Shown::puppet)) + " puppet); the run said:\n" +
           output_of("cat '" + log + "'");
  };
  const auto cam = open_loopback({1280, 480, 60, "YUYV", 4}, late);
  if (!cam) FAIL("nothing came on /dev/video10: " << said());
  REQUIRE(cam->format().width == 1280);
  cv::Mat got;
  std::chrono::steady_clock::time_point t;
  const auto start = std::chrono::steady_clock::now();
  while (count(Shown::puppet) < puppets) {
    // A few frames a second are enough to classify, and leave the emulated CPUs to the run
    // (a calibration builds a model meanwhile).
    std::this_thread::sleep_for(150ms);
    if (!cam->read(got, t, late)) FAIL("the frames stopped: " << said());
    std::string why;
    const auto shown = classify(got, why);
    if (!shown) {
      keep_frame(got, "unclassified");
      FAIL("neither the driver, calibration nor a puppet face (" << why << "), after " << said());
    }
    seen.push_back(*shown);
  }
  std::printf("  %zu frames read in %.0f s, the first puppet frame the %td-th\n", seen.size(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
              std::find(seen.begin(), seen.end(), Shown::puppet) - seen.begin() + 1);
  std::fflush(stdout);
  return seen;
}

// Starts `persona run` from the camera into the loopback device, side by side.
std::string puppet_run(const TempDir& dir, const std::string& name, const std::string& extra) {
  const std::string models = PERSONA_TEST_MODELS_DIR;
  return "XDG_CACHE_HOME='" + dir / "cache" + "' '" + kExe +
         "' run -i /dev/video0 -o /dev/video10 --video-size 640x480 --set v4l2.pixel_format=YUYV "
         "--mode side-by-side --puppet "
         "'" +
         models + "/obama.persona' " + extra + " --stats '" + dir / (name + ".json") + "' > '" +
         dir / (name + ".log") + "' 2>&1 & echo $! > '" + dir / (name + ".pid") + "'";
}

// SIGINT, then the run's statistics: every frame captured was written or dropped.
nlohmann::json stop_run(const TempDir& dir, const std::string& name) {
  REQUIRE(sh("pid=$(cat '" + dir / (name + ".pid") +
             "'); kill -INT $pid; while kill -0 $pid 2>/dev/null; do sleep 0.2; done") == 0);
  INFO(output_of("cat '" + dir / (name + ".log") + "'"));
  const auto j = read_json(dir / (name + ".json"));
  REQUIRE(j["frames_in"] == j["frames_out"].get<int>() + j["frames_dropped"].get<int>());
  // vivid captures at 60 fps; the emulated machine composites a few frames a second.
  REQUIRE(j["frames_dropped"] > 0);
  return j;
}

}  // namespace

TEST_CASE(
    "the puppet on a camera: a real face captured, the puppet on v4l2loopback, calibrated "
    "once and cached",
    "[v4l2_puppet]") {
  TempDir dir;
  const std::string models = PERSONA_TEST_MODELS_DIR;
  LoopedFace face(dir);
  std::string said;

  // With the driver's model: puppet frames from the first face on, never calibration.
  REQUIRE(sh(puppet_run(dir, "given", "--driver-model '" + models + "/aoc.persona'")) == 0);
  {
    const auto seen = read_until_puppet(5, dir / "given.log");
    CHECK(std::count(seen.begin(), seen.end(), Shown::calibrating) == 0);
  }
  stop_run(dir, "given");

  // Without it: the camera is calibrated on its first seconds (the overlay, the driver still
  // flowing), then the puppet, and the model is cached under the camera's name. From a second
  // of frames, 12 of them: what a model needs, in minutes under emulation (30 take longer).
  // The cache is keyed by these settings too: the next run gives the same.
  const std::string calibration =
      "--set run.calibration_seconds=1 --set build.max_frames_per_video=12";
  REQUIRE(sh(puppet_run(dir, "calibrate", calibration)) == 0);
  {
    const auto seen = read_until_puppet(5, dir / "calibrate.log");
    const auto first_puppet = std::find(seen.begin(), seen.end(), Shown::puppet);
    CHECK(std::count(seen.begin(), first_puppet, Shown::calibrating) > 0);
    CHECK(std::count(first_puppet, seen.end(), Shown::calibrating) == 0);
  }
  stop_run(dir, "calibrate");
  said = output_of("cat '" + dir / "calibrate.log" + "'");
  INFO(said);
  CHECK(said.find("persona run: calibrated; the puppet follows from frame") != std::string::npos);
  CHECK(output_of("ls '" + dir / "cache/persona" + "' | grep -c '^driver-camera-.*\\.persona$'") ==
        "1\n");

  // The next run takes the cached model: no calibration at all.
  REQUIRE(sh(puppet_run(dir, "cached", calibration)) == 0);
  {
    const auto seen = read_until_puppet(5, dir / "cached.log");
    CHECK(std::count(seen.begin(), seen.end(), Shown::calibrating) == 0);
  }
  stop_run(dir, "cached");
  said = output_of("cat '" + dir / "cached.log" + "'");
  INFO(said);
  CHECK(said.find("persona run: the driver model cached for /dev/video0") != std::string::npos);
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
