// persona run --mode mesh on the samples: the Obama model's mesh driven by the AOC clip.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include <unistd.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "io/media/video_reader.hpp"
#include "tests/support/command.hpp"

using namespace persona;
using namespace persona::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const std::string kClip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

}  // namespace

TEST_CASE("run --mode mesh: every frame out, the puppet drawn over the driver's face",
          "[integration][run_mesh]") {
  const fs::path dir = fresh_dir("run");
  const auto r = run_command(persona_cmd(
      "run -i " + kClip + " -o " + (dir / "out.mp4").string() + " --mode mesh --puppet " +
      (kModels / "obama.persona").string() + " --driver-model " +
      (kModels / "aoc.persona").string() + " --stats " + (dir / "s.json").string()));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto stats = nlohmann::json::parse(std::ifstream(dir / "s.json"));
  CHECK(stats["frames_in"] == 200);
  CHECK(stats["frames_out"] == 200);
  for (const char* stage : {"track", "pose", "driver_flow", "transfer", "render"})
    CHECK(stats["stages"].contains(stage));

  io::VideoReader driver(kClip), out((dir / "out.mp4").string());
  cv::Mat a, b;
  int frames = 0;
  double face_diff = 0, corner_diff = 0, mark_diff = 0;
  while (driver.read(a) && out.read(b)) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    face_diff += cv::mean(d(cv::Rect(206, 206, 100, 100)))[0];  // the middle of the face
    corner_diff += cv::mean(d(cv::Rect(0, 0, 60, 60)))[0];      // the flag behind her
    mark_diff += cv::mean(d(cv::Rect(470, 492, 30, 10)))[0];    // the label's box
    ++frames;
  }
  CHECK(frames == 200);
  INFO("mean abs difference: face " << face_diff / frames << ", corner " << corner_diff / frames);
  CHECK(face_diff / frames > 20);
  CHECK(corner_diff / frames < 3);
  // The visible "synthetic" label, bottom right, darkens the corner it sits in.
  CHECK(mark_diff / frames > 30);
  fs::remove_all(dir);
}

TEST_CASE("run --mode mesh: the driver's model is built from the clip once, then cached",
          "[integration][run_mesh]") {
  const fs::path dir = fresh_dir("cache");
  const std::string env = "XDG_CACHE_HOME=" + (dir / "cache").string() + " ";
  const std::string args = "run -i " + kClip + " -o " + (dir / "out.mp4").string() +
                           " --mode mesh --puppet " + (kModels / "obama.persona").string();
  auto r = run_command(env + persona_cmd(args));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.output, Contains("building the driver's model from"));
  int cached = 0;
  for (const auto& e : fs::directory_iterator(dir / "cache" / "persona"))
    cached += e.path().extension() == ".persona";
  CHECK(cached == 1);
  r = run_command(env + persona_cmd(args));
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.output, !Contains("building the driver's model"));
  fs::remove_all(dir);
}

TEST_CASE("run --mode mesh: missing or misused models are refused before any output",
          "[integration][run_mesh]") {
  const fs::path dir = fresh_dir("bad");
  const std::string out = " -o " + (dir / "out.mp4").string();
  auto r = run_command(persona_cmd("run -i " + kClip + out + " --mode mesh"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("--puppet MODEL"));
  const std::string obama = (kModels / "obama.persona").string();
  r = run_command(persona_cmd("run -i " + kClip + out + " --mode mesh --puppet " + obama +
                              " --driver-model " + obama));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("both the puppet and the driver model"));
  std::ofstream(dir / "junk.persona") << "not a model";
  r = run_command(persona_cmd("run -i " + kClip + out + " --mode mesh --puppet " +
                              (dir / "junk.persona").string()));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("junk.persona: not a persona model"));
  CHECK_FALSE(fs::exists(dir / "out.mp4"));
  fs::remove_all(dir);
}

TEST_CASE("run --mode mesh: a pipe without a driver model calibrates on its first seconds",
          "[integration][run_mesh]") {
  const fs::path dir = fresh_dir("calibrate");
  const std::string out = (dir / "out.mp4").string();
  // The clip as a stream: nothing of it is known before it flows.
  const auto r = run_command("ffmpeg -nostdin -v error -i " + kClip + " -an -c:v ffv1 -f nut - | " +
                             persona_cmd("run -i - -o " + out + " --mode mesh --puppet " +
                                         (kModels / "obama.persona").string() + " --stats " +
                                         (dir / "s.json").string()));
  INFO(r.output);
  // Not the exit status: persona run reports any pipe's end as "cut short" (exit 1), with or
  // without calibration, a problem of the pipe input of its own.
  CHECK_THAT(r.output, Contains("building the driver's model from 30 frames of the first 3 s"));
  // run.calibration_seconds = 3 at 25 fps: the pipe's frames wait for the model after 75.
  CHECK_THAT(r.output, Contains("calibrated; the puppet follows from frame 75"));
  const auto stats = nlohmann::json::parse(std::ifstream(dir / "s.json"));
  CHECK(stats["frames_out"] == 200);

  io::VideoReader driver(kClip), result(out);
  cv::Mat a, b;
  double band_before = 0, face_before = 0, face_after = 0;
  int i = 0;
  for (; driver.read(a) && result.read(b); ++i) {
    cv::Mat d;
    cv::absdiff(a, b, d);
    const double face = cv::mean(d(cv::Rect(206, 206, 100, 100)))[0];
    if (i < 75) {
      band_before += cv::mean(d(cv::Rect(0, 0, 512, 12)))[0] / 75;  // the overlay's band
      face_before += face / 75;
    } else {
      face_after += face / 125;
    }
  }
  CHECK(i == 200);
  INFO("mean abs difference: overlay band " << band_before << ", face while calibrating "
                                            << face_before << ", face after " << face_after);
  CHECK(band_before > 30);  // "calibrating N s" on a darkened band
  CHECK(face_before < 6);   // the driver herself meanwhile (x264 at crf 20: ~3.7 on her face)
  CHECK(face_after > 20);   // then the puppet
  fs::remove_all(dir);
}
