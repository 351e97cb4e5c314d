// `persona run --mode passthrough` end to end, checked with ffprobe/ffmpeg against the input.
#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "tests/support/media_check.hpp"

using namespace persona::test;

namespace {

const std::string kExe = PERSONA_EXE;
const std::string kAoc = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";
const std::string kObama = std::string(PERSONA_SAMPLES_DIR) + "/obama/clip01.mp4";

std::string run_cmd(const std::string& in, const std::string& out, const std::string& extra = "") {
  return "'" + kExe + "' run --mode passthrough -i '" + in + "' -o '" + out + "' " + extra;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

// The first audio stream's duration: the stream's own, or Matroska's DURATION tag (its
// streams have no duration field).
double audio_duration(const std::string& f) {
  const std::string d = probe(f, "a:0", "duration");
  if (d != "N/A" && !d.empty()) return std::atof(d.c_str());
  const std::string tag = output_of(
      "ffprobe -v error -select_streams a:0 -show_entries "
      "stream_tags=DURATION -of csv=p=0 '" +
      f + "'");
  int h = 0, m = 0;
  double s = 0;
  return std::sscanf(tag.c_str(), "%d:%d:%lf", &h, &m, &s) == 3 ? h * 3600 + m * 60 + s : -1;
}

void check_transcode(const std::string& input, double frame_s) {
  TempDir dir;
  const std::string out = dir / "out.mp4", stats = dir / "stats.json";
  REQUIRE(sh(run_cmd(input, out, "--stats '" + stats + "' 2>/dev/null")) == 0);
  const auto in_pts = video_pts(input), out_pts = video_pts(out);
  REQUIRE(!in_pts.empty());
  REQUIRE(out_pts == in_pts);  // same frame count, same pts per frame
  REQUIRE(probe(out, "v:0", "codec_name") == "h264");
  REQUIRE(std::abs(audio_duration(out) - audio_duration(input)) <= frame_s);
  REQUIRE(psnr(out, input) > 40.0);
  REQUIRE(output_of("ffprobe -v error -show_entries format_tags=comment -of csv=p=0 '" + out +
                    "'") == "Synthetic media made by persona\n");
  const auto j = read_json(stats);
  REQUIRE(j["frames_in"] == in_pts.size());
  REQUIRE(j["frames_out"] == in_pts.size());
  REQUIRE(j["frames_dropped"] == 0);
  for (const char* k : {"p50", "p95", "p99", "max"}) REQUIRE(j["latency_ms"][k] > 0);
  REQUIRE(j["stages"].contains("decode"));
  REQUIRE(j["stages"].contains("passthrough"));
  REQUIRE(j["stages"]["encode"]["p99"] > 0);
  REQUIRE(j["geometry"]["roughness"].is_null());  // no transfer in passthrough
  REQUIRE(j["geometry"]["mouth_gain"].is_null());
  // Nothing but the output and the stats is left in the folder (no temporary file).
  REQUIRE(std::distance(std::filesystem::directory_iterator(dir.path),
                        std::filesystem::directory_iterator()) == 2);
}

}  // namespace

TEST_CASE("passthrough keeps frames, pts, audio and quality: aoc (MPEG-4 + AAC)", "[integration]") {
  check_transcode(kAoc, 1 / 25.0);
}

TEST_CASE("passthrough keeps frames, pts, audio and quality: Obama clip (H.264 + AAC)",
          "[integration]") {
  check_transcode(kObama, 1 / 29.97);
}

TEST_CASE("audio the container cannot hold is re-encoded; audio it holds is copied",
          "[integration]") {
  TempDir dir;
  SECTION("AAC into WebM: Opus or Vorbis, same duration within one frame") {
    const std::string out = dir / "out.webm";
    REQUIRE(sh(run_cmd(kAoc, out, "2>/dev/null")) == 0);
    const std::string codec = probe(out, "a:0", "codec_name");
    REQUIRE((codec == "opus" || codec == "vorbis"));
    REQUIRE(std::abs(audio_duration(out) - audio_duration(kAoc)) <= 1 / 25.0);
    REQUIRE(std::abs(std::atof(probe(out, "a:0", "start_time").c_str()) -
                     std::atof(probe(kAoc, "a:0", "start_time").c_str())) <= 1 / 25.0);
    REQUIRE(video_pts(out).size() == 200);
    REQUIRE(output_of("ffmpeg -nostdin -v error -i '" + out + "' -f null - 2>&1") == "");
  }
  for (const char* ext : {"mp4", "mkv"}) {
    SECTION(std::string("AAC into ") + ext + ": copied") {
      const std::string out = dir / (std::string("out.") + ext);
      REQUIRE(sh(run_cmd(kAoc, out, "2>/dev/null")) == 0);
      // Copied packet for packet (Matroska's DURATION tag counts AAC's priming, so the
      // packets are compared rather than the durations).
      const std::string packets = "codec_name,nb_read_packets -count_packets";
      REQUIRE(probe(out, "a:0", packets) == "aac,126");
      REQUIRE(probe(kAoc, "a:0", packets) == "aac,126");
    }
  }
}

TEST_CASE("run --preview without a display: one warning line and a normal run", "[integration]") {
  TempDir dir;
  const std::string out = dir / "out.mp4", stats = dir / "stats.json";
  const std::string err = output_of(
      "env -u DISPLAY -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM " +
      run_cmd(kAoc, out, "--preview --stats '" + stats + "' 2>&1 >/dev/null; echo rc=$?"));
  INFO(err);
  const std::string warning = "persona run: --preview: no display, showing nothing\n";
  REQUIRE(err.rfind(warning, 0) == 0);
  REQUIRE(err.find("--preview", warning.size()) == std::string::npos);  // one line only
  REQUIRE(err.find("rc=0") != std::string::npos);
  const auto j = read_json(stats);
  REQUIRE(j["frames_in"] == 200);
  REQUIRE(j["frames_out"] == 200);
  REQUIRE(video_pts(out).size() == 200);
}

TEST_CASE("run --preview with a display that does not answer: one warning line, a normal run",
          "[integration]") {
  // DISPLAY set (an ssh session without forwarding, a server gone): Qt would abort the run.
  TempDir dir;
  const std::string out = dir / "out.mp4";
  const std::string err = output_of("env -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM DISPLAY=:59 " +
                                    run_cmd(kAoc, out, "--preview 2>&1 >/dev/null; echo rc=$?"));
  INFO(err);
  const std::string warning = "persona run: --preview: cannot open display :59, showing nothing\n";
  REQUIRE(err.rfind(warning, 0) == 0);
  REQUIRE(err.find("--preview", warning.size()) == std::string::npos);
  REQUIRE(err.find("rc=0") != std::string::npos);
  REQUIRE(video_pts(out).size() == 200);
}

namespace {

// A private X server on :97 for the --preview tests, bounded by a watchdog (a sanitizer build
// on a loaded machine runs for minutes) and killed at the end whatever happens; `ready` is
// false where Xvfb or xwininfo is not installed. The tests using it take turns through a lock
// (under ctest -j one would kill the other's server).
struct Xvfb {
  int lock = ::open("/tmp/persona_test_xvfb97.lock", O_CREAT | O_RDWR | O_CLOEXEC, 0666);
  std::string pid;
  bool ready = false;
  Xvfb() {
    if (lock >= 0) ::flock(lock, LOCK_EX);
    if (sh("command -v Xvfb >/dev/null && command -v xwininfo >/dev/null") != 0) return;
    // -noreset: by default the server resets when its last client leaves, and every probe
    // below is such a client; a run connecting during a reset is refused (Qt then aborts).
    pid =
        lines_of(output_of("timeout 900 Xvfb :97 -nolisten tcp -noreset >/dev/null 2>&1 & echo $!"))
            .at(0);
    ready = sh("for i in $(seq 600); do xwininfo -root -display :97 >/dev/null 2>&1 && exit 0; "
               "sleep 0.05; done; exit 1") == 0;
  }
  ~Xvfb() {
    if (!pid.empty()) sh("kill " + pid + " 2>/dev/null");
    if (lock >= 0) ::close(lock);
  }
};

// Shell loop: waits while persona ($p) runs until the preview window appears; seen=1 then.
const std::string kWaitForWindow =
    "seen=0; while kill -0 $p 2>/dev/null; do xwininfo -root -tree -display :97 2>/dev/null | "
    "grep -q '\"persona\"' && seen=1 && break; sleep 0.05; done; ";

}  // namespace

TEST_CASE("run --preview on a display: a window named persona during the run", "[integration]") {
  Xvfb x;
  if (!x.ready) {
    WARN("skipped: Xvfb or xwininfo is not installed (apt-get install xvfb x11-utils)");
    return;
  }
  TempDir dir;
  const std::string out = dir / "out.mp4", stats = dir / "stats.json", err = dir / "err.txt";
  // A slower preset makes the run last while the window is looked for.
  const std::string result = output_of(
      "DISPLAY=:97 " +
      run_cmd(kAoc, out,
              "--preview --set encode.preset=medium --stats '" + stats + "' >/dev/null 2>'" + err +
                  "' & p=$!; " + kWaitForWindow + "wait $p; echo \"seen=$seen rc=$?\""));
  INFO("the run said: " << output_of("cat '" + err + "'"));
  REQUIRE(result == "seen=1 rc=0\n");
  const auto j = read_json(stats);
  REQUIRE(j["frames_out"] == 200);
  REQUIRE(video_pts(out).size() == 200);
}

TEST_CASE("run --preview: q in the window stops the run like the first Ctrl-C", "[integration]") {
  Xvfb x;
  // The key press goes through XTest (libxtst6 comes with x11-utils) from python3's ctypes.
  if (!x.ready || sh("python3 -c 'import ctypes; ctypes.CDLL(\"libXtst.so.6\")' 2>/dev/null")) {
    WARN("skipped: Xvfb, xwininfo, python3 or libXtst is not installed");
    return;
  }
  TempDir dir;
  const std::string in = dir / "long.mkv", out = dir / "out.mp4", stats = dir / "stats.json",
                    press = dir / "press_q.py";
  REQUIRE(sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=640x480:rate=30 -t 30 "
             "-c:v libx264 -preset ultrafast '" +
             in + "'") == 0);
  std::ofstream(press) << "import ctypes\n"
                          "x = ctypes.CDLL('libX11.so.6'); t = ctypes.CDLL('libXtst.so.6')\n"
                          "x.XOpenDisplay.restype = ctypes.c_void_p\n"
                          "x.XStringToKeysym.restype = ctypes.c_ulong\n"
                          "d = ctypes.c_void_p(x.XOpenDisplay(b':97'))\n"
                          "k = x.XKeysymToKeycode(d, x.XStringToKeysym(b'q'))\n"
                          "t.XTestFakeKeyEvent(d, k, 1, 0); t.XTestFakeKeyEvent(d, k, 0, 0)\n"
                          "x.XFlush(d)\n";
  const std::string err = output_of(
      "DISPLAY=:97 " + run_cmd(in, out,
                               "--preview --set encode.preset=medium --stats '" + stats +
                                   "' 2>&1 >/dev/null & p=$!; " + kWaitForWindow +
                                   "sleep 0.5; python3 '" + press + "'; wait $p; echo rc=$?"));
  INFO(err);
  REQUIRE(err.find("stopped: the preview was closed; output finalised") != std::string::npos);
  REQUIRE(err.find("rc=0") != std::string::npos);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 0);
  REQUIRE(frames < 900);
  REQUIRE(read_json(stats)["frames_out"] == frames);
  REQUIRE(output_of("ffmpeg -nostdin -v error -i '" + out + "' -f null - 2>&1") == "");
}

