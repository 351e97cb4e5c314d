// The identity figure of persona eval means something only if its recogniser tells the
// puppet from the driver: Obama vs AOC, on frames held back from the models it is trained
// on (other recording sessions for Obama, the other half of the clip for AOC), each frame
// observed exactly as `persona eval` observes an output frame.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "../core/synthetic_face.hpp"
#include "eval/identity.hpp"
#include "eval/observe.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_file.hpp"
#include "tests/support/command.hpp"

using namespace persona;
namespace fs = std::filesystem;

namespace {

const fs::path kSamples = PERSONA_SAMPLES_DIR;

std::vector<cv::Mat1b> class_of(const PersonaModel& m, const cv::Mat1b& mask,
                                const eval::IdentityParams& p) {
  std::vector<cv::Mat1b> out;
  for (const auto& photo : m.photos)
    out.push_back(eval::identity_image(photo.texture, photo.visible, mask, p));
  return out;
}

/// Share of the faces in frames [first, last) (every `step`-th) of a video that the
/// recogniser puts on the expected side; counts the faces seen.
double accuracy(const eval::IdentityRecogniser& rec, const std::string& video, int first, int last,
                int step, bool expect_puppet, const test::TemplateFixture& T, FaceDetector& det,
                int& faces) {
  const FrontalizeParams fp = FrontalizeParams::from_config(T.config);
  const eval::IdentityParams ip = eval::IdentityParams::from_config(T.config);
  io::VideoReader r(video);
  cv::Mat frame;
  int right = 0, seen = 0;
  for (int i = 0; r.read(frame) && i < last; ++i) {
    if (i < first || (i - first) % step) continue;
    const auto o = eval::observe_frame(det, frame, T.frontal, T.grid, fp);
    if (!o) continue;
    const auto s =
        rec.score(eval::identity_image(o->texture, o->frontal.visible, T.shape.mask, ip));
    right += s.nearer_puppet() == expect_puppet;
    ++seen;
  }
  faces += seen;
  return seen ? double(right) / seen : 0;
}

}  // namespace

TEST_CASE("eval identity: Obama vs AOC on held-back frames, >= 95 % each", "[integration][eval]") {
  const fs::path dir =
      fs::temp_directory_path() / ("persona_eval_id_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Models from part of the footage: five Obama sessions, the first half of the AOC clip.
  std::string obama_clips;
  for (const char* c : {"clip01", "clip02", "clip03", "clip04", "clip05"})
    obama_clips += " '" + (kSamples / "obama" / (std::string(c) + ".mp4")).string() + "'";
  const auto aoc_half = dir / "aoc_first_half.mp4";
  REQUIRE(test::run_command("ffmpeg -v error -y -i '" + (kSamples / "aoc/aoc.mp4").string() +
                            "' -frames:v 100 -an '" + aoc_half.string() + "'")
              .exit_code == 0);
  const auto obama_model = dir / "obama5.persona", aoc_model = dir / "aoc_half.persona";
  REQUIRE(test::run_command(
              test::persona_cmd("build" + obama_clips + " -o '" + obama_model.string() + "'"))
              .exit_code == 0);
  REQUIRE(test::run_command(test::persona_cmd("build '" + aoc_half.string() + "' -o '" +
                                              aoc_model.string() + "'"))
              .exit_code == 0);

  test::TemplateFixture T;
  const eval::IdentityParams ip = eval::IdentityParams::from_config(T.config);
  const eval::IdentityRecogniser rec(class_of(io::read_model(obama_model), T.shape.mask, ip),
                                     class_of(io::read_model(aoc_model), T.shape.mask, ip), ip);
  FaceDetector det(DetectorParams::from_config(T.config));

  int obama_faces = 0, aoc_faces = 0;
  double obama_right = 0;
  for (const char* c : {"clip12", "clip20", "clip27", "clip39"}) {
    int n = 0;
    const double a = accuracy(rec, (kSamples / "obama" / (std::string(c) + ".mp4")).string(), 0,
                              100000, 4, true, T, det, n);
    INFO(c << ": " << a << " of " << n << " faces");
    CHECK(n > 5);
    obama_right += a * n, obama_faces += n;
  }
  // AOC frames 100-199 were not in her model; the driver is the "not puppet" side.
  const double aoc =
      accuracy(rec, (kSamples / "aoc/aoc.mp4").string(), 100, 200, 2, false, T, det, aoc_faces);
  const double obama = obama_right / obama_faces;
  INFO("Obama held-back accuracy " << obama << " over " << obama_faces << " faces; AOC " << aoc
                                   << " over " << aoc_faces);
  CHECK(obama_faces >= 40);
  CHECK(aoc_faces >= 40);
  CHECK(obama >= 0.95);
  CHECK(aoc >= 0.95);
  WARN("identity recogniser, held-back accuracy: Obama "
       << obama << " (" << obama_faces << " faces), AOC " << aoc << " (" << aoc_faces << " faces)");
  fs::remove_all(dir);
}
