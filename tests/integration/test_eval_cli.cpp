// persona eval as scripts use it, on a passthrough run of the AOC clip: exit status, the
// stable JSON keys, plots, --require pass and fail (exit 3 naming the figure), bad input.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/command.hpp"

using namespace persona::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kSamples = PERSONA_SAMPLES_DIR;
const fs::path kModels = PERSONA_TEST_MODELS_DIR;

std::string q(const fs::path& p) {
  std::string s = "'";  // appended, not "'" + ...: g++ 12 warns (-Wrestrict) falsely on that
  s += p.string();
  return s += "'";
}

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

const nlohmann::json& at(const nlohmann::json& j, const std::string& dotted) {
  const nlohmann::json* n = &j;
  for (size_t s = 0, d; s != std::string::npos; s = d == std::string::npos ? d : d + 1) {
    d = dotted.find('.', s);
    n = &n->at(dotted.substr(s, d - s));
  }
  return *n;
}

// The keys scripts rely on (issue 6): every report has them, measured or null.
void check_stable_keys(const nlohmann::json& j) {
  for (const char* key :
       {"frames", "expression.mouth_corr", "expression.eye_corr", "expression.residual",
        "pose.median_deg", "pose.p95_deg", "identity.puppet_share", "stability.ratio",
        "stability.flicker", "self_reenactment.psnr", "self_reenactment.ssim",
        "self_reenactment.baseline_psnr", "self_reenactment.baseline_ssim", "coverage.tracked",
        "coverage.fallback", "coverage.dropped", "realism.seam", "realism.colour_de",
        "realism.highlight"}) {
    INFO(key);
    CHECK_NOTHROW(at(j, key));
  }
}

}  // namespace

TEST_CASE("persona eval: a passthrough run of aoc.mp4 measured, --require fails with exit 3",
          "[integration][eval]") {
  const fs::path dir = fresh_dir("pass");
  const fs::path aoc = kSamples / "aoc/aoc.mp4", out = dir / "out.mp4";
  REQUIRE(run_command(
              persona_cmd("run -i " + q(aoc) + " -o " + q(out) + " --stats " + q(dir / "run.json")))
              .exit_code == 0);
  const auto r = run_command(persona_cmd(
      "eval --driver " + q(aoc) + " --output " + q(out) + " --puppet " +
      q(kModels / "obama.persona") + " --stats " + q(dir / "run.json") + " --json " +
      q(dir / "eval.json") + " --plots " + q(dir / "plots") +
      " --require 'expression.mouth_corr>=0.9' --require 'identity.puppet_share>=0.9'"));
  INFO(r.output);
  // The output is AOC herself, not the Obama puppet: that requirement fails, by name and value.
  CHECK(r.exit_code == 3);
  CHECK_THAT(r.output, Contains("requirement identity.puppet_share>=0.9 failed: measured 0"));
  CHECK_THAT(r.output, !Contains("mouth_corr>=0.9 failed"));
  CHECK_THAT(r.output, !Contains("persona:"));  // a verdict, not an error
  CHECK_THAT(r.output, Contains("mouth opening correlation"));

  const auto j = read_json(dir / "eval.json");
  check_stable_keys(j);
  // Passthrough re-encodes the frames, so the figures are near, not at, their ideal.
  CHECK(at(j, "frames") == 200);
  CHECK(at(j, "expression.mouth_corr").get<double>() > 0.9);
  CHECK(at(j, "expression.eye_corr").get<double>() > 0.9);
  CHECK(at(j, "expression.residual").get<double>() < 0.02);
  CHECK(at(j, "pose.median_deg").get<double>() < 2);
  CHECK(at(j, "stability.ratio").get<double>() == Approx(1).margin(0.1));
  CHECK(at(j, "stability.flicker").get<double>() == Approx(1).margin(0.2));
  CHECK(at(j, "identity.puppet_share").get<double>() < 0.05);
  CHECK(at(j, "self_reenactment.psnr").is_null());  // no --reference
  // Nothing was replaced: no border to measure (the re-encoding's noise is not a face).
  CHECK(at(j, "realism.seam").is_null());
  CHECK(at(j, "realism.colour_de").is_null());
  CHECK(at(j, "coverage.tracked").get<int>() >= 190);
  CHECK(at(j, "coverage.fallback") == 0);
  CHECK(at(j, "coverage.dropped") == 0);
  CHECK(j["per_frame"].size() == 200);
  for (const char* png : {"expression.png", "pose.png", "latency.png", "contact_sheet.png"}) {
    INFO(png);
    CHECK(!cv::imread((dir / "plots" / png).string()).empty());
  }
  fs::remove_all(dir);
}