TEST_CASE("stdin to stdout: matroska by default, y4m and rawvideo on request", "[integration]") {
  TempDir dir;
  const std::string fast = dir / "fast.mp4";  // an MP4 from a pipe needs its index first
  REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc + "' -c copy -movflags +faststart '" + fast +
             "'") == 0);
  REQUIRE(
      output_of("cat '" + fast + "' | " + run_cmd("-", "-", "2>/dev/null") +
                " | ffprobe -v error -count_frames -show_entries stream=codec_name,nb_read_frames "
                "-of csv=p=0 -") == "h264,200\naac,126\n");
  REQUIRE(output_of(run_cmd(fast, "-", "-f y4m 2>/dev/null") +
                    " | ffprobe -v error -count_frames -show_entries stream=nb_read_frames,width "
                    "-of csv=p=0 -") == "512,200\n");
  REQUIRE(output_of(run_cmd(fast, "-", "-f rawvideo 2>/dev/null") + " | wc -c") ==
          std::to_string(512 * 512 * 3 * 200) + "\n");
}

TEST_CASE("odd frame sizes, rotation metadata and variable frame rate are kept", "[integration]") {
  TempDir dir;
  SECTION("641x479") {
    const std::string in = dir / "odd.mkv", out = dir / "odd.mp4";
    REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc +
               "' -frames:v 30 -vf scale=641:479 -c:v ffv1 '" + in + "'") == 0);
    REQUIRE(sh(run_cmd(in, out, "2>/dev/null")) == 0);
    REQUIRE(probe(out, "v:0", "width,height") == "641,479");
    REQUIRE(video_pts(out).size() == 30);
    REQUIRE(psnr(out, in) > 40.0);
  }
  SECTION("rotated 90 degrees: the output is upright, as ffmpeg shows it") {
    const std::string plain = dir / "plain.mp4", in = dir / "rot.mp4", out = dir / "upright.mp4",
                      ref = dir / "ref.mkv";
    REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc +
               "' -frames:v 30 -vf scale=320:240 -c:v libx264 -crf 10 '" + plain + "'") == 0);
    REQUIRE(sh("ffmpeg -nostdin -v error -i '" + plain + "' -c copy -metadata:s:v:0 rotate=90 '" +
               in + "'") == 0);
    REQUIRE(sh("ffmpeg -nostdin -v error -i '" + in + "' -c:v ffv1 '" + ref + "'") ==
            0);  // autorotated
    // A fine crf, so that the comparison measures the rotation, not the encoder.
    REQUIRE(sh(run_cmd(in, out, "--set encode.crf=10 2>/dev/null")) == 0);
    REQUIRE(probe(out, "v:0", "width,height") == "240,320");
    REQUIRE(psnr(out, ref) > 40.0);
  }
  SECTION("variable frame rate") {
    const std::string in = dir / "vfr.mkv", out = dir / "vfr_out.mkv";
    // Frame intervals of 40 ms, then 100 ms.
    REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc +
               "' -frames:v 60 -vf "
               "\"setpts='if(lt(N,20),N*0.04,0.8+(N-20)*0.1)/TB'\" "
               "-fps_mode passthrough -c:v libx264 '" +
               in + "'") == 0);
    REQUIRE(sh(run_cmd(in, out, "2>/dev/null")) == 0);
    const auto pts = video_pts(out);
    REQUIRE(pts == video_pts(in));
    REQUIRE(pts.size() == 60);
    REQUIRE(std::atof(pts[30].c_str()) - std::atof(pts[0].c_str()) == Approx(1.8).margin(0.002));
  }
}

