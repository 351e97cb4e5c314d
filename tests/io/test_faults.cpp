// `persona run` when the world fails around it: an input that stalls, an output that cannot
// be written (a full disk, a closed pipe), signals at different points. Each ends with a
// clear message, never a hang, and leaves a playable output or the old file untouched —
// never a half-written file under the final name.
#include <fstream>
#include <iterator>

#include <signal.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "tests/support/media_check.hpp"

using namespace persona::test;
namespace fs = std::filesystem;

namespace {

// 320x240 at 25 fps without audio: `seconds` long.
std::string make_clip(const TempDir& dir, int seconds) {
  const std::string clip = dir / ("clip" + std::to_string(seconds) + ".mkv");
  REQUIRE(sh("ffmpeg -nostdin -v error -f lavfi -i testsrc2=size=320x240:rate=25 -t " +
             std::to_string(seconds) + " -c:v libx264 -preset ultrafast '" + clip + "'") == 0);
  return clip;
}

std::string file_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// The old file a run is about to replace: 8 kB that no run writes.
std::string put_old_file(const std::string& path) {
  std::string old(8192, '\0');
  for (std::size_t i = 0; i < old.size(); ++i) old[i] = static_cast<char>(i * 7 + 3);
  std::ofstream(path, std::ios::binary) << old;
  return old;
}

bool has_temp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return true;
  return false;
}

bool plays(const std::string& file) {
  return !video_pts(file).empty() &&
         output_of("ffmpeg -nostdin -v error -i '" + file + "' -f null - 2>&1") == "";
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

// "persona run" on `in` into `out`, in the background ($pid), its stderr into `err`.
std::string start(const std::string& in, const std::string& out, const std::string& err,
                  const std::string& extra = "") {
  return persona_cmd("run -i '" + in + "' -o '" + out + "'" + extra + " 2>'" + err +
                     "' & pid=$!; ");
}

}  // namespace

TEST_CASE("faults: stdin that goes quiet: a timeout, the frames before it written",
          "[integration]") {
  TempDir dir;
  const std::string clip = make_clip(dir, 2), out = dir / "out.mp4", stats = dir / "s.json";
  // Two thirds of the clip, then a writer that keeps the pipe open and says nothing until
  // persona has ended (a watchdog of 60 s): however slowly persona gets through the data
  // before, it then sees the silence.
  const auto part = fs::file_size(clip) * 2 / 3;
  const std::string ended = dir / "ended";
  const CommandResult r = run_command(
      "{ head -c " + std::to_string(part) + " '" + clip + "'; for i in $(seq 600); do [ -e '" +
      ended + "' ] && break; sleep 0.1; done; } | { timeout 60 " +
      persona_cmd("run -i - -o '" + out + "' --stats '" + stats + "' --set run.input_timeout_s=1") +
      "; rc=$?; touch '" + ended + "'; exit $rc; }");
  INFO(r.output);
  REQUIRE(r.exit_code == 1);
  REQUIRE(r.output.find("persona: stdin: no data for 1 s; the input stalled "
                        "(run.input_timeout_s)\n") != std::string::npos);
  const auto frames = video_pts(out).size();
  REQUIRE(frames > 10);
  REQUIRE(frames < 50);
  REQUIRE(read_json(stats)["frames_out"] == frames);
  REQUIRE(plays(out));
}

TEST_CASE("faults: a full disk: a clear error, the input stops, no file left", "[integration]") {
  TempDir dir;
  const std::string clip = make_clip(dir, 20), stats = dir / "s.json";
  SECTION("/dev/full") {
    const CommandResult r = run_command(
        "timeout 120 " +
        persona_cmd("run -i '" + clip + "' -o /dev/full -f matroska --stats '" + stats + "'"));
    INFO(r.output);
    REQUIRE(r.exit_code == 1);
    REQUIRE(r.output.find("persona: /dev/full: cannot write video: No space left on device\n") !=
            std::string::npos);
    REQUIRE(read_json(stats)["frames_in"] < 500);  // stopped reading at the error
    REQUIRE(fs::is_character_file("/dev/full"));   // written to, not renamed over
  }
  SECTION("a 100 kB tmpfs") {
    const fs::path mnt = dir.path / "tiny";
    fs::create_directories(mnt);
    const std::string out = (mnt / "out.mp4").string();
    // A private mount namespace (unshare): the mount vanishes with the command.
    const std::string mount =
        "unshare -m sh -c \"mount -t tmpfs -o size=100k tmpfs '" + mnt.string() + "' && ";
    if (sh(mount + "true\" 2>/dev/null") != 0) {
      WARN("skipped: cannot mount a tmpfs here (needs root or user namespaces)");
      return;
    }
    const std::string old = dir / "old.bin";
    put_old_file(old);
    // Inside the double quotes: \$? is the inner shell's.
    const CommandResult r =
        run_command(mount + "cp '" + old + "' '" + out + "' && timeout 120 " +
                    persona_cmd("run -i '" + clip + "' -o '" + out + "' --stats '" + stats + "'") +
                    "; echo rc=\\$?; cmp -s '" + old + "' '" + out +
                    "' && echo old-untouched; ls -A '" + mnt.string() + "'\"");
    INFO(r.output);
    REQUIRE(r.output.find("persona: " + out + ": cannot write video: No space left on device\n") !=
            std::string::npos);
    REQUIRE(r.output.find("rc=1\nold-untouched\nout.mp4\n") != std::string::npos);
    REQUIRE(read_json(stats)["frames_in"] < 500);
  }
}