TEST_CASE("persona eval: self-reenactment of a clip against itself, requirements that pass",
          "[integration][eval]") {
  const fs::path dir = fresh_dir("self");
  const fs::path clip = dir / "aoc40.mp4";
  REQUIRE(run_command("ffmpeg -v error -y -i " + q(kSamples / "aoc/aoc.mp4") +
                      " -frames:v 40 -an " + q(clip))
              .exit_code == 0);
  const auto r = run_command(
      persona_cmd("eval --driver " + q(clip) + " --output " + q(clip) + " --reference " + q(clip) +
                  " --puppet " + q(kModels / "aoc.persona") + " --json " + q(dir / "eval.json") +
                  " --require 'self_reenactment.psnr>=100' --require 'self_reenactment.ssim>=0.999'"
                  " --require 'pose.p95_deg<=0.001'"));
  INFO(r.output);
  CHECK(r.exit_code == 0);
  const auto j = read_json(dir / "eval.json");
  CHECK(at(j, "self_reenactment.psnr") == "inf");
  CHECK(at(j, "self_reenactment.ssim").get<double>() == Approx(1).epsilon(1e-6));
  CHECK(at(j, "self_reenactment.frames") == 40);
  // Baseline 1 (her one average texture, warped) is measured in the same run, and is worse.
  CHECK(at(j, "self_reenactment.baseline_psnr").get<double>() < 35);
  CHECK(at(j, "self_reenactment.baseline_ssim").get<double>() < 0.95);
  CHECK(at(j, "expression.mouth_corr").get<double>() == Approx(1));
  CHECK(at(j, "stability.ratio").get<double>() == Approx(1));
  CHECK_THAT(r.output, Contains("PSNR in the face                          inf dB"));
  fs::remove_all(dir);
}