TEST_CASE("bad inputs fail with a clear message and a non-zero exit", "[integration]") {
  TempDir dir;
  const std::string out = dir / "out.mp4";
  const auto fails_with = [&](const std::string& in, const std::string& message) {
    const std::string err = output_of(run_cmd(in, out, "2>&1 >/dev/null; echo \"rc=$?\""));
    INFO(err);
    REQUIRE(err.find("persona: " + in + ": " + message) != std::string::npos);
    REQUIRE(err.find("rc=1") != std::string::npos);
  };
  std::ofstream(dir / "empty.mp4").close();
  std::ofstream(dir / "text.mp4") << "this is not a video\n";
  REQUIRE(sh("head -c 200000 /dev/urandom > '" + dir / "random.mp4" + "'") == 0);
  REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc + "' -vn -c copy '" + dir / "audio.m4a" +
             "'") == 0);
  fails_with(dir / "missing.mp4", "cannot open: No such file or directory");
  fails_with(dir / "empty.mp4", "cannot open: Invalid data found when processing input");
  fails_with(dir / "text.mp4", "cannot open: Invalid data found when processing input");
  fails_with(dir / "random.mp4", "cannot open: Invalid data found when processing input");
  fails_with(dir / "audio.m4a", "no video stream");
  REQUIRE(!std::filesystem::exists(out));
}

