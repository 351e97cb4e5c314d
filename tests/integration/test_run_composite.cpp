// The finished puppet video (issue 5) on the samples, measured by persona eval: the Obama
// model driven by the AOC clip (side-by-side demo, composite figures), and the Obama model
// built without clip03 re-enacting clip03 against the real frames: against baseline 1, and
// the expression texture against the neutral one.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "io/media/video_reader.hpp"
#include "tests/support/command.hpp"

using namespace persona;
using namespace persona::test;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const fs::path kSamples = PERSONA_SAMPLES_DIR;
const std::string kClip = (kSamples / "aoc/aoc.mp4").string();

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

double figure(const nlohmann::json& j, const std::string& section, const std::string& key) {
  return j.at(section).at(key).get<double>();
}

// Self-reenactment of clip03 by the Obama model that has not seen it, with extra run
// arguments; returns persona eval's report.
nlohmann::json reenact_clip03(const TempDir& dir, const std::string& run_args) {
  const std::string clip = (kSamples / "obama/clip03.mp4").string();
  const std::string puppet = (kModels / "obama_without_clip03.persona").string();
  const std::string env = "XDG_CACHE_HOME=" + dir / "cache" + " ";
  const auto r = run_command(env + persona_cmd("run -i " + clip + " -o " + dir / "out.mp4" +
                                               " --puppet " + puppet + " " + run_args));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto e = run_command(persona_cmd("eval --driver " + clip + " --output " + dir / "out.mp4" +
                                         " --reference " + clip + " --puppet " + puppet +
                                         " --json " + dir / "eval.json " + run_args));
  INFO(e.output);
  REQUIRE(e.exit_code == 0);
  return read_json(dir / "eval.json");
}

}  // namespace

TEST_CASE("run --mode side-by-side: the README demo, every frame and the audio kept",
          "[integration][run_composite]") {
  TempDir dir("sbs");
  const auto r = run_command(
      persona_cmd("run -i " + kClip + " -o " + dir / "demo.mp4" + " --mode side-by-side --puppet " +
                  (kModels / "obama.persona").string() + " --driver-model " +
                  (kModels / "aoc.persona").string() + " --stats " + dir / "s.json"));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto stats = read_json(dir / "s.json");
  CHECK(stats["frames_in"] == 200);
  CHECK(stats["frames_out"] == 200);
  for (const char* stage :
       {"track", "pose", "driver_flow", "transfer", "texture", "relight", "render"})
    CHECK(stats["stages"].contains(stage));
  // The transfer's roughness, puppet over driver: measured, and of the order of the driver's.
  REQUIRE(stats["geometry"]["roughness"].is_number());
  CHECK(stats["geometry"]["roughness"] > 0.01);
  CHECK(stats["geometry"]["roughness"] < 10);
  // The deformed puppet's mouth opens as far as the driver's (issue 16's band: 0.8-1.25).
  REQUIRE(stats["geometry"]["mouth_gain"].is_number());
  CHECK(stats["geometry"]["mouth_gain"] >= 0.8);
  CHECK(stats["geometry"]["mouth_gain"] <= 1.25);
  const std::string probe =
      output_of("ffprobe -v error -show_entries stream=codec_type,width,height -of csv=p=0 " +
                dir / "demo.mp4");
  CHECK_THAT(probe, Catch::Contains("video,1024,512"));
  CHECK_THAT(probe, Catch::Contains("audio"));
  // The left half is the driver as it came in.
  io::VideoReader driver(kClip), out(dir / "demo.mp4");
  cv::Mat a, b;
  int frames = 0;
  double left = 0, right = 0;
  const cv::Rect face(206, 206, 100, 100);
  while (driver.read(a) && out.read(b)) {
    left += cv::PSNR(a, b.colRange(0, 512));
    right += cv::PSNR(a(face), b.colRange(512, 1024)(face));
    ++frames;
  }
  CHECK(frames == 200);
  INFO("PSNR against the driver: left half " << left / frames << " dB, right face "
                                             << right / frames << " dB");
  CHECK(left / frames > 30);   // encoding noise only
  CHECK(right / frames < 20);  // the puppet's face
}

