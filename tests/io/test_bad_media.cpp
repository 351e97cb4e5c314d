// `persona run --mode passthrough` on media that is damaged, unusual or not video at all:
// each ends in a playable output with every frame, or in a clear error and exit 1 with no
// output. (Truncated files, rotation, variable frame rate, odd sizes, audio-only and
// non-media files: test_run.cpp.)
#include <fstream>
#include <iterator>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include "tests/support/media_check.hpp"

using namespace persona::test;

namespace {

const std::string kAoc = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

std::string run_args(const std::string& in, const std::string& out) {
  return "run --mode passthrough -i '" + in + "' -o '" + out + "'";
}

void make(const std::string& ffmpeg_args) {
  REQUIRE(sh("ffmpeg -nostdin -v error -y " + ffmpeg_args) == 0);
}

// What ffmpeg itself decodes of the first video stream: frame count and errors.
std::string decode_errors(const std::string& file) {
  return output_of("ffmpeg -nostdin -v error -i '" + file + "' -map 0:v:0 -f null - 2>&1");
}

std::size_t frames_of(const std::string& file) {
  const std::string n = probe(file, "v:0", "nb_read_frames -count_frames");
  return n.empty() ? 0 : std::stoul(n);
}

// Runs persona on `in`, expecting an error naming `in` and exit 1, with nothing at `out`.
void refused(const std::string& in, const std::string& out, const std::string& message,
             const std::string& extra = "") {
  const CommandResult r = run_command(persona_cmd(run_args(in, out) + extra));
  INFO(r.output);
  REQUIRE(r.exit_code == 1);
  REQUIRE(r.output.find("persona: " + message) != std::string::npos);
  REQUIRE(!std::filesystem::exists(out));
}

// Runs persona on `in`, expecting success and every frame of it in a cleanly decoding `out`.
std::string passed(const std::string& in, const std::string& out, std::size_t frames,
                   const std::string& extra = "") {
  const CommandResult r = run_command(persona_cmd(run_args(in, out) + extra));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  REQUIRE(frames_of(out) == frames);
  REQUIRE(decode_errors(out) == "");
  return r.output;
}

}  // namespace

