// `persona run` (composite, the puppet mode users run) on drivers that are hard to track: no
// face, two faces, a face cut by the border, a head turned beyond the model, a hand over the
// mouth, an extreme expression, very dark and overexposed frames, a 1x1 picture. Every frame
// comes out, the output plays, and the puppet goes where it should.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>

#include "io/media/video_reader.hpp"
#include "tests/support/media_check.hpp"

using namespace persona;
using namespace persona::test;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const std::string kAoc = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

void make(const std::string& ffmpeg_args) {
  REQUIRE(sh("ffmpeg -nostdin -v error -y " + ffmpeg_args) == 0);
}

// The first second of the AOC clip (25 frames, 512x512, the face in the middle), through
// `filter` (empty: as it is).
std::string driver(const TempDir& dir, const std::string& name, const std::string& filter = "") {
  const std::string out = dir / (name + ".mkv");
  make("-i '" + kAoc + "' -frames:v 25 -an " + (filter.empty() ? "" : "-vf '" + filter + "' ") +
       "-c:v libx264 -preset ultrafast -crf 12 '" + out + "'");
  return out;
}

// Runs the Obama puppet over `in` into `out`; returns what persona said. Every frame out and
// playable, whatever the driver shows.
std::string puppet(const std::string& in, const std::string& out, const std::string& extra = "") {
  const CommandResult r =
      run_command(persona_cmd("run --mode composite -i '" + in + "' -o '" + out + "' --puppet '" +
                              (kModels / "obama.persona").string() + "' --driver-model '" +
                              (kModels / "aoc.persona").string() + "'" + extra));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  REQUIRE(std::stoul(probe(in, "v:0", "nb_read_frames -count_frames")) ==
          std::stoul(probe(out, "v:0", "nb_read_frames -count_frames")));
  REQUIRE(output_of("ffmpeg -nostdin -v error -i '" + out + "' -f null - 2>&1") == "");
  return r.output;
}

// Mean absolute difference of `a` and `b` inside `box`, over all their frames.
double difference(const std::string& a, const std::string& b, const cv::Rect& box) {
  io::VideoReader ra(a), rb(b);
  cv::Mat fa, fb, d;
  double sum = 0;
  int frames = 0;
  while (ra.read(fa) && rb.read(fb)) {
    cv::absdiff(fa(box), fb(box), d);
    sum += cv::mean(d)[0];
    ++frames;
  }
  REQUIRE(frames > 0);
  return sum / frames;
}

const std::string kAsDriver = " --set run.no_face=driver --set run.visible_mark=false";

}  // namespace

TEST_CASE("bad faces: no face at all: the driver's frames as the no_face policy says",
          "[integration][bad_faces]") {
  TempDir dir;
  const std::string in = dir / "pattern.mkv", out = dir / "out.mkv";
  make(
      "-f lavfi -i testsrc2=size=320x240:rate=25 -frames:v 25 -c:v libx264 -preset ultrafast "
      "-crf 12 '" +
      in + "'");
  puppet(in, out, kAsDriver + " --set encode.crf=10");
  REQUIRE(psnr(out, in) > 40.0);
  puppet(in, dir / "held.mkv", " --set run.no_face=hold");  // nothing yet to hold
}

TEST_CASE("bad faces: two faces: the largest gets the puppet, said once",
          "[integration][bad_faces]") {
  TempDir dir;
  // The clip beside a half-size copy of itself: 768x512, faces at (256,256) and (640,256).
  const std::string in = driver(dir, "two",
                                "split[a][b];[b]scale=256:256,pad=256:512:0:128[s];[a][s]hstack"),
                    out = dir / "out.mkv";
  const std::string said = puppet(in, out, kAsDriver + " --set encode.crf=10");
  const std::string note = "persona: track: 2 faces in frame 0; following the largest\n";
  REQUIRE(said.find(note) != std::string::npos);
  REQUIRE(said.find("faces in frame", said.find(note) + note.size()) == std::string::npos);
  const double big = difference(in, out, {206, 206, 100, 100}),
               small = difference(in, out, {615, 231, 50, 50});
  INFO("mean abs difference: large face " << big << ", small face " << small);
  REQUIRE(big > 20);
  REQUIRE(small < 3);
}

TEST_CASE("bad faces: a face cut by the image border", "[integration][bad_faces]") {
  TempDir dir;
  // The left third of the face outside the frame (and a width of 300: rows of 900 bytes,
  // which swscale once wrote past the end of).
  const std::string in = driver(dir, "border", "crop=300:512:212:0");
  puppet(in, dir / "out.mkv");
}