TEST_CASE("faults: a reader that closes stdout: EPIPE ends the run with an error",
          "[integration]") {
  TempDir dir;
  const std::string clip = make_clip(dir, 20), err = dir / "err", rc = dir / "rc";
  REQUIRE(sh("{ timeout 120 " + persona_cmd("run -i '" + clip + "' -o - 2>'" + err + "'") +
             "; echo $? > '" + rc + "'; } | head -c 1000 > /dev/null") == 0);
  const std::string said = file_bytes(err);
  INFO(said);
  REQUIRE(file_bytes(rc) == "1\n");
  REQUIRE(said.find("persona: stdout: cannot write video: Broken pipe\n") != std::string::npos);
}

TEST_CASE("faults: signals: a playable output or the old file, never a partial one",
          "[integration]") {
  TempDir dir;
  const std::string out = dir / "out.mp4", err = dir / "err", stats = dir / "s.json";
  const std::string old = put_old_file(out);
  const std::string slow = " --set encode.preset=veryslow";
  SECTION("SIGTERM mid-run: finalised, every frame read is written") {
    const std::string clip = make_clip(dir, 20);
    REQUIRE(sh(start(clip, out, err, slow + " --stats '" + stats + "'") + wait_for_output(out) +
               "kill -TERM $pid; wait $pid") == 0);
    const std::string said = file_bytes(err);
    INFO(said);
    REQUIRE(said.rfind("stopped by signal; ", 0) == 0);
    if (said.find("no frame was written: " + out + " left as it was\n") != std::string::npos) {
      // The signal came before the first frame was encoded (a slow, sanitized build): there
      // is nothing to finalise, and the old file stays.
      REQUIRE(file_bytes(out) == old);
      REQUIRE(!has_temp_files(dir.path));
      return;
    }
    REQUIRE(said.rfind("stopped by signal; output finalised\n", 0) == 0);
    const auto frames = video_pts(out).size();
    REQUIRE(frames < 500);
    REQUIRE(read_json(stats)["frames_in"] == frames);
    REQUIRE(read_json(stats)["frames_out"] == frames);
    REQUIRE(plays(out));
  }
  SECTION("SIGPIPE mid-run: ignored, the run completes") {
    const std::string clip = make_clip(dir, 4);
    REQUIRE(sh(start(clip, out, err, slow) + wait_for_output(out) +
               "kill -PIPE $pid && wait $pid") == 0);
    REQUIRE(video_pts(out).size() == 100);
    REQUIRE(plays(out));
  }
  SECTION("a second SIGINT: exit 130 at once, the old file untouched") {
    const std::string clip = make_clip(dir, 20);
    // Without tune=zerolatency x264 holds frames in its lookahead: the first SIGINT's
    // finalisation takes seconds, and the second lands in it (signals sent together would
    // merge into one).
    REQUIRE(sh(start(clip, out, err, slow + " --set encode.tune=") + wait_for_output(out) +
               "sleep 1; kill -INT $pid; sleep 0.3; kill -INT $pid; wait $pid") == 130);
    REQUIRE(file_bytes(out) == old);
    REQUIRE(!has_temp_files(dir.path));
  }
  SECTION("SIGKILL mid-run: the old file untouched") {
    const std::string clip = make_clip(dir, 20);
    REQUIRE(sh(start(clip, out, err, slow) + wait_for_output(out) + "kill -KILL $pid; wait $pid") ==
            137);
    REQUIRE(file_bytes(out) == old);
  }
  SECTION("SIGINT while stdin is still being opened: exit 130, nothing written") {
    // A writer silent until persona has ended; the signal once persona handles it (how long
    // a process takes to get there depends on the machine's load).
    const std::string ended = dir / "ended", pid_file = dir / "pid", rc_file = dir / "rc";
    REQUIRE(
        sh("( { for i in $(seq 600); do [ -e '" + ended + "' ] && break; sleep 0.1; done; } | " +
           persona_cmd("run -i - -o '" + out + "' --set run.input_timeout_s=60 2>'" + err + "'") +
           " & echo $! > '" + pid_file + "'; wait $!; echo $? > '" + rc_file + "'; touch '" +
           ended + "' ) &") == 0);
    REQUIRE(sh("for i in $(seq 600); do [ -s '" + pid_file + "' ] && break; sleep 0.1; done") == 0);
    const pid_t pid = std::stoi(file_bytes(pid_file));
    REQUIRE(wait_until_catches(pid, SIGINT));
    REQUIRE(::kill(pid, SIGINT) == 0);
    REQUIRE(sh("for i in $(seq 600); do [ -s '" + rc_file + "' ] && break; sleep 0.1; done") == 0);
    REQUIRE(file_bytes(rc_file) == "130\n");
    REQUIRE(file_bytes(err).rfind("persona: interrupted; nothing written\n", 0) == 0);
    REQUIRE(file_bytes(out) == old);
    REQUIRE(!has_temp_files(dir.path));
  }
}
