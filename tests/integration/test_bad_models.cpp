// `persona run` refuses bad models and bad configuration before any output exists, naming
// the file or the key (the reader itself: tests/core/test_model_file.cpp, test_config.cpp).
#include <catch2/catch.hpp>

#include <fstream>
#include <iterator>

#include "tests/support/command.hpp"

using namespace persona::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const std::string kClip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

// Exit 1 with `message` and no output file.
void refused(const fs::path& dir, const std::string& args, const std::string& message) {
  const std::string out = (dir / "out.mp4").string();
  const CommandResult r =
      run_command(persona_cmd("run -i '" + kClip + "' -o '" + out + "' " + args));
  INFO(args << ": " << r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains(message));
  CHECK_FALSE(fs::exists(out));
}

}  // namespace

TEST_CASE("bad models: truncated, bit-flipped, foreign and future puppets are refused by name",
          "[integration][bad_models]") {
  TempDir dir("bad_models");
  std::ifstream f(kModels / "obama.persona", std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  REQUIRE(good.size() > 1000);
  const std::string driver = " --driver-model '" + (kModels / "aoc.persona").string() + "'";
  const auto puppet_from = [&](const std::string& name, const std::string& bytes) {
    const std::string path = dir / name;
    std::ofstream(path, std::ios::binary) << bytes;
    return "--mode mesh --puppet '" + path + "'" + driver;
  };
  refused(dir.path, puppet_from("cut.persona", good.substr(0, good.size() / 2)),
          "persona: " + dir / "cut.persona" + ": ");
  refused(dir.path, puppet_from("cut.persona", good.substr(0, good.size() / 2)), "truncated");
  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x10);
  refused(dir.path, puppet_from("flipped.persona", flipped),
          "persona: " + dir / "flipped.persona" + ": corrupt model (checksum mismatch)");
  refused(dir.path, puppet_from("photo.persona", "\x89PNG\r\n\x1a\n and then some image data"),
          "persona: " + dir / "photo.persona" + ": not a persona model");
  std::string future = good;
  future[8] = 99;  // the format version, the u32 after the magic
  refused(dir.path, puppet_from("future.persona", future),
          "persona: " + dir / "future.persona" + ": model format version 99 is newer");
}

TEST_CASE("bad config: run's keys refused by name: unknown, wrong type, out of range",
          "[integration][bad_models]") {
  TempDir dir("bad_run_config");
  refused(dir.path, "--set run.input_timeout=5", "unknown key 'run.input_timeout'");
  std::ofstream(dir / "bad.toml") << "[run]\ninput_timeout_s = \"soon\"\n";
  refused(dir.path, "--config '" + dir / "bad.toml" + "'", "bad.toml:2");
  refused(dir.path, "--config '" + dir / "bad.toml" + "'", "run.input_timeout_s");
  refused(dir.path, "--set run.input_timeout_s=-1", "run.input_timeout_s");
  refused(dir.path, "--set run.input_timeout_s=-1", "out of range");
}

TEST_CASE("bad output: a model is never renamed over a device", "[integration][bad_models]") {
  const std::string stills = std::string(PERSONA_SAMPLES_DIR) + "/stills";
  const CommandResult r = run_command(persona_cmd("build '" + stills + "' -o /dev/null"));
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("/dev/null: not a regular file; cannot write here"));
  CHECK(fs::is_character_file("/dev/null"));
}