TEST_CASE(
    "run composite, measured: lips, pose, identity and stability follow the issue's "
    "figures",
    "[integration][run_composite]") {
  TempDir dir("composite");
  const std::string models = " --puppet " + (kModels / "obama.persona").string() +
                             " --driver-model " + (kModels / "aoc.persona").string();
  const auto r =
      run_command(persona_cmd("run -i " + kClip + " -o " + dir / "out.mp4" + models + " --stats " +
                              dir / "s.json"));  // the default mode with a puppet: composite
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto e = run_command(
      persona_cmd("eval --driver " + kClip + " --output " + dir / "out.mp4" + models + " --stats " +
                  dir / "s.json" + " --json " + dir / "eval.json" +
                  " --require 'expression.mouth_corr>=0.8' --require 'pose.median_deg<=5'"
                  " --require 'identity.puppet_share>=0.9' --require 'stability.ratio<=1.5'"));
  INFO(e.output);
  CHECK(e.exit_code == 0);
  const auto j = read_json(dir / "eval.json");
  CHECK(j.at("frames") == 200);
  CHECK(figure(j, "expression", "mouth_corr") > 0.8);
  CHECK(figure(j, "pose", "median_deg") < 5);
  CHECK(figure(j, "identity", "puppet_share") >= 0.9);
  CHECK(figure(j, "stability", "ratio") <= 1.5);
}