TEST_CASE("persona eval: bad input is refused with one line, before any work",
          "[integration][eval]") {
  const fs::path aoc = kSamples / "aoc/aoc.mp4", puppet = kModels / "aoc.persona";
  const std::string base = "eval --driver " + q(aoc) + " --puppet " + q(puppet);
  auto r = run_command(persona_cmd(base + " --output " + q(aoc) + " --require 'frames>200'"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("--require frames>200: expected KEY>=VALUE or KEY<=VALUE"));
  r = run_command(persona_cmd(base + " --output " + q(aoc) + " --require 'pose.median<=2'"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("the report has no figure 'pose.median'"));
  r = run_command(persona_cmd(base + " --output /nonexistent/out.mp4"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("/nonexistent/out.mp4"));
  const fs::path dir = fresh_dir("bad");
  std::ofstream(dir / "run.json") << "frames_in: 3";
  r = run_command(persona_cmd(base + " --output " + q(aoc) + " --stats " + q(dir / "run.json")));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("run.json: not a statistics JSON file"));
  fs::remove_all(dir);
}

TEST_CASE("persona eval: an output that is the puppet's own footage is seen as the puppet",
          "[integration][eval]") {
  // No --driver-model: the driver's class is made of driver frames, observed as the output
  // is; the puppet's of its model photos. Real Obama footage must land on the puppet side
  // (some of its frames are in the model; test_eval_identity holds frames back).
  const fs::path dir = fresh_dir("swap");
  const auto r = run_command(
      persona_cmd("eval --driver " + q(kSamples / "aoc/aoc.mp4") + " --output " +
                  q(kSamples / "obama/clip12.mp4") + " --puppet " + q(kModels / "obama.persona") +
                  " --json " + q(dir / "eval.json") + " --require 'identity.puppet_share>=0.95'"));
  INFO(r.output);
  CHECK(r.exit_code == 0);
  const auto j = read_json(dir / "eval.json");
  CHECK(at(j, "identity.margin_median").get<double>() > 0);
  // The videos differ in length: the shorter one is compared, the rest counted and flagged.
  CHECK(at(j, "frames") == 61);
  CHECK(at(j, "coverage.dropped") == 139);
  CHECK_THAT(j["flags"].dump(), Contains("the driver has 200 frames and the output 61"));
  fs::remove_all(dir);
}

TEST_CASE("persona eval: a real output frozen on one frame: correlation 0, flagged",
          "[integration][eval]") {
  const fs::path dir = fresh_dir("frozen");
  const fs::path clip = dir / "aoc60.mp4", frozen = dir / "frozen.mp4";
  REQUIRE(run_command("ffmpeg -v error -y -i " + q(kSamples / "aoc/aoc.mp4") +
                      " -frames:v 60 -an " + q(clip))
              .exit_code == 0);
  // Frame 10 held for 60 frames, re-encoded: the landmark fit still jitters a little.
  REQUIRE(run_command("ffmpeg -v error -y -i " + q(clip) +
                      " -vf 'select=eq(n\\,10),loop=59:1:0' -frames:v 60 -an " + q(frozen))
              .exit_code == 0);
  const auto r =
      run_command(persona_cmd("eval --driver " + q(clip) + " --output " + q(frozen) + " --puppet " +
                              q(kModels / "aoc.persona") + " --json " + q(dir / "eval.json")));
  INFO(r.output);
  CHECK(r.exit_code == 0);
  const auto j = read_json(dir / "eval.json");
  CHECK(at(j, "frames") == 60);
  CHECK(at(j, "expression.mouth_corr") == 0);
  CHECK(at(j, "expression.mouth_frozen") == true);
  CHECK(at(j, "expression.eye_frozen") == true);
  CHECK(at(j, "stability.ratio").get<double>() < 0.05);
  CHECK_THAT(j["flags"].dump(), Contains("mouth opening does not move (frozen output)"));
  CHECK_THAT(r.output, Contains("flag: expression.mouth_corr"));
  fs::remove_all(dir);
}

TEST_CASE("persona eval: footage without a face is measured as such, not an error",
          "[integration][eval]") {
  const fs::path dir = fresh_dir("noface");
  const fs::path clip = dir / "testsrc.mp4";
  REQUIRE(run_command("ffmpeg -v error -y -f lavfi -i testsrc=size=320x240:rate=25 -frames:v 20 " +
                      q(clip))
              .exit_code == 0);
  const auto r = run_command(persona_cmd("eval --driver " + q(clip) + " --output " + q(clip) +
                                         " --puppet " + q(kModels / "aoc.persona") + " --json " +
                                         q(dir / "eval.json") + " --require 'pose.p95_deg<=5'"));
  INFO(r.output);
  CHECK(r.exit_code == 3);
  CHECK_THAT(r.output, Contains("requirement pose.p95_deg<=5 failed: not measured"));
  const auto j = read_json(dir / "eval.json");
  CHECK(at(j, "frames") == 20);
  CHECK(at(j, "coverage.tracked") == 0);
  CHECK(at(j, "expression.mouth_corr").is_null());
  CHECK(at(j, "pose.median_deg").is_null());
  CHECK_THAT(j["flags"].dump(), Contains("faces were measured in only 0 of 20 frames"));
  fs::remove_all(dir);
}

TEST_CASE("persona eval without --output makes it by a mesh run and measures it",
          "[integration][eval]") {
  const fs::path dir = fresh_dir("made");
  const auto r = run_command(persona_cmd(
      "eval --driver " + q(kSamples / "aoc/aoc.mp4") + " --puppet " + q(kModels / "obama.persona") +
      " --driver-model " + q(kModels / "aoc.persona") + " --json " + q(dir / "eval.json")));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto j = read_json(dir / "eval.json");
  check_stable_keys(j);
  CHECK(at(j, "frames") == 200);
  CHECK(at(j, "coverage.dropped") == 0);  // from the made run's statistics
  // --stats belongs to a given --output, --mode to a made one.
  const std::string base =
      "eval --driver " + q(kSamples / "aoc/aoc.mp4") + " --puppet " + q(kModels / "obama.persona");
  auto bad = run_command(persona_cmd(base + " --stats " + q(dir / "eval.json")));
  CHECK(bad.exit_code != 0);
  CHECK_THAT(bad.output, Contains("--stats requires --output"));
  bad = run_command(persona_cmd(base + " --mode mesh --output " + q(kSamples / "aoc/aoc.mp4")));
  CHECK(bad.exit_code != 0);
  CHECK_THAT(bad.output, Contains("--output excludes --mode"));
  fs::remove_all(dir);
}

TEST_CASE("tools/eval-suite: a folder of drivers in one table, each model built once",
          "[integration][eval]") {
  TempDir dir("suite");
  const fs::path clips = dir / "drivers", out = dir / "out";
  fs::create_directories(clips);
  // Two drivers: a second of the AOC clip, and the same mirrored (another face to the tool).
  REQUIRE(sh("ffmpeg -nostdin -v error -i " + q(kSamples / "aoc/aoc.mp4") +
             " -frames:v 25 -an -c:v libx264 -preset ultrafast " + q(clips / "a.mp4")) == 0);
  REQUIRE(sh("ffmpeg -nostdin -v error -i " + q(kSamples / "aoc/aoc.mp4") +
             " -frames:v 25 -an -vf hflip -c:v libx264 -preset ultrafast " + q(clips / "b.mp4")) ==
          0);
  const std::string suite = std::string(PERSONA_SOURCE_DIR) + "/tools/eval-suite --persona '" +
                            PERSONA_EXE + "' " + q(kModels / "obama.persona") + " " + q(clips) +
                            " " + q(out) + " -- --set run.visible_mark=false";
  const CommandResult r = run_command(suite);
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  // The table: a header and a row per driver, every column filled.
  std::ifstream tsv(out / "suite.tsv");
  std::vector<std::string> rows;
  for (std::string line; std::getline(tsv, line);) rows.push_back(line);
  REQUIRE(rows.size() == 3);
  CHECK_THAT(rows[0], Contains("expression.mouth_gain") && Contains("coverage.ghost") &&
                          Contains("realism.seam") && Contains("geometry.mouth_gain") &&
                          Contains("fps") && Contains("p99_ms"));
  for (const std::string name : {"a", "b"}) {
    const auto row = std::find_if(rows.begin(), rows.end(), [&](const std::string& l) {
      return l.rfind(name + "\t", 0) == 0;
    });
    REQUIRE(row != rows.end());
    CHECK(std::count(row->begin(), row->end(), '\t') ==
          std::count(rows[0].begin(), rows[0].end(), '\t'));
    CHECK(fs::exists(out / "models" / (name + ".persona")));
  }
  const auto j = read_json(out / "suite.json");
  CHECK(at(j, "a.eval.frames").get<int>() == 25);
  CHECK(at(j, "b.run.frames_out").get<int>() == 25);
  CHECK(at(j, "a.eval.coverage.ghost").get<int>() == 0);
  // A composite has a border: the realism figures are measured on it.
  CHECK(at(j, "a.eval.realism.seam").get<double>() > 0);
  CHECK(at(j, "a.eval.realism.colour_de").is_number());
  // A second run reuses the models (the build logs are not written again).
  fs::remove(out / "a.build.log");
  REQUIRE(run_command(suite).exit_code == 0);
  CHECK_FALSE(fs::exists(out / "a.build.log"));
}