TEST_CASE("a truncated file: the frames before the damage come out, playable, and an error",
          "[integration]") {
  TempDir dir;
  const std::string fast = dir / "fast.mp4", cut = dir / "cut.mp4", out = dir / "out.mp4";
  REQUIRE(sh("ffmpeg -nostdin -v error -i '" + kAoc + "' -c copy -movflags +faststart '" + fast +
             "'") == 0);
  const auto size = std::filesystem::file_size(fast);
  REQUIRE(sh("head -c " + std::to_string(size / 2) + " '" + fast + "' > '" + cut + "'") == 0);
  const std::string err = output_of(run_cmd(cut, out, "2>&1 >/dev/null; echo \"rc=$?\""));
  INFO(err);
  REQUIRE(err.find("persona: " + cut + ": the file is cut short") != std::string::npos);
  REQUIRE(err.find("rc=1") != std::string::npos);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 50);  // the first half of 200, less the damaged tail
  REQUIRE(frames < 120);
  // Playable: ffmpeg decodes every frame without an error.
  REQUIRE(output_of("ffmpeg -nostdin -v error -i '" + out + "' -f null - 2>&1") == "");
}

TEST_CASE("SIGINT mid-run: a playable output whose frame count matches its stats",
          "[integration]") {
  TempDir dir;
  const std::string in = dir / "long.mkv", out = dir / "out.mp4", stats = dir / "stats.json";
  REQUIRE(sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=640x480:rate=30 -t 60 "
             "-c:v libx264 -preset ultrafast '" +
             in + "'") == 0);
  // A slow preset keeps the run going well past the signal. The signal waits for the output's
  // temporary file: a background job ignores SIGINT until persona installs its handler, which
  // a slow start (a sanitizer build, a loaded machine) may not have done after a fixed delay.
  const std::string cmd =
      run_cmd(in, out,
              "--set encode.preset=medium --stats '" + stats +
                  "' 2>/dev/null & pid=$!; for i in $(seq 600); do ls -A '" + dir.path.string() +
                  "' | grep -q '^\\.out\\.mp4\\.tmp-' && break; sleep 0.05; done; sleep 1; "
                  "kill -INT $pid; wait $pid");
  REQUIRE(sh(cmd) == 0);
  const auto j = read_json(stats);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 0);
  REQUIRE(frames < 1800);
  REQUIRE(j["frames_out"] == frames);
  REQUIRE(j["frames_in"] == frames);
  REQUIRE(output_of("ffmpeg -nostdin -v error -i '" + out + "' -f null - 2>&1") == "");
}