TEST_CASE("bad faces: a head turned beyond the model falls back to the driver, undistorted",
          "[integration][bad_faces]") {
  TempDir dir;
  const std::string in = driver(dir, "aoc"), out = dir / "out.mkv";
  // Photos turned by more than detect.max_angle_deg are not in the model: a driver turned
  // further gets the no_face policy. With a limit of 0 deg every frame of the (near
  // frontal) clip is beyond it: the output is the driver, not a puppet seen from the side.
  puppet(in, out, kAsDriver + " --set detect.max_angle_deg=0 --set encode.crf=10");
  REQUIRE(psnr(out, in) > 40.0);
  // Within the default limit the same clip gets the puppet.
  const std::string drawn = dir / "drawn.mkv";
  puppet(in, drawn, kAsDriver);
  REQUIRE(difference(in, drawn, {206, 206, 100, 100}) > 20);
  // A face whose left half is squeezed to a quarter (a turned head's foreshortening): every
  // frame out, whatever the tracker makes of it.
  puppet(driver(dir, "squeezed",
                "split[a][b];[a]crop=256:512:0:0,scale=64:512[l];[b]crop=256:512:256:0[r];[l]["
                "r]hstack"),
         dir / "squeezed_out.mkv");
}

TEST_CASE("bad faces: a hand over the mouth, an extreme expression", "[integration][bad_faces]") {
  TempDir dir;
  const cv::Rect eyes(196, 190, 120, 50);
  // A skin-coloured block over the mouth and chin, as a hand held there.
  const std::string hand =
      driver(dir, "hand", "drawbox=x=186:y=330:w=140:h=150:color=0x9070c0:t=fill");
  puppet(hand, dir / "hand_out.mkv", kAsDriver);
  // The mouth and chin stretched to 1.8x their height: a jaw opened far beyond the clip's.
  const std::string wide =
      driver(dir, "wide", "split[a][b];[b]crop=512:100:0:330,scale=512:180[m];[a][m]overlay=0:330");
  puppet(wide, dir / "wide_out.mkv", kAsDriver);
  // Both are still faces: the puppet is drawn over them (its eyes are not hers).
  CHECK(difference(hand, dir / "hand_out.mkv", eyes) > 15);
  CHECK(difference(wide, dir / "wide_out.mkv", eyes) > 15);
}

TEST_CASE("bad faces: very dark and overexposed frames", "[integration][bad_faces]") {
  TempDir dir;
  for (const char* eq : {"eq=brightness=-0.4", "eq=brightness=0.6"}) {
    INFO(eq);
    puppet(driver(dir, "lit", eq), dir / "out.mkv");
  }
}

TEST_CASE("bad faces: a 1x1 picture", "[integration][bad_faces]") {
  TempDir dir;
  const std::string in = dir / "tiny.mkv";
  make("-f lavfi -i testsrc2=size=64x64:rate=25 -frames:v 25 -vf scale=1:1 -c:v ffv1 '" + in + "'");
  puppet(in, dir / "out.mkv");
}

namespace {

// Per frame, the mean absolute difference of `a` and `b` inside `box`.
std::vector<double> differences(const std::string& a, const std::string& b, const cv::Rect& box) {
  io::VideoReader ra(a), rb(b);
  cv::Mat fa, fb, d;
  std::vector<double> out;
  while (ra.read(fa) && rb.read(fb)) {
    cv::absdiff(fa(box), fb(box), d);
    out.push_back(cv::mean(d)[0]);
  }
  return out;
}

}  // namespace

TEST_CASE("bad faces: a cut to black and back: the puppet only while the face is there",
          "[integration][bad_faces]") {
  TempDir dir;
  // 75 frames of the clip, frames 25-44 black: no face there, none carried over.
  const std::string in = dir / "black.mkv";
  make("-i '" + kAoc +
       "' -frames:v 75 -an -vf \"drawbox=enable='between(n,25,44)':c=black:t=fill\" "
       "-c:v libx264 -preset ultrafast -crf 12 '" +
       in + "'");
  const cv::Rect face(156, 156, 200, 200);
  SECTION("run.no_face = driver (the default): the driver's black frames") {
    const std::string out = dir / "out.mkv";
    puppet(in, out, " --set run.visible_mark=false --set encode.crf=10");
    const auto d = differences(in, out, face);
    REQUIRE(d.size() == 75);
    for (int i = 0; i < 75; ++i) {
      INFO("frame " << i << ": mean difference in the face " << d[i]);
      const bool black = i >= 25 && i < 45;
      if (black) CHECK(d[i] < 1);                          // the driver's frame: black
      if (!black && (i < 25 || i >= 50)) CHECK(d[i] > 8);  // the puppet, found again within 5
    }
  }
  SECTION("run.no_face = hold: the last puppet face for hold_max_s, then the driver's") {
    const std::string out = dir / "held.mkv";
    // 0.2 s at 25 fps: 5 frames.
    puppet(in, out,
           " --set run.visible_mark=false --set encode.crf=10 --set run.no_face=hold "
           "--set run.hold_max_s=0.2");
    const auto d = differences(in, out, face);
    REQUIRE(d.size() == 75);
    for (int i = 25; i < 45; ++i) {
      INFO("frame " << i << ": mean difference in the face " << d[i]);
      if (i < 30) CHECK(d[i] > 8);  // the face held over the black frame
      if (i >= 30) CHECK(d[i] < 1);
    }
  }
}