TEST_CASE("bad media: bit flips in the data: every frame out, playable", "[integration]") {
  TempDir dir;
  const std::string clean = dir / "clean.mp4", flipped = dir / "flipped.mp4", out = dir / "out.mp4";
  make("-i '" + kAoc + "' -t 2 -c copy -movflags +faststart '" + clean + "'");
  std::ifstream f(clean, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  // 200 single-bit flips past the index at the front, at fixed pseudo-random places.
  std::uint32_t x = 12345;
  for (int i = 0; i < 200; ++i) {
    x = x * 1664525u + 1013904223u;
    const std::size_t at = bytes.size() / 10 + x % (bytes.size() - bytes.size() / 10);
    bytes[at] = static_cast<char>(bytes[at] ^ (1 << (x >> 29)));
  }
  std::ofstream(flipped, std::ios::binary) << bytes;
  REQUIRE(decode_errors(flipped) != "");  // the damage is real
  const std::size_t frames = frames_of(flipped);
  REQUIRE(frames == 50);
  passed(flipped, out, frames);
}

TEST_CASE("bad media: streams joined end to end, frame size changing: one timeline, scaled",
          "[integration]") {
  TempDir dir;
  const std::string a = dir / "a.ts", b = dir / "b.ts", joined = dir / "joined.ts",
                    out = dir / "out.mkv", b_scaled = dir / "b_scaled.mkv";
  // Each part with a second of audio: both parts' timestamps start at the same time.
  const std::string src =
      "-f lavfi -i testsrc2=size=320x240:rate=25 -f lavfi -i sine=duration=1 -frames:v 25 "
      "-c:a aac ";
  make(src + "-c:v libx264 -preset ultrafast -f mpegts '" + a + "'");
  make(src + "-vf scale=160:120 -c:v libx264 -preset ultrafast -f mpegts '" + b + "'");
  REQUIRE(sh("cat '" + a + "' '" + b + "' > '" + joined + "'") == 0);
  const std::string said = passed(joined, out, 50);
  REQUIRE(said.find("persona: " + joined +
                    ": the frame size changes to 160x120 at frame 25; scaled to 320x240\n") !=
          std::string::npos);
  REQUIRE(said.find("frame size changes", said.find("frame size changes") + 1) ==
          std::string::npos);
  REQUIRE(probe(out, "v:0", "width,height") == "320,240");
  // The second half's timeline continues the first's, audio with it (copied, every packet).
  const std::string packets = "nb_read_packets -count_packets";
  REQUIRE(probe(out, "a:0", packets) == probe(joined, "a:0", packets));
  const auto pts = video_pts(out);
  REQUIRE(pts.size() == 50);
  REQUIRE(std::stod(pts[49]) - std::stod(pts[0]) == Approx(49 / 25.0).margin(0.002));
  // Its frames are the small part's, scaled as ffmpeg scales them (bilinear).
  make("-i '" + b + "' -vf scale=320:240:flags=bilinear -c:v ffv1 '" + b_scaled + "'");
  const std::string second = dir / "second.mkv";
  make("-i '" + out + "' -vf trim=start_frame=25,setpts=PTS-STARTPTS -c:v ffv1 '" + second + "'");
  REQUIRE(psnr(second, b_scaled) > 35.0);
}

TEST_CASE("bad media: 1x1 and 8K frames", "[integration]") {
  TempDir dir;
  SECTION("1x1") {
    const std::string in = dir / "tiny.mkv", out = dir / "tiny.mp4";
    make("-f lavfi -i testsrc2=size=64x64:rate=25 -frames:v 25 -vf scale=1:1 -c:v ffv1 '" + in +
         "'");
    passed(in, out, 25);
    REQUIRE(probe(out, "v:0", "width,height") == "1,1");
  }
  SECTION("7680x4320") {
    const std::string in = dir / "8k.mp4", out = dir / "8k_out.mkv";
    make(
        "-f lavfi -i testsrc2=size=7680x4320:rate=25 -frames:v 2 -c:v libx264 -preset "
        "ultrafast '" +
        in + "'");
    passed(in, out, 2, " --set encode.preset=ultrafast");
    REQUIRE(probe(out, "v:0", "width,height") == "7680,4320");
    REQUIRE(psnr(out, in) > 35.0);
  }
}

TEST_CASE("bad media: 10-bit and 4:4:4 pictures come out as ffmpeg converts them",
          "[integration]") {
  TempDir dir;
  for (const char* pix_fmt : {"yuv420p10le", "yuv444p", "yuv422p"}) {
    INFO(pix_fmt);
    const std::string in = dir / (std::string(pix_fmt) + ".mkv"), out = dir / "out.mkv",
                      ref = dir / "ref.mkv";
    make("-f lavfi -i testsrc2=size=320x240:rate=25 -frames:v 25 -pix_fmt " + std::string(pix_fmt) +
         " -c:v libx264 -preset ultrafast -crf 0 '" + in + "'");
    REQUIRE(probe(in, "v:0", "pix_fmt") == pix_fmt);
    passed(in, out, 25, " --set encode.crf=0");
    REQUIRE(probe(out, "v:0", "pix_fmt") == "yuv420p");
    // The reference: ffmpeg's own conversion of the same frames to 8-bit 4:2:0. (The BGR8
    // the filters work on rounds 10-bit values once more: 39.4 dB measured against it.)
    make("-i '" + in + "' -pix_fmt yuv420p -c:v ffv1 '" + ref + "'");
    const double db = psnr(out, ref);
    UNSCOPED_INFO(pix_fmt << ": " << db << " dB");
    REQUIRE(db > 38.0);
  }
}

TEST_CASE("bad media: zero-duration inputs", "[integration]") {
  TempDir dir;
  const std::string out = dir / "out.mp4";
  const std::string src = "-f lavfi -i testsrc2=size=64x64:rate=25 -c:v libx264 ";
  SECTION("a Matroska file with a video track and no frames") {
    make(src + "-frames:v 0 '" + dir / "none.mkv" + "'");
    refused(dir / "none.mkv", out, dir / "none.mkv" + ": cannot open: no media data in it");
  }
  SECTION("an MP4 file without frames (ffmpeg writes no track)") {
    make(src + "-frames:v 0 '" + dir / "none.mp4" + "'");
    refused(dir / "none.mp4", out, dir / "none.mp4" + ": no video stream");
  }
  SECTION("a single frame") {
    make(src + "-frames:v 1 '" + dir / "one.mp4" + "'");
    passed(dir / "one.mp4", out, 1);
  }
  SECTION("stdin that ends at once") {
    const CommandResult r = run_command(persona_cmd(run_args("-", out)) + " < /dev/null");
    INFO(r.output);
    REQUIRE(r.exit_code == 1);
    REQUIRE(r.output.find("persona: stdin: cannot open: Invalid data found when processing "
                          "input") != std::string::npos);
  }
}

TEST_CASE("bad media: a subtitle-only file has no video", "[integration]") {
  TempDir dir;
  const std::string srt = dir / "s.srt", mkv = dir / "subs.mkv";
  std::ofstream(srt) << "1\n00:00:00,000 --> 00:00:01,000\nhello\n";
  make("-i '" + srt + "' '" + mkv + "'");
  REQUIRE(probe(mkv, "s:0", "codec_type") == "subtitle");
  refused(mkv, dir / "out.mp4", mkv + ": no video stream");
}

TEST_CASE("bad media: a URL that refuses, and one that never answers, fail with the reason",
          "[integration]") {
  TempDir dir;
  const std::string out = dir / "out.mp4";
  // A listening socket that accepts connections (the kernel does) but never answers.
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(s >= 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof addr;
  REQUIRE(::bind(s, reinterpret_cast<sockaddr*>(&addr), len) == 0);
  REQUIRE(::listen(s, 4) == 0);
  REQUIRE(::getsockname(s, reinterpret_cast<sockaddr*>(&addr), &len) == 0);
  const std::string silent = "http://127.0.0.1:" + std::to_string(ntohs(addr.sin_port)) + "/x.mp4";
  // A port nothing listens on: the one just used, closed again.
  const int c = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in caddr{};
  caddr.sin_family = AF_INET;
  caddr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t clen = sizeof caddr;
  REQUIRE(::bind(c, reinterpret_cast<sockaddr*>(&caddr), clen) == 0);
  REQUIRE(::getsockname(c, reinterpret_cast<sockaddr*>(&caddr), &clen) == 0);
  ::close(c);
  const std::string closed = "http://127.0.0.1:" + std::to_string(ntohs(caddr.sin_port)) + "/x.mp4";

  refused(closed, out, closed + ": cannot open: Connection refused");
  // `timeout` bounds the test should the input timeout not work (exit 124, a failure).
  const CommandResult r = run_command("timeout 60 " + persona_cmd(run_args(silent, out)) +
                                      " --set run.input_timeout_s=1");
  INFO(r.output);
  REQUIRE(r.exit_code == 1);
  REQUIRE(r.output.find("persona: " + silent +
                        ": no data for 1 s; the input stalled (run.input_timeout_s)") !=
          std::string::npos);
  REQUIRE(!std::filesystem::exists(out));
  ::close(s);
}