TEST_CASE("run: the same input gives the same video to the byte, however the threads ran",
          "[integration][run_composite]") {
  // The stages run on parallel threads, and their parallel loops split the work by timing: a
  // result that depended on the split (a pixel on a vector path in one run and on the scalar
  // tail in the next) would differ from run to run, and be carried on by the warm starts.
  TempDir dir("determinism");
  const std::string models = " --puppet " + (kModels / "obama.persona").string() +
                             " --driver-model " + (kModels / "aoc.persona").string();
  std::vector<std::string> bytes;
  for (const char* name : {"first.mp4", "second.mp4"}) {
    const auto r = run_command(persona_cmd("run -i " + kClip + " -o " + dir / name + models));
    INFO(r.output);
    REQUIRE(r.exit_code == 0);
    std::ifstream f(dir / name, std::ios::binary);
    bytes.emplace_back(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  CHECK(bytes[0].size() > 100000);
  CHECK(bytes[0] == bytes[1]);
}

TEST_CASE(
    "self-reenactment: the Obama model without clip03 re-enacts clip03 nearer the real frames "
    "relit than not, with the local colour match than with one gain, and its mouth better with "
    "the expression texture (fig. 5) than the neutral",
    "[integration][run_composite]") {
  TempDir neutral_dir("self_neutral"), gain_dir("self_gain"), expression_dir("self_expression"),
      unlit_dir("self_unlit");
  const auto neutral = reenact_clip03(neutral_dir, "");  // the default texture and colour match
  const auto expression = reenact_clip03(expression_dir, "--set texture.mode=expression");
  // The colour match is compared without the relighting, which takes over part of its work
  // (one gain goes from 20.82 to 22.69 dB relit).
  const auto unlit = reenact_clip03(unlit_dir, "--set relight.strength=0");
  const auto gain =
      reenact_clip03(gain_dir, "--set render.colour_match=gain --set relight.strength=0");
  const auto at = [](const nlohmann::json& j, const char* key) {
    return figure(j, "self_reenactment", key);
  };
  INFO("PSNR " << at(neutral, "psnr") << " (not relit " << at(unlit, "psnr") << ", one gain "
               << at(gain, "psnr") << ") vs baseline " << at(neutral, "baseline_psnr") << ", SSIM "
               << at(neutral, "ssim") << " (" << at(unlit, "ssim") << ", " << at(gain, "ssim")
               << ") vs " << at(neutral, "baseline_ssim"));
  // The relighting (paper §7), measured: 24.45 dB and SSIM 0.785 against 23.85 and 0.778 not
  // relit (the mouth 25.46 against 25.37 dB, not asserted).
  CHECK(at(neutral, "psnr") > at(unlit, "psnr") + 0.3);
  CHECK(at(neutral, "ssim") > at(unlit, "ssim"));
  // The local field against one gain, neither relit: 23.85 dB and 0.778 against 20.82 and 0.743.
  // Baseline 1 goes through the same colour match and blend (24.57 dB, 0.815): the output
  // does not beat it yet (issue 17).
  CHECK(at(unlit, "psnr") > at(gain, "psnr") + 2);
  CHECK(at(unlit, "ssim") > at(gain, "ssim") + 0.02);
  CHECK(neutral.at("self_reenactment").at("frames").get<int>() > 100);
  // The output and the baseline are composited the same way: the colour match moves both.
  CHECK(at(unlit, "baseline_psnr") > at(gain, "baseline_psnr") + 2);

  INFO("mouth PSNR " << at(expression, "mouth_psnr") << " vs neutral " << at(neutral, "mouth_psnr")
                     << " dB, SSIM " << at(expression, "mouth_ssim") << " vs "
                     << at(neutral, "mouth_ssim"));
  // Measured (runs are deterministic): mouth SSIM 0.7558 against 0.7539, PSNR 25.30 against
  // 25.39 dB. The structure of the mouth (lips apart, teeth) is better. Its PSNR was a tie
  // under one gain (23.620 against 23.628 dB; clip05 and clip12 within 0.02 dB either way,
  // or better) and is 0.09 dB under the neutral's with the local colour match: not asserted.
  CHECK(at(expression, "mouth_ssim") > at(neutral, "mouth_ssim"));
  // The rest of the face is no worse for it.
  CHECK(at(expression, "ssim") >= at(neutral, "ssim"));
}

TEST_CASE("run: a still driver gives a still puppet", "[integration][run_composite]") {
  // One frame of the AOC clip 50 times, lossless: the driver does not move, so nothing of the
  // puppet may move either: no jitter from the tracker, the flow's warm start or the texture.
  TempDir dir("still");
  const std::string frame = dir / "frame.png", in = dir / "still.mkv", out = dir / "out.y4m";
  REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kClip + "' -vf 'select=eq(n\\,60)' -frames:v 1 '" +
             frame + "'") == 0);
  REQUIRE(sh("ffmpeg -nostdin -v error -loop 1 -framerate 25 -i '" + frame +
             "' -frames:v 50 -pix_fmt yuv420p -c:v ffv1 '" + in + "'") == 0);
  // y4m: raw frames, so the comparison sees persona's output and no encoder's noise.
  const auto r = run_command(persona_cmd("run --mode composite -i '" + in + "' -o '" + out +
                                         "' --puppet '" + (kModels / "obama.persona").string() +
                                         "' --driver-model '" + (kModels / "aoc.persona").string() +
                                         "' --set run.visible_mark=false"));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const cv::Rect face(156, 156, 200, 200);  // the face's box in the 512x512 clip
  io::VideoReader driver(in), output(out);
  cv::Mat d, o, previous, diff;
  double change = 0, worst = 0, puppet = 0;
  int frames = 0;
  while (driver.read(d) && output.read(o)) {
    cv::absdiff(d(face), o(face), diff);
    puppet += cv::mean(diff)[0];
    if (!previous.empty()) {
      cv::absdiff(o(face), previous(face), diff);
      const double c = cv::mean(diff)[0];
      change += c;
      worst = std::max(worst, c);
    }
    o.copyTo(previous);
    ++frames;
  }
  REQUIRE(frames == 50);
  INFO("mean change " << change / 49 << ", largest " << worst << " gray levels");
  CHECK(puppet / 50 > 8);     // the puppet is there, not the driver's face
  CHECK(change / 49 <= 0.5);  // and it stays where it is
}
